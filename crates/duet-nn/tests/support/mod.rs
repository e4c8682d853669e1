//! What the network tests share: a short generated sparring bout, its windows and a small
//! model for it.

#![allow(dead_code)] // each test binary uses its own part

use std::path::PathBuf;

use duet_data::PairDataset;
use duet_data::sparring::{self, SparringConfig};
use duet_data::windows::{self, WindowConfig, Windows};
use duet_nn::ModelConfig;
use duet_nn::checkpoint::CheckpointMeta;

/// The repository root, from the package folder cargo names at run time (a path fixed at
/// compile time would be another checkout's when two share a target folder).
pub fn repo() -> PathBuf {
    std::env::var_os("CARGO_MANIFEST_DIR")
        .map_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")), PathBuf::from)
        .join("../..")
}

pub fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("duet-nn-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A short sparring bout, its windows, and a small model for it.
pub fn fixture(name: &str) -> (PairDataset, Windows, ModelConfig) {
    let dir = temp(name);
    let bouts = sparring::generate(&SparringConfig {
        seconds: 12.0,
        seed: 3,
        bout_seconds: 12.0,
    })
    .unwrap();
    sparring::write_bouts(&dir, &bouts).unwrap();
    let dataset = PairDataset::open(&dir).unwrap();
    let config = WindowConfig {
        stride: 20,
        mirror: false,
        ..WindowConfig::default()
    };
    let windows = windows::sample(&dataset, &dataset.take_ids(), &config).unwrap();
    let mut model = ModelConfig::for_joint_map(&dataset.joint_map);
    model.hidden = 16;
    model.conv_channels = 4;
    model.latent = 8;
    model.gcn_blocks = 1;
    model.dropout = 0.0;
    (dataset, windows, model)
}

pub fn meta(dataset: &PairDataset, windows: &Windows, config: &ModelConfig) -> CheckpointMeta {
    CheckpointMeta::for_training(
        config,
        &dataset.joint_map,
        &dataset.takes[0].a.skeleton,
        windows,
        &dataset.name,
    )
}

/// Every frame of clip `c` of the first take: the network's joints' features in world.
pub fn world_history(
    dataset: &PairDataset,
    c: usize,
) -> Vec<Vec<duet_motion::features::JointFeature>> {
    let clip = dataset.takes[0].clips()[c];
    let map = &dataset.joint_map;
    (0..clip.frame_count())
        .map(|f| {
            let all = duet_motion::features::pose_features(
                &clip.skeleton,
                &clip.poses[f],
                &duet_motion::Transform::IDENTITY,
            );
            map.indices.iter().map(|&i| all[i]).collect()
        })
        .collect()
}
