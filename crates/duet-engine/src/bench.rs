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

use std::time::{Duration, Instant};

use duet_nn::infer::Inbetweener;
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
}
