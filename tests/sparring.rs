//! The embedded sparring generator: deterministic, boxing-like, physically clean.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a test fails loudly by design

use duet_data::sparring::{self, Bout, CapsuleRig, SparringConfig, deepest, segment_distance};
use duet_motion::metrics::foot_sliding;
use duet_motion::{Clip, quat_distance};
use glam::Vec3;

fn bout(seconds: f32, seed: u64) -> Bout {
    let config = SparringConfig {
        seconds,
        seed,
        bout_seconds: seconds,
    };
    sparring::generate(&config).unwrap().remove(0)
}

fn world(clip: &Clip) -> Vec<Vec<Vec3>> {
    (0..clip.frame_count())
        .map(|f| clip.world_positions(f))
        .collect()
}

#[test]
fn same_seed_same_bout_other_seed_other_bout() {
    let a = bout(8.0, 3);
    let b = bout(8.0, 3);
    assert_eq!(a, b);
    assert_eq!(duet_motion::bvh::write(&a.a), duet_motion::bvh::write(&b.a));
    let c = bout(8.0, 4);
    assert_ne!(a.a.poses, c.a.poses);
}

#[test]
fn default_is_at_least_25000_frames_in_many_takes() {
    let config = SparringConfig::default();
    let frames = (config.seconds * sparring::FPS).round() as usize;
    assert!(frames >= 25_000);
    // Enough takes for a 90/5/5 split to leave one each for validation and test.
    assert!((config.seconds / config.bout_seconds).ceil() >= 20.0);
    let short = sparring::generate(&SparringConfig {
        seconds: 5.0,
        seed: 1,
        bout_seconds: 2.0,
    })
    .unwrap();
    assert_eq!(short.iter().map(|b| b.a.frame_count()).sum::<usize>(), 150);
    assert_eq!(short.len(), 3);
    assert!(
        sparring::generate(&SparringConfig {
            seconds: f32::NAN,
            seed: 1,
            bout_seconds: 2.0
        })
        .is_err()
    );
}

/// Per 10 s, how often a fist comes within 15 cm of the partner's head or torso (counted once
/// per approach), and whether the two bodies ever overlap.
#[test]
fn fists_reach_the_partner_and_bodies_never_overlap() {
    let b = bout(60.0, 11);
    let rig = CapsuleRig::mixamo(&b.a.skeleton).unwrap();
    let (wa, wb) = (world(&b.a), world(&b.b));
    let s = &b.a.skeleton;
    let fists = [
        (
            s.find("LeftHand").unwrap(),
            s.find("LeftHandMiddle1").unwrap(),
        ),
        (
            s.find("RightHand").unwrap(),
            s.find("RightHandMiddle1").unwrap(),
        ),
    ];
    let (hips, spine2, neck, head) = (
        s.find("Hips").unwrap(),
        s.find("Spine2").unwrap(),
        s.find("Neck").unwrap(),
        s.find("Head").unwrap(),
    );
    let mut approaches = 0;
    let mut near = [[false; 2]; 2];
    let mut deepest_overlap = f32::NEG_INFINITY;
    for f in 0..wa.len() {
        for (k, (me, other)) in [(&wa[f], &wb[f]), (&wb[f], &wa[f])].into_iter().enumerate() {
            for (h, &(wrist, knuckles)) in fists.iter().enumerate() {
                let fist = me[wrist].lerp(me[knuckles], 0.6);
                let head_centre =
                    other[head] + (other[head] - other[neck]).normalize_or_zero() * 0.095;
                let to_head = fist.distance(head_centre) - 0.095;
                let to_torso = segment_distance(fist, fist, other[hips], other[spine2]) - 0.13;
                let close = to_head.min(to_torso) < 0.15;
                if close && !near[k][h] {
                    approaches += 1;
                }
                near[k][h] = close;
            }
        }
        let (ca, cb) = (rig.capsules(&wa[f]), rig.capsules(&wb[f]));
        deepest_overlap = deepest_overlap.max(deepest(&ca, &cb).0);
    }
    let per_10s = approaches as f32 / 6.0;
    println!(
        "fist within 15 cm of the partner's head or torso: {per_10s:.1} times per 10 s; deepest capsule overlap {deepest_overlap:.4} m"
    );
    assert!(per_10s >= 3.0, "{per_10s}");
    assert!(
        deepest_overlap < 0.005,
        "bodies overlap by {deepest_overlap} m"
    );
}

/// Closest distance between segments `a0-a1` and `b0-b1`, by sampling both densely (written here
/// rather than taken from the generator, whose own geometry it checks).
fn sampled_segment_distance(a: (Vec3, Vec3), b: (Vec3, Vec3)) -> f32 {
    const N: usize = 12;
    let mut best = f32::INFINITY;
    for i in 0..=N {
        let p = a.0.lerp(a.1, i as f32 / N as f32);
        for j in 0..=N {
            best = best.min(p.distance(b.0.lerp(b.1, j as f32 / N as f32)));
        }
    }
    best
}

/// Independently of the generator's capsule rig: the two skeletons' bones (every joint to its
/// parent, fingers and end sites left out) never come closer than two limbs' thickness, and the
/// torsos (hips to head) never closer than two chests.
#[test]
fn the_two_skeletons_bones_keep_apart() {
    let b = bout(30.0, 11);
    let s = &b.a.skeleton;
    let fingers = ["Thumb", "Index", "Middle", "Ring", "Pinky", "End", "Top"];
    let bones: Vec<(usize, usize)> = (0..s.len())
        .filter_map(|j| Some((s.parent(j)?, j)))
        .filter(|&(_, j)| !fingers.iter().any(|f| s.joint(j).name.contains(f)))
        .collect();
    let torso = ["Hips", "Spine", "Spine1", "Spine2", "Neck", "Head"].map(|n| s.find(n).unwrap());
    let torso_bones: Vec<(usize, usize)> = bones
        .iter()
        .copied()
        .filter(|(p, j)| torso.contains(p) && torso.contains(j))
        .collect();
    assert!(bones.len() > 15 && torso_bones.len() == 5, "{bones:?}");
    let (wa, wb) = (world(&b.a), world(&b.b));
    let closest = |set: &[(usize, usize)], f: usize| {
        let mut best = f32::INFINITY;
        for &(p, j) in set {
            for &(q, k) in set {
                let d = sampled_segment_distance((wa[f][p], wa[f][j]), (wb[f][q], wb[f][k]));
                best = best.min(d);
            }
        }
        best
    };
    let (mut any, mut torsos) = (f32::INFINITY, f32::INFINITY);
    for f in (0..wa.len()).step_by(2) {
        any = any.min(closest(&bones, f));
        torsos = torsos.min(closest(&torso_bones, f));
    }
    println!("closest bones {any:.3} m, closest torsos {torsos:.3} m");
    assert!(any > 0.08, "two bones {any} m apart");
    assert!(torsos > 0.3, "the torsos {torsos} m apart");
}

#[test]
fn feet_stay_planted_and_motion_is_continuous() {
    let b = bout(30.0, 5);
    let s = &b.a.skeleton;
    let feet: Vec<usize> = ["LeftToeBase", "RightToeBase"]
        .iter()
        .map(|n| s.find(n).unwrap())
        .collect();
    let rest = s.world_positions(&s.rest_pose());
    let heights: Vec<f32> = feet.iter().map(|&j| rest[j].y).collect();
    for clip in [&b.a, &b.b] {
        let w = world(clip);
        let foot_positions: Vec<Vec<Vec3>> = w
            .iter()
            .map(|p| feet.iter().map(|&j| p[j]).collect())
            .collect();
        let sliding = foot_sliding(&foot_positions, &heights, 30.0, 0.025).unwrap();
        // The feet travel, but not while they are on the floor.
        let travel: f32 = foot_positions
            .windows(2)
            .map(|f| f[0][0].distance(f[1][0]))
            .sum::<f32>()
            / 30.0;
        println!("foot sliding {sliding:.4} m/s; toes travel {travel:.3} m/s on average");
        assert!(sliding < 0.01, "{sliding}");
        assert!(travel > 0.05, "the feet never step: {travel}");

        // No pops: joints move less than a fist's 10 m/s between frames, and local rotations
        // turn less than 60 degrees a frame.
        for f in 1..w.len() {
            for j in 0..w[f].len() {
                assert!(
                    w[f][j].distance(w[f - 1][j]) < 0.34,
                    "frame {f} joint {}",
                    s.joint(j).name
                );
                let turn =
                    quat_distance(clip.poses[f].rotations[j], clip.poses[f - 1].rotations[j]);
                // Chord length of a 60 degree turn is 2 sin(15 deg).
                assert!(
                    turn < 0.52,
                    "frame {f} joint {} turns {turn}",
                    s.joint(j).name
                );
            }
        }
    }
}

#[test]
fn elbows_and_knees_bend_only_the_way_they_can() {
    let b = bout(20.0, 9);
    let s = &b.a.skeleton;
    for clip in [&b.a, &b.b] {
        for (upper, lower, end) in [
            ("LeftArm", "LeftForeArm", "LeftHand"),
            ("RightArm", "RightForeArm", "RightHand"),
            ("LeftUpLeg", "LeftLeg", "LeftFoot"),
            ("RightUpLeg", "RightLeg", "RightFoot"),
        ] {
            let (u, l, e) = (
                s.find(upper).unwrap(),
                s.find(lower).unwrap(),
                s.find(end).unwrap(),
            );
            for f in 0..clip.frame_count() {
                let w = clip.world_positions(f);
                let (a, b) = (
                    (w[l] - w[u]).normalize_or_zero(),
                    (w[e] - w[l]).normalize_or_zero(),
                );
                let flexion = a.dot(b).clamp(-1.0, 1.0).acos().to_degrees();
                assert!(
                    flexion < 165.0,
                    "{lower} folds {flexion} degrees at frame {f}"
                );
                // A hinge: the lower bone's local rotation is about one axis only, and one way
                // about it (the rest direction turned toward the side it folds to: the forearm
                // forward from an arm along x, the shin backward from a leg along -y).
                let q = clip.poses[f].rotations[l];
                let q = if q.w < 0.0 { -q } else { q };
                let (axis, angle) = q.to_axis_angle();
                if angle > 0.2 {
                    let hinge = match lower {
                        "LeftForeArm" => Vec3::X.cross(Vec3::Z),
                        "RightForeArm" => Vec3::NEG_X.cross(Vec3::Z),
                        _ => Vec3::NEG_Y.cross(Vec3::NEG_Z),
                    };
                    assert!(
                        axis.dot(hinge) > 0.99,
                        "{lower} frame {f}: bends about {axis}, not {hinge}"
                    );
                }
            }
        }
    }
}

/// The yardstick, through the same `duet data stats` code a user runs: 60 s of
/// sparring has hands reaching the partner several times per 10 s, and feet that slide less than
/// the real salsa capture's.
#[test]
fn stats_of_a_minute_compare_with_the_salsa_capture() {
    let dir = std::env::temp_dir().join(format!("duet-sparring-stats-{}", std::process::id()));
    let bouts = sparring::generate(&SparringConfig {
        seconds: 60.0,
        seed: 7,
        bout_seconds: 30.0,
    })
    .unwrap();
    sparring::write_bouts(&dir, &bouts).unwrap();
    let spar =
        duet_data::stats::dataset_stats(&duet_data::PairDataset::open(&dir).unwrap()).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    let reaches = spar.hand_reaches_per_10s.unwrap();
    let sliding = spar.foot_sliding_m_per_s.unwrap();
    println!("sparring: {reaches:.1} reaches per 10 s, foot sliding {sliding:.4} m/s");
    assert!(reaches >= 3.0, "{reaches}");
    let Some(salsa_dir) = duet_tests::dataset("cmu-salsa") else {
        return;
    };
    let salsa = duet_data::stats::dataset_stats(&duet_data::PairDataset::open(&salsa_dir).unwrap())
        .unwrap();
    let salsa_sliding = salsa.foot_sliding_m_per_s.unwrap();
    println!("salsa: foot sliding {salsa_sliding:.4} m/s");
    assert!(
        sliding < salsa_sliding / 10.0,
        "{sliding} vs {salsa_sliding}"
    );
}
