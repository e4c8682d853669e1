//! `duet data stats`, run as a user runs it.

use super::duet;

use duet_tests::dataset;

#[test]
fn stats_of_the_salsa_couples() {
    let Some(dir) = dataset("cmu-salsa") else {
        return;
    };
    let dir = dir.to_str().unwrap();
    let out = duet(&["data", "stats", dir, "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(s["kind"], "cmu-salsa");
    assert_eq!(s["pairs"], 12);
    assert_eq!(s["joints"], 21);
    assert_eq!(s["skeleton_joints"], 43);
    let frames = s["frames"].as_u64().unwrap();
    assert!((5600..6200).contains(&frames), "{s}");
    let duration = s["duration_s"].as_f64().unwrap();
    assert!((duration - frames as f64 / 30.0).abs() < 0.01, "{s}");
    let (mean, min) = (
        s["hip_distance_mean_m"].as_f64().unwrap(),
        s["hip_distance_min_m"].as_f64().unwrap(),
    );
    assert!(0.1 < min && min < mean && mean < 3.0, "{s}");
    let body = s["hand_near_partner_body"].as_f64().unwrap();
    let any = s["hand_near_partner_any"].as_f64().unwrap();
    // Body contacts are measured to the partner's surface, any-joint contacts joint to joint,
    // so neither bounds the other.
    assert!(0.0 < body && body < 1.0 && 0.0 < any && any < 1.0, "{s}");
    let reaches = s["hand_reaches_per_10s"].as_f64().unwrap();
    assert!(reaches > 0.0, "{s}");
    let sliding = s["foot_sliding_m_per_s"].as_f64().unwrap();
    assert!(sliding > 0.0 && sliding < 0.5, "{s}");

    let text = String::from_utf8_lossy(&duet(&["data", "stats", dir]).stdout).into_owned();
    assert!(text.contains("pairs:         12"), "{text}");
    assert!(text.contains("joints:        21 of 43"), "{text}");
    println!("{text}");
}

#[test]
fn stats_of_a_folder_that_is_no_dataset_fail_cleanly() {
    let dir = std::env::temp_dir().join(format!("duet-data-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = duet(&["data", "stats", dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("no dataset layout") && !stderr.contains("panicked"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
