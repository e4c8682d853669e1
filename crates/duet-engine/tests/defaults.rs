//! The compiled-in default scene and model: the scene is what its generator makes, validates,
//! and in-betweens with the embedded model.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a test fails loudly by design

use std::path::PathBuf;

use duet_engine::defaults::{
    DEFAULT_SCENE_ASSET, DEFAULT_SCENE_JSON, EMBEDDED_MODEL, default_scene, default_scene_json,
    generate_default_scene,
};
use duet_engine::scene::{MIN_HISTORY, SceneDoc};
use duet_engine::storage;
use duet_nn::infer::{Inbetweener, ReachOptions};

/// The repository root, from the package folder cargo names at run time (a path fixed at
/// compile time would be another checkout's when two share a target folder).
fn repo() -> PathBuf {
    std::env::var_os("CARGO_MANIFEST_DIR")
        .map_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")), PathBuf::from)
        .join("../..")
}

fn asset() -> PathBuf {
    repo().join(DEFAULT_SCENE_ASSET)
}

/// Writes `assets/scenes/default.json` from the generator.
#[test]
#[ignore = "writes the asset; run after changing the generator"]
fn regenerate_default_scene() {
    std::fs::write(asset(), default_scene_json().unwrap()).unwrap();
}

#[test]
fn default_scene_matches_its_generator() {
    let stored = storage::parse(DEFAULT_SCENE_JSON, &asset()).unwrap();
    let made = generate_default_scene().unwrap();
    assert_eq!(stored.joints, made.joints);
    assert_eq!(
        stored
            .keyposes
            .iter()
            .map(|k| (k.frame, &k.label))
            .collect::<Vec<_>>(),
        made.keyposes
            .iter()
            .map(|k| (k.frame, &k.label))
            .collect::<Vec<_>>()
    );
    let values = |s: &SceneDoc| -> Vec<f32> {
        s.history
            .iter()
            .flatten()
            .chain(s.keyposes.iter().flat_map(|k| k.poses.iter()))
            .flatten()
            .flatten()
            .copied()
            .collect()
    };
    let (a, b) = (values(&stored), values(&made));
    assert_eq!(a.len(), b.len());
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max);
    assert!(
        worst < 1e-4,
        "the asset is out of date by {worst}; regenerate it (see the defaults module)"
    );
    assert!(
        DEFAULT_SCENE_JSON.len() < 400_000,
        "{} bytes",
        DEFAULT_SCENE_JSON.len()
    );
}

#[test]
fn default_scene_fits_the_embedded_model() {
    let scene = default_scene();
    scene.validate().unwrap();
    assert_eq!(scene.joints.len(), 52);
    assert_eq!(scene.history[0].len(), MIN_HISTORY);
    assert!((3..=4).contains(&scene.keyposes.len()));
    let gaps: Vec<usize> = std::iter::once(0)
        .chain(scene.keyposes.iter().map(|k| k.frame))
        .collect::<Vec<_>>()
        .windows(2)
        .map(|w| w[1] - w[0])
        .collect();
    assert!(gaps.iter().all(|g| (40..=60).contains(g)), "{gaps:?}");

    let model = Inbetweener::from_bytes(EMBEDDED_MODEL, std::path::Path::new("embedded")).unwrap();
    duet_nn::checkpoint::check_skeleton(
        std::path::Path::new("embedded"),
        model.meta(),
        &scene.joints,
    )
    .unwrap();
    let mut keys = scene.keys();
    keys.truncate(1);
    let out = model
        .inbetween(scene.history_frames(), &keys, &ReachOptions::default())
        .unwrap();
    assert!(out.frames[0].len() >= scene.keyposes[0].frame);
    assert!(out.frames.iter().flatten().flatten().all(|j| j.is_finite()));
    // The generated motion starts near where the history ends.
    let last = &scene.history_frames()[0][MIN_HISTORY - 1][0];
    assert!(out.frames[0][0][0].position.distance(last.position) < 0.3);
}
