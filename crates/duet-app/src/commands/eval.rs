//! `duet eval --data DIR --checkpoint F [--split FILE]`: 30-frame in-betweens on the test takes,
//! the model against the interpolation and zero-velocity baselines (mean joint position error).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use duet_data::PairDataset;
use duet_data::split::{Part, Split};
use duet_data::windows::{self, WindowConfig};
use duet_nn::checkpoint;
use duet_nn::evaluate::score;
use duet_nn::normalise::Normaliser;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[arg(long)]
    data: PathBuf,
    #[arg(long)]
    checkpoint: PathBuf,
    /// The split the model was trained with (default: next to the checkpoint).
    #[arg(long)]
    split: Option<PathBuf>,
    /// Skip the motion refiner.
    #[arg(long)]
    no_refiner: bool,
    #[arg(long)]
    json: bool,
}

pub fn run(args: &Args) -> Result<()> {
    let (model, meta) = checkpoint::load(&args.checkpoint)
        .with_context(|| format!("cannot load {}", args.checkpoint.display()))?;
    let dataset = PairDataset::open(&args.data)
        .with_context(|| format!("cannot open {}", args.data.display()))?;
    checkpoint::check_skeleton(&args.checkpoint, &meta, &dataset.joint_map.names)?;
    let split_path = args
        .split
        .clone()
        .unwrap_or_else(|| args.checkpoint.with_extension("split.json"));
    let split = Split::read(&split_path, &dataset.take_ids())
        .with_context(|| format!("cannot read the split {}", split_path.display()))?;
    // The keypose right after the 30 generated frames, windows every 10 frames, no mirroring.
    let config = WindowConfig {
        key_min: 50,
        key_max: 50,
        mirror: false,
        ..WindowConfig::default()
    };
    let test = windows::sample(&dataset, split.part(Part::Test), &config)
        .context("cannot sample test windows")?;
    if test.is_empty() {
        bail!(
            "the test takes ({}) are too short for a 50-frame window",
            split.part(Part::Test).join(", ")
        );
    }
    let norm = Normaliser::new(&meta.stats, model.config.joints, &candle_core::Device::Cpu)?;
    let refine = !args.no_refiner && model.config.ablation != duet_nn::Ablation::NoRefiner;
    let s = score(&model, &test, &norm, refine)?;
    if args.json {
        println!(
            "{}",
            serde_json::json!({
                "test_takes": split.part(Part::Test),
                "windows": s.windows,
                "frames": s.frames,
                "model_m": s.model_m,
                "interpolation_m": s.interpolation_m,
                "zero_velocity_m": s.zero_velocity_m,
            })
        );
    } else {
        println!(
            "{} test windows from takes {} ({}-frame in-betweens), mean joint position error:",
            s.windows,
            split.part(Part::Test).join(", "),
            s.frames
        );
        println!("  model:          {:.4} m", s.model_m);
        println!(
            "  interpolation:  {:.4} m ({:+.1} % vs the model)",
            s.interpolation_m,
            100.0 * (s.interpolation_m / s.model_m - 1.0)
        );
        println!("  zero velocity:  {:.4} m", s.zero_velocity_m);
    }
    Ok(())
}
