//! Streaming in-betweening on the shipped sparring model: chunks come out as they are made,
//! the caller can stop it, `inbetween` is the same motion, a seed samples the latent, and the
//! model loads from memory as from its file.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a test fails loudly by design

use std::ops::ControlFlow;
use std::path::PathBuf;

use duet_data::sparring::{self, SparringConfig};
use duet_nn::checkpoint;
use duet_nn::infer::{Frame, Inbetweener, Noise, ReachOptions};

fn model_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/sparring.safetensors")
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

#[test]
fn stream_hands_out_the_chunks_of_inbetween() {
    let model = Inbetweener::load(&model_path()).unwrap();
    let (history, keys) = inputs(&model);
    let options = ReachOptions::default();
    let whole = model.inbetween(history.clone(), &keys, &options).unwrap();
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
                reached.push((chunk.keypose, r));
            }
            ControlFlow::Continue(())
        })
        .unwrap();
    assert_eq!(seen, whole.frames);
    assert_eq!(streamed.frames, whole.frames);
    assert_eq!(
        reached,
        whole
            .reached
            .iter()
            .copied()
            .enumerate()
            .collect::<Vec<_>>()
    );
    // The first keypose is due 30 frames in: chunks of 10 land on it exactly.
    assert_eq!(&starts[..3], [0, 10, 20]);
    assert!(whole.frames[0].len() >= 55);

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
    assert_eq!(cut.frames[0], whole.frames[0][..20]);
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
