//! The networks on small random weights: shapes, gradients, checkpoints, a tiny overfit.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a test fails loudly by design

use std::path::PathBuf;

use candle_core::{Device, Tensor};
use duet_data::PairDataset;
use duet_data::sparring::{self, SparringConfig};
use duet_data::windows::{self, WindowConfig, Windows};
use duet_nn::batch::make_batch;
use duet_nn::checkpoint::{self, CheckpointError, CheckpointMeta, TrainState};
use duet_nn::infer::Inbetweener;
use duet_nn::normalise::{NormalisationStats, Normaliser};
use duet_nn::train::{TrainRun, rollout, train};
use duet_nn::{Ablation, Model, ModelConfig, TrainConfig};

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("duet-nn-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A short sparring bout, its windows, and a small model for it.
fn fixture(name: &str) -> (PairDataset, Windows, ModelConfig) {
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

fn meta(dataset: &PairDataset, windows: &Windows, config: &ModelConfig) -> CheckpointMeta {
    CheckpointMeta {
        config: config.clone(),
        joint_map: dataset.joint_map.clone(),
        skeleton: dataset.takes[0].a.skeleton.clone(),
        stats: NormalisationStats::from_windows(windows, &config.key_joints),
        state: TrainState::default(),
    }
}

#[test]
fn shapes_gradients_and_checkpoints() {
    let (dataset, windows, config) = fixture("shapes");
    let model = Model::new(&config, &Device::Cpu).unwrap();
    let meta = meta(&dataset, &windows, &config);
    let norm = Normaliser::new(&meta.stats, config.joints, &Device::Cpu).unwrap();
    let batch = make_batch(&windows, &[0, 1, 2], &norm, &Device::Cpu).unwrap();
    let j = config.joints;
    assert_eq!(batch.context.dims(), &[6, 20, j, 9]);
    let mut rng = duet_data::rng::SplitMix64::new(1);
    let out = rollout(&model, &batch, &norm, 3, 0.0, &mut rng, true).unwrap();
    assert_eq!(out.frames.dims(), &[6, 30, j, 9]);
    let signal = duet_nn::losses::phase_signal(&model, &batch, &out.frames, &norm).unwrap();
    assert_eq!(signal.dims(), &[3, config.phase_channels, 30]);
    let logits = model.discriminator.forward(&signal).unwrap();
    assert_eq!(logits.dims(), &[3, 1]);
    let refined = model
        .refiner
        .forward(&out.frames.narrow(1, 0, 10).unwrap(), false)
        .unwrap();
    assert_eq!(refined.dims(), &[6, 10, j, 9]);

    // Gradients reach every generator parameter, finite.
    let adversarial = logits.mean_all().unwrap();
    let loss = ((out.mse + out.coarse).unwrap() + (out.kl + adversarial).unwrap()).unwrap();
    let grads = loss.backward().unwrap();
    for (name, var) in model.vars[0].data().lock().unwrap().iter() {
        let g = grads
            .get(var.as_tensor())
            .unwrap_or_else(|| panic!("no gradient for {name}"));
        let sum: f32 = g.abs().unwrap().sum_all().unwrap().to_scalar().unwrap();
        assert!(sum.is_finite(), "{name}");
        assert!(sum > 0.0, "zero gradient for {name}");
    }
    let refined_loss = refined.sqr().unwrap().mean_all().unwrap();
    let grads = refined_loss.backward().unwrap();
    for (name, var) in model.vars[3].data().lock().unwrap().iter() {
        assert!(grads.get(var.as_tensor()).is_some(), "refiner {name}");
    }

    // Save and load: bit-identical outputs.
    let dir = temp("ckpt");
    let path = dir.join("model.safetensors");
    checkpoint::save(&path, &model, &meta).unwrap();
    let a = Inbetweener::new(model, meta.clone()).unwrap();
    let b = Inbetweener::load(&path).unwrap();
    let (wa, wb) = (world_history(&dataset, 0), world_history(&dataset, 1));
    let key = [wa[60].clone(), wb[60].clone()];
    let out_a = a
        .step([&wa[..20], &wb[..20]], [&key[0], &key[1]], 40, None)
        .unwrap();
    let out_b = b
        .step([&wa[..20], &wb[..20]], [&key[0], &key[1]], 40, None)
        .unwrap();
    assert_eq!(out_a, out_b);
    assert_eq!(out_a[0].len(), 10);

    // A checkpoint for another model is refused, naming what differs.
    let mut other = config.clone();
    other.hidden = 8;
    let small = Model::new(&other, &Device::Cpu).unwrap();
    let mut wrong = meta.clone();
    wrong.config = config.clone();
    let bad = dir.join("bad.safetensors");
    checkpoint::save(&bad, &small, &wrong).unwrap();
    let err = checkpoint::load(&bad).unwrap_err();
    assert!(matches!(err, CheckpointError::Mismatch { .. }), "{err}");
    assert!(err.to_string().contains("shape"), "{err}");
    // And one for another skeleton.
    let names: Vec<String> = (0..j).map(|i| format!("joint{i}")).collect();
    let err = checkpoint::check_skeleton(&path, &meta, &names).unwrap_err();
    assert!(err.to_string().contains("joint 0 is 'Hips'"), "{err}");
    // And a file that is not a checkpoint at all.
    std::fs::write(dir.join("junk.safetensors"), b"not a checkpoint").unwrap();
    assert!(checkpoint::load(&dir.join("junk.safetensors")).is_err());
}

fn world_history(dataset: &PairDataset, c: usize) -> Vec<Vec<duet_motion::features::JointFeature>> {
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

#[test]
fn a_tiny_model_overfits_a_handful_of_windows() {
    let (dataset, windows, mut config) = fixture("overfit");
    config.ablation = Ablation::NoGan;
    let handful = windows_subset(&windows, 2);
    let model = Model::new(&config, &Device::Cpu).unwrap();
    let dir = temp("overfit-out");
    let train_config = TrainConfig {
        steps: 150,
        batch: 2,
        rollout: 1,
        learning_rate: 1e-2,
        final_learning_rate: 2e-3,
        scheduled_sampling_max: 0.0,
        checkpoint_every: 1000,
        ..TrainConfig::default()
    };
    let mut run = TrainRun {
        train: &handful,
        validation: &handful,
        config: &train_config,
        meta: meta(&dataset, &handful, &config),
        out: &dir.join("overfit.safetensors"),
        csv: None,
    };
    let mut losses = Vec::new();
    train(&model, &mut run, 0, &mut |r| losses.push(r.mse)).unwrap();
    let first: f32 = losses[..5].iter().sum::<f32>() / 5.0;
    let last: f32 = losses[losses.len() - 5..].iter().sum::<f32>() / 5.0;
    println!("overfit: chunk MSE {first:.4} -> {last:.4}");
    assert!(last < first / 10.0, "{first} -> {last}");
    let _ = Tensor::zeros((), candle_core::DType::F32, &Device::Cpu);
}

fn windows_subset(w: &Windows, n: usize) -> Windows {
    let per = |v: &Vec<f32>| v.len() / w.len();
    let take = |v: &Vec<f32>| v[..per(v) * n].to_vec();
    Windows {
        config: w.config.clone(),
        joints: w.joints,
        specs: w.specs[..n].to_vec(),
        context: take(&w.context),
        target: take(&w.target),
        keypose: take(&w.keypose),
        keypose_root: take(&w.keypose_root),
        partner_root: take(&w.partner_root),
    }
}

#[test]
fn ablations_keep_the_parameter_count() {
    let (_, _, config) = fixture("ablations");
    let full = Model::new(&config, &Device::Cpu)
        .unwrap()
        .inference_parameters();
    for ablation in [
        Ablation::NoInteraction,
        Ablation::NoGan,
        Ablation::NoRefiner,
    ] {
        let c = ModelConfig {
            ablation,
            ..config.clone()
        };
        let n = Model::new(&c, &Device::Cpu).unwrap().inference_parameters();
        let ratio = n as f64 / full as f64;
        assert!((0.9..=1.1).contains(&ratio), "{ablation:?}: {n} vs {full}");
    }
}
