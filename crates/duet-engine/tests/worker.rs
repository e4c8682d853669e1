//! The inference worker on the embedded model: chunks stream back, a newer request supersedes
//! the running one, bad checkpoints are refused without losing the model, and failures fall
//! back to interpolation while the worker goes on.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a test fails loudly by design

use std::path::PathBuf;
use std::time::Duration;

use duet_engine::defaults::{EMBEDDED_MODEL, default_scene};
use duet_engine::{BuiltModel, Event, ModelSource, Request, Track, Worker};
use duet_nn::infer::{Inbetweener, ReachOptions};

const WAIT: Duration = Duration::from_secs(180);

/// The repository root, from the package folder cargo names at run time (a path fixed at
/// compile time would be another checkout's when two share a target folder).
fn repo() -> PathBuf {
    std::env::var_os("CARGO_MANIFEST_DIR")
        .map_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")), PathBuf::from)
        .join("../..")
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("duet-engine-worker-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn next(worker: &mut Worker) -> Event {
    worker
        .wait_event(WAIT)
        .unwrap_or_else(|| panic!("no event within {WAIT:?}"))
}

fn ready(worker: &mut Worker) {
    match next(worker) {
        Event::ModelReady { .. } => {}
        other => panic!("expected the model, got {other:?}"),
    }
}

fn request(revision: u64) -> Request {
    Request::from_scene(&default_scene(), revision, true, None)
}

/// Collects the events of `revision` until it finishes or fails.
fn run_to_end(worker: &mut Worker, revision: u64) -> (Track, Vec<Event>) {
    let mut track = Track::new(revision);
    let mut all = Vec::new();
    loop {
        let event = next(worker);
        track.apply(&event);
        let end = matches!(&event, Event::Finished { revision: r } | Event::Failed { revision: r, .. } if *r == revision);
        all.push(event);
        if end {
            return (track, all);
        }
    }
}

#[test]
fn chunks_stream_back_and_match_the_network() {
    let mut worker = Worker::spawn(ModelSource::Embedded);
    ready(&mut worker);
    let r = request(7);
    worker.submit(r.clone());
    let (track, events) = run_to_end(&mut worker, 7);
    assert!(
        track.is_complete() && !track.is_fallback(),
        "{:?}",
        track.error()
    );
    let chunks: Vec<(usize, usize)> = events
        .iter()
        .filter_map(|e| match e {
            Event::Chunk { start, frames, .. } => Some((*start, frames[0].len())),
            _ => None,
        })
        .collect();
    assert!(chunks.len() >= r.frames() / 10, "{chunks:?}");
    // Contiguous chunks of at most 10 frames, in order.
    let mut at = 0;
    for (start, len) in &chunks {
        assert_eq!(*start, at);
        assert!((1..=10).contains(len));
        at += len;
    }
    assert_eq!(track.len(), at);
    assert!(track.len() >= r.frames());
    let reached: Vec<usize> = events
        .iter()
        .filter_map(|e| match e {
            Event::Reached { keypose, .. } => Some(*keypose),
            _ => None,
        })
        .collect();
    assert_eq!(reached, [0, 1, 2]);
    // The same motion as the network in-betweening the request directly.
    let net = Inbetweener::from_bytes(EMBEDDED_MODEL, std::path::Path::new("embedded")).unwrap();
    let direct = net
        .inbetween(r.history.clone(), &r.keys, &ReachOptions::default())
        .unwrap();
    assert_eq!(direct.frames[0].len(), track.len());
    for c in 0..2 {
        for (a, b) in direct.frames[c].iter().zip(&track.frames()[c]) {
            for (x, y) in a.iter().zip(b) {
                assert!(x.position.distance(y.position) < 1e-3);
            }
        }
    }
}

#[test]
fn a_newer_request_supersedes_the_running_one() {
    let mut worker = Worker::spawn(ModelSource::Embedded);
    ready(&mut worker);
    let first = request(1);
    let needed_chunks = first.frames().div_ceil(10);
    worker.submit(first);
    // Wait for the first request to be under way.
    loop {
        if let Event::Chunk { revision: 1, .. } = next(&mut worker) {
            break;
        }
    }
    let mut second = request(2);
    second.keys.truncate(1);
    worker.submit(second);
    // A track for the newest revision takes only its own events.
    let mut track = Track::new(2);
    let (mut old_chunks, mut old_finished) = (1, false);
    loop {
        let event = next(&mut worker);
        match &event {
            Event::Chunk { revision: 1, .. } => old_chunks += 1,
            Event::Finished { revision: 1 } => old_finished = true,
            _ => {}
        }
        track.apply(&event);
        if let Event::Finished { revision: 2 } = event {
            break;
        }
    }
    assert!(!old_finished, "the superseded request ran to its end");
    assert!(
        old_chunks < needed_chunks,
        "{old_chunks} chunks of {needed_chunks}"
    );
    assert!(track.is_complete());
    assert_eq!(track.chunk_starts()[0], 0);
    assert!(track.len() >= default_scene().keyposes[0].frame);
    assert!(track.len() < 150, "frames of the first request got in");
}

#[test]
fn bad_checkpoints_are_refused_and_the_model_stays() {
    let mut worker = Worker::spawn(ModelSource::Embedded);
    ready(&mut worker);
    let dir = temp("bad");
    let junk = dir.join("junk.safetensors");
    std::fs::write(&junk, b"not a checkpoint at all").unwrap();
    let bytes = std::fs::read(repo().join("models/sparring.safetensors")).unwrap();
    // A copy cut off mid-way, as a file being written in place would be.
    let truncated = dir.join("truncated.safetensors");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let cases = [
        (ModelSource::File(junk), "not a safetensors file"),
        (ModelSource::File(truncated), "not a safetensors file"),
        (
            ModelSource::File(repo().join("models/salsa.safetensors")),
            "another skeleton",
        ),
        (
            ModelSource::File(dir.join("missing.safetensors")),
            "cannot read",
        ),
    ];
    for (source, expected) in cases {
        worker.open_checkpoint(source.clone());
        match next(&mut worker) {
            Event::ModelFailed { source: s, message } => {
                assert_eq!(s, source.label());
                assert!(message.contains(expected), "{message}");
            }
            other => panic!("{source:?}: {other:?}"),
        }
    }
    // The embedded model is still in use.
    let mut r = request(3);
    r.keys.truncate(1);
    worker.submit(r);
    let (track, _) = run_to_end(&mut worker, 3);
    assert!(
        track.is_complete() && !track.is_fallback(),
        "{:?}",
        track.error()
    );
    assert_eq!(track.frames()[0][0].len(), 52);
    // A good file loads.
    worker.open_checkpoint(ModelSource::File(
        repo().join("models/sparring.safetensors"),
    ));
    assert!(matches!(next(&mut worker), Event::ModelReady { .. }));
    // A model for other joints is refused when asked for those of the scene.
    worker.open_checkpoint_for(
        ModelSource::File(repo().join("models/sparring.safetensors")),
        vec!["hip".into(); 21],
    );
    assert!(matches!(next(&mut worker), Event::ModelFailed { .. }));
}

#[test]
fn a_failed_request_falls_back_to_interpolation_and_the_next_one_works() {
    let mut worker = Worker::spawn(ModelSource::Embedded);
    ready(&mut worker);
    let mut bad = request(5);
    bad.history[0][19][3].position.y = f32::NAN;
    let frames = bad.frames();
    worker.submit(bad);
    let (track, _) = run_to_end(&mut worker, 5);
    assert!(track.is_fallback() && track.is_complete());
    assert!(
        track.error().unwrap().contains("non-finite"),
        "{:?}",
        track.error()
    );
    assert_eq!(track.len(), frames);
    assert!(
        track
            .frames()
            .iter()
            .flatten()
            .flatten()
            .all(|j| j.is_finite())
    );

    // Wrong joint counts fail the same way.
    let mut wrong = request(6);
    wrong.keys[0].0[1].truncate(10);
    worker.submit(wrong);
    let (track, _) = run_to_end(&mut worker, 6);
    assert!(track.is_fallback());
    assert!(
        track.error().unwrap().contains("joints"),
        "{:?}",
        track.error()
    );

    let mut good = request(8);
    good.keys.truncate(1);
    worker.submit(good);
    let (track, _) = run_to_end(&mut worker, 8);
    assert!(!track.is_fallback(), "{:?}", track.error());
}

#[test]
fn a_noise_seed_samples_another_interaction() {
    let mut worker = Worker::spawn(ModelSource::Embedded);
    ready(&mut worker);
    let mut runs = Vec::new();
    for (revision, seed) in [(1, Some(11)), (2, Some(11)), (3, Some(12)), (4, None)] {
        let mut r = request(revision);
        r.keys.truncate(1);
        r.noise_seed = seed;
        worker.submit(r);
        runs.push(run_to_end(&mut worker, revision).0);
    }
    let close = |a: &Track, b: &Track| {
        a.frames()[0]
            .iter()
            .zip(&b.frames()[0])
            .flat_map(|(x, y)| x.iter().zip(y))
            .all(|(x, y)| x.position.distance(y.position) < 1e-4)
    };
    assert!(
        close(&runs[0], &runs[1]),
        "the same seed gives the same motion"
    );
    assert!(!close(&runs[0], &runs[2]), "another seed, another motion");
    assert!(!close(&runs[0], &runs[3]), "sampled differs from the mean");
}

#[test]
fn a_model_that_outputs_nan_falls_back_and_a_good_model_recovers() {
    // The shipped model with one refiner weight made NaN, built here: the checkpoint loader
    // refuses such a file, so the network is handed to the worker as it is.
    let make = || {
        let (model, meta) = duet_nn::checkpoint::load(&repo().join("models/sparring.safetensors"))?;
        {
            let data = model.vars[3].data().lock().unwrap();
            let (_, var) = data.iter().min_by(|a, b| a.0.cmp(b.0)).unwrap();
            var.set(&var.as_tensor().affine(0.0, f64::NAN)?)?;
        }
        Inbetweener::new(model, meta)
    };
    let mut worker = Worker::spawn(ModelSource::Built(BuiltModel::new("a NaN network", make)));
    ready(&mut worker);
    let mut r = request(1);
    r.keys.truncate(2);
    let frames = r.frames();
    worker.submit(r);
    let (track, _) = run_to_end(&mut worker, 1);
    assert!(track.is_fallback());
    assert!(
        track.error().unwrap().contains("non-finite value"),
        "{:?}",
        track.error()
    );
    assert_eq!(track.len(), frames);
    assert!(
        track
            .frames()
            .iter()
            .flatten()
            .flatten()
            .all(|j| j.is_finite())
    );

    // Back to the embedded model: motion again.
    worker.open_checkpoint(ModelSource::Embedded);
    assert!(matches!(next(&mut worker), Event::ModelReady { .. }));
    let mut r = request(2);
    r.keys.truncate(1);
    worker.submit(r);
    let (track, _) = run_to_end(&mut worker, 2);
    assert!(!track.is_fallback(), "{:?}", track.error());
}

/// A request's prior share sets the embedded blend's share for that request: at 0 the worker
/// streams the network alone, as the shipped network without its prior in-betweens the request
/// directly, and a request without a share gets the checkpoint's own back.
#[test]
fn a_request_sets_the_blends_prior_share_and_one_without_gets_the_models_own() {
    let mut worker = Worker::spawn(ModelSource::Embedded);
    let share = match next(&mut worker) {
        Event::ModelReady { prior_share, .. } => prior_share,
        other => panic!("expected the model, got {other:?}"),
    };
    assert_eq!(share, Some(0.3), "the embedded model is a blend at 0.3");
    let mut run = |revision: u64, share: Option<f32>| {
        let mut r = request(revision);
        r.prior_share = share;
        worker.submit(r.clone());
        let (track, _) = run_to_end(&mut worker, revision);
        assert!(
            track.is_complete() && !track.is_fallback(),
            "{:?}",
            track.error()
        );
        (r, track.frames().clone())
    };
    let (_, own) = run(1, None);
    let (r, network) = run(2, Some(0.0));
    let (_, again) = run(3, None);
    assert_eq!(
        own, again,
        "a request without a share did not get the model's own back"
    );
    let net =
        Inbetweener::load(&repo().join("models/experiments/sparring-network.safetensors")).unwrap();
    let direct = net
        .inbetween(r.history.clone(), &r.keys, &ReachOptions::default())
        .unwrap();
    let mut apart = 0f32;
    for c in 0..2 {
        assert_eq!(direct.frames[c].len(), network[c].len());
        for ((a, b), o) in direct.frames[c].iter().zip(&network[c]).zip(&own[c]) {
            for ((x, y), z) in a.iter().zip(b).zip(o) {
                assert!(x.position.distance(y.position) < 1e-3);
                apart = apart.max(y.position.distance(z.position));
            }
        }
    }
    // The prior's share does move the motion.
    assert!(apart > 0.01, "{apart}");
}

/// The waker is called after every event the worker sends, so a window asleep between frames
/// draws each chunk as soon as it exists.
#[test]
fn the_waker_is_called_for_every_event() {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let woken = std::sync::Arc::new(AtomicUsize::new(0));
    let counter = woken.clone();
    let mut worker = Worker::spawn_with(
        ModelSource::Embedded,
        duet_engine::worker::WorkerConfig {
            threads: Some(1),
            waker: Some(duet_engine::worker::Waker::new(move || {
                counter.fetch_add(1, Ordering::SeqCst);
            })),
            ..Default::default()
        },
    );
    ready(&mut worker);
    worker.submit(request(1));
    let mut events = 1; // ModelReady
    loop {
        let event = next(&mut worker);
        events += 1;
        if matches!(event, Event::Finished { .. } | Event::Failed { .. }) {
            break;
        }
    }
    assert!(
        woken.load(Ordering::SeqCst) >= events,
        "woken {} times for {events} events",
        woken.load(Ordering::SeqCst)
    );
}
