//! Partner suggestions: for a posed character, the two-person frames of a data set where one
//! character stands most like it and the other stands where its partner stands now, and the
//! other's pose from each, placed on the posed character as it was placed in the data.
//!
//! The index is built once when the data is loaded: per frame (every [`STRIDE`]th) and per role
//! (either character as the posed one), the posed character's joint positions in its own root
//! frame and the partner's root placement relative to it. A query is a brute-force nearest
//! neighbour search over those vectors: for the 21 sparring bouts (25 200 frames) about 25 000
//! vectors of 160 numbers, a few milliseconds.

use duet_motion::features::Frame;
use duet_motion::features::JointFeature;
use duet_motion::root::BodyJoints;
use glam::Vec3;

use crate::posing::root_of;

/// Every this many frames of a take go into the index.
pub const STRIDE: usize = 2;

/// One suggestion: where it comes from, how far its posed character and placement are from the
/// query, and the partner's pose placed on the posed character (world).
#[derive(Clone, Debug, PartialEq)]
pub struct Suggestion {
    pub take: String,
    pub frame: usize,
    /// Which character of the take stood like the posed one (0 or 1).
    pub role: usize,
    pub distance: f32,
    pub partner: Frame,
}

#[derive(Debug)]
struct Entry {
    take: usize,
    frame: usize,
    role: usize,
}

/// The searchable frames of a data set.
#[derive(Debug)]
pub struct PartnerIndex {
    /// The network joints the frames are in.
    pub joints: Vec<String>,
    body: BodyJoints,
    takes: Vec<(String, [Vec<Frame>; 2])>,
    entries: Vec<Entry>,
    features: Vec<f32>,
    dim: usize,
}

/// The query vector: the posed character's joints in its root frame, then the partner's root
/// offset and facing in that frame, weighted so that a metre of placement counts like a metre
/// at every joint.
fn features(posed: &[JointFeature], partner: &[JointFeature], body: &BodyJoints) -> Vec<f32> {
    let root = root_of(posed, body);
    let to_root = root.inverse();
    let mut out = Vec::with_capacity(posed.len() * 3 + 4);
    for f in posed {
        out.extend_from_slice(&to_root.transform_point(f.position).to_array());
    }
    let weight = (posed.len() as f32).sqrt();
    let other = root_of(partner, body);
    let offset = to_root.transform_point(other.translation);
    let facing = to_root.transform_vector(other.rotation * Vec3::Z);
    out.extend([offset.x, offset.z, facing.x, facing.z].map(|v| v * weight));
    out
}

impl PartnerIndex {
    /// Indexes the takes (each two characters' frames, network joints, world space).
    pub fn build(
        joints: Vec<String>,
        body: BodyJoints,
        takes: Vec<(String, [Vec<Frame>; 2])>,
    ) -> Self {
        let dim = joints.len() * 3 + 4;
        let mut entries = Vec::new();
        let mut features_all = Vec::new();
        for (t, (_, frames)) in takes.iter().enumerate() {
            let n = frames[0].len().min(frames[1].len());
            for f in (0..n).step_by(STRIDE) {
                for role in 0..2 {
                    let (posed, partner) = (&frames[role][f], &frames[1 - role][f]);
                    if posed.len() != joints.len() || partner.len() != joints.len() {
                        continue;
                    }
                    let v = features(posed, partner, &body);
                    if v.iter().all(|x| x.is_finite()) {
                        features_all.extend(v);
                        entries.push(Entry {
                            take: t,
                            frame: f,
                            role,
                        });
                    }
                }
            }
        }
        Self {
            joints,
            body,
            takes,
            entries,
            features: features_all,
            dim,
        }
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The `k` nearest frames to `posed` with its partner at `partner` (both world space),
    /// nearest first, each with the data's partner pose placed on `posed`.
    pub fn query(
        &self,
        posed: &[JointFeature],
        partner: &[JointFeature],
        k: usize,
    ) -> Vec<Suggestion> {
        if posed.len() != self.joints.len() || partner.len() != self.joints.len() {
            return Vec::new();
        }
        let q = features(posed, partner, &self.body);
        if q.iter().any(|x| !x.is_finite()) {
            return Vec::new();
        }
        let mut best: Vec<(f32, usize)> = Vec::with_capacity(k + 1);
        for (i, v) in self.features.chunks_exact(self.dim).enumerate() {
            let d: f32 = v.iter().zip(&q).map(|(a, b)| (a - b) * (a - b)).sum();
            if best.len() < k || d < best[best.len() - 1].0 {
                let at = best.partition_point(|b| b.0 <= d);
                best.insert(at, (d, i));
                best.truncate(k);
            }
        }
        let here = root_of(posed, &self.body);
        best.into_iter()
            .map(|(d, i)| {
                let e = &self.entries[i];
                let (name, frames) = &self.takes[e.take];
                let data_posed = &frames[e.role][e.frame];
                let data_partner = &frames[1 - e.role][e.frame];
                let t = here * root_of(data_posed, &self.body).inverse();
                Suggestion {
                    take: name.clone(),
                    frame: e.frame,
                    role: e.role,
                    distance: (d / self.dim as f32).sqrt(),
                    partner: data_partner.iter().map(|f| f.transformed(&t)).collect(),
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use duet_data::JointMap;
    use duet_data::sparring::{SparringConfig, generate};

    fn index() -> (PartnerIndex, Vec<[Vec<Frame>; 2]>) {
        let bouts = generate(&SparringConfig {
            seconds: 20.0,
            seed: 3,
            bout_seconds: 10.0,
        })
        .unwrap();
        let map = JointMap::detect(&bouts[0].a.skeleton).unwrap();
        let takes: Vec<(String, [Vec<Frame>; 2])> = bouts
            .iter()
            .map(|b| {
                (
                    b.id.clone(),
                    [map.clip_features(&b.a), map.clip_features(&b.b)],
                )
            })
            .collect();
        let frames = takes.iter().map(|t| t.1.clone()).collect();
        (
            PartnerIndex::build(map.names.clone(), map.body, takes),
            frames,
        )
    }

    #[test]
    fn a_frame_of_the_data_finds_itself_first_and_its_partner_in_place() {
        let (index, frames) = index();
        assert_eq!(index.len(), 2 * 2 * 150);
        let (posed, partner) = (&frames[1][0][40], &frames[1][1][40]);
        let found = index.query(posed, partner, 5);
        assert_eq!(found.len(), 5);
        assert!(found.windows(2).all(|w| w[0].distance <= w[1].distance));
        assert_eq!((found[0].frame, found[0].role), (40, 0));
        assert!(found[0].distance < 1e-4, "{}", found[0].distance);
        for (a, b) in found[0].partner.iter().zip(partner) {
            assert!(a.position.distance(b.position) < 1e-3);
        }
        // Moved and turned as a whole, the same pose finds the same frame, its partner moved
        // with it.
        let t =
            duet_motion::Transform::new(glam::Quat::from_rotation_y(0.8), Vec3::new(3.0, 0.0, 1.0));
        let moved: Frame = posed.iter().map(|f| f.transformed(&t)).collect();
        let moved_partner: Frame = partner.iter().map(|f| f.transformed(&t)).collect();
        let again = index.query(&moved, &moved_partner, 1);
        assert_eq!(again[0].frame, 40);
        for (a, b) in again[0].partner.iter().zip(&moved_partner) {
            assert!(a.position.distance(b.position) < 1e-3);
        }
        assert!(index.query(&posed[..3], partner, 3).is_empty());
    }
}
