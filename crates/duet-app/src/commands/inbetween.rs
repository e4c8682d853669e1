//! `duet inbetween --checkpoint F --data DIR --take ID --start FRAME --keys F,F,... --out DIR`:
//! in-betweens a take from its own context and keyposes, and writes the result next to the
//! truth as BVH pairs on the full skeleton at 30 fps.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use duet_data::PairDataset;
use duet_motion::{Clip, Pose, bvh};
use duet_nn::checkpoint;
use duet_nn::infer::{Frame, Inbetweener, ReachOptions};

#[derive(Debug, clap::Args)]
pub struct Args {
    #[arg(long)]
    checkpoint: PathBuf,
    #[arg(long)]
    data: PathBuf,
    /// The take, as the data set names it (e.g. `07` for CMU salsa 60_07/61_07).
    #[arg(long)]
    take: String,
    /// First generated frame; the 20 frames before it are the context (30 fps timeline).
    #[arg(long)]
    start: usize,
    /// Frames whose ground-truth poses are the keyposes, in order.
    #[arg(long, value_delimiter = ',')]
    keys: Vec<usize>,
    #[arg(long)]
    out: PathBuf,
    /// Mean joint distance (m) at which a keypose counts as reached.
    #[arg(long, default_value_t = ReachOptions::default().threshold_m)]
    threshold: f32,
}

pub fn run(args: &Args) -> Result<()> {
    let model = Inbetweener::load(&args.checkpoint)
        .with_context(|| format!("cannot load {}", args.checkpoint.display()))?;
    let dataset = PairDataset::open(&args.data)
        .with_context(|| format!("cannot open {}", args.data.display()))?;
    checkpoint::check_skeleton(&args.checkpoint, model.meta(), &dataset.joint_map.names)?;
    let take = dataset.take(&args.take).with_context(|| {
        format!(
            "no take '{}' in {} (takes: {})",
            args.take,
            args.data.display(),
            dataset.take_ids().join(", ")
        )
    })?;
    let context = model.model().config.context;
    if args.start < context {
        bail!("--start must leave {context} frames of context before it");
    }
    if args.keys.is_empty()
        || args.keys.windows(2).any(|w| w[1] <= w[0])
        || args.keys[0] <= args.start
    {
        bail!("--keys must be increasing frames after --start");
    }
    let last = *args.keys.last().unwrap_or(&0);
    if last >= take.frame_count() {
        bail!(
            "key frame {last} is beyond the take's {} frames",
            take.frame_count()
        );
    }
    let map = &dataset.joint_map;
    let features = take.clips().map(|c| map.clip_features(c));
    let history = [0, 1].map(|c| features[c][args.start - context..args.start].to_vec());
    // Each keypose is due at its own frame: the network is told how many frames are left.
    let mut previous = args.start - 1;
    let keys: Vec<([Frame; 2], usize)> = args
        .keys
        .iter()
        .map(|&k| {
            let frames = k - previous;
            previous = k;
            ([features[0][k].clone(), features[1][k].clone()], frames)
        })
        .collect();
    let options = ReachOptions {
        threshold_m: args.threshold,
        ..ReachOptions::default()
    };
    let generated = model.inbetween(history, &keys, &options)?;

    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let frames = generated.frames[0].len();
    let span = (args.start - context)..(args.start + frames).min(take.frame_count());
    for (c, name) in ["a", "b"].iter().enumerate() {
        let clip = take.clips()[c];
        let mut poses: Vec<Pose> = clip.poses[args.start - context..args.start].to_vec();
        poses.extend(
            generated.frames[c]
                .iter()
                .map(|f| map.full_pose(&clip.skeleton, f)),
        );
        let out = Clip {
            poses,
            ..clip.clone()
        };
        bvh::write_file(args.out.join(format!("{name}.bvh")), &out)?;
        let truth = Clip {
            poses: clip.poses[span.clone()].to_vec(),
            ..clip.clone()
        };
        bvh::write_file(args.out.join(format!("truth_{name}.bvh")), &truth)?;
    }
    for ((frame, distances), key) in generated.reached.iter().zip(&args.keys) {
        println!(
            "keypose at take frame {key}: generated frame {frame}, mean joint distance a {:.3} m, b {:.3} m",
            distances[0], distances[1]
        );
    }
    println!(
        "wrote {frames} generated frames (+{context} context) to {}",
        args.out.display()
    );
    Ok(())
}
