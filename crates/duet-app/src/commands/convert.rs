//! `duet convert IN.bvh OUT.bvh [--fps 30] [--scale S] [--up z]`.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use duet_motion::bvh;

use crate::{InputPath, UnitArgs};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The BVH file to read.
    input: InputPath,
    /// Where to write the converted BVH.
    output: PathBuf,
    /// Resample to this frame rate (translations lerped, rotations slerped).
    #[arg(long)]
    fps: Option<f32>,
    #[command(flatten)]
    units: UnitArgs,
}

pub fn run(args: &Args) -> Result<()> {
    if args
        .output
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
        != Some("bvh")
    {
        bail!("the output {} must end in .bvh", args.output.display());
    }
    let clip = bvh::read_file(&args.input, &args.units.load_options(args.fps))
        .with_context(|| format!("cannot load {}", args.input.display()))?;
    bvh::write_file(&args.output, &clip)
        .with_context(|| format!("cannot write {}", args.output.display()))?;
    println!(
        "wrote {}: {} joints, {} frames at {} fps",
        args.output.display(),
        clip.skeleton.len(),
        clip.frame_count(),
        clip.fps
    );
    Ok(())
}
