//! The CMU salsa couples as a pair dataset: loading, the joint map, plausible distances, and
//! training windows with a split by take.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a test fails loudly by design

use duet_data::joint_map::CMU_SALSA_JOINTS;
use duet_data::normalisation::NormStats;
use duet_data::split::{SPLIT_FILE, Split};
use duet_data::windows::{self, WindowConfig};
use duet_data::{DatasetKind, PairDataset};
use duet_motion::features::{CHANNELS, JointFeature};
use duet_motion::root::character_root;
use duet_tests::dataset;
use glam::{Quat, Vec3};

fn salsa() -> Option<PairDataset> {
    let dir = dataset("cmu-salsa")?;
    Some(PairDataset::open(&dir).unwrap_or_else(|e| panic!("{e}")))
}

#[test]
fn all_twelve_couples_load_at_30_fps_with_21_joints() {
    let Some(data) = salsa() else { return };
    assert_eq!(data.kind, DatasetKind::CmuSalsa);
    assert_eq!(data.takes.len(), 12);
    let ids = data.take_ids();
    assert_eq!(ids.first().map(String::as_str), Some("01"));
    assert!(!ids.contains(&"08".to_owned()), "take 08 is not in the set");
    assert_eq!(data.joint_map.names, CMU_SALSA_JOINTS);
    assert_eq!(data.joint_map.len(), 21);
    let (mut min_hip, mut max_hip, mut heights) = (f32::INFINITY, 0f32, Vec::new());
    let mut beyond_3m = 0;
    for take in &data.takes {
        assert_eq!(
            take.a.frame_count(),
            take.b.frame_count(),
            "take {}",
            take.id
        );
        assert_eq!((take.a.fps, take.b.fps), (30.0, 30.0));
        assert_eq!(
            take.a.skeleton.len(),
            43,
            "the full skeleton is kept for export"
        );
        let mean_height = 0.5 * (take.a.skeleton.rest_height() + take.b.skeleton.rest_height());
        assert!(
            (mean_height - 1.75).abs() < 1e-4,
            "take {}: {mean_height}",
            take.id
        );
        heights.push((take.a.skeleton.rest_height(), take.b.skeleton.rest_height()));
        let hips = data.joint_map.indices[data.joint_map.body.hips];
        for f in 0..take.frame_count() {
            let d = take.a.world_positions(f)[hips].distance(take.b.world_positions(f)[hips]);
            // Take 09 opens with the dancers 3.1 m apart, walking in: allow that, but no more.
            assert!(
                (0.1..3.5).contains(&d),
                "take {} frame {f}: hips {d} m apart",
                take.id
            );
            beyond_3m += usize::from(d >= 3.0);
            min_hip = min_hip.min(d);
            max_hip = max_hip.max(d);
        }
    }
    let frames = data.frame_count();
    assert!(
        beyond_3m * 200 < frames,
        "{beyond_3m} frames with hips over 3 m apart"
    );
    // 24 files of 120 fps resampled to 30: about 5,900 frames per dancer.
    assert!((5600..6200).contains(&frames), "{frames}");
    println!(
        "CMU salsa: {} pairs, {frames} frames per dancer ({:.1} s), hip to hip {min_hip:.3}..{max_hip:.3} m \
         ({beyond_3m} frames over 3 m), rest heights (lead, follow) of take 01: {:.3}, {:.3} m",
        data.takes.len(),
        frames as f32 / 30.0,
        heights[0].0,
        heights[0].1
    );
}

fn feature(slice: &[f32], joint: usize) -> JointFeature {
    JointFeature::from_slice(
        slice[joint * CHANNELS..(joint + 1) * CHANNELS]
            .try_into()
            .unwrap(),
    )
}

#[test]
fn windows_sit_in_keypose_space_and_keep_test_takes_out() {
    let Some(data) = salsa() else { return };
    let ids = data.take_ids();
    let split = Split::by_take(&ids, 2025);
    assert_eq!(
        (split.train.len(), split.validation.len(), split.test.len()),
        (10, 1, 1)
    );
    // The data folder is read-only: the split goes where the caller says.
    let dir = std::env::temp_dir().join(format!("duet-salsa-split-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let stored = Split::load_or_create(&dir.join(SPLIT_FILE), &ids, 2025).unwrap();
    assert_eq!(stored, split);
    let _ = std::fs::remove_dir_all(&dir);

    let config = WindowConfig {
        stride: 25,
        mirror: true,
        seed: 5,
        ..WindowConfig::default()
    };
    let train = windows::sample(&data, &split.train, &config).unwrap();
    assert!(train.len() > 300, "{}", train.len());
    let map = &data.joint_map;
    let j = map.len();
    assert_eq!(train.context.len(), train.len() * 20 * 2 * j * CHANNELS);
    assert_eq!(train.target.len(), train.len() * 30 * 2 * j * CHANNELS);
    assert_eq!(train.keypose.len(), train.len() * 2 * j * CHANNELS);
    assert_eq!(train.keypose_root.len(), train.len() * 2 * 7);
    assert!(train.specs.iter().any(|s| s.mirrored) && train.specs.iter().any(|s| !s.mirrored));
    let mut offsets = std::collections::BTreeSet::new();
    for (n, spec) in train.specs.iter().enumerate() {
        assert!(!split.test.contains(&spec.take) && !split.validation.contains(&spec.take));
        let offset = spec.keyframe - spec.start;
        assert!((50..=70).contains(&offset), "{spec:?}");
        assert!(spec.keyframe < data.take(&spec.take).unwrap().frame_count());
        offsets.insert(offset);
        for c in 0..2 {
            let key = train.keypose(n, c);
            let positions: Vec<Vec3> = (0..j).map(|k| feature(key, k).position).collect();
            let root = character_root(&positions, &map.body);
            assert!(root.translation.length() < 1e-4, "{spec:?} {c}: {root:?}");
            assert!((root.transform_vector(Vec3::Z) - Vec3::Z).length() < 1e-4);
            // The world root stored with the window is the root of the world keypose.
            let r = &train.keypose_root[(n * 2 + c) * 7..(n * 2 + c + 1) * 7];
            assert!(r[1].abs() < 1e-6, "roots lie on the ground");
            let q = Quat::from_slice(&r[3..]);
            assert!((q.length() - 1.0).abs() < 1e-4);
        }
        // The window's last context frame is continuous with its first target frame.
        let (last, next) = (train.frame(n, 19, 0), train.frame(n, 20, 0));
        assert!(
            feature(last, 0)
                .position
                .distance(feature(next, 0).position)
                < 0.2
        );
    }
    assert!(
        offsets.len() > 15,
        "keyframes spread over 50..70: {offsets:?}"
    );
    // Same seed, same windows; another seed, other keyframes.
    let again = windows::sample(&data, &split.train[..1], &config).unwrap();
    assert_eq!(again.specs, train.specs[..again.len()]);
    let other = windows::sample(
        &data,
        &split.train[..1],
        &WindowConfig {
            seed: 6,
            ..config.clone()
        },
    )
    .unwrap();
    assert_ne!(other.specs, again.specs);

    let stats = NormStats::from_windows(&train).unwrap();
    assert_eq!(stats.width(), j * CHANNELS);
    assert!(stats.std.iter().all(|s| s.is_finite() && *s >= 1e-3));
    let test = windows::sample(&data, &split.test, &config).unwrap();
    assert!(test.specs.iter().all(|s| split.test.contains(&s.take)));
    println!(
        "salsa windows: {} train (10 takes, mirrored, stride 25), {} test (take {:?})",
        train.len(),
        test.len(),
        split.test
    );
}
