//! `duet convert IN.bvh OUT.bvh [--fps 30] [--scale S] [--up z]` and
//! `duet convert A.bvh B.bvh OUT.glb`: the second form writes one glTF with both characters as
//! skinned mannequins (blue and red) and one animation driving them together.

use duet_motion::output::{self, Kind};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use duet_motion::{Clip, bvh};
use duet_render::colors;
use duet_render::gltf_io::{self, ExportCharacter};

use crate::UnitArgs;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// `IN.bvh OUT.bvh`, or `A.bvh B.bvh OUT.glb`.
    #[arg(num_args = 2..=3, required = true, value_names = ["IN", "OUT"])]
    paths: Vec<PathBuf>,
    /// Resample to this frame rate (translations lerped, rotations slerped); without it the
    /// file keeps its own frame rate.
    #[arg(long)]
    fps: Option<f32>,
    #[command(flatten)]
    units: UnitArgs,
}

fn extension(path: &Path) -> Option<String> {
    path.extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
}

pub fn run(args: &Args) -> Result<()> {
    match args.paths.as_slice() {
        [input, output] => to_bvh(args, input, output),
        [a, b, output] => to_glb(args, a, b, output),
        _ => bail!("give IN.bvh OUT.bvh or A.bvh B.bvh OUT.glb"),
    }
}

fn load(args: &Args, path: &Path) -> Result<Clip> {
    bvh::read_file(path, &args.units.load_options(args.fps))
        .with_context(|| format!("cannot load {}", path.display()))
}

fn to_bvh(args: &Args, input: &Path, output: &Path) -> Result<()> {
    if extension(output).as_deref() != Some("bvh") {
        bail!(
            "the output {} must end in .bvh (or give two inputs and a .glb)",
            output.display()
        );
    }
    output::check(output, Kind::Bvh, &[input])?;
    let clip = load(args, input)?;
    bvh::write_file(output, &clip)?;
    println!(
        "wrote {}: {} joints, {} frames at {} fps",
        output.display(),
        clip.skeleton.len(),
        clip.frame_count(),
        clip.fps
    );
    Ok(())
}

fn to_glb(args: &Args, a: &Path, b: &Path, output: &Path) -> Result<()> {
    if extension(output).as_deref() != Some("glb") {
        bail!(
            "with two inputs the output {} must end in .glb",
            output.display()
        );
    }
    output::check(output, Kind::Glb, &[a, b])?;
    let clips = [load(args, a)?, load(args, b)?];
    if (clips[0].fps - clips[1].fps).abs() > 1e-3 {
        bail!(
            "{} runs at {} fps and {} at {}: pass --fps to resample both",
            a.display(),
            clips[0].fps,
            b.display(),
            clips[1].fps
        );
    }
    let meshes = clips
        .iter()
        .map(|c| duet_render::mannequin::generate(&c.skeleton, "mannequin"))
        .collect::<Result<Vec<_>, _>>()?;
    let names = ["lead", "follow"];
    let prefixes = ["lead:", "follow:"];
    let characters: Vec<ExportCharacter<'_>> = (0..2)
        .map(|i| ExportCharacter {
            name: names[i],
            prefix: prefixes[i],
            skeleton: &clips[i].skeleton,
            mesh: &meshes[i],
            color: colors::character(i, true),
            poses: Some(&clips[i].poses),
        })
        .collect();
    let bytes = gltf_io::to_glb(&characters, clips[0].fps)?;
    gltf_io::write_file(output, &bytes)?;
    let frames = clips[0].frame_count().max(clips[1].frame_count());
    println!(
        "wrote {}: 2 skinned characters ({} and {} joints), one animation of {frames} frames at {} fps ({:.2} s), {} bytes",
        output.display(),
        clips[0].skeleton.len(),
        clips[1].skeleton.len(),
        clips[0].fps,
        frames.saturating_sub(1) as f32 / clips[0].fps,
        bytes.len()
    );
    Ok(())
}
