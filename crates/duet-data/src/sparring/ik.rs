//! Two-bone inverse kinematics for arms and legs, and the bone rotations that realise a solved
//! chain on a skeleton whose rest pose has identity rotations (the T-pose of our Mixamo rig).

use glam::{Mat3, Quat, Vec3};

/// The furthest a chain extends, as a fraction of its length.
pub const MAX_REACH: f32 = 0.98;

/// A solved two-bone chain in world space.
#[derive(Clone, Copy, Debug)]
pub struct Chain {
    pub root: Vec3,
    pub mid: Vec3,
    pub end: Vec3,
    /// Unit direction, perpendicular to the upper bone, towards which the lower bone folds.
    pub fold: Vec3,
}

/// Places the middle joint so that the chain of lengths `upper` and `lower` reaches `target`
/// from `root`, bending towards `pole` (the side the elbow or knee points to). Out-of-reach
/// targets leave the chain almost straight along the line to them; the end then stops short.
pub fn solve(root: Vec3, target: Vec3, upper: f32, lower: f32, pole: Vec3) -> Chain {
    let to_target = target - root;
    let dir = to_target.try_normalize().unwrap_or(Vec3::NEG_Y);
    // Never fully straight: a straight chain has no bend plane, and the last few millimetres of
    // reach would snap the joint through tens of degrees in a frame. 98 % of the length keeps
    // about 23 degrees of bend at full extension, like a real elbow or knee.
    let reach = to_target
        .length()
        .clamp((upper - lower).abs() + 1e-3, (upper + lower) * MAX_REACH);
    let pole = (pole - dir * pole.dot(dir))
        .try_normalize()
        .unwrap_or_else(|| dir.any_orthonormal_vector());
    let cos_a =
        ((upper * upper + reach * reach - lower * lower) / (2.0 * upper * reach)).clamp(-1.0, 1.0);
    let sin_a = (1.0 - cos_a * cos_a).max(0.0).sqrt();
    let mid = root + dir * (upper * cos_a) + pole * (upper * sin_a);
    let end = root + dir * reach;
    let upper_dir = (mid - root) / upper;
    let lower_dir = (end - mid) / lower;
    let fold = (lower_dir - upper_dir * lower_dir.dot(upper_dir))
        .try_normalize()
        .unwrap_or(-pole);
    Chain {
        root,
        mid,
        end,
        fold,
    }
}

/// The rotation taking a rest bone (direction `rest_dir`, fold side `rest_fold`) to a posed one.
pub fn bone_rotation(rest_dir: Vec3, rest_fold: Vec3, dir: Vec3, fold: Vec3) -> Quat {
    let frame = |b: Vec3, n: Vec3| {
        let b = b.try_normalize().unwrap_or(Vec3::X);
        let n = (n - b * n.dot(b))
            .try_normalize()
            .unwrap_or_else(|| b.any_orthonormal_vector());
        Mat3::from_cols(b, n, b.cross(n))
    };
    let rest = frame(rest_dir, rest_fold);
    let posed = frame(dir, fold);
    duet_motion::normalize_or_identity(Quat::from_mat3(&(posed * rest.transpose())))
}

/// Global rotations of the upper and lower bone of a solved chain.
pub fn chain_rotations(chain: &Chain, rest_dir: Vec3, rest_fold: Vec3) -> (Quat, Quat) {
    let upper_dir = chain.mid - chain.root;
    let lower_dir = chain.end - chain.mid;
    let axis = upper_dir.normalize_or_zero().cross(chain.fold);
    // The lower bone's fold side is the upper one's turned about the bend axis by the bend.
    let lower_fold = axis.cross(lower_dir.normalize_or_zero());
    (
        bone_rotation(rest_dir, rest_fold, upper_dir, chain.fold),
        bone_rotation(rest_dir, rest_fold, lower_dir, lower_fold),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reaches_targets_and_keeps_bone_lengths() {
        let root = Vec3::new(0.2, 1.4, 0.0);
        for target in [
            Vec3::new(0.45, 1.2, 0.4),
            Vec3::new(0.3, 1.0, 0.1),
            Vec3::new(0.2, 1.4, 0.3),
        ] {
            let c = solve(root, target, 0.28, 0.26, Vec3::NEG_Y);
            assert!((c.end - target).length() < 1e-4, "{target}");
            assert!(((c.mid - c.root).length() - 0.28).abs() < 1e-4);
            assert!(((c.end - c.mid).length() - 0.26).abs() < 1e-4);
            // Elbow on the pole's side.
            assert!((c.mid - (c.root + c.end) * 0.5).y < 0.0);
        }
        // Out of reach: stops short along the line.
        let c = solve(Vec3::ZERO, Vec3::X * 5.0, 0.3, 0.3, Vec3::Y);
        assert!((c.end.x - 0.6 * MAX_REACH).abs() < 1e-5);
    }

    #[test]
    fn rotations_place_the_bones() {
        let root = Vec3::new(0.2, 1.4, 0.0);
        let c = solve(
            root,
            Vec3::new(0.3, 1.3, 0.45),
            0.28,
            0.26,
            Vec3::new(0.3, -1.0, 0.0),
        );
        let (ru, rl) = chain_rotations(&c, Vec3::X, Vec3::Z);
        assert!((root + ru * (Vec3::X * 0.28) - c.mid).length() < 1e-4);
        assert!((c.mid + rl * (Vec3::X * 0.26) - c.end).length() < 1e-4);
        // The elbow bends only in its hinge plane: the lower bone's rotation relative to the
        // upper one is about the upper bone's rest bend axis (Y for a bone along X folding to Z).
        let local = ru.conjugate() * rl;
        let (axis, angle) = local.to_axis_angle();
        assert!(angle > 0.1);
        assert!(axis.cross(Vec3::Y).length() < 1e-3, "{axis}");
    }
}
