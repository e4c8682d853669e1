//! `duet synth --seconds S --seed N --out DIR`: the embedded sparring data set.

use std::path::PathBuf;

use anyhow::{Context, Result};
use duet_data::sparring::{self, SparringConfig};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Total length of all bouts, in seconds (the default gives 25,200 frames at 30 fps).
    #[arg(long, default_value_t = SparringConfig::default().seconds)]
    seconds: f32,
    /// Same seed, same bouts.
    #[arg(long, default_value_t = SparringConfig::default().seed)]
    seed: u64,
    /// Length of one bout (one take), in seconds.
    #[arg(long, default_value_t = SparringConfig::default().bout_seconds)]
    bout_seconds: f32,
    /// Folder to write the BVH pairs and manifest.json into.
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: &Args) -> Result<()> {
    let config = SparringConfig {
        seconds: args.seconds,
        seed: args.seed,
        bout_seconds: args.bout_seconds,
    };
    let started = std::time::Instant::now();
    let bouts = sparring::generate(&config).context("cannot generate the bouts")?;
    sparring::write_bouts(&args.out, &bouts).context("cannot write the bouts")?;
    let frames: usize = bouts.iter().map(|b| b.a.frame_count()).sum();
    println!(
        "wrote {} bouts, {frames} frames at {} fps per fighter, to {} in {:.1} s",
        bouts.len(),
        sparring::FPS,
        args.out.display(),
        started.elapsed().as_secs_f32()
    );
    Ok(())
}
