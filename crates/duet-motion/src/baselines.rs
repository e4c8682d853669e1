//! The two baselines every comparison in duet reports (Harvey et al. 2020's LaFAN1 benchmark):
//! zero-velocity (hold the last context frame) and interpolation (lerp the root and positions,
//! slerp the rotations from the last context frame to the keypose).
//!
//! Both produce the `frames` in-between frames strictly after the last context frame and
//! strictly before the keypose: frame `i` (1-based) of `n` sits at `t = i / (n + 1)`.

use crate::features::JointFeature;
use crate::pose::Pose;

/// Holds the last context frame for every in-between frame.
pub fn zero_velocity(last: &Pose, frames: usize) -> Vec<Pose> {
    vec![last.clone(); frames]
}

/// Interpolates local poses from the last context frame to the keypose.
pub fn interpolate(last: &Pose, keypose: &Pose, frames: usize) -> Vec<Pose> {
    (1..=frames)
        .map(|i| last.interpolate(keypose, i as f32 / (frames + 1) as f32))
        .collect()
}

/// Interpolates joint features: positions linearly, orientations by slerp of the rotations they
/// describe (so forward and up stay unit and orthogonal).
pub fn interpolate_features(
    last: &[JointFeature],
    keypose: &[JointFeature],
    frames: usize,
) -> Vec<Vec<JointFeature>> {
    (1..=frames)
        .map(|i| {
            let t = i as f32 / (frames + 1) as f32;
            last.iter()
                .zip(keypose)
                .map(|(a, b)| {
                    let q = a.rotation().slerp(b.rotation(), t);
                    JointFeature {
                        position: a.position.lerp(b.position, t),
                        forward: q * glam::Vec3::Z,
                        up: q * glam::Vec3::Y,
                    }
                })
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{Quat, Vec3};

    #[test]
    fn interpolation_is_evenly_spaced_and_excludes_endpoints() {
        let a = Pose {
            translations: vec![Vec3::ZERO],
            rotations: vec![Quat::IDENTITY],
        };
        let b = Pose {
            translations: vec![Vec3::new(4.0, 0.0, 0.0)],
            rotations: vec![Quat::from_rotation_y(1.0)],
        };
        let mid = interpolate(&a, &b, 3);
        assert_eq!(mid.len(), 3);
        let xs: Vec<f32> = mid.iter().map(|p| p.translations[0].x).collect();
        assert_eq!(xs, vec![1.0, 2.0, 3.0]);
        assert!(crate::quat_distance(mid[1].rotations[0], Quat::from_rotation_y(0.5)) < 1e-5);
        let held = zero_velocity(&a, 2);
        assert_eq!(held, vec![a.clone(), a]);

        let fa = [JointFeature {
            position: Vec3::ZERO,
            forward: Vec3::Z,
            up: Vec3::Y,
        }];
        let fb = [JointFeature {
            position: Vec3::X * 2.0,
            forward: Vec3::X,
            up: Vec3::Y,
        }];
        let f = interpolate_features(&fa, &fb, 1);
        assert!((f[0][0].position - Vec3::X).length() < 1e-6);
        let half = std::f32::consts::FRAC_1_SQRT_2;
        assert!((f[0][0].forward - Vec3::new(half, 0.0, half)).length() < 1e-5);
    }
}
