//! Drawing limbs onto their ends' own positions.
//!
//! A network predicts every joint's position and rotation on its own (the paper draws each joint
//! from its own position). Drawn through the skeleton from rotations alone, bones keep their
//! lengths but an error in a hip or spine rotation carries the hands and feet away from where
//! the network put them, which is where contacts and planted feet are. A [`Limb`] is a two-bone
//! chain (hip, knee, ankle or shoulder, elbow, wrist); [`reach`] places its end on the end's
//! own predicted position and its middle joint as near the middle joint's own predicted
//! position as the skeleton's bone lengths allow, turning each bone by the shortest arc. A limb
//! that already reaches (any pose drawn from consistent features: the data, a keypose) is left
//! as it is.

use glam::{Quat, Vec3};

use crate::Skeleton;

/// A two-bone chain: `upper` (hip, shoulder) is the parent of `middle` (knee, elbow), which is
/// the parent of `end` (ankle, wrist).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limb {
    pub upper: usize,
    pub middle: usize,
    pub end: usize,
}

impl Limb {
    /// The limb ending at `end`: its parent and grandparent, if it has both and both bones
    /// have a length.
    pub fn ending_at(skeleton: &Skeleton, end: usize) -> Option<Self> {
        if end >= skeleton.len() {
            return None;
        }
        let middle = skeleton.parent(end)?;
        let upper = skeleton.parent(middle)?;
        let has_length = |j: usize| skeleton.joint(j).offset.length() > 1e-6;
        (has_length(middle) && has_length(end)).then_some(Self { upper, middle, end })
    }
}

/// New world rotations of a limb's upper and middle joints, so that from `root` (the upper
/// joint's position) with bones `middle_offset` and `end_offset` (the middle and end joints'
/// rest offsets from their parents) its end lands on `target` and its middle joint is as near
/// `pole` (where the middle joint was predicted) as the bone lengths allow: on the circle of
/// places it can take, the one on the pole's side of the line from root to target. Each bone is
/// turned by the shortest arc, so a limb that already reaches (features consistent with the
/// skeleton: the data, a keypose) keeps its rotations. A target out of reach gets the limb
/// straightened toward it; non-finite input gives the rotations back unchanged.
pub fn reach(
    root: Vec3,
    upper: Quat,
    middle: Quat,
    (middle_offset, end_offset): (Vec3, Vec3),
    pole: Vec3,
    target: Vec3,
) -> (Quat, Quat) {
    let finite = [root, target, pole].iter().all(|v| v.is_finite())
        && upper.is_finite()
        && middle.is_finite();
    let upper_bone = upper * middle_offset;
    let lower_bone = middle * end_offset;
    let (l1, l2) = (upper_bone.length(), lower_bone.length());
    // Bones so long their lengths overflow (a forged skeleton) leave the limb as it is too:
    // `clamp` below needs finite bounds.
    if !finite || !(l1 + l2).is_finite() || l1 < 1e-6 || l2 < 1e-6 {
        return (upper, middle);
    }
    let to_target = target - root;
    let Some(dir) = to_target.try_normalize() else {
        return (upper, middle);
    };
    let d = to_target.length().clamp((l1 - l2).abs(), l1 + l2).max(1e-6);
    // The middle joint's side of the line: toward the pole, else where the bones bend now.
    let side = |p: Vec3| (p - dir * p.dot(dir)).try_normalize();
    let side = side(pole - root)
        .or_else(|| side(upper_bone))
        .unwrap_or_else(|| dir.any_orthonormal_vector());
    let along = (l1 * l1 - l2 * l2 + d * d) / (2.0 * d);
    let across = (l1 * l1 - along * along).max(0.0).sqrt();
    let knee = root + dir * along + side * across;
    let end = root + dir * d;
    let turn = |from: Vec3, to: Vec3| match (from.try_normalize(), to.try_normalize()) {
        (Some(a), Some(b)) => Quat::from_rotation_arc(a, b),
        _ => Quat::IDENTITY,
    };
    (
        crate::normalize_or_identity(turn(upper_bone, knee - root) * upper),
        crate::normalize_or_identity(turn(lower_bone, end - knee) * middle),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    const BONES: (Vec3, Vec3) = (Vec3::new(0.0, -0.42, 0.01), Vec3::new(0.01, -0.5, -0.06));

    fn joints(root: Vec3, upper: Quat, middle: Quat) -> (Vec3, Vec3) {
        let knee = root + upper * BONES.0;
        (knee, knee + middle * BONES.1)
    }

    #[test]
    fn the_end_lands_on_a_reachable_target_with_the_middle_toward_the_pole() {
        let root = Vec3::new(0.1, 0.95, 0.0);
        let upper = Quat::from_rotation_x(0.3);
        let middle = Quat::from_rotation_x(-0.4) * Quat::from_rotation_z(0.1);
        for (target, pole) in [
            (Vec3::new(0.15, 0.2, 0.2), Vec3::new(0.1, 0.6, 0.4)),
            (Vec3::new(0.0, 0.5, 0.3), Vec3::new(0.3, 0.7, 0.0)),
            (Vec3::new(0.3, 0.1, -0.1), Vec3::new(-0.2, 0.5, 0.0)),
        ] {
            let (u, m) = reach(root, upper, middle, BONES, pole, target);
            let (knee, end) = joints(root, u, m);
            assert!((end - target).length() < 1e-4, "{end} against {target}");
            // The knee is on the pole's side of the line from the hip to the target.
            let dir = (target - root).normalize_or_zero();
            let off = |p: Vec3| (p - root) - dir * (p - root).dot(dir);
            assert!(off(knee).dot(off(pole)) > 0.0, "{knee} away from {pole}");
        }
    }

    #[test]
    fn a_limb_that_already_reaches_is_left_alone() {
        let root = Vec3::new(0.1, 0.95, 0.0);
        let upper = Quat::from_rotation_x(0.3) * Quat::from_rotation_y(0.2);
        let middle = Quat::from_rotation_x(-0.4);
        let (knee, end) = joints(root, upper, middle);
        let (u, m) = reach(root, upper, middle, BONES, knee, end);
        assert!(crate::quat_distance(u, upper) < 1e-5);
        assert!(crate::quat_distance(m, middle) < 1e-5);
    }

    #[test]
    fn out_of_reach_straightens_toward_the_target_and_bad_input_changes_nothing() {
        let root = Vec3::ZERO;
        let (upper, middle) = (Quat::from_rotation_x(0.5), Quat::from_rotation_x(-0.5));
        let target = Vec3::new(0.0, 0.0, 20.0);
        let (u, m) = reach(root, upper, middle, BONES, Vec3::Y, target);
        let (_, end) = joints(root, u, m);
        let full = BONES.0.length() + BONES.1.length();
        assert!((end - Vec3::new(0.0, 0.0, full)).length() < 1e-3, "{end}");
        let nan = Vec3::new(f32::NAN, 0.0, 0.0);
        assert_eq!(
            reach(root, upper, middle, BONES, nan, target),
            (upper, middle)
        );
        assert_eq!(
            reach(root, upper, middle, BONES, Vec3::Y, nan),
            (upper, middle)
        );
        // Bones whose lengths overflow to infinity (a forged skeleton's offsets).
        let huge = Vec3::new(0.0, -3e38, 0.0);
        assert_eq!(
            reach(root, upper, middle, (huge, huge), Vec3::Y, target),
            (upper, middle)
        );
    }
}
