//! `duet scene --data DIR --take ID --start FRAME --keys F,F,... --out SCENE.json`: an editor
//! scene from a take of a data set, on that data set's joints, so that a model trained on it
//! (the salsa model, say, whose skeleton the default sparring scene does not have) can be
//! opened in the editor (`duet edit --scene SCENE.json --checkpoint F`) or run by `duet
//! inbetween --scene`.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use duet_data::PairDataset;
use duet_engine::scene::MIN_HISTORY;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The data set folder the take is in (any folder `duet data stats` reads).
    #[arg(long)]
    data: PathBuf,
    /// The take, as the data set names it (e.g. `04` for CMU salsa 60_04/61_04).
    #[arg(long)]
    take: String,
    /// The first frame after the history: the 20 frames before it become the scene's history.
    #[arg(long, default_value_t = 100)]
    start: usize,
    /// Keyposes, in frames after the last history frame: each is the take's pose there.
    #[arg(long, value_delimiter = ',', default_values_t = [45, 95, 150])]
    keys: Vec<usize>,
    /// Where to write the scene (.json), to open with `duet edit --scene`.
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: &Args) -> Result<()> {
    let dataset = PairDataset::open(&args.data)
        .with_context(|| format!("cannot open the data set {}", args.data.display()))?;
    let Some(take) = dataset.take(&args.take) else {
        bail!(
            "{} has no take '{}'; its takes are {}",
            args.data.display(),
            args.take,
            dataset.take_ids().join(", ")
        );
    };
    if args.keys.is_empty() || args.keys.contains(&0) || !args.keys.is_sorted_by(|a, b| a < b) {
        bail!(
            "--keys needs at least one keypose, in increasing frames, each at least 1 frame \
             after the history"
        );
    }
    let frames = take.frame_count();
    let latest = args.keys.iter().max().copied().unwrap_or(0);
    let last_key = args.start.saturating_add(latest).saturating_sub(1);
    if args.start < MIN_HISTORY || last_key >= frames {
        bail!(
            "take '{}' has {frames} frames: --start must be at least {MIN_HISTORY} and the last \
             keypose (frame {last_key} of the take) inside it",
            args.take,
        );
    }
    duet_motion::output::check(&args.out, duet_motion::output::Kind::Json, &[&args.data])?;
    let [a, b] = take.clips();
    let scene = duet_engine::defaults::scene_from_clips(
        &dataset.joint_map,
        [a, b],
        args.start,
        &args.keys,
        &format!("take {}", args.take),
    )?;
    duet_engine::storage::save_atomic(&args.out, &scene)
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    println!(
        "wrote {}: {} joints, {MIN_HISTORY} history frames and {} keyposes from take {}",
        args.out.display(),
        scene.joints.len(),
        scene.keyposes.len(),
        args.take
    );
    Ok(())
}
