//! Posing a keypose joint by joint, on the network's joint features (world position, forward =
//! local +Z, up = local +Y per joint). Every operation is a function from a pose to a pose:
//! rotating a joint turns it and everything below it about the joint's position, leaving its
//! parent and everything above it where they were; mirroring reflects the pose across the
//! character's own sagittal plane with left and right swapped; placing copies a pose onto
//! another character's root. Every result is finite (a degenerate input gives the input back).
//!
//! A joint's local axes are its feature basis: +X = up x forward, +Y = up, +Z = forward.

use duet_motion::Transform;
use duet_motion::features::Frame;
use duet_motion::features::JointFeature;
use duet_motion::root::{BodyJoints, character_root};
use glam::{Quat, Vec3};

pub use duet_motion::chains::{
    Chain, HINGE_LIMITS_DEG, aim, hinge_angle, local_axes, move_hips_with_feet_pinned,
    rotate_subtree, subtree, two_bone_ik,
};

/// Turns `joint` (and its subtree) by `degrees` about its own local axis `axis` (0 = X, 1 = Y,
/// 2 = Z).
pub fn rotate_about_local_axis(
    frame: &[JointFeature],
    parents: &[Option<usize>],
    joint: usize,
    axis: usize,
    degrees: f32,
) -> Frame {
    let Some(feature) = frame.get(joint) else {
        return frame.to_vec();
    };
    let world_axis = local_axes(feature).col(axis.min(2));
    if !(degrees.is_finite() && world_axis.is_finite()) {
        return frame.to_vec();
    }
    rotate_subtree(
        frame,
        parents,
        joint,
        Quat::from_axis_angle(world_axis.normalize_or_zero(), degrees.to_radians()),
    )
}

/// Gives `joint` back the rotation relative to its parent that it has in `reference` (the pose
/// a keypose was captured from), turning its subtree with it; the parent stays.
pub fn reset_joint(
    frame: &[JointFeature],
    reference: &[JointFeature],
    parents: &[Option<usize>],
    joint: usize,
) -> Frame {
    let (Some(now), Some(then)) = (frame.get(joint), reference.get(joint)) else {
        return frame.to_vec();
    };
    let parent_now = parents[joint].map_or(Quat::IDENTITY, |p| frame[p].rotation());
    let parent_then = parents[joint].map_or(Quat::IDENTITY, |p| reference[p].rotation());
    let local_then = parent_then.inverse() * then.rotation();
    let wanted = parent_now * local_then;
    rotate_subtree(frame, parents, joint, wanted * now.rotation().inverse())
}

/// The character's root frame: on the ground under the hips, facing where the body faces.
pub fn root_of(frame: &[JointFeature], body: &BodyJoints) -> Transform {
    let positions: Vec<Vec3> = frame.iter().map(|f| f.position).collect();
    character_root(&positions, body)
}

/// Pairs of left and right joints by name (Mixamo `Left*`/`Right*`, CMU `l*`/`r*`, `_L`/`_R`):
/// for each joint, its mirror (itself in the middle of the body).
pub fn mirror_map(names: &[String]) -> Vec<usize> {
    let joints: Vec<duet_motion::Joint> = names
        .iter()
        .enumerate()
        .map(|(i, n)| duet_motion::Joint::new(n.clone(), i.checked_sub(1).map(|_| 0), Vec3::ZERO))
        .collect();
    match duet_motion::Skeleton::new(joints) {
        Ok(s) => s.mirror_map(),
        Err(_) => (0..names.len()).collect(),
    }
}

/// The pose reflected across the character's sagittal plane, left and right swapped: in its root
/// frame x -> -x (an exact sign flip), so mirroring twice gives the pose back up to the
/// rounding of the change of frame.
pub fn mirror(frame: &[JointFeature], map: &[usize], body: &BodyJoints) -> Frame {
    if map.len() != frame.len() {
        return frame.to_vec();
    }
    let root = root_of(frame, body);
    let to_root = root.inverse();
    let local: Vec<JointFeature> = frame.iter().map(|f| f.transformed(&to_root)).collect();
    let flip = |v: Vec3| Vec3::new(-v.x, v.y, v.z);
    map.iter()
        .map(|&m| {
            let f = &local[m];
            JointFeature {
                position: flip(f.position),
                // A reflected frame is left-handed; keep forward and up reflected, which is
                // the rotation M R M of the mirrored joint.
                forward: flip(f.forward),
                up: flip(f.up),
            }
            .transformed(&root)
        })
        .collect()
}

/// `pose` moved rigidly so that its root lands on `onto`'s root (ground position and facing).
pub fn place_on(pose: &[JointFeature], onto: &[JointFeature], body: &BodyJoints) -> Frame {
    let from = root_of(pose, body);
    let to = root_of(onto, body);
    let t = to * from.inverse();
    pose.iter().map(|f| f.transformed(&t)).collect()
}
#[cfg(test)]
mod tests {
    use super::*;

    /// Joints at these positions, every one facing +Z with +Y up.
    fn facing_z(points: &[(f32, f32, f32)]) -> Frame {
        points
            .iter()
            .map(|&(x, y, z)| JointFeature {
                position: Vec3::new(x, y, z),
                forward: Vec3::Z,
                up: Vec3::Y,
            })
            .collect()
    }

    /// Every joint of `a` within `tol` of `b`'s, in position, forward and up.
    fn assert_close(a: &[JointFeature], b: &[JointFeature], tol: f32) {
        for (j, (x, y)) in a.iter().zip(b).enumerate() {
            assert!(
                x.position.distance(y.position) < tol,
                "joint {j}: {x:?} vs {y:?}"
            );
            assert!(
                x.forward.distance(y.forward) < tol,
                "joint {j}: {x:?} vs {y:?}"
            );
            assert!(x.up.distance(y.up) < tol, "joint {j}: {x:?} vs {y:?}");
        }
    }

    /// A chain along +Y (0 hips, 1 spine, 2 neck) with two arms: 3 left shoulder, 4 left hand,
    /// 5 right shoulder, 6 right hand; every joint facing +Z.
    fn chain() -> (Frame, Vec<Option<usize>>, Vec<String>) {
        let p = [
            (0.0, 1.0, 0.0),
            (0.0, 1.3, 0.0),
            (0.0, 1.6, 0.0),
            (0.2, 1.5, 0.0),
            (0.5, 1.5, 0.0),
            (-0.2, 1.5, 0.0),
            (-0.5, 1.5, 0.0),
        ];
        let frame = facing_z(&p);
        let parents = vec![None, Some(0), Some(1), Some(1), Some(3), Some(1), Some(5)];
        let names = [
            "Hips",
            "Spine",
            "Neck",
            "LeftArm",
            "LeftHand",
            "RightArm",
            "RightHand",
        ]
        .map(String::from)
        .to_vec();
        (frame, parents, names)
    }

    fn body() -> BodyJoints {
        BodyJoints {
            hips: 0,
            left_hip: 3,
            right_hip: 5,
            left_shoulder: 3,
            right_shoulder: 5,
        }
    }

    #[test]
    fn a_rotation_moves_the_subtree_and_nothing_above() {
        let (frame, parents, _) = chain();
        assert_eq!(subtree(&parents, 3), [3, 4]);
        assert_eq!(subtree(&parents, 1), [1, 2, 3, 4, 5, 6]);
        // The left arm down by 90 degrees about its local Z (forward) axis.
        let posed = rotate_about_local_axis(&frame, &parents, 3, 2, -90.0);
        for j in [0, 1, 2, 3, 5, 6] {
            assert_eq!(posed[j].position, frame[j].position, "joint {j}");
        }
        let hand = posed[4].position;
        assert!(hand.distance(Vec3::new(0.2, 1.2, 0.0)) < 1e-5, "{hand}");
        assert!(posed[4].up.distance(Vec3::X) < 1e-5);
        // Non-finite input changes nothing.
        assert_eq!(
            rotate_about_local_axis(&frame, &parents, 3, 2, f32::NAN),
            frame
        );
        assert_eq!(
            rotate_about_local_axis(&frame, &parents, 99, 0, 10.0),
            frame
        );
    }

    #[test]
    fn reset_joint_restores_its_local_rotation_under_a_moved_parent() {
        let (frame, parents, _) = chain();
        let arm = rotate_about_local_axis(&frame, &parents, 3, 0, 40.0);
        let both = rotate_about_local_axis(&arm, &parents, 1, 1, 25.0);
        let reset = reset_joint(&both, &frame, &parents, 3);
        // The arm is back to its captured rotation relative to the spine: the same as turning
        // the captured pose's spine alone.
        let expected = rotate_about_local_axis(&frame, &parents, 1, 1, 25.0);
        assert_close(&reset, &expected, 1e-5);
    }

    #[test]
    fn mirroring_swaps_sides_and_twice_gives_the_pose_back() {
        let (frame, parents, names) = chain();
        let map = mirror_map(&names);
        assert_eq!(map, [0, 1, 2, 5, 6, 3, 4]);
        let raised = rotate_about_local_axis(&frame, &parents, 3, 2, 60.0);
        let mirrored = mirror(&raised, &map, &body());
        // The right arm is now raised as the left one was, reflected.
        let l = raised[4].position;
        let r = mirrored[6].position;
        assert!(r.distance(Vec3::new(-l.x, l.y, l.z)) < 1e-5, "{r} vs {l}");
        let back = mirror(&mirrored, &map, &body());
        assert_close(&back, &raised, 1e-5);
    }

    /// The documented hinge limits, written out: a test that read them from
    /// [`HINGE_LIMITS_DEG`] would pass whatever the constant said.
    const FOLDED_DEG: f32 = 25.0;
    const STRAIGHT_DEG: f32 = 179.0;

    /// The chain's arm (root 1, hinge 3, end 4) bent 30 degrees further than it is captured,
    /// by turning the hinge about its local Z: it really bends (the angle changes by 30).
    fn bent_arm() -> (Frame, Vec<Option<usize>>, Chain) {
        let (frame, parents, _) = chain();
        let arm = Chain::ending_at(&parents, 4).unwrap();
        assert_eq!(
            arm,
            Chain {
                root: 1,
                hinge: 3,
                end: 4
            }
        );
        let bent = rotate_about_local_axis(&frame, &parents, 3, 2, -30.0);
        let (before, after) = (hinge_angle(&frame, arm), hinge_angle(&bent, arm));
        assert!((before - 135.0).abs() < 0.01, "captured at {before}");
        assert!(
            ((before - after).abs() - 30.0).abs() < 0.01,
            "bent from {before} to {after}"
        );
        (bent, parents, arm)
    }

    #[test]
    fn two_bone_ik_reaches_the_target_with_the_root_fixed_and_the_hinge_in_its_limits() {
        let (bent, parents, arm) = bent_arm();
        // Hand towards (0.3, 1.2, 0.2): within reach.
        let target = Vec3::new(0.3, 1.2, 0.2);
        let solved = two_bone_ik(&bent, &parents, arm, target);
        assert!(
            solved[4].position.distance(target) < 1e-4,
            "{}",
            solved[4].position
        );
        assert_eq!(solved[1].position, bent[1].position, "the root stays");
        let angle = hinge_angle(&solved, arm);
        assert!(
            (FOLDED_DEG - 0.01..=STRAIGHT_DEG + 0.01).contains(&angle),
            "{angle}"
        );
        assert_eq!(two_bone_ik(&bent, &parents, arm, Vec3::NAN), bent);
    }

    #[test]
    fn two_bone_ik_stops_at_the_folded_limit_with_the_target_at_the_root() {
        let (bent, parents, arm) = bent_arm();
        // The hand asked onto the chain's root: it would fold flat, and stops at the limit.
        let folded = two_bone_ik(&bent, &parents, arm, bent[1].position);
        assert!(folded.iter().all(JointFeature::is_finite));
        assert_eq!(folded[1].position, bent[1].position, "the root stays");
        let angle = hinge_angle(&folded, arm);
        assert!(
            (angle - FOLDED_DEG).abs() < 0.5,
            "folded to {angle} degrees, not {FOLDED_DEG}"
        );
    }

    #[test]
    fn two_bone_ik_straightens_towards_a_target_out_of_reach() {
        let (bent, parents, arm) = bent_arm();
        let root = bent[1].position;
        let far = Vec3::new(3.0, 1.3, 0.7);
        let bones = root.distance(bent[3].position) + bent[3].position.distance(bent[4].position);
        assert!(
            root.distance(far) > 2.0 * bones,
            "the target is out of reach"
        );
        let stretched = two_bone_ik(&bent, &parents, arm, far);
        assert_eq!(stretched[1].position, root, "the root stays");
        let angle = hinge_angle(&stretched, arm);
        assert!(
            (angle - STRAIGHT_DEG).abs() < 0.5,
            "straightened to {angle} degrees, not {STRAIGHT_DEG}"
        );
        // As far as the bones go, on the line from the root towards the target.
        let reach = stretched[4].position.distance(root);
        assert!(
            reach <= bones + 1e-4 && reach > 0.99 * bones,
            "{reach} of {bones}"
        );
        let off = (stretched[4].position - root)
            .angle_between(far - root)
            .to_degrees();
        assert!(
            off < 1.0,
            "the hand is {off} degrees off the line towards the target"
        );
    }

    #[test]
    fn aiming_turns_the_pivots_subtree_towards_the_target() {
        let (frame, parents, _) = chain();
        // Neck (2) hangs under the spine (1); aim the spine's subtree so the neck points at +Z.
        let target = frame[1].position + Vec3::new(0.0, 0.0, 1.0);
        let aimed = aim(&frame, &parents, 1, 2, target);
        let dir = (aimed[2].position - aimed[1].position).normalize_or_zero();
        assert!(dir.distance(Vec3::Z) < 1e-5, "{dir}");
        assert_eq!(aimed[0], frame[0]);
        assert_eq!(aim(&frame, &parents, 1, 2, frame[1].position), frame);
    }

    #[test]
    fn moving_the_hips_keeps_the_feet_where_they_stand() {
        // Hips 0, then two legs: hip 1 / knee 2 / ankle 3 / toe 4 and 5 / 6 / 7 / 8.
        let p = [
            (0.0, 1.0, 0.0),
            (0.1, 0.95, 0.0),
            (0.1, 0.5, 0.05),
            (0.1, 0.08, 0.0),
            (0.1, 0.0, 0.15),
            (-0.1, 0.95, 0.0),
            (-0.1, 0.5, 0.05),
            (-0.1, 0.08, 0.0),
            (-0.1, 0.0, 0.15),
        ];
        let frame = facing_z(&p);
        let parents = vec![
            None,
            Some(0),
            Some(1),
            Some(2),
            Some(3),
            Some(0),
            Some(5),
            Some(6),
            Some(7),
        ];
        let legs = [3, 7].map(|a| Chain::ending_at(&parents, a).unwrap());
        let moved =
            move_hips_with_feet_pinned(&frame, &parents, &legs, Vec3::new(0.05, -0.1, 0.03));
        assert!(moved[0].position.distance(Vec3::new(0.05, 0.9, 0.03)) < 1e-6);
        for j in [3, 4, 7, 8] {
            assert!(
                moved[j].position.distance(frame[j].position) < 1e-3,
                "joint {j}"
            );
        }
    }

    #[test]
    fn placing_moves_a_pose_onto_another_root() {
        let (frame, parents, _) = chain();
        let t = Transform::new(Quat::from_rotation_y(1.0), Vec3::new(2.0, 0.0, -1.0));
        let other: Frame = rotate_about_local_axis(&frame, &parents, 3, 0, 30.0)
            .iter()
            .map(|f| f.transformed(&t))
            .collect();
        let placed = place_on(&frame, &other, &body());
        let (a, b) = (root_of(&placed, &body()), root_of(&other, &body()));
        assert!(a.translation.distance(b.translation) < 1e-5);
        assert!(a.rotation.angle_between(b.rotation) < 1e-4);
        // The pose itself is the copied one: the same distances between joints.
        assert!(
            (placed[4].position.distance(placed[0].position)
                - frame[4].position.distance(frame[0].position))
            .abs()
                < 1e-5
        );
    }
}
