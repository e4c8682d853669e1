//! `duet drawing --checkpoint F --data DIR [--write]`: whether the model's arms and legs are
//! better drawn from its rotations alone or onto its own hand and foot positions, measured on
//! the split's validation takes, and with `--write` that choice stored in the checkpoint.

use std::path::Path;

use anyhow::{Context, Result, bail};
use duet_data::PairDataset;
use duet_data::split::{Part, Split};
use duet_eval::drawing::score_drawings;
use duet_eval::motion::PairMotion;
use duet_nn::checkpoint;
use duet_nn::infer::Inbetweener;

/// The split's validation takes are scored.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    trained: super::TrainedArgs,
    /// Frames between consecutive conditions.
    #[arg(long, default_value_t = 10)]
    stride: usize,
    /// Store the better drawing in the checkpoint (rewritten in place, tensors unchanged).
    #[arg(long)]
    write: bool,
}

fn describe(reach: bool) -> &'static str {
    if reach {
        "reaching limbs"
    } else {
        "from rotations"
    }
}

pub fn run(args: &Args) -> Result<()> {
    super::check_flag("--stride", args.stride, 1, 10_000)?;
    let (dataset, split) = args.trained.open()?;
    choose(
        &args.trained.checkpoint,
        &dataset,
        &split,
        args.stride,
        args.write,
    )
}

/// Scores both drawings of the checkpoint at `path` on the split's validation takes, prints
/// them, and with `write` stores the better one in the checkpoint.
pub fn choose(
    path: &Path,
    dataset: &PairDataset,
    split: &Split,
    stride: usize,
    write: bool,
) -> Result<()> {
    let (weights, meta) =
        checkpoint::load(path).with_context(|| format!("cannot load {}", path.display()))?;
    let model = Inbetweener::new(weights, meta)
        .with_context(|| format!("cannot load {}", path.display()))?;
    checkpoint::check_skeleton(path, model.meta(), &dataset.joint_map.names)?;
    let motions = |part: Part| PairMotion::of_part(dataset, split, part);
    let (train, validation) = (motions(Part::Train), motions(Part::Validation));
    if train.is_empty() || validation.is_empty() {
        bail!("the split needs training and validation takes of this data set");
    }
    let scores = score_drawings(
        &model,
        &train,
        &validation,
        model.model().config.context,
        stride,
    )?;
    let current = model.meta().config.reach_limbs;
    let better = scores.prefers_reach();
    println!(
        "drawing on validation takes {}: {} conditions at 30 frames, {} at 50",
        split.part(Part::Validation).join(", "),
        scores.conditions[0],
        scores.conditions[1]
    );
    for (label, l2p) in [
        (describe(false), scores.rotations),
        (describe(true), scores.reach),
    ] {
        println!("L2P 30 / 50 {label}: {:.3} / {:.3}", l2p[0], l2p[1]);
    }
    println!(
        "better: {} (the checkpoint draws {})",
        describe(better),
        describe(current)
    );
    if write && better != current {
        let mut meta = model.meta().clone();
        meta.config.reach_limbs = better;
        checkpoint::save(path, model.model(), &meta)
            .with_context(|| format!("cannot write {}", path.display()))?;
        println!("wrote {}: {}", path.display(), describe(better));
    }
    Ok(())
}
