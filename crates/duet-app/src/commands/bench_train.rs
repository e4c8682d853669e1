//! `duet bench --train --data DIR [--train-steps 30]`: training samples per second of the
//! first models' network and objective (zero-velocity prior, GELU, every DCT coefficient, no
//! drawn or foot loss, every layer a composition of candle operations) against today's, on
//! candle's compositions and on the fused kernels (`duet_nn::fused`), side by side on the same
//! windows in one run, one compute thread each.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use duet_data::PairDataset;
use duet_data::windows::{self, WindowConfig};
use duet_nn::checkpoint::CheckpointMeta;
use duet_nn::train::{TrainRun, train};
use duet_nn::{Activation, Model, ModelConfig, Prior, TrainConfig};

#[derive(Debug, clap::Args)]
pub struct TrainArgs {
    /// Time training steps on this data set.
    #[arg(long)]
    pub train: bool,
    /// With --train: the data set folder whose windows the training steps run on.
    #[arg(long, requires = "train")]
    pub data: Option<PathBuf>,
    /// Steps timed per configuration and round (the median step over all rounds is reported).
    #[arg(long, default_value_t = 30, requires = "train")]
    pub train_steps: usize,
    /// Rounds of the three configurations, run in turn so that a change in the machine's load
    /// falls on all of them.
    #[arg(long, default_value_t = 2, requires = "train")]
    pub rounds: usize,
}

/// The samples per second of every timed training step of `model_config` (the first three,
/// which warm the allocator up, left out).
fn step_rates(
    dataset: &PairDataset,
    windows: &windows::Windows,
    model_config: &ModelConfig,
    train_config: &TrainConfig,
) -> Result<Vec<f64>> {
    let meta = CheckpointMeta::for_training(
        model_config,
        &dataset.joint_map,
        &dataset.takes[0].a.skeleton,
        windows,
        &dataset.name,
    );
    let dir = std::env::temp_dir().join(format!("duet-bench-train-{}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let out = dir.join("bench.safetensors");
    let model = Model::new(model_config, &candle_core::Device::Cpu)?;
    let mut run = TrainRun {
        train: windows,
        source: None,
        validation: windows,
        config: train_config,
        meta,
        out: &out,
        csv: None,
    };
    let mut rates = Vec::new();
    train(&model, &mut run, 0, &mut |r| {
        if !r.baseline {
            rates.push(f64::from(r.samples_per_second));
        }
    })?;
    let _ = std::fs::remove_dir_all(&dir);
    Ok(rates.into_iter().skip(3).collect())
}

fn median(mut rates: Vec<f64>) -> Result<f64> {
    if rates.is_empty() {
        bail!("--train-steps must be at least 4");
    }
    rates.sort_by(f64::total_cmp);
    Ok(rates[rates.len() / 2])
}

pub fn run(args: &TrainArgs) -> Result<()> {
    let Some(data) = &args.data else {
        bail!("--train needs --data DIR");
    };
    let dataset =
        PairDataset::open(data).with_context(|| format!("cannot open {}", data.display()))?;
    let ids: Vec<String> = dataset.take_ids().into_iter().take(2).collect();
    let window_config = WindowConfig {
        key_min: 25,
        key_max: 140,
        stride: 20,
        ..WindowConfig::default()
    };
    let windows = windows::sample(&dataset, &ids, &window_config)?;
    if windows.is_empty() {
        bail!(
            "{} has no take long enough for a training window",
            data.display()
        );
    }
    let today = ModelConfig::for_joint_map(&dataset.joint_map);
    let first = ModelConfig {
        prior: Prior::Hold,
        activation: Activation::Gelu,
        coefficients: 0,
        global_mixing: false,
        ..today.clone()
    };
    let steps = args.train_steps.max(4);
    let base = TrainConfig {
        steps,
        batch: 16,
        pae_steps: 0,
        validate_every: steps + 1,
        validation_windows: 16,
        checkpoint_every: steps + 1,
        ..TrainConfig::default()
    };
    let first_train = TrainConfig {
        lambda_drawn: 0.0,
        lambda_foot: 0.0,
        ..base.clone()
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .context("cannot start a one-thread pool")?;
    let configurations = [
        (false, &first, &first_train),
        (false, &today, &base),
        (true, &today, &base),
    ];
    let mut rates = [Vec::new(), Vec::new(), Vec::new()];
    for _ in 0..args.rounds {
        for ((fused, model, train), rates) in configurations.iter().zip(&mut rates) {
            duet_nn::fused::set_enabled(*fused);
            let round = pool.install(|| step_rates(&dataset, &windows, model, train));
            duet_nn::fused::set_enabled(true);
            rates.extend(round?);
        }
    }
    let [old, composed, new] = rates;
    let (old, composed, new) = (median(old)?, median(composed)?, median(new)?);
    println!(
        "training on {} ({} joints, {} windows, batch 16, 3 rollout steps, one thread), median of {} steps in {} rounds:",
        dataset.name,
        dataset.joint_map.len(),
        windows.len(),
        steps - 3,
        args.rounds
    );
    let ratio = |rate: f64| rate / old.max(1e-9);
    println!(
        "  first models (hold prior, GELU, 30 DCT coefficients, composed layers): {old:.1} samples/s"
    );
    println!(
        "  today (interpolation prior, ReLU, {} coefficients, drawn and foot losses), composed layers: {composed:.1} samples/s ({:.2}x)",
        today.kept_coefficients(),
        ratio(composed)
    );
    println!(
        "  today, fused kernels: {new:.1} samples/s ({:.2}x)",
        ratio(new)
    );
    Ok(())
}
