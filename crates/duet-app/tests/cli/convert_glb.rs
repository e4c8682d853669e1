//! `duet convert A.bvh B.bvh OUT.glb` on a salsa couple: the file reads back with the `gltf`
//! crate with two skins and one animation as long as the input, and an independent reader from
//! PyPI (`pygltflib`) agrees.

use std::process::Command;

use duet_motion::bvh;
use duet_tests::{repo_root, salsa_files};

#[test]
fn a_salsa_couple_becomes_one_gltf_with_two_skins_and_one_animation() {
    let Some(files) = salsa_files() else { return };
    let (a, b) = (&files[0], &files[12]);
    assert!(
        a.to_string_lossy().contains("60_01") && b.to_string_lossy().contains("61_01"),
        "{a:?} {b:?}"
    );
    let dir = std::env::temp_dir().join(format!("duet-glb-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("couple.glb");
    let run = Command::new(env!("CARGO_BIN_EXE_duet"))
        .args([
            "convert",
            a.to_str().unwrap(),
            b.to_str().unwrap(),
            out.to_str().unwrap(),
            "--fps",
            "30",
            "--scale",
            "1.5",
        ])
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );

    let clip = bvh::read_file(
        a,
        &bvh::LoadOptions {
            fps: Some(30.0),
            ..Default::default()
        },
    )
    .unwrap();
    // glTF time runs from the first keyframe to the last: one frame less than the BVH duration.
    let expected = (clip.frame_count() - 1) as f32 / 30.0;
    let (doc, buffers, _) = gltf::import(&out).unwrap();
    assert_eq!(doc.skins().count(), 2);
    assert_eq!(doc.animations().count(), 1);
    let animation = doc.animations().next().unwrap();
    let mut end = 0.0f32;
    for channel in animation.channels() {
        let reader = channel.reader(|b| Some(&buffers[b.index()]));
        end = end.max(reader.read_inputs().unwrap().fold(0.0, f32::max));
    }
    assert!(
        (end - expected).abs() < 1e-3,
        "animation lasts {end} s, the input {expected} s"
    );
    for skin in doc.skins() {
        assert_eq!(skin.joints().count(), 43, "every BVH joint is a skin joint");
    }

    let expected_text = expected.to_string();
    let check = duet_tests::run_python_check(
        "check_glb_pygltflib.py",
        &[out.as_os_str(), expected_text.as_ref()],
    );
    let _ = std::fs::remove_dir_all(&dir);
    let Some(check) = check else { return };
    println!("{}", check.stdout);
    assert!(
        check.passed,
        "pygltflib disagrees:\n{}\n{}",
        check.stdout, check.stderr
    );
}

#[test]
fn convert_refuses_a_pair_without_a_glb_and_a_missing_file() {
    let fixture = repo_root().join("assets/fixtures/two_bones.bvh");
    let f = fixture.to_str().unwrap();
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_duet"))
            .args(args)
            .output()
            .unwrap()
    };
    let out = run(&["convert", f, f, "x.bvh"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains(".glb"));
    let out = run(&["convert", f, "missing.bvh", "x.glb"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing.bvh"));
    assert!(!String::from_utf8_lossy(&out.stderr).contains("panicked"));
}
