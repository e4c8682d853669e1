//! The motion core of duet: everything about skeletons and poses that needs no GPU, UI or network.
//!
//! Conventions (see `docs/ARCHITECTURE.md`): right-handed, Y up, metres, seconds; characters face
//! +Z in their own root space with their left side on +X.

pub mod baselines;
pub mod body;
pub mod budget;
pub mod bvh;
pub mod chains;
pub mod dct;
pub mod features;
pub mod metrics;
pub mod mirror;
pub mod output;
pub mod pairwise_distance;
pub mod pose;
pub mod reach;
pub mod root;
pub mod separation;
pub mod skeleton;
pub mod transform;

pub use pose::{Clip, Pose, SourceInfo, UpAxis};
pub use skeleton::{Channel, Joint, Skeleton, SkeletonError};
pub use transform::Transform;

/// Distance between two rotations as unit quaternions, blind to the sign ambiguity `q == -q`.
/// Unlike an angle from `acos`, it stays accurate for nearly equal rotations in f32.
pub fn quat_distance(a: glam::Quat, b: glam::Quat) -> f32 {
    (a - b).length().min((a + b).length())
}

/// Normalises a quaternion, or gives the identity when it has no direction (zero, NaN):
/// `Quat::normalize` would make NaNs there.
pub fn normalize_or_identity(q: glam::Quat) -> glam::Quat {
    let len = q.length();
    if len.is_finite() && len > 1e-12 {
        q / len
    } else {
        glam::Quat::IDENTITY
    }
}
