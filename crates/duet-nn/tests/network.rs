//! The networks on small random weights: shapes, gradients, checkpoints, a tiny overfit.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a test fails loudly by design

mod support;
use support::{fixture, meta, temp, world_history};

use candle_core::{Device, Tensor};
use duet_data::windows::{WindowConfig, WindowSource, Windows};
use duet_nn::batch::make_batch;
use duet_nn::checkpoint::{self, CheckpointError};
use duet_nn::infer::Inbetweener;
use duet_nn::normalise::Normaliser;
use duet_nn::train::{Free, Objective, TrainRun, rollout, train};
use duet_nn::{Ablation, Model, ModelConfig, TrainConfig};

#[test]
fn shapes_gradients_and_checkpoints() {
    let (dataset, windows, config) = fixture("shapes");
    let model = Model::new(&config, &Device::Cpu).unwrap();
    let meta = meta(&dataset, &windows, &config);
    let norm = Normaliser::new(&meta.stats, config.joints, &Device::Cpu).unwrap();
    let batch = make_batch(&windows, &[0, 1, 2], &norm, &Device::Cpu).unwrap();
    let j = config.joints;
    assert_eq!(batch.context.dims(), &[6, 20, j, 9]);
    let mut rng = duet_data::rng::SplitMix64::new(1);
    let objective = Objective::new(&meta, &TrainConfig::default()).unwrap();
    let how = Free {
        steps: 3,
        sampling: 0.0,
        train: true,
        prior_only: false,
    };
    let out = rollout(&model, &batch, &norm, &objective, how, &mut rng).unwrap();
    assert_eq!(out.frames.dims(), &[6, 30, j, 9]);
    let signal = duet_nn::losses::phase_signal(&model, &batch, &out.frames, &norm).unwrap();
    assert_eq!(signal.dims(), &[3, config.phase_channels, 30]);
    let logits = model.discriminator.forward(&signal).unwrap();
    assert_eq!(logits.dims(), &[3, 1]);
    let refined = model
        .refiner
        .forward(&out.frames.narrow(1, 0, 10).unwrap(), None, false)
        .unwrap();
    assert_eq!(refined.dims(), &[6, 10, j, 9]);

    // Gradients reach every generator parameter, finite.
    let adversarial = logits.mean_all().unwrap();
    let drawn = (out.drawn.unwrap() + out.foot.unwrap()).unwrap();
    let loss = ((out.mse + out.coarse).unwrap() + (out.kl + adversarial).unwrap()).unwrap();
    let loss = (loss + drawn).unwrap();
    let grads = loss.backward().unwrap();
    for (name, var) in model.vars[0].data().lock().unwrap().iter() {
        let g = grads
            .get(var.as_tensor())
            .unwrap_or_else(|| panic!("no gradient for {name}"));
        let sum: f32 = g.abs().unwrap().sum_all().unwrap().to_scalar().unwrap();
        assert!(sum.is_finite(), "{name}");
        assert!(sum > 0.0, "zero gradient for {name}");
    }
    let refined_loss = refined.sqr().unwrap().mean_all().unwrap();
    let grads = refined_loss.backward().unwrap();
    for (name, var) in model.vars[3].data().lock().unwrap().iter() {
        assert!(grads.get(var.as_tensor()).is_some(), "refiner {name}");
    }

    // Save and load: bit-identical outputs.
    let dir = temp("ckpt");
    let path = dir.join("model.safetensors");
    checkpoint::save(&path, &model, &meta).unwrap();
    let a = Inbetweener::new(model, meta.clone()).unwrap();
    let b = Inbetweener::load(&path).unwrap();
    let (wa, wb) = (world_history(&dataset, 0), world_history(&dataset, 1));
    let key = [wa[60].clone(), wb[60].clone()];
    let out_a = a
        .step([&wa[..20], &wb[..20]], [&key[0], &key[1]], 40, None)
        .unwrap();
    let out_b = b
        .step([&wa[..20], &wb[..20]], [&key[0], &key[1]], 40, None)
        .unwrap();
    assert_eq!(out_a, out_b);
    assert_eq!(out_a[0].len(), 10);

    // A checkpoint for another model is refused, naming what differs.
    let mut other = config.clone();
    other.hidden = 8;
    let small = Model::new(&other, &Device::Cpu).unwrap();
    let mut wrong = meta.clone();
    wrong.config = config.clone();
    let bad = dir.join("bad.safetensors");
    checkpoint::save(&bad, &small, &wrong).unwrap();
    let err = checkpoint::load(&bad).unwrap_err();
    assert!(matches!(err, CheckpointError::Mismatch { .. }), "{err}");
    assert!(err.to_string().contains("shape"), "{err}");
    // And one for another skeleton.
    let names: Vec<String> = (0..j).map(|i| format!("joint{i}")).collect();
    let err = checkpoint::check_skeleton(&path, &meta, &names).unwrap_err();
    assert!(err.to_string().contains("joint 0 is 'Hips'"), "{err}");
    // And a file that is not a checkpoint at all.
    std::fs::write(dir.join("junk.safetensors"), b"not a checkpoint").unwrap();
    assert!(checkpoint::load(&dir.join("junk.safetensors")).is_err());
}

#[test]
fn a_tiny_model_overfits_a_handful_of_windows() {
    let (dataset, windows, mut config) = fixture("overfit");
    config.ablation = Ablation::NoGan;
    let handful = windows_subset(&windows, 2);
    let model = Model::new(&config, &Device::Cpu).unwrap();
    let dir = temp("overfit-out");
    let train_config = TrainConfig {
        steps: 200,
        batch: 2,
        rollout: 1,
        learning_rate: 1e-2,
        final_learning_rate: 2e-3,
        scheduled_sampling_max: 0.0,
        checkpoint_every: 1000,
        ..TrainConfig::default()
    };
    let mut run = TrainRun {
        train: &handful,
        source: None,
        validation: &handful,
        config: &train_config,
        meta: meta(&dataset, &handful, &config),
        out: &dir.join("overfit.safetensors"),
        csv: None,
    };
    let mut losses = Vec::new();
    train(&model, &mut run, 0, &mut |r| {
        if !r.baseline {
            losses.push(r.mse)
        }
    })
    .unwrap();
    let first: f32 = losses[..5].iter().sum::<f32>() / 5.0;
    let last: f32 = losses[losses.len() - 5..].iter().sum::<f32>() / 5.0;
    println!("overfit: chunk MSE {first:.4} -> {last:.4}");
    // The prior already does well, so a 5x drop is the model fitting the windows themselves.
    assert!(last < first / 5.0, "{first} -> {last}");
    let _ = Tensor::zeros((), candle_core::DType::F32, &Device::Cpu);
}

fn windows_subset(w: &Windows, n: usize) -> Windows {
    let per = |v: &Vec<f32>| v.len() / w.len();
    let take = |v: &Vec<f32>| v[..per(v) * n].to_vec();
    Windows {
        config: w.config.clone(),
        joints: w.joints,
        specs: w.specs[..n].to_vec(),
        context: take(&w.context),
        target: take(&w.target),
        keypose: take(&w.keypose),
        keypose_root: take(&w.keypose_root),
        partner_root: take(&w.partner_root),
    }
}

#[test]
fn ablations_run_as_many_parameters_at_inference_as_the_full_model() {
    let (_, _, config) = fixture("ablations");
    let full = Model::new(&config, &Device::Cpu).unwrap();
    let refiner: usize = full.vars[3].all_vars().iter().map(|v| v.elem_count()).sum();
    let everything = full.inference_parameters();
    let ratio = |ablation, matched: bool| {
        let c = ModelConfig {
            ablation,
            ..config.clone()
        };
        let c = if matched {
            Model::budget_matched(&c).unwrap()
        } else {
            c
        };
        let n = Model::new(&c, &Device::Cpu).unwrap().inference_parameters();
        n as f64 / everything as f64
    };
    // As configured, the ablations differ by what they leave out: without the refiner the count
    // drops by the refiner's share (beyond the 10 % band), without interaction by FiLM's scale.
    let bare = ratio(Ablation::NoRefiner, false);
    let refiner_share = refiner as f64 / everything as f64;
    assert!((bare - (1.0 - refiner_share)).abs() < 1e-9, "{bare}");
    assert!(bare < 0.9, "{bare}");
    assert!(ratio(Ablation::NoInteraction, false) < 1.0);
    assert_eq!(ratio(Ablation::NoGan, false), 1.0);
    // Budget-matched, each runs within 5 % of the full model's count.
    for ablation in [
        Ablation::NoInteraction,
        Ablation::NoGan,
        Ablation::NoRefiner,
    ] {
        let matched = ratio(ablation, true);
        assert!((0.95..=1.05).contains(&matched), "{ablation:?}: {matched}");
    }
}

/// Sets every variable of `model` whose name contains one of `parts` to `value(shape)`.
fn set_vars(model: &Model, parts: &[&str], value: impl Fn(&[usize]) -> Tensor) {
    for vars in &model.vars {
        for (name, var) in vars.data().lock().unwrap().iter() {
            if parts.iter().any(|p| name.contains(p)) {
                var.set(&value(var.dims())).unwrap();
            }
        }
    }
}

/// The residual heads of the generator and the refiner's correction.
const OUTPUT_LAYERS: [&str; 3] = ["coarse_head.out", "dec.head.out", "refiner.decode"];

#[test]
fn zero_output_weights_reproduce_interpolation() {
    let (dataset, windows, config) = fixture("prior");
    let model = Model::new(&config, &Device::Cpu).unwrap();
    set_vars(&model, &OUTPUT_LAYERS, |dims| {
        Tensor::zeros(dims, candle_core::DType::F32, &Device::Cpu).unwrap()
    });
    let meta = meta(&dataset, &windows, &config);
    let net = Inbetweener::new(model, meta).unwrap();
    let (wa, wb) = (world_history(&dataset, 0), world_history(&dataset, 1));
    for gap in [3usize, 9, 25] {
        let key = [wa[40 + gap].clone(), wb[40 + gap].clone()];
        let out = net
            .step([&wa[20..40], &wb[20..40]], [&key[0], &key[1]], gap, None)
            .unwrap();
        for (c, (history, frames)) in [(&wa, &out[0]), (&wb, &out[1])].into_iter().enumerate() {
            let last = &history[39];
            for (i, frame) in frames.iter().enumerate() {
                // Linear from the last history frame to the keypose at frame `gap`, then held.
                let s = ((i + 1) as f32 / (gap + 1) as f32).min(1.0);
                for (j, f) in frame.iter().enumerate() {
                    let (a, b) = (last[j], key[c][j]);
                    let expected = [
                        a.position.lerp(b.position, s),
                        a.forward.lerp(b.forward, s),
                        a.up.lerp(b.up, s),
                    ];
                    let got = [f.position, f.forward, f.up];
                    for (e, g) in expected.iter().zip(&got) {
                        assert!(
                            e.distance(*g) < 1e-4,
                            "gap {gap} character {c} frame {i} joint {j}: {g} vs {e}"
                        );
                    }
                }
            }
        }
    }
}

/// A model whose residuals are large: the heads' weights five times their initial size.
fn loud_model(config: &ModelConfig) -> Model {
    let model = Model::new(config, &Device::Cpu).unwrap();
    set_vars(&model, &OUTPUT_LAYERS, |dims| {
        Tensor::randn(0f32, 0.05, dims, &Device::Cpu).unwrap()
    });
    model
}

#[test]
fn every_keypose_lands_on_its_frame_in_features_and_as_drawn() {
    let (dataset, windows, config) = fixture("arrival");
    let meta = meta(&dataset, &windows, &config);
    let net = Inbetweener::new(loud_model(&config), meta.clone()).unwrap();
    let (wa, wb) = (world_history(&dataset, 0), world_history(&dataset, 1));
    let history = [wa[..20].to_vec(), wb[..20].to_vec()];
    // Gaps from one frame to past the trained range, each keypose reached in turn.
    let gaps = [1usize, 7, 30, 45, 12];
    let mut due = 19;
    let keys: Vec<_> = gaps
        .iter()
        .map(|&g| {
            due += g;
            ([wa[due].clone(), wb[due].clone()], g)
        })
        .collect();
    let out = net
        .inbetween(history, &keys, &duet_nn::infer::ReachOptions::default())
        .unwrap();
    let reduced = meta.joint_map.reduced_skeleton(&meta.skeleton);
    let mut frame = 0;
    for (k, ((key, gap), reached)) in keys.iter().zip(&out.reached).enumerate() {
        frame += gap;
        assert_eq!(reached.0, frame, "keypose {k} declared at the wrong frame");
        for c in 0..2 {
            let got = &out.frames[c][frame - 1];
            let features = duet_nn::infer::mean_distance(got, &key[c]);
            assert!(
                features < 1e-4,
                "keypose {k} character {c}: {features} m off"
            );
            // As drawn: rotations through the skeleton, bones at their lengths.
            let drawn = |f: &[duet_motion::features::JointFeature]| {
                let pose = duet_motion::features::features_to_pose(
                    &reduced,
                    f,
                    &duet_motion::Transform::IDENTITY,
                );
                reduced.world_positions(&pose)
            };
            let worst = drawn(got)
                .iter()
                .zip(drawn(&key[c]))
                .map(|(a, b)| a.distance(b))
                .fold(0f32, f32::max);
            assert!(
                worst < 1e-3,
                "keypose {k} character {c} as drawn: {worst} m off"
            );
        }
    }
    // The loud residuals did move the in-between off the straight line between keyposes 2 and
    // 3 (frames 8 and 38), so the arrival above is the residual weight's doing.
    let (from, to) = (&out.frames[0][7], &keys[3].0[0]);
    let straight: Vec<_> = from
        .iter()
        .zip(to)
        .map(|(a, b)| duet_motion::features::JointFeature {
            position: a.position.lerp(b.position, 0.5),
            ..*a
        })
        .collect();
    let off = duet_nn::infer::mean_distance(&out.frames[0][22], &straight);
    assert!(off > 1e-2, "{off}");
}

#[test]
fn gaps_past_the_trained_range_stay_finite_and_near() {
    let (dataset, windows, config) = fixture("far");
    let net = Inbetweener::new(loud_model(&config), meta(&dataset, &windows, &config)).unwrap();
    let (wa, wb) = (world_history(&dataset, 0), world_history(&dataset, 1));
    for gap in [0usize, 1, 119, 400, 5000] {
        let key = [wa[60].clone(), wb[60].clone()];
        let out = net
            .step([&wa[..20], &wb[..20]], [&key[0], &key[1]], gap, None)
            .unwrap();
        for (c, frames) in out.iter().enumerate() {
            for f in frames {
                assert!(f.iter().all(|j| j.is_finite()), "gap {gap}");
                // Never further from the last history frame than a few metres.
                let d = duet_nn::infer::mean_distance(f, &[&wa, &wb][c][19]);
                assert!(d < 20.0, "gap {gap} character {c}: {d} m");
            }
        }
    }
}

#[test]
fn the_longest_gap_the_editor_allows_lands_on_time() {
    let (dataset, windows, config) = fixture("longest");
    let net = Inbetweener::new(loud_model(&config), meta(&dataset, &windows, &config)).unwrap();
    let (wa, wb) = (world_history(&dataset, 0), world_history(&dataset, 1));
    // The editor's `MAX_GAP_FRAMES`: 100 s at 30 fps, 25 times the longest trained gap.
    let gap = 3000;
    let key = [wa[200].clone(), wb[200].clone()];
    let out = net
        .inbetween(
            [wa[..20].to_vec(), wb[..20].to_vec()],
            &[(key.clone(), gap)],
            &duet_nn::infer::ReachOptions::default(),
        )
        .unwrap();
    assert_eq!(out.reached[0].0, gap);
    for c in 0..2 {
        assert_eq!(out.frames[c].len(), gap);
        assert!(out.frames[c].iter().flatten().all(|j| j.is_finite()));
        let off = duet_nn::infer::mean_distance(&out.frames[c][gap - 1], &key[c]);
        assert!(off < 1e-4, "character {c}: {off} m off");
    }
}

#[test]
fn a_posterior_model_trains_loads_and_runs_only_its_prior_at_inference() {
    let (dataset, windows, mut config) = fixture("posterior");
    config.posterior = true;
    let with = Model::new(&config, &Device::Cpu).unwrap();
    let without = Model::new(
        &ModelConfig {
            posterior: false,
            ..config.clone()
        },
        &Device::Cpu,
    )
    .unwrap();
    // The posterior trains but never runs at inference: not in the inference count.
    assert!(with.posterior_parameters() > 0);
    assert_eq!(without.posterior_parameters(), 0);
    assert_eq!(with.inference_parameters(), without.inference_parameters());
    assert!(with.parameters() > without.parameters());

    let handful = windows_subset(&windows, 2);
    let dir = temp("posterior-out");
    let out = dir.join("posterior.safetensors");
    let train_config = TrainConfig {
        steps: 12,
        batch: 2,
        rollout: 2,
        checkpoint_every: 6,
        validate_every: 6,
        lambda_kl: 0.01,
        ..TrainConfig::default()
    };
    let mut run = TrainRun {
        train: &handful,
        source: None,
        validation: &handful,
        config: &train_config,
        meta: meta(&dataset, &handful, &config),
        out: &out,
        csv: None,
    };
    let mut kls = Vec::new();
    train(&with, &mut run, 0, &mut |r| {
        if !r.baseline {
            kls.push(r.kl)
        }
    })
    .unwrap();
    assert!(kls.iter().all(|k| k.is_finite() && *k >= 0.0), "{kls:?}");
    let model = Inbetweener::load(&out).unwrap();
    assert!(model.meta().config.posterior);
    let (wa, wb) = (world_history(&dataset, 0), world_history(&dataset, 1));
    let key = [wa[40].clone(), wb[40].clone()];
    let chunk = model
        .step([&wa[..20], &wb[..20]], [&key[0], &key[1]], 20, None)
        .unwrap();
    assert!(chunk.iter().flatten().flatten().all(|f| f.is_finite()));
    // Every posterior weight made NaN: inference gives the very same chunk, so it never reads
    // them.
    let (poisoned, meta) = checkpoint::load(&out).unwrap();
    {
        let vars = poisoned.vars[0].data().lock().unwrap();
        let mut hit = 0;
        for (_, var) in vars.iter().filter(|(n, _)| n.starts_with("gen.post_")) {
            var.set(&var.as_tensor().affine(0.0, f64::NAN).unwrap())
                .unwrap();
            hit += 1;
        }
        assert!(hit > 0);
    }
    let poisoned = Inbetweener::new(poisoned, meta).unwrap();
    let again = poisoned
        .step([&wa[..20], &wb[..20]], [&key[0], &key[1]], 20, None)
        .unwrap();
    assert_eq!(again, chunk);
}

/// A model that reaches its limbs is trained and validated as it is drawn: the objective's
/// drawn hands and feet are the predicted ones; a model drawn from rotations keeps them where
/// the rotations put them.
#[test]
fn the_drawn_loss_reaches_the_limbs_of_a_model_that_reaches() {
    let (dataset, windows, mut config) = fixture("reach-loss");
    let frame = world_history(&dataset, 0)[30].clone();
    let map = &dataset.joint_map;
    let ankle = map.parts.feet[0];
    let mut moved = frame.clone();
    moved[ankle].position += glam::Vec3::new(0.03, 0.04, -0.05);
    let flat: Vec<f32> = moved.iter().flat_map(|f| f.to_array()).collect();
    let x = Tensor::from_vec(flat, (1, 1, moved.len(), 9), &Device::Cpu).unwrap();
    let mut drawn_ankle = |reach: bool| -> glam::Vec3 {
        config.reach_limbs = reach;
        let objective =
            Objective::new(&meta(&dataset, &windows, &config), &TrainConfig::default()).unwrap();
        let p: Vec<f32> = objective
            .drawn
            .unwrap()
            .positions(&x)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        glam::Vec3::new(p[ankle * 3], p[ankle * 3 + 1], p[ankle * 3 + 2])
    };
    let (reached, hanging) = (drawn_ankle(true), drawn_ankle(false));
    assert!(reached.distance(moved[ankle].position) < 1e-4, "{reached}");
    assert!(hanging.distance(frame[ankle].position) < 1e-3, "{hanging}");
}

/// Every generator weight of a model, by name, as plain numbers.
fn generator_weights(model: &Model) -> std::collections::BTreeMap<String, Vec<f32>> {
    let data = model.vars[0].data().lock().unwrap();
    data.iter()
        .map(|(name, var)| {
            let flat = var
                .as_tensor()
                .flatten_all()
                .unwrap()
                .to_vec1::<f32>()
                .unwrap();
            (name.clone(), flat)
        })
        .collect()
}

/// Largest absolute difference between two sets of weights.
fn weight_gap(
    a: &std::collections::BTreeMap<String, Vec<f32>>,
    b: &std::collections::BTreeMap<String, Vec<f32>>,
) -> f32 {
    a.iter()
        .flat_map(|(name, x)| x.iter().zip(&b[name]).map(|(x, y)| (x - y).abs()))
        .fold(0.0, f32::max)
}

#[test]
fn weight_averaging_scores_and_keeps_the_average_and_decay_shrinks_weights() {
    let (dataset, windows, mut config) = fixture("average");
    config.ablation = Ablation::NoGan;
    let handful = windows_subset(&windows, 2);
    let dir = temp("average-out");
    // One step, validated: the best checkpoint is step 1's and the `.last` one too.
    let run_once = |train_config: &TrainConfig, name: &str| {
        let model = Model::new(&config, &Device::Cpu).unwrap();
        let before = generator_weights(&model);
        let out = dir.join(format!("{name}.safetensors"));
        let mut run = TrainRun {
            train: &handful,
            source: None,
            validation: &handful,
            config: train_config,
            meta: meta(&dataset, &handful, &config),
            out: &out,
            csv: None,
        };
        train(&model, &mut run, 0, &mut |_| {}).unwrap();
        let best = generator_weights(&checkpoint::load(&out).unwrap().0);
        let last = generator_weights(
            &checkpoint::load(&duet_nn::train::last_checkpoint(&out))
                .unwrap()
                .0,
        );
        (before, best, last)
    };
    let one_step = TrainConfig {
        steps: 1,
        batch: 2,
        rollout: 1,
        learning_rate: 1e-2,
        final_learning_rate: 1e-2,
        validate_every: 1,
        checkpoint_every: 1,
        ..TrainConfig::default()
    };
    let averaged = TrainConfig {
        ema: 0.75,
        ..one_step.clone()
    };
    let (before, best, last) = run_once(&averaged, "ema");
    let moved = weight_gap(&before, &last);
    assert!(moved > 1e-3, "one step moved the weights by {moved}");
    // The best checkpoint holds a quarter of the way from the start to the trained weights.
    let expected: std::collections::BTreeMap<_, _> = before
        .iter()
        .map(|(name, b)| {
            let mixed = b.iter().zip(&last[name]);
            (
                name.clone(),
                mixed.map(|(b, l)| 0.75 * b + 0.25 * l).collect(),
            )
        })
        .collect();
    let off = weight_gap(&best, &expected);
    assert!(off < 1e-5, "best checkpoint is {off} off the average");

    // Decoupled weight decay: the same step with decay ends with smaller weights.
    let norm = |w: &std::collections::BTreeMap<String, Vec<f32>>| -> f32 {
        w.values().flatten().map(|x| x * x).sum()
    };
    let (_, _, plain) = run_once(&one_step, "plain");
    let decayed = TrainConfig {
        weight_decay: 10.0,
        ..one_step.clone()
    };
    let (_, _, shrunk) = run_once(&decayed, "decay");
    assert!(
        norm(&shrunk) < 0.95 * norm(&plain),
        "{} against {}",
        norm(&shrunk),
        norm(&plain)
    );
}

#[test]
fn redrawn_windows_are_what_the_generator_trains_on() {
    let (dataset, windows, mut config) = fixture("redraw");
    config.ablation = Ablation::NoGan;
    let handful = windows_subset(&windows, 2);
    // Fixed training windows the generator cannot train on: their targets are NaN.
    let mut poisoned = handful.clone();
    poisoned.target.iter_mut().for_each(|x| *x = f32::NAN);
    let dir = temp("redraw-out");
    let redraw = WindowConfig {
        redraw: true,
        ..windows.config.clone()
    };
    let source = WindowSource::new(&dataset, &dataset.take_ids(), &redraw).unwrap();
    assert!(source.len() > handful.len());
    let train_config = TrainConfig {
        steps: 2,
        batch: 4,
        rollout: 1,
        checkpoint_every: 1,
        ..TrainConfig::default()
    };
    let run_with = |source: Option<&WindowSource>, name: &str| {
        let model = Model::new(&config, &Device::Cpu).unwrap();
        let mut run = TrainRun {
            train: &poisoned,
            source,
            validation: &handful,
            config: &train_config,
            meta: meta(&dataset, &handful, &config),
            out: &dir.join(format!("{name}.safetensors")),
            csv: None,
        };
        train(&model, &mut run, 0, &mut |_| {})
    };
    let fixed = run_with(None, "fixed");
    assert!(
        matches!(fixed, Err(duet_nn::train::TrainError::Diverged(1))),
        "{fixed:?}"
    );
    let state = run_with(Some(&source), "drawn").expect("trains on the drawn windows");
    assert_eq!(state.step, 2);
}

/// The largest difference between two runs' values.
fn gap(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0f32, f32::max)
}

/// `TrainConfig::mean_latent`: a row marked for the mean runs on the prior's mean latent even
/// when the posterior has seen the truth and noise is drawn, as inference without sampling
/// does; an unmarked row samples the posterior.
#[test]
fn a_row_on_the_mean_latent_ignores_the_posterior_and_the_noise() {
    use duet_nn::inbetween::StepInput;
    let (dataset, windows, mut config) = fixture("mean-latent");
    config.posterior = true;
    let model = loud_model(&config);
    let meta = meta(&dataset, &windows, &config);
    let norm = Normaliser::new(&meta.stats, config.joints, &Device::Cpu).unwrap();
    let batch = make_batch(&windows, &[0, 1], &norm, &Device::Cpu).unwrap();
    let rows = 2 * batch.size;
    let input = |truth: bool, on_mean: Option<f32>| StepInput {
        context: batch.context.clone(),
        keypose: batch.keypose.clone(),
        keypose_raw: batch.keypose_raw.clone(),
        to_partner: batch.to_partner.clone(),
        frames_to_key: batch.frames_to_key.clone(),
        truth: truth.then(|| batch.target.narrow(1, 0, config.chunk).unwrap()),
        mean_latent: on_mean.map(|v| Tensor::full(v, (rows, 1), &Device::Cpu).unwrap()),
        plan: None,
    };
    let noise = Tensor::randn(0f32, 3.0, (rows, config.latent), &Device::Cpu).unwrap();
    let chunk = |input: &StepInput, noise: Option<&Tensor>| -> Vec<f32> {
        let out = model.generator.step(input, &norm, noise, false).unwrap();
        out.chunk.flatten_all().unwrap().to_vec1().unwrap()
    };
    let at_mean = chunk(&input(false, None), None);
    let marked = chunk(&input(true, Some(1.0)), Some(&noise));
    let sampled = chunk(&input(true, Some(0.0)), Some(&noise));
    assert!(gap(&marked, &at_mean) < 1e-5, "{}", gap(&marked, &at_mean));
    assert!(
        gap(&sampled, &at_mean) > 1e-3,
        "{}",
        gap(&sampled, &at_mean)
    );
}

/// A training rollout with `mean_latent` 1 runs every window on the prior's mean: two rollouts
/// agree whatever latent noise they draw (dropout off), where with 0 they sample the posterior
/// and differ.
#[test]
fn training_rollouts_on_the_mean_latent_ignore_the_noise() {
    let (dataset, windows, mut config) = fixture("mean-latent-rollout");
    config.posterior = true;
    config.dropout = 0.0;
    let model = loud_model(&config);
    let meta = meta(&dataset, &windows, &config);
    let norm = Normaliser::new(&meta.stats, config.joints, &Device::Cpu).unwrap();
    let batch = make_batch(&windows, &[0, 1], &norm, &Device::Cpu).unwrap();
    let frames = |mean_latent: f64| -> Vec<f32> {
        let train = TrainConfig {
            mean_latent,
            ..TrainConfig::default()
        };
        let objective = Objective::new(&meta, &train).unwrap();
        let how = Free {
            steps: 2,
            sampling: 0.0,
            train: true,
            prior_only: false,
        };
        let mut rng = duet_data::rng::SplitMix64::new(3);
        let out = rollout(&model, &batch, &norm, &objective, how, &mut rng).unwrap();
        out.frames.flatten_all().unwrap().to_vec1().unwrap()
    };
    let (a, b) = (frames(1.0), frames(1.0));
    assert!(gap(&a, &b) < 1e-5, "{}", gap(&a, &b));
    let (c, d) = (frames(0.0), frames(0.0));
    assert!(gap(&c, &d) > 1e-3, "{}", gap(&c, &d));
}
