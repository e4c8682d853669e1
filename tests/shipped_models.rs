//! The checkpoints shipped in `models/` load, fit their skeletons, and in-between.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a test fails loudly by design

use duet_motion::Transform;
use duet_motion::features::pose_features;
use duet_nn::infer::{Frame, Inbetweener};
use duet_tests::repo_root;
use glam::{Quat, Vec3};

fn check(name: &str, joints: usize) {
    let path = repo_root().join("models").join(name);
    let size = std::fs::metadata(&path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .len();
    assert!(size < 20 * 1024 * 1024, "{name} is {size} bytes");
    let model = Inbetweener::load(&path).unwrap();
    let meta = model.meta();
    assert_eq!(meta.joint_map.len(), joints, "{name}");
    assert!(meta.state.step > 0, "{name} was never trained");
    // Two characters at rest a metre apart, each asked to step forward and turn.
    let place = |x: f32, yaw: f32| -> Frame {
        let mut pose = meta.skeleton.rest_pose();
        pose.translations[0] += Vec3::new(x, 0.0, 0.0);
        pose.rotations[0] = Quat::from_rotation_y(yaw);
        let all = pose_features(&meta.skeleton, &pose, &Transform::IDENTITY);
        meta.joint_map.indices.iter().map(|&i| all[i]).collect()
    };
    let history = [vec![place(-0.5, 1.57); 20], vec![place(0.5, -1.57); 20]];
    let keys = [place(-0.3, 1.3), place(0.6, -1.8)];
    let chunk = model
        .step([&history[0], &history[1]], [&keys[0], &keys[1]], 29, None)
        .unwrap();
    assert_eq!(chunk[0].len(), 10);
    assert!(chunk.iter().flatten().flatten().all(|f| f.is_finite()));
}

#[test]
fn sparring_model_loads_and_inbetweens() {
    check("sparring.safetensors", duet_data::mixamo::JOINT_COUNT);
}

#[test]
fn salsa_model_loads_and_inbetweens() {
    check("salsa.safetensors", duet_data::cmu::SALSA_LIVE_JOINTS.len());
}

/// On the salsa test takes (the split written when the model was trained), the shipped model's
/// 30-frame in-betweens are closer to the capture than interpolation.
#[test]
fn salsa_model_beats_interpolation_on_the_test_takes() {
    use duet_data::split::{Part, Split};
    use duet_data::windows::{self, WindowConfig};
    let Some(dir) = duet_tests::dataset("cmu-salsa") else {
        return;
    };
    let path = repo_root().join("models/salsa.safetensors");
    let (model, meta) = duet_nn::checkpoint::load(&path).unwrap();
    let dataset = duet_data::PairDataset::open(&dir).unwrap();
    let split = Split::read(
        &repo_root().join("models/salsa.split.json"),
        &dataset.take_ids(),
    )
    .unwrap();
    let config = WindowConfig {
        key_min: 50,
        key_max: 50,
        mirror: false,
        ..WindowConfig::default()
    };
    let test = windows::sample(&dataset, split.part(Part::Test), &config).unwrap();
    let norm = duet_nn::normalise::Normaliser::new(
        &meta.stats,
        model.config.joints,
        &candle_core::Device::Cpu,
    )
    .unwrap();
    let s = duet_nn::evaluate::score(&model, &test, &norm, true).unwrap();
    println!(
        "{} windows: model {:.4} m, interpolation {:.4} m, zero velocity {:.4} m",
        s.windows, s.model_m, s.interpolation_m, s.zero_velocity_m
    );
    assert!(s.model_m < s.interpolation_m, "{s:?}");
    assert!(s.interpolation_m < s.zero_velocity_m, "{s:?}");
}
