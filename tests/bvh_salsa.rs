//! BVH reading and writing, features and mirroring on the real two-person data (CMU salsa).

#![allow(clippy::unwrap_used, clippy::expect_used)] // a test fails loudly by design

use std::path::Path;

use duet_motion::bvh::{self, LoadOptions};
use duet_motion::features::{features_to_pose, pose_features};
use duet_motion::mirror::mirror_clip;
use duet_motion::root::{BodyJoints, character_root};
use duet_motion::{Clip, Transform};
use duet_tests::salsa_files;
use glam::Vec3;

/// The salsa files are in units of about 0.66 m (their README): 1e-4 m is this many file units.
const SALSA_TOLERANCE: f32 = 1e-4 * 0.66;

fn max_position_error(a: &Clip, b: &Clip) -> f32 {
    assert_eq!(a.frame_count(), b.frame_count());
    (0..a.frame_count())
        .flat_map(|f| {
            let (pa, pb) = (a.world_positions(f), b.world_positions(f));
            pa.into_iter()
                .zip(pb)
                .map(|(x, y)| x.distance(y))
                .collect::<Vec<_>>()
        })
        .fold(0.0, f32::max)
}

fn load(path: &Path) -> Clip {
    bvh::read_file(path, &LoadOptions::default())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn every_salsa_file_survives_write_and_reread() {
    let Some(files) = salsa_files() else { return };
    assert_eq!(files.len(), 24, "the salsa set has 12 couples");
    let mut worst = 0.0f32;
    for path in &files {
        let clip = load(path);
        let text = bvh::write(&clip);
        let again = bvh::from_str(&text, &LoadOptions::default())
            .unwrap_or_else(|e| panic!("re-reading {}: {e}", path.display()));
        assert_eq!(again.skeleton, clip.skeleton, "{}", path.display());
        assert_eq!(again.fps, clip.fps);
        let err = max_position_error(&clip, &again);
        assert!(
            err < SALSA_TOLERANCE,
            "{}: max joint error {err}",
            path.display()
        );
        worst = worst.max(err);
    }
    println!(
        "24 salsa files: worst world-position error after write + re-read = {worst:.2e} file units"
    );
}

#[test]
fn features_rebuild_local_rotations_on_real_frames() {
    let Some(files) = salsa_files() else { return };
    for path in files
        .iter()
        .filter(|p| p.to_string_lossy().contains("_01_"))
    {
        let clip = load(path);
        let body = BodyJoints::find(&clip.skeleton).expect("CMU joints found by name");
        let mut worst = 0.0f32;
        for f in (0..clip.frame_count()).step_by(7) {
            let pose = &clip.poses[f];
            let world = clip.skeleton.world_positions(pose);
            // Both in world and in the character's own root space.
            for frame in [Transform::IDENTITY, character_root(&world, &body)] {
                let features = pose_features(&clip.skeleton, pose, &frame);
                let back = features_to_pose(&clip.skeleton, &features, &frame);
                for (a, b) in world.iter().zip(clip.skeleton.world_positions(&back)) {
                    worst = worst.max(a.distance(b));
                }
            }
        }
        assert!(worst < SALSA_TOLERANCE, "{}: {worst}", path.display());
    }
}

#[test]
fn mirroring_twice_is_identity_and_swaps_hands() {
    let Some(files) = salsa_files() else { return };
    let clip = load(&files[0]);
    let mirrored = mirror_clip(&clip);
    let twice = mirror_clip(&mirrored);
    assert_eq!(
        twice, clip,
        "mirroring twice must give the clip back exactly"
    );

    let l = clip.skeleton.find("lHand").expect("lHand");
    let r = clip.skeleton.find("rHand").expect("rHand");
    let reflect = |v: Vec3| Vec3::new(-v.x, v.y, v.z);
    let mut moved = 0.0f32;
    for f in (0..clip.frame_count()).step_by(50) {
        let before = clip.world_positions(f);
        let after = mirrored.world_positions(f);
        assert!(after[l].distance(reflect(before[r])) < 1e-5, "frame {f}");
        assert!(after[r].distance(reflect(before[l])) < 1e-5, "frame {f}");
        moved = moved.max(after[l].distance(before[l]));
    }
    // The mirror really moves the hand, so the swap is not trivially satisfied.
    assert!(moved > 0.1, "left hand moved at most {moved}");
}

#[test]
fn independent_reader_agrees_with_our_writer() {
    let Some(files) = salsa_files() else { return };
    let clip = load(&files[0]).resampled(30.0);
    let dir = std::env::temp_dir().join(format!("duet-bvhio-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("written.bvh");
    bvh::write_file(&out, &clip).unwrap();

    let frames = [0, 1, clip.frame_count() / 3, clip.frame_count() - 1];
    let mut expected = serde_json::Map::new();
    for f in frames {
        let positions = clip.world_positions(f);
        let joints: serde_json::Map<String, serde_json::Value> = clip
            .skeleton
            .joints()
            .iter()
            .zip(positions)
            .map(|(j, p)| (j.name.clone(), serde_json::json!([p.x, p.y, p.z])))
            .collect();
        expected.insert(f.to_string(), joints.into());
    }
    let expected_path = dir.join("expected.json");
    std::fs::write(
        &expected_path,
        serde_json::json!({ "frames": expected }).to_string(),
    )
    .unwrap();

    let tolerance = SALSA_TOLERANCE.to_string();
    let check = duet_tests::run_python_check(
        "check_bvh_bvhio.py",
        &[
            out.as_os_str(),
            expected_path.as_os_str(),
            tolerance.as_ref(),
        ],
    );
    let _ = std::fs::remove_dir_all(&dir);
    let Some(check) = check else { return };
    println!("{}", check.stdout);
    assert!(
        check.passed,
        "bvhio disagrees with our writer:\n{}\n{}",
        check.stdout, check.stderr
    );
}
