//! The network's linear prior runs the same map as the `linear` floor: with its residual heads
//! at zero, a network with a linear prior in-betweens exactly as `LinearBaseline` does with the
//! same weights, on any gap, over every chunk of the segment (the prior plans the segment once,
//! from the frames before it, as the floor does).

#![allow(clippy::unwrap_used, clippy::expect_used)] // a test fails loudly by design

use candle_core::{Device, Tensor};
use duet_data::PairDataset;
use duet_data::sparring::{self, SparringConfig};
use duet_data::windows::{self, WindowConfig};
use duet_eval::conditions::Condition;
use duet_eval::linear::LinearBaseline;
use duet_eval::methods::{Method, generate};
use duet_eval::motion::PairMotion;
use duet_motion::features::JointFeature;
use duet_nn::checkpoint::CheckpointMeta;
use duet_nn::infer::{Inbetweener, ReachOptions, mean_distance};
use duet_nn::linear_prior::{BASIS, LinearPriorWeights, input_count};
use duet_nn::{Model, ModelConfig};

/// Every frame of character `c` of the first take: the network's joints' features in world.
fn world(dataset: &PairDataset, c: usize) -> Vec<Vec<JointFeature>> {
    let clip = dataset.takes[0].clips()[c];
    (0..clip.frame_count())
        .map(|f| {
            let all = duet_motion::features::pose_features(
                &clip.skeleton,
                &clip.poses[f],
                &duet_motion::Transform::IDENTITY,
            );
            dataset.joint_map.indices.iter().map(|&i| all[i]).collect()
        })
        .collect()
}

/// Seeded weights of a linear prior of `rank` for `joints` joints, large enough to bend the
/// in-between by centimetres.
fn weights(joints: usize, rank: usize) -> LinearPriorWeights {
    let inputs = input_count(joints * duet_motion::features::CHANNELS);
    let outputs = BASIS * joints * duet_motion::features::CHANNELS;
    let values = |n: usize, std: f32| -> Vec<f32> {
        Tensor::randn(0f32, std, n, &Device::Cpu)
            .unwrap()
            .to_vec1()
            .unwrap()
    };
    LinearPriorWeights {
        mean: values(inputs, 0.1),
        scale: values(inputs, 0.2).iter().map(|v| 1.0 + v.abs()).collect(),
        down: values((inputs + 1) * rank, 0.02),
        up: values(rank * outputs, 0.02),
    }
}

/// A sparring bout written to a scratch folder, and a small network with seeded linear prior
/// weights on its joints; with `residuals` false, its residual heads and the refiner's
/// correction are zero, so it in-betweens with its prior alone.
struct Fixture {
    dir: std::path::PathBuf,
    dataset: PairDataset,
    /// Seeded weights of a prior of rank [`RANK`], set in `net` when it has a prior.
    prior: LinearPriorWeights,
    meta: CheckpointMeta,
    net: Inbetweener,
}

/// The rank of the fixture's prior.
const RANK: usize = 6;

/// [`Fixture`], its network with a linear prior when `with_prior` is set.
fn fixture(name: &str, residuals: bool, with_prior: bool) -> Fixture {
    let dir = std::env::temp_dir().join(format!("duet-eval-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let bouts = sparring::generate(&SparringConfig {
        seconds: 12.0,
        seed: 3,
        bout_seconds: 12.0,
    })
    .unwrap();
    sparring::write_bouts(&dir, &bouts).unwrap();
    let dataset = PairDataset::open(&dir).unwrap();
    let windows = windows::sample(
        &dataset,
        &dataset.take_ids(),
        &WindowConfig {
            stride: 20,
            mirror: false,
            ..WindowConfig::default()
        },
    )
    .unwrap();
    let config = ModelConfig {
        hidden: 16,
        conv_channels: 4,
        latent: 8,
        gcn_blocks: 1,
        dropout: 0.0,
        linear_prior: if with_prior { RANK } else { 0 },
        ..ModelConfig::for_joint_map(&dataset.joint_map)
    };
    let model = Model::new(&config, &Device::Cpu).unwrap();
    if !residuals {
        // The residual heads of the generator and the refiner's correction, at zero.
        for vars in &model.vars {
            for (name, var) in vars.data().lock().unwrap().iter() {
                if ["coarse_head.out", "dec.head.out", "refiner.decode"]
                    .iter()
                    .any(|p| name.contains(p))
                {
                    var.set(&var.zeros_like().unwrap()).unwrap();
                }
            }
        }
    }
    let prior = weights(config.joints, RANK);
    if with_prior {
        model.set_linear_prior(&prior).unwrap();
    }
    let meta = CheckpointMeta::for_training(
        &config,
        &dataset.joint_map,
        &dataset.takes[0].a.skeleton,
        &windows,
        &dataset.name,
    );
    let net = Inbetweener::new(model, meta.clone()).unwrap();
    Fixture {
        dir,
        dataset,
        prior,
        meta,
        net,
    }
}

#[test]
fn a_network_without_residuals_runs_its_linear_prior_as_the_floor_runs_the_same_map() {
    let Fixture {
        dir,
        dataset,
        prior,
        net,
        ..
    } = fixture("prior", false, true);
    let floor = LinearBaseline::from_prior(&prior, &dataset.joint_map.body).unwrap();
    let (wa, wb) = (world(&dataset, 0), world(&dataset, 1));
    let mut bent = 0f32;
    // Gaps inside the fitted range and past it (where the gap input is held at its longest),
    // and a keypose 6 m away, whose inputs read past the prior's bound.
    for (gap, away) in [(3usize, 0.0), (9, 0.0), (25, 0.0), (150, 0.0), (25, 6.0)] {
        let shifted = |frame: &[JointFeature]| -> Vec<JointFeature> {
            let mut frame = frame.to_vec();
            frame.iter_mut().for_each(|f| f.position.x += away);
            frame
        };
        let key = [
            shifted(&wa[40 + gap.min(60)]),
            shifted(&wb[40 + gap.min(60)]),
        ];
        // The keypose is predicted frame `gap`: a segment of `gap + 1` frames, in chunks that
        // each start from the network's own last frames.
        let out = net
            .inbetween(
                [wa[20..40].to_vec(), wb[20..40].to_vec()],
                &[(key.clone(), gap + 1)],
                // The network's own frames: separating the bodies would move them off the map.
                &ReachOptions {
                    max_chunks: 0,
                    ..ReachOptions::raw()
                },
            )
            .unwrap();
        for (c, history) in [&wa, &wb].into_iter().enumerate() {
            let expected = floor
                .segment(&history[38], &history[39], &key[c], gap + 1)
                .unwrap();
            assert_eq!(out.frames[c].len(), gap + 1, "gap {gap}");
            for (i, (got, want)) in out.frames[c].iter().zip(&expected).enumerate() {
                let straight = ((i + 1) as f32 / (gap + 1) as f32).min(1.0);
                for (j, (g, w)) in got.iter().zip(want).enumerate() {
                    let line = history[39][j].position.lerp(key[c][j].position, straight);
                    bent = bent.max(w.position.distance(line));
                    for (a, b) in [
                        (g.position, w.position),
                        (g.forward, w.forward),
                        (g.up, w.up),
                    ] {
                        assert!(
                            a.distance(b) < 2e-4,
                            "gap {gap} character {c} frame {i} joint {j}: {a} vs {b}"
                        );
                    }
                }
            }
        }
    }
    // The weights bend the in-between, so the comparison above says something.
    println!("the prior bends the line by up to {bent} m");
    assert!(bent > 0.01, "the prior bent the line by {bent} m at most");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `duet eval` scores what the editor makes: its rollout of a network over several keyposes
/// is the editor's (`Inbetweener::stream`) frame for frame, the chunk that reaches a keypose
/// stopping on its frame and the next segment, with its prior's plan, starting from there.
#[test]
fn the_evaluated_rollout_over_several_keyposes_is_the_editors() {
    let Fixture {
        dir, dataset, net, ..
    } = fixture("rollout", true, true);
    let context = net.model().config.context;
    let motion = PairMotion {
        id: "bout".into(),
        frames: [world(&dataset, 0), world(&dataset, 1)],
        skeleton: None,
        limbs: Vec::new(),
        bodies: None,
    };
    // The first keypose falls inside the third chunk, the second ends the horizon.
    let cond = Condition {
        take: 0,
        start: 40,
        horizon: 58,
        keys: vec![24, 57],
    };
    let evaluated = generate(Method::Model(&net), &motion, &cond, context, None).unwrap();
    let key = |k: usize| [0, 1].map(|c| motion.frames[c][cond.take_frame(k)].clone());
    let history = [0, 1].map(|c| motion.frames[c][cond.start - context..cond.start].to_vec());
    let edited = net
        .inbetween(
            history,
            &[(key(24), 25), (key(57), 33)],
            &ReachOptions {
                max_chunks: 0,
                ..ReachOptions::default()
            },
        )
        .unwrap();
    for c in 0..2 {
        assert_eq!(evaluated[c].len(), 58);
        assert_eq!(edited.frames[c].len(), 58);
        for (i, (a, b)) in evaluated[c].iter().zip(&edited.frames[c]).enumerate() {
            let d = mean_distance(a, b);
            assert!(d < 1e-5, "character {c} frame {i}: {d} m from the editor's");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A blended model (`prior_blend`) puts out its network's frames, made on plain interpolation as
/// the network was trained, and its prior's own in-between, each in its share: at 1 the prior
/// alone, at 0.5 halfway between the network without a prior and the `linear` floor that runs
/// the same map. A sampled latent keeps its whole reach.
#[test]
fn a_blended_model_puts_out_its_networks_frames_and_its_priors_in_their_shares() {
    let Fixture {
        dir,
        dataset,
        prior,
        meta,
        net: base,
    } = fixture("blend", true, false);
    let blended = |w: f32| {
        let config = ModelConfig {
            linear_prior: RANK,
            prior_blend: w,
            ..base.model().config.clone()
        };
        let model = base.model().extended(&config).unwrap();
        model.set_linear_prior(&prior).unwrap();
        Inbetweener::new(
            model,
            CheckpointMeta {
                config,
                ..meta.clone()
            },
        )
        .unwrap()
    };
    let floor = LinearBaseline::from_prior(&prior, &dataset.joint_map.body).unwrap();
    let (wa, wb) = (world(&dataset, 0), world(&dataset, 1));
    let history = [&wa[20..40], &wb[20..40]];
    let key = [&wa[65][..], &wb[65][..]];
    let network = base.step(history, key, 25, None).unwrap();
    for w in [0.5f32, 1.0] {
        let out = blended(w).step(history, key, 25, None).unwrap();
        for (c, h) in [&wa, &wb].into_iter().enumerate() {
            let line = floor.segment(&h[38], &h[39], key[c], 26).unwrap();
            for (i, frame) in out[c].iter().enumerate() {
                for (j, f) in frame.iter().enumerate() {
                    let want = network[c][i][j].position * (1.0 - w) + line[i][j].position * w;
                    let d = f.position.distance(want);
                    assert!(
                        d < 2e-4,
                        "blend {w} character {c} frame {i} joint {j}: {d} m off"
                    );
                }
            }
        }
    }
    // A sampled latent moves the blend as far from its mean in-between as it moves the network
    // alone: the blend corrects the mean, not the variety.
    let latent = base.model().config.latent;
    let eps = Tensor::randn(0f32, 1.0, (2, latent), &Device::Cpu).unwrap();
    let sampled = base.step(history, key, 25, Some(&eps)).unwrap();
    let model = blended(0.5);
    let mean = model.step(history, key, 25, None).unwrap();
    let blend_sampled = model.step(history, key, 25, Some(&eps)).unwrap();
    let mut moved = 0f32;
    for c in 0..2 {
        for i in 0..sampled[c].len() {
            for j in 0..sampled[c][i].len() {
                let by_network = sampled[c][i][j].position - network[c][i][j].position;
                let by_blend = blend_sampled[c][i][j].position - mean[c][i][j].position;
                moved = moved.max(by_network.length());
                let d = by_network.distance(by_blend);
                assert!(d < 2e-4, "character {c} frame {i} joint {j}: {d} m off");
            }
        }
    }
    assert!(
        moved > 1e-3,
        "the sample moved the network by {moved} m at most"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
