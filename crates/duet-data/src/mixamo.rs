//! The 52-joint Mixamo skeleton of the paper (Sec. 5.1: "J = 52 joints"), in metres, Y up,
//! facing +Z, left on +X, rest pose a T-pose. The proportions are those of a 1.75 m adult.

use duet_motion::{Joint, Skeleton};
use glam::Vec3;

/// Number of joints of the Mixamo skeleton.
pub const JOINT_COUNT: usize = 52;

const FINGERS: [&str; 5] = ["Thumb", "Index", "Middle", "Ring", "Pinky"];

/// Rest offsets of the three finger segments of the left hand (from the hand, then segment to
/// segment). The right hand mirrors them.
fn finger_offsets(finger: &str) -> [Vec3; 3] {
    match finger {
        "Thumb" => [
            Vec3::new(0.025, -0.012, 0.028),
            Vec3::new(0.03, -0.004, 0.012),
            Vec3::new(0.025, 0.0, 0.008),
        ],
        "Index" => [
            Vec3::new(0.088, 0.002, 0.026),
            Vec3::new(0.038, 0.0, 0.0),
            Vec3::new(0.024, 0.0, 0.0),
        ],
        "Middle" => [
            Vec3::new(0.092, 0.002, 0.006),
            Vec3::new(0.042, 0.0, 0.0),
            Vec3::new(0.026, 0.0, 0.0),
        ],
        "Ring" => [
            Vec3::new(0.088, 0.0, -0.013),
            Vec3::new(0.038, 0.0, 0.0),
            Vec3::new(0.024, 0.0, 0.0),
        ],
        _ => [
            Vec3::new(0.08, -0.004, -0.03),
            Vec3::new(0.03, 0.0, 0.0),
            Vec3::new(0.02, 0.0, 0.0),
        ],
    }
}

/// The skeleton, parents first. Hips carry six channels, every other joint three (Z X Y, the
/// Mixamo export order).
pub fn skeleton() -> Skeleton {
    let mut joints: Vec<Joint> = Vec::with_capacity(JOINT_COUNT);
    let mut add = |name: String, parent: Option<usize>, offset: Vec3, end: Option<Vec3>| -> usize {
        joints.push(Joint {
            end_site: end,
            ..Joint::new(name, parent, offset)
        });
        joints.len() - 1
    };
    let hips = add("Hips".into(), None, Vec3::new(0.0, 0.97, 0.0), None);
    let spine = add(
        "Spine".into(),
        Some(hips),
        Vec3::new(0.0, 0.10, 0.005),
        None,
    );
    let spine1 = add(
        "Spine1".into(),
        Some(spine),
        Vec3::new(0.0, 0.12, 0.0),
        None,
    );
    let spine2 = add(
        "Spine2".into(),
        Some(spine1),
        Vec3::new(0.0, 0.13, -0.005),
        None,
    );
    let neck = add("Neck".into(), Some(spine2), Vec3::new(0.0, 0.15, 0.0), None);
    add(
        "Head".into(),
        Some(neck),
        Vec3::new(0.0, 0.10, 0.02),
        Some(Vec3::new(0.0, 0.18, 0.0)),
    );
    for (side, sign) in [("Left", 1.0f32), ("Right", -1.0)] {
        let m = |v: Vec3| Vec3::new(v.x * sign, v.y, v.z);
        let shoulder = add(
            format!("{side}Shoulder"),
            Some(spine2),
            m(Vec3::new(0.06, 0.10, 0.0)),
            None,
        );
        let arm = add(
            format!("{side}Arm"),
            Some(shoulder),
            m(Vec3::new(0.12, 0.0, 0.0)),
            None,
        );
        let fore = add(
            format!("{side}ForeArm"),
            Some(arm),
            m(Vec3::new(0.28, 0.0, 0.0)),
            None,
        );
        let hand = add(
            format!("{side}Hand"),
            Some(fore),
            m(Vec3::new(0.26, 0.0, 0.0)),
            None,
        );
        for finger in FINGERS {
            let offsets = finger_offsets(finger);
            let mut parent = hand;
            for (k, offset) in offsets.iter().enumerate() {
                let end = (k == 2).then(|| m(Vec3::new(0.018, 0.0, 0.0)));
                parent = add(
                    format!("{side}Hand{finger}{}", k + 1),
                    Some(parent),
                    m(*offset),
                    end,
                );
            }
        }
    }
    for (side, sign) in [("Left", 1.0f32), ("Right", -1.0)] {
        let m = |v: Vec3| Vec3::new(v.x * sign, v.y, v.z);
        let up = add(
            format!("{side}UpLeg"),
            Some(hips),
            m(Vec3::new(0.09, -0.05, 0.0)),
            None,
        );
        let leg = add(
            format!("{side}Leg"),
            Some(up),
            Vec3::new(0.0, -0.43, 0.0),
            None,
        );
        let foot = add(
            format!("{side}Foot"),
            Some(leg),
            Vec3::new(0.0, -0.42, 0.0),
            None,
        );
        add(
            format!("{side}ToeBase"),
            Some(foot),
            Vec3::new(0.0, -0.07, 0.13),
            Some(Vec3::new(0.0, 0.0, 0.06)),
        );
    }
    #[allow(clippy::expect_used)] // built from constants; the unit test below covers it
    Skeleton::new(joints).expect("the Mixamo skeleton is a valid tree")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn has_the_papers_52_joints_and_stands_on_the_ground() {
        let s = skeleton();
        assert_eq!(s.len(), JOINT_COUNT);
        for name in [
            "Hips",
            "Spine2",
            "Head",
            "LeftHandPinky3",
            "RightHandThumb1",
            "RightToeBase",
            "LeftForeArm",
        ] {
            assert!(s.find(name).is_some(), "{name}");
        }
        let p = s.world_positions(&s.rest_pose());
        let toe = s.find("LeftToeBase").unwrap();
        assert!(p[toe].y.abs() < 1e-6, "toes on the floor");
        assert!((s.rest_height() - 1.75).abs() < 0.05, "{}", s.rest_height());
        // Left and right pair up and mirror exactly.
        let map = s.mirror_map();
        let l = s.find("LeftHand").unwrap();
        assert_eq!(map[l], s.find("RightHand").unwrap());
        assert!((p[l] * Vec3::new(-1.0, 1.0, 1.0) - p[map[l]]).length() < 1e-6);
        assert!(p[l].x > 0.5, "left is +X");
    }
}
