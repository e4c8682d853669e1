//! What a two-person dataset holds, in numbers a user can check against the paper's Sec. 5.1:
//! size, how close the two characters stay, how often a hand is near the partner, and how much
//! the feet slide (a sanity check of the capture and of the unit normalisation).

use duet_motion::metrics::{FOOT_CONTACT_HEIGHT, foot_sliding};
use glam::Vec3;
use serde::Serialize;

use crate::dataset::PairDataset;
use crate::error::DataError;

/// A hand closer than this to the partner's body counts as near the partner, in metres.
pub const HAND_NEAR_M: f32 = 0.15;

/// Radii that turn the partner's head joints and torso bones into a body surface, in metres:
/// "within 15 cm of the head" means of the skin, not of the joint inside the skull.
const HEAD_RADIUS_M: f32 = 0.10;
const TORSO_RADIUS_M: f32 = 0.13;
/// From the wrist joint to the middle of the hand or fist.
const PALM_REACH_M: f32 = 0.07;
/// The planted height of a foot joint: this quantile of its height over the take. The rest pose
/// would do for a rig whose feet rest flat (the sparring generator's), but dancers stand on their
/// toes and heels, and mocap floors sit a few centimetres off.
const PLANTED_QUANTILE: f32 = 0.05;

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DatasetStats {
    pub name: String,
    pub kind: &'static str,
    pub pairs: usize,
    /// Frames per character, over all takes (at 30 fps).
    pub frames: usize,
    pub duration_s: f32,
    /// Joints the network sees, of the full skeleton's.
    pub joints: usize,
    pub skeleton_joints: usize,
    /// Distance between the two characters' hips joints, over all frames.
    pub hip_distance_mean_m: f32,
    pub hip_distance_min_m: f32,
    /// Share of frames where the middle of a hand of either character is within 15 cm of the
    /// other's head or torso surface (`None` when the rig's roles are not known).
    pub hand_near_partner_body: Option<f32>,
    /// How often a hand comes within 15 cm of the partner's head or torso, counted once per
    /// approach, per 10 s of data.
    pub hand_reaches_per_10s: Option<f32>,
    /// The same with any joint of the other character (joint map) as target; holding hands counts.
    pub hand_near_partner_any: Option<f32>,
    /// Mean foot sliding (Zhang et al. 2018) over both characters, in m/s, each foot joint's
    /// planted height taken as the 5 % quantile of its height over the take.
    pub foot_sliding_m_per_s: Option<f32>,
}

/// Computes the statistics of a dataset.
pub fn dataset_stats(dataset: &PairDataset) -> Result<DatasetStats, DataError> {
    let map = &dataset.joint_map;
    let parts = &map.parts;
    let hips = map.body.hips;
    let any_targets: Vec<usize> = (0..map.len()).collect();
    let has_body = !parts.head.is_empty() || !parts.torso.is_empty();
    let roles_known = !parts.hands.is_empty() && has_body;
    let (mut hip_sum, mut hip_min) = (0f64, f32::INFINITY);
    let (mut near_body, mut near_any, mut frames, mut reaches) = (0usize, 0usize, 0usize, 0usize);
    let (mut slide_sum, mut slide_weight) = (0f64, 0usize);
    for take in &dataset.takes {
        let world: [Vec<Vec<Vec3>>; 2] = take.clips().map(|clip| {
            (0..clip.frame_count())
                .map(|f| map.select(&clip.world_positions(f)))
                .collect()
        });
        let mut was_near = vec![false; 2 * parts.hands.len()];
        for t in 0..take.frame_count() {
            let (a, b) = (&world[0][t], &world[1][t]);
            let d = a[hips].distance(b[hips]);
            hip_sum += f64::from(d);
            hip_min = hip_min.min(d);
            let mut any_body = false;
            for (c, (me, other)) in [(a, b), (b, a)].into_iter().enumerate() {
                for (k, &h) in parts.hands.iter().enumerate() {
                    let palm = palm_centre(me, h, map.parents[h]);
                    let close = roles_known
                        && surface_distance(palm, other, parts, &map.parents) < HAND_NEAR_M;
                    let slot = c * parts.hands.len() + k;
                    reaches += usize::from(close && !was_near[slot]);
                    was_near[slot] = close;
                    any_body |= close;
                }
            }
            let near_any_joint = [(a, b), (b, a)].iter().any(|(me, other)| {
                parts.hands.iter().any(|&h| {
                    any_targets
                        .iter()
                        .any(|&j| me[h].distance(other[j]) < HAND_NEAR_M)
                })
            });
            near_body += usize::from(any_body);
            near_any += usize::from(near_any_joint);
            frames += 1;
        }
        if parts.feet.is_empty() || take.frame_count() < 2 {
            continue;
        }
        for (clip, positions) in take.clips().into_iter().zip(&world) {
            let feet: Vec<Vec<Vec3>> = positions
                .iter()
                .map(|p| parts.feet.iter().map(|&f| p[f]).collect())
                .collect();
            let heights = planted_heights(&feet);
            let v = foot_sliding(&feet, &heights, clip.fps, FOOT_CONTACT_HEIGHT)
                .map_err(|e| DataError::Parameter(format!("take {} foot sliding: {e}", take.id)))?;
            slide_sum += f64::from(v) * (take.frame_count() - 1) as f64;
            slide_weight += take.frame_count() - 1;
        }
    }
    let share = |n: usize| (roles_known && frames > 0).then(|| n as f32 / frames as f32);
    Ok(DatasetStats {
        name: dataset.name.clone(),
        kind: dataset.kind.name(),
        pairs: dataset.takes.len(),
        frames: dataset.frame_count(),
        duration_s: dataset.takes.iter().map(|t| t.a.duration()).sum(),
        joints: map.len(),
        skeleton_joints: dataset.takes.first().map_or(0, |t| t.a.skeleton.len()),
        hip_distance_mean_m: if frames > 0 {
            (hip_sum / frames as f64) as f32
        } else {
            0.0
        },
        hip_distance_min_m: if frames > 0 { hip_min } else { 0.0 },
        hand_near_partner_body: share(near_body),
        hand_near_partner_any: share(near_any),
        hand_reaches_per_10s: (roles_known && frames > 0)
            .then(|| reaches as f32 / (frames as f32 / 30.0) * 10.0),
        foot_sliding_m_per_s: (slide_weight > 0).then(|| (slide_sum / slide_weight as f64) as f32),
    })
}

/// The middle of the hand: a palm's length beyond the wrist, along the forearm.
fn palm_centre(joints: &[Vec3], hand: usize, forearm: Option<usize>) -> Vec3 {
    let along = forearm
        .and_then(|f| (joints[hand] - joints[f]).try_normalize())
        .unwrap_or(Vec3::ZERO);
    joints[hand] + along * PALM_REACH_M
}

/// Distance from a point to the surface of a body's head (spheres around the head joints) and
/// torso (capsules along the bones between torso joints).
fn surface_distance(
    point: Vec3,
    body: &[Vec3],
    parts: &crate::joint_map::BodyParts,
    parents: &[Option<usize>],
) -> f32 {
    let head = parts
        .head
        .iter()
        .map(|&h| point.distance(body[h]) - HEAD_RADIUS_M);
    let torso = parts.torso.iter().map(|&t| {
        let bone = parents[t]
            .filter(|p| parts.torso.contains(p))
            .map_or(body[t], |p| body[p]);
        point_segment_distance(point, body[t], bone) - TORSO_RADIUS_M
    });
    head.chain(torso).fold(f32::INFINITY, f32::min)
}

fn point_segment_distance(p: Vec3, a: Vec3, b: Vec3) -> f32 {
    let ab = b - a;
    let t = if ab.length_squared() > 1e-12 {
        ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    p.distance(a + ab * t)
}

/// Each foot joint's planted height: the [`PLANTED_QUANTILE`] of its height over the frames.
pub fn planted_heights(feet: &[Vec<Vec3>]) -> Vec<f32> {
    let count = feet.first().map_or(0, Vec::len);
    (0..count)
        .map(|k| {
            let mut heights: Vec<f32> = feet.iter().map(|f| f[k].y).collect();
            heights.sort_by(f32::total_cmp);
            let at = ((heights.len() as f32 - 1.0) * PLANTED_QUANTILE).round() as usize;
            heights.get(at).copied().unwrap_or(0.0)
        })
        .collect()
}
