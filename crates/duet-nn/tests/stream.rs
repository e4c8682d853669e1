//! Streaming in-betweening on the shipped sparring model: chunks come out as they are made and
//! are the motion a hand-written rollout of `plan` and `step_planned` gives, the caller can stop
//! it, a seed samples the latent, the model loads from memory as from its file, and a blend's
//! prior share is set within its range.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a test fails loudly by design

mod support;

use std::ops::ControlFlow;
use std::path::PathBuf;

use duet_data::sparring::{self, SparringConfig};
use duet_motion::features::Frame;
use duet_nn::checkpoint;
use duet_nn::infer::{Inbetweener, Noise, ReachOptions};

fn model_path() -> PathBuf {
    support::repo().join("models/sparring.safetensors")
}

type Keys = Vec<([Frame; 2], usize)>;

/// A history and two keyposes 30 and 25 frames apart from a generated bout.
fn inputs(model: &Inbetweener) -> ([Vec<Frame>; 2], Keys) {
    let bouts = sparring::generate(&SparringConfig {
        seconds: 10.0,
        seed: 5,
        bout_seconds: 10.0,
    })
    .unwrap();
    let map = model.joint_map();
    let clips = [&bouts[0].a, &bouts[0].b];
    let features = clips.map(|c| map.clip_features(c));
    let history = [0, 1].map(|c| features[c][100..120].to_vec());
    let keys = [149, 174]
        .iter()
        .zip([30, 25])
        .map(|(&f, gap)| ([features[0][f].clone(), features[1][f].clone()], gap))
        .collect();
    (history, keys)
}

/// The rollout `stream` promises, written out with nothing but `plan` and `step_planned`: each
/// keypose's segment planned once where it starts (the shipped model blends a linear prior),
/// then chunks of 10 frames, each told how many frames remain to its keypose, cut at the
/// keypose's frame, the next keypose's segment starting there. (The shipped model lands
/// exactly, so no chunk runs past a key.)
fn rollout_by_hand(model: &Inbetweener, history: &[Vec<Frame>; 2], keys: &Keys) -> [Vec<Frame>; 2] {
    let mut all = history.clone();
    let mut due = history[0].len();
    for (key, gap) in keys {
        due += gap;
        let keypose = [key[0].as_slice(), key[1].as_slice()];
        let plan = model
            .plan([&all[0], &all[1]], keypose, due - all[0].len() - 1)
            .unwrap();
        assert!(plan.is_some(), "the shipped model plans its prior");
        while all[0].len() < due {
            let left = due - all[0].len();
            let chunk = model
                .step_planned([&all[0], &all[1]], keypose, left - 1, plan.as_ref(), None)
                .unwrap();
            for (c, frames) in chunk.into_iter().enumerate() {
                assert_eq!(frames.len(), 10, "a chunk is 10 frames");
                all[c].extend(frames.into_iter().take(left.min(10)));
            }
        }
    }
    [0, 1].map(|c| all[c][history[c].len()..].to_vec())
}

#[test]
fn stream_hands_out_the_chunks_of_a_rollout_by_hand() {
    let model = Inbetweener::load(&model_path()).unwrap();
    let (history, keys) = inputs(&model);
    // The network's own chunks, as the rollout by hand makes them: no separation.
    let options = ReachOptions::raw();
    let expected = rollout_by_hand(&model, &history, &keys);
    assert_eq!(expected[0].len(), 55);
    let mut seen: [Vec<Frame>; 2] = Default::default();
    let mut starts = Vec::new();
    let mut reached = Vec::new();
    let streamed = model
        .stream(history.clone(), &keys, &options, Noise::Mean, |chunk| {
            assert_eq!(chunk.start, seen[0].len());
            starts.push(chunk.start);
            for c in 0..2 {
                seen[c].extend_from_slice(chunk.frames[c]);
            }
            if let Some(r) = chunk.reached {
                reached.push((chunk.keypose, r.0));
            }
            ControlFlow::Continue(())
        })
        .unwrap();
    assert_eq!(seen, expected);
    assert_eq!(streamed.frames, expected);
    // Keyposes due 30 and 25 frames apart: chunks start every 10 frames and the one heading for
    // the second key starts at the first key's frame; each key is reached on its frame.
    assert_eq!(starts, [0, 10, 20, 30, 40, 50]);
    assert_eq!(reached, [(0, 30), (1, 55)]);
    assert_eq!(
        streamed.reached.iter().map(|r| r.0).collect::<Vec<_>>(),
        [30, 55]
    );
    let whole = model.inbetween(history.clone(), &keys, &options).unwrap();
    assert_eq!(whole.frames, expected);

    // Breaking after the second chunk stops there.
    let mut calls = 0;
    let cut = model
        .stream(history, &keys, &options, Noise::Mean, |_| {
            calls += 1;
            if calls == 2 {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        })
        .unwrap();
    assert_eq!(calls, 2);
    assert_eq!(cut.frames[0].len(), 20);
    assert_eq!(cut.frames[0], expected[0][..20]);
    assert!(cut.reached.is_empty());
}

#[test]
fn a_seed_samples_the_latent_reproducibly() {
    let model = Inbetweener::load(&model_path()).unwrap();
    let (history, mut keys) = inputs(&model);
    keys.truncate(1);
    let options = ReachOptions::default();
    let run = |noise| {
        model
            .stream(history.clone(), &keys, &options, noise, |_| {
                ControlFlow::Continue(())
            })
            .unwrap()
            .frames
    };
    let (a, b, c, mean) = (
        run(Noise::Seeded(1)),
        run(Noise::Seeded(1)),
        run(Noise::Seeded(2)),
        run(Noise::Mean),
    );
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert_ne!(a, mean);
    assert!(a.iter().flatten().flatten().all(|j| j.is_finite()));
    assert_eq!(Noise::from_seed(None), Noise::Mean);
    assert_eq!(Noise::from_seed(Some(4)), Noise::Seeded(4));
}

#[test]
fn the_model_loads_from_memory_as_from_its_file() {
    let path = model_path();
    let bytes = std::fs::read(&path).unwrap();
    let from_file = Inbetweener::load(&path).unwrap();
    let from_bytes = Inbetweener::from_bytes(&bytes, &path).unwrap();
    assert_eq!(from_file.meta(), from_bytes.meta());
    let (history, keys) = inputs(&from_file);
    let step = |m: &Inbetweener| {
        m.step(
            [&history[0], &history[1]],
            [&keys[0].0[0], &keys[0].0[1]],
            29,
            None,
        )
        .unwrap()
    };
    assert_eq!(step(&from_file), step(&from_bytes));
    // Cut short, it is refused with a message, not a panic.
    let err = checkpoint::load_bytes(&bytes[..bytes.len() / 3], &path).unwrap_err();
    assert!(err.to_string().contains("not a safetensors file"), "{err}");
    let err = checkpoint::load_bytes(&bytes[..5], &path).unwrap_err();
    assert!(err.to_string().contains("not a safetensors file"), "{err}");
}

/// A blended model's prior share is the checkpoint's until set, and is set within 0 to 1: a
/// share past either end is clamped and a NaN leaves it as it was; a model that is not a blend
/// has none.
#[test]
fn a_blends_prior_share_is_set_within_0_to_1() {
    let mut model = Inbetweener::load(&model_path()).unwrap();
    assert_eq!(model.prior_share(), Some(0.3));
    assert_eq!(model.set_prior_share(0.0), Some(0.0));
    assert_eq!(model.set_prior_share(2.0), Some(1.0));
    assert_eq!(model.set_prior_share(-1.0), Some(0.0));
    // A NaN leaves the share as it was (not clamped to 0).
    assert_eq!(model.set_prior_share(0.7), Some(0.7));
    assert_eq!(model.set_prior_share(f32::NAN), Some(0.7));
    let mut network =
        Inbetweener::load(&support::repo().join("models/experiments/sparring-network.safetensors"))
            .unwrap();
    assert_eq!(network.prior_share(), None);
    assert_eq!(network.set_prior_share(0.5), None);
}
