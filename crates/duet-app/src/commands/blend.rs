//! `duet blend --checkpoint IN --data DIR --out OUT`: a trained model with a linear prior
//! attached, fitted in closed form on the split's training takes, whose frames the model's
//! are blended with (`ModelConfig::prior_blend`). The network's weights are unchanged.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use duet_motion::output::{self, Kind};
use duet_nn::checkpoint;
use duet_nn::infer::Inbetweener;

/// The trained model must not have a linear prior of its own; the prior is fitted on the
/// split's training takes.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    trained: super::TrainedArgs,
    /// The prior's share of every output frame, from 0 to 1 (the network's the rest; the shipped
    /// models use 0.5 for salsa, 0.3 for sparring).
    #[arg(long, default_value_t = 0.5)]
    weight: f32,
    /// The rank the prior is stored at (the shipped models use 512 for salsa, 256 for sparring).
    #[arg(long, default_value_t = 64)]
    rank: usize,
    /// The least ridge penalty the fit may choose (the shipped sparring model uses 0.001).
    #[arg(long, default_value_t = 0.1)]
    penalty: f64,
    /// Seeds the fit's held-out blocks and its factoring.
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// The blended model; its split is written next to it (unless the split is there).
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: &Args) -> Result<()> {
    if !(args.weight > 0.0 && args.weight <= 1.0) {
        bail!("--weight {} is not in (0, 1]", args.weight);
    }
    super::check_flag("--rank", args.rank, 1, duet_nn::ModelConfig::MAX_PRIOR_RANK)?;
    super::check_flag("--penalty", args.penalty, 0.0, 1e6)?;
    let input = &args.trained.checkpoint;
    let split_path = args.trained.split_path();
    let out_split = args.out.with_extension("split.json");
    output::check(&args.out, Kind::Checkpoint, &[input, &split_path])?;
    // The split is the model's own: written next to it unless it is there already.
    let write_split = !output::same_file(&out_split, &split_path);
    if write_split {
        output::check(&out_split, Kind::Json, &[input, &split_path, &args.out])?;
    }
    let (model, mut meta) =
        checkpoint::load(input).with_context(|| format!("cannot load {}", input.display()))?;
    if model.config.linear_prior > 0 {
        bail!(
            "{} already has a linear prior (rank {})",
            input.display(),
            model.config.linear_prior
        );
    }
    let (dataset, split) = args.trained.open()?;
    checkpoint::check_skeleton(input, &meta, &dataset.joint_map.names)?;
    let config = duet_nn::ModelConfig {
        linear_prior: args.rank,
        prior_blend: args.weight,
        ..model.config.clone()
    };
    config
        .validate()
        .context("the blended model's configuration is out of range")?;
    let blended = model
        .extended(&config)
        .context("cannot carry the weights over")?;
    super::train::fit_linear_prior(&blended, &dataset, &split, args.seed, args.penalty)?;
    meta.config = config;
    // It loads as the editor will load it.
    let check = Inbetweener::new(blended, meta).context("the blended model does not load")?;
    checkpoint::save(&args.out, check.model(), check.meta())
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    if write_split {
        split
            .write(&out_split)
            .with_context(|| format!("cannot write {}", out_split.display()))?;
    }
    println!(
        "wrote {}: the network's frames blended with a rank-{} linear prior at {}",
        args.out.display(),
        args.rank,
        args.weight
    );
    Ok(())
}
