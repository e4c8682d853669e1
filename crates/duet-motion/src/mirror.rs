//! Mirroring across the YZ plane (X -> -X) with left and right swapped: the paper's augmentation.
//!
//! The mirror is exact: the skeleton's offsets are mirrored with the motion, so a mirrored left
//! hand lands exactly where the reflected right hand was, even on rigs whose two sides differ by
//! a few millimetres (CMU's do). Mirroring twice gives back the original bit for bit.

use glam::{Quat, Vec3};

use crate::pose::{Clip, Pose};
use crate::skeleton::{Joint, Skeleton};

fn reflect(v: Vec3) -> Vec3 {
    Vec3::new(-v.x, v.y, v.z)
}

/// `M R M` for the reflection `M = diag(-1, 1, 1)`: the X component of the axis survives, Y and Z
/// flip.
fn reflect_rotation(q: Quat) -> Quat {
    Quat::from_xyzw(q.x, -q.y, -q.z, q.w)
}

/// Mirrors a pose. `map` is [`Skeleton::mirror_map`].
pub fn mirror_pose(pose: &Pose, map: &[usize]) -> Pose {
    Pose {
        translations: map.iter().map(|&m| reflect(pose.translations[m])).collect(),
        rotations: map
            .iter()
            .map(|&m| reflect_rotation(pose.rotations[m]))
            .collect(),
    }
}

/// Mirrors a skeleton's offsets; names, parents and channels stay put.
pub fn mirror_skeleton(skeleton: &Skeleton, map: &[usize]) -> Skeleton {
    let joints: Vec<Joint> = skeleton
        .joints()
        .iter()
        .zip(map)
        .map(|(joint, &m)| {
            let other = skeleton.joint(m);
            Joint {
                offset: reflect(other.offset),
                end_site: other.end_site.map(reflect),
                ..joint.clone()
            }
        })
        .collect();
    // Same names and parents as a valid skeleton, so this cannot fail; keep the original if the
    // map did not come from this skeleton.
    Skeleton::new(joints).unwrap_or_else(|_| skeleton.clone())
}

/// Mirrors a clip, skeleton and motion.
pub fn mirror_clip(clip: &Clip) -> Clip {
    let map = clip.skeleton.mirror_map();
    Clip {
        skeleton: mirror_skeleton(&clip.skeleton, &map),
        fps: clip.fps,
        poses: clip.poses.iter().map(|p| mirror_pose(p, &map)).collect(),
        source: clip.source,
    }
}

/// Mirrors world positions directly (for features computed outside a clip).
pub fn mirror_positions(positions: &[Vec3], map: &[usize]) -> Vec<Vec3> {
    map.iter().map(|&m| reflect(positions[m])).collect()
}
