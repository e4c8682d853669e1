//! `duet inbetween --checkpoint F --data DIR --take ID --start FRAME --keys F,F,... --out DIR`:
//! in-betweens a take from its own context and keyposes, and writes the result next to the
//! truth as BVH pairs on the full skeleton at 30 fps.
//!
//! `duet inbetween --scene SCENE.json [--checkpoint F] [--no-refiner] [--seed N]
//! [--prior-share S] [--no-contacts] --out DIR`:
//! in-betweens an editor scene headless, through the editor's own inference worker and request
//! (edited keyposes at their frames, the scene's contacts held), and writes `a.bvh` and
//! `b.bvh`: the history, then the in-between, so keypose `frame` f is BVH frame H - 1 + f for H
//! history frames.
//!
//! Either way the two bodies are kept from passing through each other
//! ([`duet_motion::separation`]) unless `--no-separation` is given, and keyposes whose two
//! characters already overlap are named (they are never changed).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use duet_data::PairDataset;
use duet_motion::features::Frame;
use duet_motion::{Clip, Pose, bvh};
use duet_nn::checkpoint;
use duet_nn::infer::{Inbetweener, ReachOptions};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The model (with --scene, the embedded default when left out).
    #[arg(long, required_unless_present = "scene")]
    checkpoint: Option<PathBuf>,
    /// An editor scene to in-between instead of a take.
    #[arg(long, conflicts_with_all = ["data", "take", "start", "keys"])]
    scene: Option<PathBuf>,
    /// With --scene: leave the motion refiner out, as the editor's "refiner" box does.
    #[arg(long, requires = "scene")]
    no_refiner: bool,
    /// With --scene: sample the interaction latent from this seed, as the editor's "sample z".
    #[arg(long, requires = "scene")]
    seed: Option<u64>,
    /// With --scene and a blended model: its linear prior's share, 0 (the network alone) to 1
    /// (the prior alone), as the editor's "Prior share" slider (default: the model's own).
    #[arg(long, requires = "scene")]
    prior_share: Option<f32>,
    /// Leave the overlap between the two bodies in: the network's frames as they are.
    #[arg(long)]
    no_separation: bool,
    /// With --scene: do not hold the scene's contacts.
    #[arg(long, requires = "scene")]
    no_contacts: bool,
    /// The data set folder to take the context and keyposes from (without --scene).
    #[arg(long, required_unless_present = "scene")]
    data: Option<PathBuf>,
    /// The take, as the data set names it (e.g. `07` for CMU salsa 60_07/61_07).
    #[arg(long, required_unless_present = "scene")]
    take: Option<String>,
    /// First generated frame; the 20 frames before it are the context (30 fps timeline).
    #[arg(long, required_unless_present = "scene")]
    start: Option<usize>,
    /// Frames whose ground-truth poses are the keyposes, in order.
    #[arg(long, value_delimiter = ',', required_unless_present = "scene")]
    keys: Vec<usize>,
    /// The folder to write `a.bvh` and `b.bvh` into (new or existing).
    #[arg(long)]
    out: PathBuf,
    /// Mean joint distance (m) at which a keypose counts as reached.
    #[arg(long, default_value_t = ReachOptions::default().threshold_m)]
    threshold: f32,
}

/// The largest reach threshold (mean joint distance, m): past it every pose counts as reached.
const MAX_THRESHOLD_M: f32 = 10.0;

pub fn run(args: &Args) -> Result<()> {
    // NaN fails both comparisons and is refused with the range.
    super::check_flag("--threshold", args.threshold, 0.0001, MAX_THRESHOLD_M)?;
    super::check_folder("--out", &args.out)?;
    if let Some(scene) = &args.scene {
        return run_scene(args, scene);
    }
    let (Some(checkpoint_path), Some(data), Some(take_id), Some(start)) =
        (&args.checkpoint, &args.data, &args.take, args.start)
    else {
        bail!("give --checkpoint, --data, --take, --start and --keys, or --scene");
    };
    let model = Inbetweener::load(checkpoint_path)
        .with_context(|| format!("cannot load {}", checkpoint_path.display()))?;
    let dataset =
        PairDataset::open(data).with_context(|| format!("cannot open {}", data.display()))?;
    checkpoint::check_skeleton(checkpoint_path, model.meta(), &dataset.joint_map.names)?;
    let take = dataset.take(take_id).with_context(|| {
        format!(
            "no take '{}' in {} (takes: {})",
            take_id,
            data.display(),
            dataset.take_ids().join(", ")
        )
    })?;
    let context = model.model().config.context;
    if start < context {
        bail!("--start must leave {context} frames of context before it");
    }
    if args.keys.is_empty() || args.keys.windows(2).any(|w| w[1] <= w[0]) || args.keys[0] <= start {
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
    let history = [0, 1].map(|c| features[c][start - context..start].to_vec());
    // Each keypose is due at its own frame: the network is told how many frames are left.
    let mut previous = start - 1;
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
        separate: !args.no_separation,
        ..ReachOptions::default()
    };
    let overlaps = model.keypose_overlaps(&keys);
    report_overlaps(overlaps.into_iter().enumerate(), |k| {
        format!("take frame {}", args.keys.get(k).copied().unwrap_or(0))
    });
    let generated = model.inbetween(history, &keys, &options)?;

    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let frames = generated.frames[0].len();
    let span = (start - context)..(start + frames).min(take.frame_count());
    for (c, name) in ["a", "b"].iter().enumerate() {
        let clip = take.clips()[c];
        let mut poses: Vec<Pose> = clip.poses[start - context..start].to_vec();
        poses.extend(
            generated.frames[c]
                .iter()
                .map(|f| map.full_pose(&clip.skeleton, f, model.meta().config.reach_limbs)),
        );
        let out = Clip {
            poses,
            ..clip.clone()
        };
        let path = args.out.join(format!("{name}.bvh"));
        duet_motion::output::check(&path, duet_motion::output::Kind::Bvh, &[])?;
        bvh::write_file(path, &out)?;
        let truth = Clip {
            poses: clip.poses[span.clone()].to_vec(),
            ..clip.clone()
        };
        let path = args.out.join(format!("truth_{name}.bvh"));
        duet_motion::output::check(&path, duet_motion::output::Kind::Bvh, &[])?;
        bvh::write_file(path, &truth)?;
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

/// How long a headless scene run waits for the worker's next event before giving up.
const WORKER_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(300);

fn run_scene(args: &Args, scene_path: &std::path::Path) -> Result<()> {
    use duet_engine::{Event, ModelSource, Request, Worker};

    if let Some(share) = args.prior_share {
        super::check_flag("--prior-share", share, 0.0, 1.0)?;
    }
    let scene = duet_engine::storage::load(scene_path)
        .with_context(|| format!("cannot open the scene {}", scene_path.display()))?;
    let source = args
        .checkpoint
        .clone()
        .map_or(ModelSource::Embedded, ModelSource::File);
    let label = source.label();
    let mut worker = Worker::spawn(source);
    let next = |worker: &mut Worker| {
        worker
            .wait_event(WORKER_TIMEOUT)
            .with_context(|| format!("the inference worker did not answer in {WORKER_TIMEOUT:?}"))
    };
    let (map, skeleton, reach_limbs) = loop {
        match next(&mut worker)? {
            Event::ModelReady {
                joint_map,
                skeleton,
                reach_limbs,
                prior_share,
                ..
            } => {
                if args.prior_share.is_some() && prior_share.is_none() {
                    bail!("--prior-share: {label} is not blended with a linear prior");
                }
                break (joint_map, skeleton, reach_limbs);
            }
            Event::ModelFailed { message, .. } => bail!("cannot load {label}: {message}"),
            _ => {}
        }
    };
    checkpoint::check_joint_names(std::path::Path::new(&label), &map.names, &scene.joints)?;
    let mut request = Request {
        prior_share: args.prior_share,
        separate: !args.no_separation,
        ..Request::from_scene(&scene, 1, !args.no_refiner, args.seed)
    };
    if args.no_contacts {
        request.contacts.clear();
    }
    let wanted = request.frames();
    worker.submit(request);
    let mut generated: [Vec<Frame>; 2] = Default::default();
    let mut reached = Vec::new();
    loop {
        match next(&mut worker)? {
            Event::Chunk { start, frames, .. } => {
                for (c, frames) in frames.into_iter().enumerate() {
                    generated[c].truncate(start);
                    generated[c].extend(frames);
                }
            }
            Event::Reached {
                keypose,
                frame,
                distances,
                ..
            } => reached.push((keypose, frame, distances)),
            Event::Overlapping { keyposes, .. } => {
                report_overlaps(keyposes.into_iter(), |k| {
                    format!("frame {}", scene.keyposes.get(k).map_or(0, |key| key.frame))
                });
            }
            Event::Finished { .. } => break,
            Event::Failed { message, .. } => {
                bail!("in-betweening {} failed: {message}", scene_path.display())
            }
            Event::ModelFailed { message, .. } => bail!("the model failed: {message}"),
            Event::Restarted { message } => bail!("the inference worker stopped: {message}"),
            Event::ModelReady { .. } => {}
        }
    }
    drop(worker);

    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let history = scene.history_frames();
    for (c, name) in ["a", "b"].iter().enumerate() {
        let poses: Vec<Pose> = history[c]
            .iter()
            .chain(&generated[c])
            .map(|f| map.full_pose(&skeleton, f, reach_limbs))
            .collect();
        let clip = Clip::new(skeleton.clone(), scene.fps, poses);
        let path = args.out.join(format!("{name}.bvh"));
        duet_motion::output::check(&path, duet_motion::output::Kind::Bvh, &[])?;
        bvh::write_file(&path, &clip)?;
    }
    let h = history[0].len();
    for (keypose, frame, distances) in &reached {
        let due = scene.keyposes.get(*keypose).map_or(0, |k| k.frame);
        println!(
            "keypose {keypose} (frame {due}, BVH frame {}): reached at generated frame {frame}, mean joint distance a {:.4} m, b {:.4} m",
            h + due - 1,
            distances[0],
            distances[1]
        );
    }
    println!(
        "wrote {} history and {} generated frames ({wanted} asked for) with {label} to {}",
        h,
        generated[0].len(),
        args.out.display()
    );
    Ok(())
}

/// Names each keypose whose two characters overlap by more than the worker's threshold, on
/// standard error: separation leaves keyposes as they are.
fn report_overlaps(overlaps: impl Iterator<Item = (usize, f32)>, at: impl Fn(usize) -> String) {
    for (k, depth) in overlaps {
        if depth > duet_engine::worker::KEYPOSE_OVERLAP_M {
            eprintln!(
                "warning: keypose {k} ({}): the two characters overlap by {:.1} cm; keyposes are kept as posed, so move one of them apart",
                at(k),
                depth * 100.0
            );
        }
    }
}
