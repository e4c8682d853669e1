//! The paper's pose representation: per joint a position, a forward (local +Z) and an up (local
//! +Y) vector, C = 9 channels, expressed in a reference frame; and its inverse back to local
//! rotations by Gram-Schmidt.
//!
//! Reference frames (all rigid transforms from the frame to world):
//! - world: identity;
//! - root space of a character: [`crate::root::character_root`] of its pose;
//! - keypose space of character i: the root frame of i's target keypose;
//! - counterpart space: i's joints in the root frame of the other character j.
//!
//! Frames can further be taken as offsets from the keypose joint by joint
//! ([`offsets_from_keypose`]), the "target joint space" of Starke et al. 2023.

use glam::{Mat3, Quat, Vec3};
use serde::{Deserialize, Serialize};

use crate::pose::Pose;
use crate::reach::{Limb, reach};
use crate::skeleton::Skeleton;
use crate::transform::Transform;

/// Channels per joint: position, forward, up.
pub const CHANNELS: usize = 9;

/// A frame of one character: world-space features of its joints, in the skeleton's order.
pub type Frame = Vec<JointFeature>;

/// One joint's feature: where it is and how it is turned.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct JointFeature {
    pub position: Vec3,
    pub forward: Vec3,
    pub up: Vec3,
}

impl JointFeature {
    pub fn from_transform(t: &Transform) -> Self {
        Self {
            position: t.translation,
            forward: t.rotation * Vec3::Z,
            up: t.rotation * Vec3::Y,
        }
    }

    /// The rotation whose +Z is `forward` and whose +Y is `up` made orthogonal to it
    /// (Gram-Schmidt). Degenerate vectors fall back to the identity axes instead of NaN.
    pub fn rotation(&self) -> Quat {
        let f = self.forward.try_normalize().unwrap_or(Vec3::Z);
        let u = (self.up - f * self.up.dot(f))
            .try_normalize()
            .unwrap_or_else(|| f.any_orthonormal_vector());
        let x = u.cross(f);
        crate::normalize_or_identity(Quat::from_mat3(&Mat3::from_cols(x, u, f)))
    }

    pub fn to_transform(&self) -> Transform {
        Transform::new(self.rotation(), self.position)
    }

    /// Moves the feature by a rigid transform.
    pub fn transformed(&self, t: &Transform) -> Self {
        Self {
            position: t.transform_point(self.position),
            forward: t.rotation * self.forward,
            up: t.rotation * self.up,
        }
    }

    pub fn to_array(&self) -> [f32; CHANNELS] {
        let (p, f, u) = (self.position, self.forward, self.up);
        [p.x, p.y, p.z, f.x, f.y, f.z, u.x, u.y, u.z]
    }

    pub fn from_slice(s: &[f32; CHANNELS]) -> Self {
        Self {
            position: Vec3::new(s[0], s[1], s[2]),
            forward: Vec3::new(s[3], s[4], s[5]),
            up: Vec3::new(s[6], s[7], s[8]),
        }
    }

    pub fn is_finite(&self) -> bool {
        self.position.is_finite() && self.forward.is_finite() && self.up.is_finite()
    }
}

/// Features of every joint of a pose, expressed in `frame` (a transform from that frame to
/// world; pass [`Transform::IDENTITY`] for world space).
pub fn pose_features(skeleton: &Skeleton, pose: &Pose, frame: &Transform) -> Vec<JointFeature> {
    let to_frame = frame.inverse();
    skeleton
        .world_transforms(pose)
        .iter()
        .map(|t| JointFeature::from_transform(t).transformed(&to_frame))
        .collect()
}

/// Re-expresses features given in frame `from` in frame `to` (both transforms to world).
pub fn change_frame(
    features: &[JointFeature],
    from: &Transform,
    to: &Transform,
) -> Vec<JointFeature> {
    let t = to.inverse() * *from;
    features.iter().map(|f| f.transformed(&t)).collect()
}

/// Back from features (expressed in `frame`) to local joint transforms. Rotations are rebuilt
/// by Gram-Schmidt; joints with position channels (the root) take their translation from the
/// feature position, all others keep their rest offset so bone lengths stay those of the
/// skeleton.
pub fn features_to_pose(skeleton: &Skeleton, features: &[JointFeature], frame: &Transform) -> Pose {
    features_to_pose_reaching(skeleton, features, frame, &[])
}

/// [`features_to_pose`] with each of `limbs` turned to reach its end's own position
/// ([`crate::reach`]): the way generated frames are drawn, so that hands and feet are where
/// the network put them. Features without a finite position leave their limb as drawn. No limb
/// may hang below another (arms and legs do not).
pub fn features_to_pose_reaching(
    skeleton: &Skeleton,
    features: &[JointFeature],
    frame: &Transform,
    limbs: &[Limb],
) -> Pose {
    let mut world: Vec<Transform> = features.iter().map(|f| *frame * f.to_transform()).collect();
    if world.len() >= skeleton.len() && !limbs.is_empty() {
        // Arms and legs do not carry one another, so each limb's root is where the rotations
        // alone put it.
        let drawn = drawn_positions(skeleton, &world);
        for limb in limbs {
            if [limb.upper, limb.middle, limb.end]
                .iter()
                .any(|&j| j >= skeleton.len())
            {
                continue;
            }
            let (upper, middle) = reach(
                drawn[limb.upper],
                world[limb.upper].rotation,
                world[limb.middle].rotation,
                (
                    skeleton.joint(limb.middle).offset,
                    skeleton.joint(limb.end).offset,
                ),
                world[limb.middle].translation,
                world[limb.end].translation,
            );
            world[limb.upper].rotation = upper;
            world[limb.middle].rotation = middle;
        }
    }
    let mut pose = skeleton.rest_pose();
    for (j, joint) in skeleton.joints().iter().enumerate() {
        let Some(w) = world.get(j) else { break };
        match joint.parent {
            None => {
                pose.rotations[j] = w.rotation;
                pose.translations[j] = w.translation;
            }
            Some(p) => {
                let parent_inv = world[p].inverse();
                pose.rotations[j] = crate::normalize_or_identity(parent_inv.rotation * w.rotation);
                if joint.has_position_channels() {
                    pose.translations[j] = parent_inv.transform_point(w.translation);
                }
            }
        }
    }
    pose
}

/// Joint positions drawn from world rotations: the root and joints with position channels where
/// their features put them, every other joint at its rest offset from its parent.
fn drawn_positions(skeleton: &Skeleton, world: &[Transform]) -> Vec<Vec3> {
    let mut positions: Vec<Vec3> = Vec::with_capacity(skeleton.len());
    for (j, joint) in skeleton.joints().iter().enumerate() {
        let p = match joint.parent {
            Some(p) if !joint.has_position_channels() => {
                positions[p] + world[p].rotation * joint.offset
            }
            _ => world[j].translation,
        };
        positions.push(p);
    }
    positions
}

/// Per-joint offsets of a frame from the keypose (both in the same space): the keypose's own
/// features subtracted channel by channel.
pub fn offsets_from_keypose(frame: &[JointFeature], keypose: &[JointFeature]) -> Vec<JointFeature> {
    frame
        .iter()
        .zip(keypose)
        .map(|(f, k)| JointFeature {
            position: f.position - k.position,
            forward: f.forward - k.forward,
            up: f.up - k.up,
        })
        .collect()
}

/// Inverse of [`offsets_from_keypose`].
pub fn add_keypose_offsets(
    offsets: &[JointFeature],
    keypose: &[JointFeature],
) -> Vec<JointFeature> {
    offsets
        .iter()
        .zip(keypose)
        .map(|(o, k)| JointFeature {
            position: o.position + k.position,
            forward: o.forward + k.forward,
            up: o.up + k.up,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::{Channel, Joint};

    fn arm() -> Skeleton {
        let j = |name: &str, parent, offset, channels: Vec<Channel>| Joint {
            name: String::from(name),
            parent,
            offset,
            channels,
            end_site: None,
        };
        use Channel::*;
        Skeleton::new(vec![
            j(
                "root",
                None,
                Vec3::ZERO,
                vec![
                    Xposition, Yposition, Zposition, Zrotation, Xrotation, Yrotation,
                ],
            ),
            j(
                "a",
                Some(0),
                Vec3::new(0.0, 0.5, 0.0),
                vec![Zrotation, Xrotation, Yrotation],
            ),
            j(
                "b",
                Some(1),
                Vec3::new(0.3, 0.0, 0.1),
                vec![Zrotation, Xrotation, Yrotation],
            ),
        ])
        .unwrap()
    }

    #[test]
    fn gram_schmidt_recovers_rotation_from_noisy_vectors() {
        let q = Quat::from_euler(glam::EulerRot::YXZ, 0.4, -1.1, 2.0);
        let mut f = JointFeature::from_transform(&Transform::new(q, Vec3::ZERO));
        assert!(crate::quat_distance(f.rotation(), q) < 1e-5);
        // A network never predicts orthonormal vectors; scale and skew them.
        f.forward *= 1.7;
        f.up = f.up * 0.5 + f.forward * 0.2;
        assert!(crate::quat_distance(f.rotation(), q) < 1e-5);
        let zero = JointFeature::default();
        assert!(zero.rotation().is_finite());
    }

    #[test]
    fn features_round_trip_through_any_frame() {
        let s = arm();
        let mut pose = s.rest_pose();
        pose.translations[0] = Vec3::new(0.2, 0.9, -0.4);
        pose.rotations[0] = Quat::from_rotation_y(1.0);
        pose.rotations[1] = Quat::from_rotation_x(0.5) * Quat::from_rotation_z(-0.3);
        pose.rotations[2] = Quat::from_rotation_z(1.2);
        let frame = Transform::new(Quat::from_rotation_y(-2.0), Vec3::new(3.0, 0.0, 1.0));
        let feats = pose_features(&s, &pose, &frame);
        let back = features_to_pose(&s, &feats, &frame);
        let (a, b) = (s.world_positions(&pose), s.world_positions(&back));
        for (p, q) in a.iter().zip(&b) {
            assert!((*p - *q).length() < 1e-5);
        }
        let moved = change_frame(&feats, &frame, &Transform::IDENTITY);
        let world = pose_features(&s, &pose, &Transform::IDENTITY);
        assert!((moved[2].position - world[2].position).length() < 1e-5);
        let offsets = offsets_from_keypose(&feats, &feats);
        assert!(offsets.iter().all(|o| o.position == Vec3::ZERO));
        assert_eq!(add_keypose_offsets(&offsets, &feats), feats);
    }
}
