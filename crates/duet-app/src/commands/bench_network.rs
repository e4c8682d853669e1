//! `duet bench --checkpoint F [--chunks 200] [--json]`: milliseconds per 10-frame chunk of both
//! characters, on one thread and on all, against the real-time budget and the paper's figure.
//! A chunk is timed as the editor's stream makes it: a model with a linear prior plans it once
//! per keypose, so the plan is timed on its own and the chunks step within one plan.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use duet_motion::Transform;
use duet_motion::features::Frame;
use duet_motion::features::{JointFeature, pose_features};
use duet_nn::infer::Inbetweener;
use glam::{Quat, Vec3};
use serde::Serialize;

/// 10 frames at 30 fps.
const REAL_TIME_MS: f64 = 1000.0 / 3.0;
/// The paper's reported time per 10 frames (Sec. 5.1).
const PAPER_MS: f64 = 125.0;

#[derive(Debug, clap::Args)]
pub struct NetworkArgs {
    /// Time this checkpoint's network.
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Chunks timed per thread setting (the median is reported).
    #[arg(long, default_value_t = 200)]
    chunks: usize,
    /// Print the figures as JSON (also for `--separation`).
    #[arg(long)]
    pub json: bool,
}

impl NetworkArgs {
    pub fn check(&self) -> Result<()> {
        super::check_flag("--chunks", self.chunks, 1, 1_000_000)
    }
}

#[derive(Debug, Serialize)]
struct Report {
    checkpoint: String,
    joints: usize,
    parameters: usize,
    chunks: usize,
    threads_all: usize,
    ms_per_chunk_single_thread: f64,
    ms_per_chunk_all_threads: f64,
    /// Planning the linear prior for a keypose's segment, once per keypose (one thread);
    /// `None` for a model without a prior.
    ms_plan_per_keypose_single_thread: Option<f64>,
    real_time_budget_ms: f64,
    ratio_to_real_time_single_thread: f64,
    paper_ms: f64,
    ratio_to_paper_single_thread: f64,
}

/// A plausible input: the checkpoint's own skeleton at rest, the two characters facing each
/// other a metre apart, each keypose a step ahead and turned. Timing does not depend on values.
fn inputs(model: &Inbetweener) -> ([Vec<Frame>; 2], [Frame; 2]) {
    let meta = model.meta();
    let skeleton = &meta.skeleton;
    let pick = |features: Vec<JointFeature>| -> Frame {
        meta.joint_map
            .indices
            .iter()
            .map(|&i| features[i])
            .collect()
    };
    let place = |x: f32, yaw: f32| {
        let mut pose = skeleton.rest_pose();
        pose.translations[0] += Vec3::new(x, 0.0, 0.0);
        pose.rotations[0] = Quat::from_rotation_y(yaw);
        pick(pose_features(skeleton, &pose, &Transform::IDENTITY))
    };
    let history = [vec![place(-0.5, 1.57); 30], vec![place(0.5, -1.57); 30]];
    let keys = [place(-0.2, 1.2), place(0.8, -1.9)];
    (history, keys)
}

/// Frames from the last history frame to the keypose in the timed chunks.
const FRAMES_TO_KEY: usize = 30;

/// The median of `runs` timings of `f` (ms).
fn median_ms(runs: usize, mut f: impl FnMut() -> Result<()>) -> Result<f64> {
    let mut times = Vec::with_capacity(runs.max(1));
    for _ in 0..runs.max(1) {
        let t = Instant::now();
        f()?;
        times.push(t.elapsed().as_secs_f64() * 1000.0);
    }
    times.sort_by(f64::total_cmp);
    Ok(times[times.len() / 2])
}

/// Both characters' history and keypose, as [`Inbetweener::step_planned`] reads them.
type Input<'a> = ([&'a [Frame]; 2], [&'a [JointFeature]; 2]);

/// Median ms per chunk, stepping within one plan of the segment as the editor's stream does.
fn time(model: &Inbetweener, chunks: usize, (history, keys): Input<'_>) -> Result<f64> {
    let plan = model.plan(history, keys, FRAMES_TO_KEY)?;
    median_ms(chunks, || {
        model.step_planned(history, keys, FRAMES_TO_KEY, plan.as_ref(), None)?;
        Ok(())
    })
}

/// Median ms to plan a keypose's segment, `None` for a model without a linear prior.
fn time_plan(model: &Inbetweener, runs: usize, (history, keys): Input<'_>) -> Result<Option<f64>> {
    if model.model().config.linear_prior == 0 {
        return Ok(None);
    }
    median_ms(runs, || {
        model.plan(history, keys, FRAMES_TO_KEY)?;
        Ok(())
    })
    .map(Some)
}

pub fn run(args: &NetworkArgs, checkpoint: &std::path::Path) -> Result<()> {
    let model = Inbetweener::load(checkpoint)
        .with_context(|| format!("cannot load {}", checkpoint.display()))?;
    let (history, keys) = inputs(&model);
    let input: Input<'_> = (
        [&history[0][..], &history[1][..]],
        [&keys[0][..], &keys[1][..]],
    );
    // Warm up allocations and caches before timing.
    time(&model, 5, input)?;
    let single = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .thread_name(|i| format!("bench-{i}"))
        .build()
        .context("cannot start a one-thread pool")?;
    let one = single.install(|| time(&model, args.chunks, input))?;
    let all = time(&model, args.chunks, input)?;
    let plan = single.install(|| time_plan(&model, args.chunks, input))?;
    let report = Report {
        checkpoint: checkpoint.display().to_string(),
        joints: model.joint_map().len(),
        parameters: model.model().inference_parameters(),
        chunks: args.chunks,
        threads_all: rayon::current_num_threads(),
        ms_per_chunk_single_thread: one,
        ms_per_chunk_all_threads: all,
        ms_plan_per_keypose_single_thread: plan,
        real_time_budget_ms: REAL_TIME_MS,
        ratio_to_real_time_single_thread: one / REAL_TIME_MS,
        paper_ms: PAPER_MS,
        ratio_to_paper_single_thread: one / PAPER_MS,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "checkpoint: {} ({} joints, {} parameters at inference)",
            report.checkpoint, report.joints, report.parameters
        );
        println!(
            "median over {} chunks of 10 frames, both characters:",
            report.chunks
        );
        println!(
            "  1 thread:   {:.2} ms ({:.3}x the {:.0} ms real-time budget, {:.3}x the paper's {:.0} ms)",
            one,
            report.ratio_to_real_time_single_thread,
            REAL_TIME_MS,
            report.ratio_to_paper_single_thread,
            PAPER_MS
        );
        println!("  {} threads: {:.2} ms", report.threads_all, all);
        if let Some(plan) = plan {
            println!("  planning the linear prior, once per keypose (1 thread): {plan:.2} ms");
        }
    }
    Ok(())
}
