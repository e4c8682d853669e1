//! The `duet` binary, run as a user runs it.

use std::process::Output;

use super::{duet, scratch};

use duet_tests::{dataset, repo_root};

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn inspect_reports_the_salsa_take() {
    let Some(dir) = dataset("cmu-salsa") else {
        return;
    };
    let file = dir.join("60_01_scaled.bvh");
    let file = file.to_str().unwrap();
    let out = duet(&["inspect", file, "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_str(&stdout(&out)).expect("JSON report");
    assert_eq!(report["joints"], 43);
    assert_eq!(report["frames"], 2242);
    assert_eq!(report["fps"], 120.0);
    assert!((report["duration_s"].as_f64().unwrap() - 2242.0 / 120.0).abs() < 1e-3);
    assert!(report["root_path_m"].as_f64().unwrap() > 1.0);
    assert_eq!(report["joint_names"][0], "hip");

    let text = stdout(&duet(&["inspect", file]));
    assert!(text.contains("joints:      43"), "{text}");
    assert!(text.contains("frames:      2242"), "{text}");
    assert!(text.contains("fps:         120"), "{text}");
}

#[test]
fn convert_resamples_and_rescales() {
    let fixture = repo_root().join("assets/fixtures/two_bones.bvh");
    let dir = scratch("basics");
    let out_path = dir.join("out.bvh");
    let out = duet(&[
        "convert",
        fixture.to_str().unwrap(),
        out_path.to_str().unwrap(),
        "--fps",
        "60",
        "--scale",
        "2",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report = duet(&["inspect", out_path.to_str().unwrap(), "--json"]);
    let report: serde_json::Value = serde_json::from_str(&stdout(&report)).unwrap();
    // 3 frames at 30 fps span 2 intervals: 5 frames at 60 fps.
    assert_eq!(report["frames"], 5);
    assert_eq!(report["fps"], 60.0);
    // Rest height: hips to feet end sites, 0.05 + 0.4 + 0.4 = 0.85, doubled.
    assert!(
        (report["height_m"].as_f64().unwrap() - 1.7).abs() < 1e-4,
        "{report}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let dir = scratch("bad");
    let bad = dir.join("bad.bvh");
    std::fs::write(
        &bad,
        "HIERARCHY\nROOT a\n{\n\tOFFSET 0 0 0\n\tCHANNELS 3 Xrotation Qrotation Zrotation\n}\n",
    )
    .unwrap();
    let out = duet(&["inspect", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("line 5") && stderr.contains("Qrotation"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");

    let missing = duet(&["inspect", dir.join("nope.bvh").to_str().unwrap()]);
    assert_eq!(missing.status.code(), Some(1));
    // A good input to an output that is not a BVH: refused by its name, nothing written.
    let text_out = dir.join("x.txt");
    let out = duet(&[
        "convert",
        repo_root()
            .join("assets/fixtures/two_bones.bvh")
            .to_str()
            .unwrap(),
        text_out.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("must end in .bvh"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(!text_out.exists());
    let out = duet(&["inspect", bad.to_str().unwrap(), "--scale", "-3"]);
    assert_eq!(out.status.code(), Some(2), "clap rejects a negative scale");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn help_lists_the_editor_and_its_flags() {
    // `duet` alone opens the editor window; `--help` still prints the commands.
    let out = duet(&["--help"]);
    assert!(out.status.success());
    let text = stdout(&out);
    assert!(
        text.contains("edit") && text.contains("inspect") && text.contains("convert"),
        "{text}"
    );
    let out = duet(&["edit", "--help"]);
    assert!(out.status.success());
    let text = stdout(&out);
    for flag in ["--scene", "--checkpoint", "--data"] {
        assert!(text.contains(flag), "{text}");
    }
}

#[test]
fn a_broken_scene_is_refused_before_the_window_opens() {
    let dir = scratch("edit");
    let bad = dir.join("broken.json");
    std::fs::write(&bad, "{ not a scene").unwrap();
    let out = duet(&["edit", "--scene", bad.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("cannot open the scene"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    // The file is left as it was.
    assert_eq!(std::fs::read_to_string(&bad).unwrap(), "{ not a scene");
    let _ = std::fs::remove_dir_all(&dir);
}
