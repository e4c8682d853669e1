use super::*;
use crate::body::tests::{facing, humanoid, placed};
use crate::chains::rotate_subtree;
use crate::features::Frame;
use crate::{Skeleton, Transform};

fn setup() -> (Skeleton, Bodies) {
    let s = humanoid();
    let joints: Vec<usize> = (0..s.len()).collect();
    let bodies = Bodies::new(&s, &joints);
    (s, bodies)
}

/// The first character with its right arm straight out in front, as a jab.
fn jabbing(s: &Skeleton, bodies: &Bodies) -> Frame {
    let frame = placed(s, Transform::IDENTITY);
    let arm = s.find("RightArm").expect("arm");
    rotate_subtree(
        &frame,
        bodies.model().parents(),
        arm,
        Quat::from_rotation_arc(-Vec3::X, Vec3::Z),
    )
}

#[test]
fn a_jab_through_the_chest_comes_out_by_the_arm() {
    let (s, bodies) = setup();
    let mut a = jabbing(&s, &bodies);
    let mut b = placed(&s, facing(0.5));
    let before = bodies.penetration([&a, &b]);
    assert!(before > 0.05, "the jab should go in: {before}");
    let b0 = b.clone();
    let hips_a = a[0].position;
    let left = bodies.separate([&mut a, &mut b], 1.0, [&[], &[]]);
    assert!(left <= SLACK_M + 1e-4, "left {left}");
    assert!(bodies.penetration([&a, &b]) <= SLACK_M + 1e-4);
    // The arm gave way (and the partner's arm it crossed), not the partner's body (which at
    // most leans aside where the two arms lock), nor the puncher's hips.
    for (x, y) in b[..5].iter().zip(&b0[..5]) {
        assert!(x.position.distance(y.position) < 0.02);
    }
    assert!(a[0].position.distance(hips_a) < 1e-5);
}

#[test]
fn two_bodies_chest_to_chest_both_step_back_with_feet_pinned() {
    let (s, bodies) = setup();
    let mut a = placed(&s, Transform::IDENTITY);
    // Off to one side, so that their feet stand clear of each other's.
    let beside = Transform::new(
        Quat::from_rotation_y(std::f32::consts::PI),
        Vec3::new(0.1, 0.0, 0.15),
    );
    let mut b = placed(&s, beside);
    assert!(bodies.penetration([&a, &b]) > 0.03);
    let feet: Vec<usize> = ["LeftFoot", "RightFoot"]
        .iter()
        .map(|n| s.find(n).expect("foot"))
        .collect();
    let (a0, b0) = (a.clone(), b.clone());
    bodies.separate([&mut a, &mut b], 1.0, [&[], &[]]);
    assert!(bodies.penetration([&a, &b]) <= SLACK_M + 1e-3);
    for &f in &feet {
        assert!(a[f].position.distance(a0[f].position) < 0.01);
        assert!(b[f].position.distance(b0[f].position) < 0.01);
    }
    // Both gave way, on the ground: the hips moved apart, not up.
    assert!(a[0].position.z < a0[0].position.z - 0.02);
    assert!(b[0].position.z > b0[0].position.z + 0.02);
    assert!((a[0].position.y - a0[0].position.y).abs() < 0.06);
}

#[test]
fn weight_scales_the_push_and_zero_moves_nothing() {
    let (s, bodies) = setup();
    let (a0, b0) = (jabbing(&s, &bodies), placed(&s, facing(0.5)));
    let (mut a, mut b) = (a0.clone(), b0.clone());
    let left = bodies.separate([&mut a, &mut b], 0.0, [&[], &[]]);
    assert_eq!((&a, &b), (&a0, &b0));
    assert!(left > 0.05);
    let (mut a, mut b) = (a0.clone(), b0.clone());
    bodies.separate([&mut a, &mut b], 0.5, [&[], &[]]);
    let half = bodies.penetration([&a, &b]);
    assert!(
        half > SLACK_M && half < bodies.penetration([&a0, &b0]),
        "{half}"
    );
}

#[test]
fn a_held_joint_is_left_to_its_contact() {
    let (s, bodies) = setup();
    let arm: Vec<usize> = ["RightArm", "RightForeArm", "RightHand"]
        .iter()
        .map(|n| s.find(n).expect("arm joint"))
        .collect();
    let (a0, b0) = (jabbing(&s, &bodies), placed(&s, facing(0.5)));
    let (mut a, mut b) = (a0.clone(), b0.clone());
    // Only the arm overlaps: with its joints held, nothing is left to push.
    bodies.separate([&mut a, &mut b], 1.0, [&arm, &[]]);
    assert_eq!((&a, &b), (&a0, &b0));
    bodies.separate([&mut a, &mut b], 1.0, [&arm[..2], &[]]);
    assert_ne!(a, a0, "the fist alone is not held: it pushes out");
}

#[test]
fn a_hand_is_held_to_a_partner_point_in_reach_and_out_of_it() {
    let (s, bodies) = setup();
    let contact = HeldContact {
        character: 0,
        joint: s.find("RightHand").expect("hand"),
        partner_joint: s.find("LeftHand").expect("hand"),
        offset: Vec3::new(0.0, 0.0, 0.05),
    };
    bodies.check_contact(&contact).expect("a hand can be held");
    for z in [0.9, 2.0] {
        let mut a = placed(&s, Transform::IDENTITY);
        let b = placed(&s, facing(z));
        let target = bodies.contact_target(&contact, &b).expect("target");
        bodies.hold(&mut a, &contact, target, 1.0);
        let miss = a[contact.joint].position.distance(target);
        assert!(miss < 0.01, "{z} m apart: missed by {miss}");
    }
    // Half a blend goes half the way.
    let mut a = placed(&s, Transform::IDENTITY);
    let b = placed(&s, facing(0.9));
    let start = a[contact.joint].position;
    let target = bodies.contact_target(&contact, &b).expect("target");
    bodies.hold(&mut a, &contact, target, 0.5);
    let now = a[contact.joint].position;
    assert!((now.distance(target) - 0.5 * start.distance(target)).abs() < 0.01);
}

#[test]
fn only_ends_are_held() {
    let (s, bodies) = setup();
    let elbow = HeldContact {
        character: 0,
        joint: s.find("RightForeArm").expect("forearm"),
        partner_joint: 0,
        offset: Vec3::ZERO,
    };
    assert!(matches!(
        bodies.check_contact(&elbow),
        Err(ContactError::NotAnEnd(_))
    ));
    let outside = HeldContact {
        partner_joint: 99,
        ..elbow
    };
    assert!(matches!(
        bodies.check_contact(&outside),
        Err(ContactError::OutOfRange { joint: 99, .. })
    ));
    let head = HeldContact {
        joint: s.find("Head").expect("head"),
        ..elbow
    };
    assert!(bodies.check_contact(&head).is_ok());
}

#[test]
fn non_finite_frames_are_left_alone() {
    let (s, bodies) = setup();
    let mut a = jabbing(&s, &bodies);
    let mut b = placed(&s, facing(0.5));
    b[3].position = Vec3::NAN;
    let left = bodies.separate([&mut a, &mut b], 1.0, [&[], &[]]);
    assert!(left.is_finite());
    assert!(a.iter().all(|f| f.is_finite()));
}
