use super::*;
use crate::features::pose_features;
use crate::{Joint, Transform};
use glam::Quat;

/// A 1.77 m humanoid with Mixamo's names, facing +Z, its left on +X, feet on the ground.
pub(crate) fn humanoid() -> Skeleton {
    let mut joints = vec![
        Joint::new("Hips", None, Vec3::new(0.0, 0.95, 0.0)),
        Joint::new("Spine", Some(0), Vec3::new(0.0, 0.1, 0.0)),
        Joint::new("Spine2", Some(1), Vec3::new(0.0, 0.25, 0.0)),
        Joint::new("Neck", Some(2), Vec3::new(0.0, 0.2, 0.0)),
        Joint::new("Head", Some(3), Vec3::new(0.0, 0.1, 0.0)),
    ];
    joints[4].end_site = Some(Vec3::new(0.0, 0.18, 0.0));
    for (side, x) in [("Left", 1.0), ("Right", -1.0)] {
        let base = joints.len();
        joints.push(Joint::new(
            format!("{side}Shoulder"),
            Some(2),
            Vec3::new(0.05 * x, 0.15, 0.0),
        ));
        joints.push(Joint::new(
            format!("{side}Arm"),
            Some(base),
            Vec3::new(0.12 * x, 0.0, 0.0),
        ));
        joints.push(Joint::new(
            format!("{side}ForeArm"),
            Some(base + 1),
            Vec3::new(0.28 * x, 0.0, 0.0),
        ));
        joints.push(Joint::new(
            format!("{side}Hand"),
            Some(base + 2),
            Vec3::new(0.25 * x, 0.0, 0.0),
        ));
    }
    for (side, x) in [("Left", 1.0), ("Right", -1.0)] {
        let base = joints.len();
        joints.push(Joint::new(
            format!("{side}UpLeg"),
            Some(0),
            Vec3::new(0.1 * x, -0.05, 0.0),
        ));
        joints.push(Joint::new(
            format!("{side}Leg"),
            Some(base),
            Vec3::new(0.0, -0.42, 0.0),
        ));
        let mut foot = Joint::new(
            format!("{side}Foot"),
            Some(base + 1),
            Vec3::new(0.0, -0.42, 0.0),
        );
        foot.end_site = Some(Vec3::new(0.0, -0.05, 0.15));
        joints.push(foot);
    }
    Skeleton::new(joints).expect("a valid skeleton")
}

/// The rest pose of `skeleton` placed by `placement`, as world features.
pub(crate) fn placed(skeleton: &Skeleton, placement: Transform) -> Vec<JointFeature> {
    pose_features(skeleton, &skeleton.rest_pose(), &Transform::IDENTITY)
        .iter()
        .map(|f| f.transformed(&placement))
        .collect()
}

/// A second character `z` metres in front of the first, facing it.
pub(crate) fn facing(z: f32) -> Transform {
    Transform::new(
        Quat::from_rotation_y(std::f32::consts::PI),
        Vec3::new(0.0, 0.0, z),
    )
}

fn all_joints(s: &Skeleton) -> Vec<usize> {
    (0..s.len()).collect()
}

#[test]
fn segment_distance_and_closest_points() {
    assert!((segment_distance(Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Y + Vec3::X) - 1.0).abs() < 1e-6);
    let (s, t) = closest_parameters(
        -Vec3::X,
        Vec3::X,
        Vec3::new(0.0, -1.0, 2.0),
        Vec3::new(0.0, 1.0, 2.0),
    );
    assert!((s - 0.5).abs() < 1e-6 && (t - 0.5).abs() < 1e-6);
    assert!((segment_distance(Vec3::ZERO, Vec3::ZERO, Vec3::Y, Vec3::Y) - 1.0).abs() < 1e-6);
}

#[test]
fn a_capsule_is_as_thick_as_the_part_table_says() {
    let s = humanoid();
    let model = BodyModel::new(&s, &all_joints(&s));
    let frame = placed(&s, Transform::IDENTITY);
    let capsules = model.capsules(&frame);
    let forearm = s.find("LeftForeArm").expect("forearm");
    let (i, piece) = model
        .pieces()
        .iter()
        .enumerate()
        .find(|(_, p)| p.owner == forearm && p.end != forearm)
        .expect("a forearm bone");
    let scale = s.rest_height() / REFERENCE_HEIGHT;
    assert!((piece.ra - BodyPart::Forearm.radius() * scale).abs() < 1e-6);
    let mid = capsules[i].axis_at(0.5);
    let r = capsules[i].radius_at(0.5);
    assert!(capsules[i].signed_distance(mid + Vec3::Y * (r - 0.002)) < 0.0);
    assert!(capsules[i].signed_distance(mid + Vec3::Y * (r + 0.002)) > 0.0);
}

#[test]
fn every_drawn_part_has_a_capsule_and_fingers_none() {
    let mut s = humanoid();
    let hand = s.find("LeftHand").expect("hand");
    let mut joints = s.joints().to_vec();
    joints.push(Joint::new(
        "LeftHandIndex1",
        Some(hand),
        Vec3::new(0.08, 0.0, 0.0),
    ));
    s = Skeleton::new(joints).expect("skeleton");
    let model = BodyModel::new(&s, &all_joints(&s));
    let finger = s.len() - 1;
    assert!(
        model
            .pieces()
            .iter()
            .all(|p| p.owner != finger && p.end != finger)
    );
    for name in ["Head", "LeftHand", "LeftFoot", "Spine2", "RightLeg", "Hips"] {
        let j = s.find(name).expect(name);
        assert!(
            model.pieces().iter().any(|p| p.owner == j),
            "{name} has no piece"
        );
    }
}

#[test]
fn two_apart_do_not_overlap_and_face_to_face_do() {
    let s = humanoid();
    let model = BodyModel::new(&s, &all_joints(&s));
    let models = [model.clone(), model];
    let a = placed(&s, Transform::IDENTITY);
    let far = placed(&s, facing(1.0));
    assert_eq!(penetration(&models, [&a, &far]), 0.0);
    let near = placed(&s, facing(0.1));
    let depth = penetration(&models, [&a, &near]);
    assert!(depth > 0.05, "{depth}");
    let o = overlaps(&models[0].capsules(&a), &models[1].capsules(&near), 0.0);
    assert!(o.windows(2).all(|w| w[0].depth >= w[1].depth));
    // The first character is behind (-Z of) the second: its way out is -Z.
    assert!(o[0].normal.z < 0.0, "{:?}", o[0].normal);
}

#[test]
fn a_capsule_turns_with_its_joint_and_scales_with_the_skeleton() {
    let s = humanoid();
    let model = BodyModel::new(&s, &all_joints(&s));
    let turned = placed(
        &s,
        Transform::new(Quat::from_rotation_y(1.0), Vec3::new(3.0, 0.0, 2.0)),
    );
    let rest = placed(&s, Transform::IDENTITY);
    let (c0, c1) = (model.capsules(&rest), model.capsules(&turned));
    for (x, y) in c0.iter().zip(&c1) {
        assert!((x.a.distance(x.b) - y.a.distance(y.b)).abs() < 1e-4);
    }
    let big: Vec<Joint> = s
        .joints()
        .iter()
        .map(|j| Joint {
            offset: j.offset * 2.0,
            end_site: j.end_site.map(|e| e * 2.0),
            ..j.clone()
        })
        .collect();
    let big = Skeleton::new(big).expect("skeleton");
    let twice = BodyModel::new(&big, &all_joints(&big));
    let (p, q) = (model.pieces()[0], twice.pieces()[0]);
    assert!((q.ra / p.ra - 2.0).abs() < 1e-3);
}

#[test]
fn nan_frames_count_as_no_overlap() {
    let s = humanoid();
    let model = BodyModel::new(&s, &all_joints(&s));
    let a = placed(&s, Transform::IDENTITY);
    let mut b = placed(&s, facing(0.1));
    for f in &mut b {
        f.position = Vec3::NAN;
    }
    assert_eq!(deepest(&model.capsules(&a), &model.capsules(&b)), 0.0);
}
