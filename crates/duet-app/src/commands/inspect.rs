//! `duet inspect FILE.bvh [--json]`.

use anyhow::{Context, Result};
use duet_motion::bvh;
use serde::Serialize;

use crate::{InputPath, UnitArgs};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The BVH file.
    file: InputPath,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    units: UnitArgs,
}

#[derive(Debug, Serialize)]
struct Report {
    file: String,
    joints: usize,
    joint_names: Vec<String>,
    channels: usize,
    frames: usize,
    fps: f32,
    frame_time_s: f64,
    duration_s: f32,
    unit_scale: f32,
    height_m: f32,
    root_path_m: f32,
    root_net_m: f32,
}

pub fn run(args: &Args) -> Result<()> {
    let text = duet_motion::budget::read_file(&args.file, duet_motion::budget::MAX_BVH_BYTES)?;
    let text = String::from_utf8_lossy(&text);
    let file = bvh::parse(&text)
        .with_context(|| format!("{} is not a valid BVH file", args.file.display()))?;
    let clip = bvh::from_str(&text, &args.units.load_options(None))
        .with_context(|| format!("cannot convert {}", args.file.display()))?;
    let (root_path_m, root_net_m) = clip.root_travel();
    let report = Report {
        file: args.file.display().to_string(),
        joints: clip.skeleton.len(),
        joint_names: clip
            .skeleton
            .joints()
            .iter()
            .map(|j| j.name.clone())
            .collect(),
        channels: clip.skeleton.channel_count(),
        frames: clip.frame_count(),
        fps: clip.fps,
        frame_time_s: file.frame_time,
        duration_s: clip.duration(),
        unit_scale: clip.source.unit_scale,
        height_m: clip.skeleton.rest_height(),
        root_path_m,
        root_net_m,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!("file:        {}", report.file);
        println!(
            "joints:      {} ({} channels)",
            report.joints, report.channels
        );
        println!("frames:      {}", report.frames);
        println!(
            "fps:         {} (frame time {} s)",
            report.fps, report.frame_time_s
        );
        println!("duration:    {:.2} s", report.duration_s);
        println!(
            "height:      {:.3} m (rest pose, unit scale {})",
            report.height_m, report.unit_scale
        );
        println!(
            "root travel: {:.2} m along the ground, {:.2} m start to end",
            report.root_path_m, report.root_net_m
        );
    }
    Ok(())
}
