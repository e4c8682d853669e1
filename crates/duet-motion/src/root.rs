//! The character root: the hips projected onto the ground, facing the horizontal direction
//! perpendicular to the hip-to-hip and shoulder-to-shoulder axes.

use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};

use crate::skeleton::Skeleton;
use crate::transform::Transform;

/// The joints that define a character's root frame, found by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct BodyJoints {
    pub hips: usize,
    pub left_hip: usize,
    pub right_hip: usize,
    pub left_shoulder: usize,
    pub right_shoulder: usize,
}

#[derive(Debug, thiserror::Error, PartialEq)]
#[error("the skeleton has no {0} joint (tried: {1})")]
pub struct MissingJoint(pub &'static str, pub String);

const HIPS: &[&str] = &["Hips", "hip", "Hip", "hips", "pelvis", "Pelvis"];
const LEFT_HIP: &[&str] = &[
    "LeftUpLeg",
    "lThigh",
    "LeftThigh",
    "LeftHip",
    "l_hip",
    "left_hip",
];
const RIGHT_HIP: &[&str] = &[
    "RightUpLeg",
    "rThigh",
    "RightThigh",
    "RightHip",
    "r_hip",
    "right_hip",
];
const LEFT_SHOULDER: &[&str] = &[
    "LeftArm",
    "lShldr",
    "LeftUpArm",
    "LeftShoulder",
    "l_shoulder",
    "left_shoulder",
];
const RIGHT_SHOULDER: &[&str] = &[
    "RightArm",
    "rShldr",
    "RightUpArm",
    "RightShoulder",
    "r_shoulder",
    "right_shoulder",
];

impl BodyJoints {
    /// Finds the root-defining joints by the names of the common rigs (Mixamo, CMU, SMPL-like).
    pub fn find(skeleton: &Skeleton) -> Result<Self, MissingJoint> {
        let get = |what: &'static str, names: &[&str]| {
            skeleton
                .find_any(names)
                .ok_or_else(|| MissingJoint(what, names.join(", ")))
        };
        Ok(Self {
            // Every rig's first joint is its hips when none is named so.
            hips: skeleton.find_any(HIPS).unwrap_or(0),
            left_hip: get("left hip", LEFT_HIP)?,
            right_hip: get("right hip", RIGHT_HIP)?,
            left_shoulder: get("left shoulder", LEFT_SHOULDER)?,
            right_shoulder: get("right shoulder", RIGHT_SHOULDER)?,
        })
    }
}

/// The root frame of a character from its joints' world positions: origin at the hips on the
/// ground (y = 0), +Z along the facing direction, +Y up. Our characters have their left side on
/// +X when facing +Z, so facing = across x up, with across = left - right.
pub fn character_root(world: &[Vec3], body: &BodyJoints) -> Transform {
    let across = (world[body.left_hip] - world[body.right_hip])
        + (world[body.left_shoulder] - world[body.right_shoulder]);
    let forward = Vec3::new(across.x, 0.0, across.z).cross(Vec3::Y);
    // A character lying exactly along the vertical has no facing; keep +Z rather than a NaN.
    let yaw = if forward.length_squared() > 1e-12 {
        forward.x.atan2(forward.z)
    } else {
        0.0
    };
    let hips = world[body.hips];
    Transform::new(Quat::from_rotation_y(yaw), Vec3::new(hips.x, 0.0, hips.z))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn body() -> BodyJoints {
        BodyJoints {
            hips: 0,
            left_hip: 1,
            right_hip: 2,
            left_shoulder: 3,
            right_shoulder: 4,
        }
    }

    #[test]
    fn root_faces_away_from_the_left_right_axis() {
        // Left on +X: facing +Z.
        let w = [
            Vec3::new(1.0, 0.9, 2.0),
            Vec3::new(1.1, 0.9, 2.0),
            Vec3::new(0.9, 0.9, 2.0),
            Vec3::new(1.2, 1.4, 2.0),
            Vec3::new(0.8, 1.4, 2.0),
        ];
        let root = character_root(&w, &body());
        assert!((root.translation - Vec3::new(1.0, 0.0, 2.0)).length() < 1e-6);
        assert!((root.transform_vector(Vec3::Z) - Vec3::Z).length() < 1e-6);
        // Turned to face +X: left is then -Z.
        let w = [
            Vec3::ZERO,
            -Vec3::Z * 0.1,
            Vec3::Z * 0.1,
            -Vec3::Z * 0.2,
            Vec3::Z * 0.2,
        ];
        let root = character_root(&w, &body());
        assert!((root.transform_vector(Vec3::Z) - Vec3::X).length() < 1e-6);
    }
}
