//! The editor's latency: from an edit to the first chunk of the new motion, ready to draw.
//!
//! Each timed edit is what a drag does: [`Document::apply`], the [`Request`] built from the
//! scene, [`Worker::submit`], then waiting for the first [`Event::Chunk`] of the new revision.
//! The worker runs the network on one thread. Two cases are timed:
//!
//! - idle: the worker has finished the previous request when the edit comes;
//! - busy: the edit comes while the previous request is streaming (a drag in progress), so it
//!   waits for the chunk under way before it is served.
//!
//! In the same run, [`Inbetweener::step`] alone (one chunk, one thread) is timed as the floor,
//! between the idle edits, and the editor's own share of an edit (apply, request, submit).
//!
//! [`separation_cost`] times what taking the overlap between the two bodies out of every
//! streamed frame adds to a chunk.

use std::ops::ControlFlow;
use std::time::{Duration, Instant};

use duet_motion::features::{Frame, JointFeature};
use duet_motion::separation::SLACK_M;
use duet_nn::infer::{Generated, Inbetweener, Noise, ReachOptions};
use serde::Serialize;

use crate::defaults::{EMBEDDED_MODEL, default_scene};
use crate::document::Document;
use crate::scene::{SceneEdit, Who};
use crate::worker::{Event, ModelSource, Request, Worker, WorkerConfig};

const TIMEOUT: Duration = Duration::from_secs(120);

/// Median, 90th percentile and extremes of a set of timings, in milliseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Stats {
    pub median_ms: f64,
    pub p90_ms: f64,
    pub min_ms: f64,
    pub max_ms: f64,
}

impl Stats {
    /// From timings in milliseconds (all zero when there are none).
    pub fn of(mut ms: Vec<f64>) -> Self {
        if ms.is_empty() {
            return Self::default();
        }
        ms.sort_by(f64::total_cmp);
        let at = |q: f64| ms[((ms.len() - 1) as f64 * q).round() as usize];
        Self {
            median_ms: at(0.5),
            p90_ms: at(0.9),
            min_ms: ms[0],
            max_ms: ms[ms.len() - 1],
        }
    }
}

/// What [`edit_latency`] measured.
#[derive(Clone, Debug, Serialize)]
pub struct LatencyReport {
    pub model: String,
    /// Threads the network ran on.
    pub threads: usize,
    /// Edits timed per case.
    pub iterations: usize,
    /// Edit to first chunk, the worker idle.
    pub idle: Stats,
    /// Edit to first chunk, the worker streaming the previous request.
    pub busy: Stats,
    /// One `Inbetweener::step` (10 frames of both characters), the floor, timed between the
    /// idle edits.
    pub step: Stats,
    /// The editor's side of an edit: apply, build the request, submit.
    pub overhead: Stats,
    /// Median latency over median step time.
    pub idle_ratio_to_step: f64,
    pub busy_ratio_to_step: f64,
    /// The goal for the edit-to-chunk latency.
    pub goal_ms: f64,
}

impl std::fmt::Display for LatencyReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "edit to first chunk, {} ({} thread, {} edits each):",
            self.model, self.threads, self.iterations
        )?;
        let line = |f: &mut std::fmt::Formatter<'_>, name: &str, s: &Stats| {
            writeln!(
                f,
                "  {name:<28} median {:6.2} ms  p90 {:6.2} ms  (min {:.2}, max {:.2})",
                s.median_ms, s.p90_ms, s.min_ms, s.max_ms
            )
        };
        line(f, "worker idle:", &self.idle)?;
        line(f, "worker streaming:", &self.busy)?;
        line(f, "Inbetweener::step alone:", &self.step)?;
        line(f, "apply + request + submit:", &self.overhead)?;
        writeln!(
            f,
            "  ratio to step: idle {:.2}x, streaming {:.2}x; goal {:.0} ms",
            self.idle_ratio_to_step, self.busy_ratio_to_step, self.goal_ms
        )
    }
}

#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error("the model did not load: {0}")]
    Model(String),
    #[error("no answer from the worker within {0:?}")]
    Timeout(Duration),
    #[error("the worker failed: {0}")]
    Failed(String),
    #[error("cannot start a one-thread pool: {0}")]
    Pool(String),
    #[error("in-betweening failed: {0}")]
    Inference(#[from] duet_nn::infer::InferenceError),
}

/// Waits for the first chunk of `revision`, skipping everything else. Fails on its failure.
fn first_chunk(worker: &mut Worker, revision: u64) -> Result<(), BenchError> {
    loop {
        match worker.wait_event(TIMEOUT) {
            Some(Event::Chunk { revision: r, .. }) if r == revision => return Ok(()),
            Some(Event::Failed {
                revision: r,
                message,
                ..
            }) if r == revision => return Err(BenchError::Failed(message)),
            Some(_) => {}
            None => return Err(BenchError::Timeout(TIMEOUT)),
        }
    }
}

fn finished(worker: &mut Worker, revision: u64) -> Result<(), BenchError> {
    loop {
        match worker.wait_event(TIMEOUT) {
            Some(Event::Finished { revision: r }) if r == revision => return Ok(()),
            Some(Event::Failed {
                revision: r,
                message,
                ..
            }) if r == revision => return Err(BenchError::Failed(message)),
            Some(_) => {}
            None => return Err(BenchError::Timeout(TIMEOUT)),
        }
    }
}

/// One edit as a drag makes it, submitted; returns its revision.
fn edit(worker: &Worker, doc: &mut Document, i: usize) -> u64 {
    // Back and forth by 2 cm, so the scene stays where it was.
    let dx = if i.is_multiple_of(2) { 0.02 } else { -0.02 };
    // The edit is valid by construction (the default scene, a 2 cm move); a refusal would
    // still submit the unchanged scene, which times the same path.
    let _ = doc.apply(SceneEdit::Translate {
        key: 0,
        who: Who::A,
        delta: [dx, 0.0],
    });
    worker.submit(Request::from_scene(doc.scene(), doc.revision(), true, None));
    doc.revision()
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1000.0
}

/// Times `iterations` edits in each case on the embedded model and default scene, the network
/// on one thread.
pub fn edit_latency(iterations: usize) -> Result<LatencyReport, BenchError> {
    let iterations = iterations.max(1);
    let mut worker = Worker::spawn_with(
        ModelSource::Embedded,
        WorkerConfig {
            threads: Some(1),
            ..WorkerConfig::default()
        },
    );
    let model = loop {
        match worker.wait_event(TIMEOUT) {
            Some(Event::ModelReady { label, .. }) => break label,
            Some(Event::ModelFailed { message, .. }) => return Err(BenchError::Model(message)),
            Some(_) => {}
            None => return Err(BenchError::Timeout(TIMEOUT)),
        }
    };
    let mut doc = Document::new(default_scene());

    // Warm up: one whole request.
    let r = edit(&worker, &mut doc, 0);
    finished(&mut worker, r)?;

    // The floor: the first chunk's step alone, on one thread, here, interleaved with the idle
    // edits so that both see the same machine load.
    let net = Inbetweener::from_bytes(EMBEDDED_MODEL, std::path::Path::new("<embedded>"))
        .map_err(|e| BenchError::Model(e.to_string()))?;
    let request = Request::from_scene(doc.scene(), doc.revision(), true, None);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .thread_name(|i| format!("bench-{i}"))
        .build()
        .map_err(|e| BenchError::Pool(e.to_string()))?;
    let (key, frames) = request
        .keys
        .first()
        .ok_or_else(|| BenchError::Failed("the default scene has no keypose".into()))?;
    let step_once = || -> Result<f64, BenchError> {
        pool.install(|| {
            let t = Instant::now();
            net.step(
                [&request.history[0], &request.history[1]],
                [&key[0], &key[1]],
                frames.saturating_sub(1),
                None,
            )?;
            Ok(ms(t.elapsed()))
        })
    };
    for _ in 0..3 {
        step_once()?;
    }

    let mut idle = Vec::with_capacity(iterations);
    let mut overhead = Vec::with_capacity(iterations);
    let mut step = Vec::with_capacity(iterations);
    for i in 0..iterations {
        let t = Instant::now();
        let r = edit(&worker, &mut doc, i + 1);
        overhead.push(ms(t.elapsed()));
        first_chunk(&mut worker, r)?;
        idle.push(ms(t.elapsed()));
        finished(&mut worker, r)?;
        step.push(step_once()?);
    }

    let mut busy = Vec::with_capacity(iterations);
    let mut r = edit(&worker, &mut doc, 1);
    first_chunk(&mut worker, r)?;
    for i in 0..iterations {
        let t = Instant::now();
        r = edit(&worker, &mut doc, i);
        first_chunk(&mut worker, r)?;
        busy.push(ms(t.elapsed()));
    }
    finished(&mut worker, r)?;

    let (idle, busy, step) = (Stats::of(idle), Stats::of(busy), Stats::of(step));
    let overhead = Stats::of(overhead);
    let ratio = |s: &Stats| {
        if step.median_ms > 0.0 {
            s.median_ms / step.median_ms
        } else {
            0.0
        }
    };
    Ok(LatencyReport {
        model,
        threads: 1,
        iterations,
        idle_ratio_to_step: ratio(&idle),
        busy_ratio_to_step: ratio(&busy),
        idle,
        busy,
        step,
        overhead,
        goal_ms: 20.0,
    })
}

/// What [`separation_cost`] measured, one thread throughout.
#[derive(Clone, Debug, Serialize)]
pub struct SeparationReport {
    pub model: String,
    /// Streams timed with the resolver and as many without, interleaved.
    pub runs: usize,
    /// Chunks per stream of the default scene.
    pub chunks_per_run: usize,
    /// Frames per stream.
    pub frames_per_run: usize,
    /// One chunk as the editor's stream makes it with separation ([`ReachOptions::default`]):
    /// the network's step (and, on a segment's first chunk, its plan) and the separation of
    /// its frames.
    pub with_resolver: Stats,
    /// The same chunks with no separation ([`ReachOptions::raw`]).
    pub without_resolver: Stats,
    /// The resolver's share of a chunk (%): the two medians' difference over the median with it.
    pub resolver_share_pct: f64,
    /// `Bodies::separate` alone over one chunk's frames of the stream without the resolver,
    /// every frame at full weight (the most the stream asks of it: it eases to nothing next
    /// to a keypose).
    pub separate_per_chunk: Stats,
    /// `Bodies::separate` alone on one frame.
    pub separate_per_frame: Stats,
    /// The median of `separate_per_chunk` over the median chunk with the resolver (%).
    pub separate_share_pct: f64,
    /// `Bodies::separate` alone over one chunk's frames when they overlap: the same frames
    /// with B moved half way to A along the ground, at full weight.
    pub separate_overlapping_per_chunk: Stats,
    /// The deepest overlap of those moved frames before separation (cm), and after it.
    pub deepest_overlapping_cm: f64,
    pub deepest_overlapping_left_cm: f64,
    /// Frames of the stream without the resolver whose bodies overlap by more than
    /// [`SLACK_M`], and the deepest overlap there (cm).
    pub overlapping_frames_raw: usize,
    pub deepest_raw_cm: f64,
    /// The deepest overlap left in the stream with the resolver (cm).
    pub deepest_with_resolver_cm: f64,
}

impl std::fmt::Display for SeparationReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "separating the two bodies, {} on the default scene (1 thread, {} streams each way, interleaved; {} chunks, {} frames per stream):",
            self.model, self.runs, self.chunks_per_run, self.frames_per_run
        )?;
        let line = |f: &mut std::fmt::Formatter<'_>, name: &str, s: &Stats| {
            writeln!(
                f,
                "  {name:<34} median {:7.3} ms  p90 {:7.3} ms  (min {:.3}, max {:.3})",
                s.median_ms, s.p90_ms, s.min_ms, s.max_ms
            )
        };
        line(f, "chunk with the resolver:", &self.with_resolver)?;
        line(f, "chunk without:", &self.without_resolver)?;
        writeln!(
            f,
            "  the resolver's share of a chunk: {:.1} %",
            self.resolver_share_pct
        )?;
        line(
            f,
            "Bodies::separate alone, per chunk:",
            &self.separate_per_chunk,
        )?;
        line(
            f,
            "Bodies::separate alone, per frame:",
            &self.separate_per_frame,
        )?;
        writeln!(
            f,
            "  separate alone over a chunk with the resolver: {:.1} %",
            self.separate_share_pct
        )?;
        line(
            f,
            "Bodies::separate, B moved half in:",
            &self.separate_overlapping_per_chunk,
        )?;
        writeln!(
            f,
            "  (per chunk; those frames overlap by up to {:.1} cm, {:.2} cm left after)",
            self.deepest_overlapping_cm, self.deepest_overlapping_left_cm
        )?;
        writeln!(
            f,
            "  frames overlapping past the slack without the resolver: {} of {} (deepest {:.2} cm); deepest left with it: {:.2} cm",
            self.overlapping_frames_raw,
            self.frames_per_run,
            self.deepest_raw_cm,
            self.deepest_with_resolver_cm
        )
    }
}

/// The deepest overlap of each generated frame (m).
fn depths(net: &Inbetweener, generated: &Generated) -> Vec<f32> {
    let [a, b] = &generated.frames;
    a.iter()
        .zip(b)
        .map(|(x, y)| net.bodies().penetration([x, y]))
        .collect()
}

/// Times streaming the default scene with the embedded model, per chunk, with the resolver
/// ([`ReachOptions::default`]) against without ([`ReachOptions::raw`]), `runs` streams each,
/// interleaved (the order swapped every run), the network on one thread; and
/// `Bodies::separate` alone on the frames of the stream without it.
pub fn separation_cost(runs: usize) -> Result<SeparationReport, BenchError> {
    let runs = runs.max(1);
    let net = Inbetweener::from_bytes(EMBEDDED_MODEL, std::path::Path::new("<embedded>"))
        .map_err(|e| BenchError::Model(e.to_string()))?;
    let scene = default_scene();
    let (history, keys) = (scene.history_frames(), scene.keys());
    if keys.is_empty() {
        return Err(BenchError::Failed(
            "the default scene has no keypose".into(),
        ));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .thread_name(|i| format!("bench-{i}"))
        .build()
        .map_err(|e| BenchError::Pool(e.to_string()))?;
    // One stream: the time from the start (or the previous chunk) to each chunk.
    let stream = |reach: &ReachOptions| -> Result<(Vec<f64>, Generated), BenchError> {
        pool.install(|| {
            let mut times = Vec::new();
            let mut last = Instant::now();
            let generated = net.stream(history.clone(), &keys, reach, Noise::Mean, |_| {
                let now = Instant::now();
                times.push(ms(now - last));
                last = now;
                ControlFlow::Continue(())
            })?;
            Ok((times, generated))
        })
    };
    let (with, without) = (ReachOptions::default(), ReachOptions::raw());
    // Warm up both.
    let (_, separated) = stream(&with)?;
    let (_, raw) = stream(&without)?;
    let (mut on, mut off) = (Vec::new(), Vec::new());
    let mut chunks_per_run = 0;
    for r in 0..runs {
        for separate in [r % 2 == 0, r % 2 == 1] {
            let (times, _) = stream(if separate { &with } else { &without })?;
            chunks_per_run = times.len();
            if separate {
                on.extend(times);
            } else {
                off.extend(times);
            }
        }
    }

    // Separation alone on the network's own frames, chunk by chunk: as they are, and with B
    // moved half way to A so that every frame has overlap to take out.
    let chunk = net.model().config.chunk.max(1);
    let bodies = net.bodies();
    let [a, b] = &raw.frames;
    let frames: Vec<(Frame, Frame)> = a.iter().cloned().zip(b.iter().cloned()).collect();
    let pressed: Vec<(Frame, Frame)> = frames
        .iter()
        .map(|(x, y)| {
            let half = match (x.first(), y.first()) {
                (Some(p), Some(q)) => (p.position - q.position) * 0.5,
                _ => glam::Vec3::ZERO,
            };
            let step = glam::Vec3::new(half.x, 0.0, half.z);
            let moved = y
                .iter()
                .map(|j| JointFeature {
                    position: j.position + step,
                    ..*j
                })
                .collect();
            (x.clone(), moved)
        })
        .collect();
    let time_separate = |frames: &[(Frame, Frame)]| {
        let (mut per_chunk, mut per_frame, mut left) = (Vec::new(), Vec::new(), 0f32);
        pool.install(|| {
            for _ in 0..runs {
                for group in frames.chunks(chunk) {
                    let mut sum = 0.0;
                    for (x, y) in group {
                        let (mut x, mut y) = (x.clone(), y.clone());
                        let t = Instant::now();
                        let rest = bodies.separate([&mut x, &mut y], 1.0, [&[], &[]]);
                        let took = ms(t.elapsed());
                        left = left.max(rest);
                        per_frame.push(took);
                        sum += took;
                    }
                    per_chunk.push(sum);
                }
            }
        });
        (per_chunk, per_frame, left)
    };
    let (per_chunk, per_frame, _) = time_separate(&frames);
    let (pressed_chunk, _, pressed_left) = time_separate(&pressed);
    let pressed_depth = pressed
        .iter()
        .map(|(x, y)| bodies.penetration([x, y]))
        .fold(0.0, f32::max);

    let raw_depths = depths(&net, &raw);
    let cm = |d: &[f32]| 100.0 * f64::from(d.iter().copied().fold(0.0, f32::max));
    let (with_resolver, without_resolver) = (Stats::of(on), Stats::of(off));
    let (separate_per_chunk, separate_per_frame) = (Stats::of(per_chunk), Stats::of(per_frame));
    let share = |part: f64| {
        if with_resolver.median_ms > 0.0 {
            100.0 * part / with_resolver.median_ms
        } else {
            0.0
        }
    };
    Ok(SeparationReport {
        model: "the embedded sparring model".into(),
        runs,
        chunks_per_run,
        frames_per_run: raw.frames[0].len(),
        resolver_share_pct: share(with_resolver.median_ms - without_resolver.median_ms),
        separate_share_pct: share(separate_per_chunk.median_ms),
        separate_overlapping_per_chunk: Stats::of(pressed_chunk),
        deepest_overlapping_cm: 100.0 * f64::from(pressed_depth),
        deepest_overlapping_left_cm: 100.0 * f64::from(pressed_left),
        with_resolver,
        without_resolver,
        separate_per_chunk,
        separate_per_frame,
        overlapping_frames_raw: raw_depths.iter().filter(|d| **d > SLACK_M).count(),
        deepest_raw_cm: cm(&raw_depths),
        deepest_with_resolver_cm: cm(&depths(&net, &separated)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_pick_the_median_and_p90() {
        let s = Stats::of((1..=10).map(f64::from).rev().collect());
        assert_eq!(s.min_ms, 1.0);
        assert_eq!(s.max_ms, 10.0);
        assert_eq!(s.median_ms, 6.0);
        assert_eq!(s.p90_ms, 9.0);
        assert_eq!(Stats::of(Vec::new()), Stats::default());
    }

    #[test]
    fn separation_is_timed_on_every_chunk_both_ways() {
        let r = separation_cost(1).unwrap();
        assert!(r.chunks_per_run > 1, "{r:?}");
        assert!(r.frames_per_run > r.chunks_per_run, "{r:?}");
        for s in [r.with_resolver, r.without_resolver, r.separate_per_chunk] {
            assert!(s.median_ms > 0.0 && s.median_ms.is_finite(), "{r:?}");
        }
        // The bodies pressed into each other are taken apart, most of the way.
        assert!(r.deepest_overlapping_cm > 3.0, "{r:?}");
        assert!(
            r.deepest_overlapping_left_cm < r.deepest_overlapping_cm / 2.0,
            "{r:?}"
        );
        assert!(r.to_string().contains("the resolver's share of a chunk"));
    }
}
