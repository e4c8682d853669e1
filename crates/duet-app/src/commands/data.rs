//! `duet data stats DIR... [--json]`: what a two-person dataset holds.

use anyhow::{Context, Result};
use duet_data::PairDataset;
use duet_data::stats::{DatasetStats, HAND_NEAR_M, dataset_stats};

use crate::InputPath;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: DataCommand,
}

#[derive(Debug, clap::Subcommand)]
enum DataCommand {
    /// Pairs, frames, duration, hip-to-hip distance, hand proximity and foot sliding of each
    /// dataset folder (CMU salsa, manifest.json pairs, InterHuman, ReMoCap).
    Stats(StatsArgs),
}

#[derive(Debug, clap::Args)]
struct StatsArgs {
    /// One or more data set folders.
    #[arg(required = true)]
    dirs: Vec<InputPath>,
    /// Print JSON instead of text: one object for one folder, an array for several.
    #[arg(long)]
    json: bool,
}

pub fn run(args: &Args) -> Result<()> {
    match &args.command {
        DataCommand::Stats(stats) => run_stats(stats),
    }
}

fn run_stats(args: &StatsArgs) -> Result<()> {
    let mut all = Vec::with_capacity(args.dirs.len());
    for dir in &args.dirs {
        let dataset = PairDataset::open(dir)
            .with_context(|| format!("cannot open the dataset in {}", dir.display()))?;
        all.push(dataset_stats(&dataset)?);
    }
    if args.json {
        let text = match all.as_slice() {
            [one] => serde_json::to_string_pretty(one)?,
            many => serde_json::to_string_pretty(many)?,
        };
        println!("{text}");
    } else {
        for (i, stats) in all.iter().enumerate() {
            if i > 0 {
                println!();
            }
            print_text(stats);
        }
    }
    Ok(())
}

fn print_text(s: &DatasetStats) {
    let percent = |v: Option<f32>| v.map_or("n/a".to_owned(), |v| format!("{:.1} %", 100.0 * v));
    println!("dataset:       {} ({})", s.name, s.kind);
    println!("pairs:         {}", s.pairs);
    println!("frames:        {} per character (30 fps)", s.frames);
    println!("duration:      {:.1} s", s.duration_s);
    println!("joints:        {} of {}", s.joints, s.skeleton_joints);
    println!(
        "hip to hip:    mean {:.3} m, min {:.3} m",
        s.hip_distance_mean_m, s.hip_distance_min_m
    );
    println!(
        "hand near partner (< {:.0} cm): {} of frames to head/torso, {} to any joint",
        HAND_NEAR_M * 100.0,
        percent(s.hand_near_partner_body),
        percent(s.hand_near_partner_any)
    );
    println!(
        "hand reaches:  {} per 10 s (a hand coming within {:.0} cm of the partner's head or torso)",
        s.hand_reaches_per_10s
            .map_or("n/a".to_owned(), |v| format!("{v:.1}")),
        HAND_NEAR_M * 100.0
    );
    println!(
        "foot sliding:  {}",
        s.foot_sliding_m_per_s
            .map_or("n/a".to_owned(), |v| format!("{v:.3} m/s"))
    );
}
