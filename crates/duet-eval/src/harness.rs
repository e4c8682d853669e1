//! Runs every method on the same conditions and fills in the table.

use std::path::PathBuf;

use candle_core::{Device, Tensor};
use duet_data::JointMap;
use duet_data::rng::SplitMix64;
use duet_data::stats::planted_heights;
use duet_motion::features::Frame;
use duet_motion::metrics::{
    FOOT_CONTACT_HEIGHT, PositionStats, diversity, foot_sliding, frechet_distance, l2p, l2q, npss,
    quaternion_features,
};
use duet_nn::infer::ReachOptions;
use glam::{Quat, Vec3};

use crate::EvalError;
use crate::conditions::{self, Condition};
use crate::methods::{Method, generate, generate_as, truth};
use crate::motion::{PairMotion, mean_distance, mpjpe_cm, position_stats, positions, rotations};
use crate::nets::{InteractionEvaluator, MotionAutoencoder, NetInfo, WINDOW, describe};
use crate::pair_frame::{PairFrame, PairL2p, pair_stats};
use crate::penetration::{self, Tally};
use crate::report::{MethodScores, NetSummary, Report};

/// Short horizons (L2P, MPJPE, L2Q, diversity; foot sliding and keypose error at the second).
pub const SHORT: [usize; 2] = [30, 50];
/// Interaction horizons.
pub const INTERACTION: [usize; 3] = [40, 60, 80];
/// Long horizons (FID, NPSS).
pub const LONG: [usize; 3] = [100, 150, 200];

#[derive(Clone, Debug)]
pub struct EvalConfig {
    /// Context frames (the network's).
    pub context: usize,
    /// Frames between the starts of consecutive conditions.
    pub stride: usize,
    /// Samples per condition for diversity.
    pub samples: usize,
    /// At most this many conditions per horizon are sampled for diversity (evenly spread).
    pub diversity_conditions: usize,
    /// Seeds the keypose gaps of long conditions, the latent samples and the metric networks.
    pub seed: u64,
    /// Where the evaluator and the autoencoder are cached.
    pub cache_dir: PathBuf,
    /// Frames per second of the takes.
    pub fps: f32,
    /// When a model declares a keypose reached (keypose error column).
    pub reach: ReachOptions,
    /// Training steps of the interaction evaluator and the motion autoencoder.
    pub net_steps: usize,
    /// Score generated frames re-posed through the skeleton (rotations and bone lengths, what
    /// the editor draws and BVH export writes) rather than the network's own joint positions.
    pub reposed: bool,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            context: 20,
            stride: 10,
            samples: 10,
            diversity_conditions: 8,
            seed: 0,
            cache_dir: default_cache_dir(),
            fps: 30.0,
            reach: ReachOptions::default(),
            net_steps: 1500,
            reposed: true,
        }
    }
}

/// `$DUET_CACHE`, else `$XDG_CACHE_HOME/duet/eval`, else `~/.cache/duet/eval`, else a folder
/// under the system's temporary directory.
pub fn default_cache_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("DUET_CACHE") {
        return PathBuf::from(dir);
    }
    if let Some(dir) = std::env::var_os("XDG_CACHE_HOME") {
        return PathBuf::from(dir).join("duet").join("eval");
    }
    if let Some(home) = std::env::var_os("HOME") {
        return PathBuf::from(home).join(".cache").join("duet").join("eval");
    }
    std::env::temp_dir().join("duet-eval-cache")
}

/// Where the evaluation is.
#[derive(Clone, Debug)]
pub struct Progress<'a> {
    pub method: &'a str,
    pub stage: &'static str,
    pub done: usize,
    pub total: usize,
}

/// What is evaluated.
#[derive(Debug)]
pub struct Inputs<'a> {
    /// The data set's name (keys the metric networks' cache).
    pub dataset: &'a str,
    pub train: &'a [PairMotion],
    pub test: &'a [PairMotion],
    pub joint_map: &'a JointMap,
    /// Joints whose pairwise distances form the interaction signal.
    pub key_joints: &'a [usize],
}

/// Per-frame quaternions made continuous in time (no sign flips), as NPSS expects.
fn continuous(mut seq: Vec<Vec<Quat>>) -> Vec<Vec<Quat>> {
    for t in 1..seq.len() {
        let (before, now) = seq.split_at_mut(t);
        for (q, prev) in now[0].iter_mut().zip(&before[t - 1]) {
            if q.dot(*prev) < 0.0 {
                *q = -*q;
            }
        }
    }
    seq
}

fn mean(values: &[f32]) -> Option<f32> {
    (!values.is_empty()).then(|| values.iter().sum::<f32>() / values.len() as f32)
}

/// Standard normal noise for the interaction latent of both characters.
fn noise(rng: &mut SplitMix64, latent: usize) -> candle_core::Result<Tensor> {
    let values: Vec<f32> = (0..2 * latent)
        .map(|_| {
            let (u, v) = (rng.unit().max(1e-7), rng.unit());
            (-2.0 * u.ln()).sqrt() * (std::f32::consts::TAU * v).cos()
        })
        .collect();
    Tensor::from_vec(values, (2, latent), &Device::Cpu)
}

/// Evenly spread subset of at most `n` items.
fn spread<T: Clone>(items: &[T], n: usize) -> Vec<T> {
    if items.len() <= n || n == 0 {
        return items.to_vec();
    }
    (0..n).map(|i| items[i * items.len() / n].clone()).collect()
}

/// The metric networks and the conditions, shared by every method.
struct Bench<'a> {
    inputs: &'a Inputs<'a>,
    config: &'a EvalConfig,
    stats: PositionStats,
    /// Each character's statistics in the pair's frame over the training windows of each short
    /// horizon; `None` where no training take holds a window.
    pair_stats: [Option<[PositionStats; 2]>; 2],
    /// Planted foot heights per test take and character.
    planted: Vec<[Vec<f32>; 2]>,
    evaluator: InteractionEvaluator,
    autoencoder: MotionAutoencoder,
    short: [Vec<Condition>; 2],
    long: Vec<Condition>,
}

impl<'a> Bench<'a> {
    fn new(
        inputs: &'a Inputs<'a>,
        config: &'a EvalConfig,
        progress: &mut dyn FnMut(Progress<'_>),
    ) -> Result<(Self, Report), EvalError> {
        let mut nets = |done| {
            progress(Progress {
                method: "metric networks",
                stage: "load or train",
                done,
                total: 2,
            })
        };
        if inputs.test.is_empty() || inputs.train.is_empty() {
            return Err(EvalError::Input(
                "evaluation needs at least one training and one test take".into(),
            ));
        }
        let stats = position_stats(inputs.train)?;
        let pair_stats = [
            pair_stats(inputs.train, config.context, SHORT[0], config.stride)?,
            pair_stats(inputs.train, config.context, SHORT[1], config.stride)?,
        ];
        let feet = &inputs.joint_map.parts.feet;
        let planted = inputs
            .test
            .iter()
            .map(|m| {
                m.frames.each_ref().map(|f| {
                    let feet_pos: Vec<Vec<Vec3>> = f
                        .iter()
                        .map(|frame| feet.iter().map(|&j| frame[j].position).collect())
                        .collect();
                    planted_heights(&feet_pos)
                })
            })
            .collect();
        let joints = inputs.joint_map.len();
        let description = format!(
            "{} steps {}",
            describe(inputs.dataset, inputs.train, joints, config.seed),
            config.net_steps
        );
        nets(0);
        let (evaluator, eval_info) = InteractionEvaluator::load_or_train(
            &config.cache_dir,
            &description,
            inputs.train,
            inputs.key_joints,
            config.seed,
            config.net_steps,
        )?;
        nets(1);
        let (autoencoder, ae_info) = MotionAutoencoder::load_or_train(
            &config.cache_dir,
            &description,
            inputs.train,
            &inputs.joint_map.body,
            config.seed,
            config.net_steps,
        )?;
        nets(2);
        let short = SHORT.map(|h| conditions::short(inputs.test, config.context, h, config.stride));
        let horizon = LONG[LONG.len() - 1];
        let long = long_conditions(inputs, config);
        if short.iter().any(Vec::is_empty) || long.is_empty() {
            return Err(EvalError::Input(format!(
                "the test takes ({}) are too short: a {}-frame evaluation needs {} frames",
                inputs
                    .test
                    .iter()
                    .map(|m| format!("{}: {} frames", m.id, m.len()))
                    .collect::<Vec<_>>()
                    .join(", "),
                horizon,
                config.context + horizon + conditions::LONG_GAP.1
            )));
        }
        let bench = Self {
            inputs,
            config,
            stats,
            pair_stats,
            planted,
            evaluator,
            autoencoder,
            short,
            long,
        };
        let report = bench.empty_report(eval_info, ae_info)?;
        Ok((bench, report))
    }

    /// The report's header: data, conditions, and the metric networks' held-out checks.
    fn empty_report(&self, eval: NetInfo, ae: NetInfo) -> Result<Report, EvalError> {
        // Held out: the evaluator on the test takes' truth against the interpolation baseline.
        let (mut truth_p, mut interp_p, mut ae_err) = (Vec::new(), Vec::new(), Vec::new());
        for cond in &self.long {
            let motion = &self.inputs.test[cond.take];
            let t = truth(motion, cond);
            let i = generate(
                Method::Interpolation,
                motion,
                cond,
                self.config.context,
                None,
            )?;
            truth_p.extend(
                self.evaluator
                    .probabilities(&InteractionEvaluator::windows_of(&t, 10))?,
            );
            interp_p.extend(
                self.evaluator
                    .probabilities(&InteractionEvaluator::windows_of(&i, 10))?,
            );
            ae_err.push(self.autoencoder.reconstruction_error(&t)?);
        }
        Ok(Report {
            dataset: self.inputs.dataset.to_owned(),
            train_takes: self.inputs.train.iter().map(|m| m.id.clone()).collect(),
            test_takes: self.inputs.test.iter().map(|m| m.id.clone()).collect(),
            conditions: [self.short[0].len(), self.short[1].len(), self.long.len()],
            seed: self.config.seed,
            samples: self.config.samples,
            reposed: self.config.reposed,
            evaluator: NetSummary {
                net: eval,
                held_out: [mean(&truth_p), mean(&interp_p)],
            },
            autoencoder: NetSummary {
                net: ae,
                held_out: [mean(&ae_err), None],
            },
            methods: Vec::new(),
        })
    }

    fn score(
        &self,
        label: &str,
        method: Method<'_>,
        progress: &mut dyn FnMut(Progress<'_>),
    ) -> Result<MethodScores, EvalError> {
        let context = self.config.context;
        let test = self.inputs.test;
        let mut scores = MethodScores::new(label, method);
        let total = self.short[0].len() + self.short[1].len() + self.long.len();
        let mut done = 0;
        let tick = |stage, done: usize, progress: &mut dyn FnMut(Progress<'_>)| {
            progress(Progress {
                method: label,
                stage,
                done,
                total,
            })
        };

        // Short horizons: L2P, L2Q; foot sliding, penetration and keypose error at 50.
        let mut overlap = Tally::default();
        for (h, conds) in self.short.iter().enumerate() {
            let (mut pred_p, mut true_p, mut pred_q, mut true_q) =
                (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            let mut foot = Vec::new();
            let mut pair = PairL2p::default();
            for cond in conds {
                let motion = &test[cond.take];
                let generated =
                    generate_as(method, motion, cond, context, None, self.config.reposed)?;
                let t = truth(motion, cond);
                // Penetration on the frames Foot 50 scores, against the truth's on each frame.
                if let (1, Some(bodies)) = (h, &motion.bodies) {
                    overlap.add(
                        &penetration::overlap_depths(bodies, &generated),
                        &penetration::overlap_depths(bodies, &t),
                    );
                }
                let (gp, tp) = (
                    generated.each_ref().map(|f| positions(f)),
                    t.each_ref().map(|f| positions(f)),
                );
                pair.add(
                    &PairFrame::of_condition(motion, cond, context),
                    [&gp[0], &gp[1]],
                    [&tp[0], &tp[1]],
                );
                pred_p.extend(gp);
                true_p.extend(tp);
                for c in 0..2 {
                    pred_q.push(rotations(&generated[c]));
                    true_q.push(rotations(&t[c]));
                    if h == 1 && !self.inputs.joint_map.parts.feet.is_empty() {
                        let feet: Vec<Vec<Vec3>> = generated[c]
                            .iter()
                            .map(|f| {
                                self.inputs
                                    .joint_map
                                    .parts
                                    .feet
                                    .iter()
                                    .map(|&j| f[j].position)
                                    .collect()
                            })
                            .collect();
                        foot.push(foot_sliding(
                            &feet,
                            &self.planted[cond.take][c],
                            self.config.fps,
                            FOOT_CONTACT_HEIGHT,
                        )?);
                    }
                }
                done += 1;
                tick("short horizons", done, progress);
            }
            scores.l2p_world[h] = Some(l2p(&pred_p, &true_p, &self.stats)?);
            scores.l2p_pair[h] = self.pair_stats[h]
                .as_ref()
                .map(|stats| pair.score(stats))
                .transpose()?;
            scores.mpjpe_cm[h] = Some(mpjpe_cm(&pred_p, &true_p)?);
            scores.l2q[h] = Some(l2q(&pred_q, &true_q)?);
            if h == 1 {
                scores.foot = mean(&foot);
            }
        }
        scores.penetration = overlap.scores();

        // Long horizons: interaction, FID, NPSS, and the error curve.
        let longest = LONG[LONG.len() - 1];
        let mut error_sum = vec![0f64; longest];
        let mut probabilities: [Vec<f32>; 3] = Default::default();
        let mut codes: [[Vec<Vec<f32>>; 2]; 3] = Default::default();
        let mut quats: [[Vec<Vec<Vec<f32>>>; 2]; 3] = Default::default();
        for cond in &self.long {
            let motion = &test[cond.take];
            let generated = generate_as(method, motion, cond, context, None, self.config.reposed)?;
            let t = truth(motion, cond);
            for c in 0..2 {
                for (i, (g, tr)) in generated[c].iter().zip(&t[c]).enumerate() {
                    error_sum[i] += f64::from(mean_distance(g, tr));
                }
            }
            let prefix =
                |frames: &[Vec<Frame>; 2], n: usize| frames.each_ref().map(|f| f[..n].to_vec());
            for (k, &h) in INTERACTION.iter().enumerate() {
                let windows = InteractionEvaluator::windows_of(&prefix(&generated, h), 10);
                probabilities[k].extend(self.evaluator.probabilities(&windows)?);
            }
            for (k, &h) in LONG.iter().enumerate() {
                let (g, tr) = (prefix(&generated, h), prefix(&t, h));
                codes[k][0].extend(self.autoencoder.codes(&g)?);
                codes[k][1].extend(self.autoencoder.codes(&tr)?);
                for c in 0..2 {
                    quats[k][0].push(quaternion_features(&continuous(rotations(&g[c]))));
                    quats[k][1].push(quaternion_features(&continuous(rotations(&tr[c]))));
                }
            }
            done += 1;
            tick("long horizons", done, progress);
        }
        let n = (2 * self.long.len()) as f64;
        scores.error_curve = error_sum.iter().map(|s| (s / n) as f32).collect();
        for k in 0..3 {
            scores.interaction[k] = mean(&probabilities[k]);
            scores.fid[k] = Some(frechet_distance(&codes[k][0], &codes[k][1])? as f32);
            scores.npss[k] = Some(100.0 * npss(&quats[k][0], &quats[k][1])?);
        }

        if let Some(model) = method.inbetweener() {
            self.keypose_error(model, &method.reach(&self.config.reach), &mut scores)?;
            self.diversity(method, model, &mut scores, label, progress)?;
        } else if !matches!(method, Method::GroundTruth) {
            // A deterministic method has one sample per condition.
            scores.diversity = [Some(0.0), Some(0.0)];
        }
        Ok(scores)
    }

    /// Distance to the keypose on the frame it is due, and the frames the model took to declare
    /// it reached (or give up), on the 50-frame conditions, streamed with `reach`.
    fn keypose_error(
        &self,
        model: &duet_nn::infer::Inbetweener,
        reach: &ReachOptions,
        scores: &mut MethodScores,
    ) -> Result<(), EvalError> {
        let context = self.config.context;
        let (mut distance, mut frames, mut worst) = (Vec::new(), Vec::new(), None::<f32>);
        for cond in &self.short[1] {
            let motion = &self.inputs.test[cond.take];
            let history = [0, 1].map(|c| motion.frames[c][cond.history(context)].to_vec());
            let key_frame = cond.take_frame(cond.horizon);
            let key = [0, 1].map(|c| motion.frames[c][key_frame].clone());
            let generated = model.inbetween(history, &[(key.clone(), cond.horizon + 1)], reach)?;
            // Measured on the keypose's own frame, whether or not the model declares it
            // reached there (a model that gives up later is charged for its miss).
            let due = cond.horizon;
            let d = [0, 1].map(|c| {
                generated.frames[c]
                    .get(due)
                    .map_or(f32::INFINITY, |f| mean_distance(f, &key[c]))
            });
            distance.push((d[0] + d[1]) / 2.0);
            worst = Some(worst.unwrap_or(0.0).max(d[0]).max(d[1]));
            if let Some((frame, _)) = generated.reached.first() {
                frames.push(*frame as f32);
            }
        }
        scores.keypose_m = mean(&distance);
        scores.keypose_worst_m = worst;
        scores.keypose_frames = mean(&frames);
        Ok(())
    }

    /// Diversity of `method`'s samples, `model` its checkpoint.
    fn diversity(
        &self,
        method: Method<'_>,
        model: &duet_nn::infer::Inbetweener,
        scores: &mut MethodScores,
        label: &str,
        progress: &mut dyn FnMut(Progress<'_>),
    ) -> Result<(), EvalError> {
        let context = self.config.context;
        let latent = model.model().config.latent;
        let mut rng = SplitMix64::new(self.config.seed ^ 0xd1e5_ea5e);
        let samples = self.config.samples.max(2);
        for (h, conds) in self.short.iter().enumerate() {
            let chosen = spread(conds, self.config.diversity_conditions);
            let mut per_condition = Vec::with_capacity(chosen.len());
            for (i, cond) in chosen.iter().enumerate() {
                let motion = &self.inputs.test[cond.take];
                let mut sequences = Vec::with_capacity(samples);
                for _ in 0..samples {
                    let z = noise(&mut rng, latent)?;
                    let g =
                        generate_as(method, motion, cond, context, Some(&z), self.config.reposed)?;
                    let both: Vec<Vec<Vec3>> = positions(&g[0])
                        .into_iter()
                        .zip(positions(&g[1]))
                        .map(|(mut a, b)| {
                            a.extend(b);
                            a
                        })
                        .collect();
                    sequences.push(both);
                }
                per_condition.push(diversity(&sequences)?);
                progress(Progress {
                    method: label,
                    stage: "diversity",
                    done: h * chosen.len() + i + 1,
                    total: 2 * chosen.len(),
                });
            }
            scores.diversity[h] = mean(&per_condition);
        }
        Ok(())
    }
}

/// The long (200-frame) conditions of the test takes.
fn long_conditions(inputs: &Inputs<'_>, config: &EvalConfig) -> Vec<Condition> {
    conditions::long(
        inputs.test,
        config.context,
        LONG[LONG.len() - 1],
        config.stride,
        config.seed,
    )
}

/// Evaluates every method on the same conditions. The metric networks are loaded from the cache
/// or trained first.
pub fn evaluate(
    inputs: &Inputs<'_>,
    methods: &[(String, Method<'_>)],
    config: &EvalConfig,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<Report, EvalError> {
    if WINDOW > LONG[0] {
        return Err(EvalError::Input("window longer than the horizon".into()));
    }
    let (bench, mut report) = Bench::new(inputs, config, progress)?;
    for (label, method) in methods {
        report.methods.push(bench.score(label, *method, progress)?);
    }
    Ok(report)
}

/// Both characters' positions over the middle long condition, truth and generated by `method`:
/// what the pairwise-distance plot shows.
pub type Example = ([Vec<Vec<Vec3>>; 2], [Vec<Vec<Vec3>>; 2]);

pub fn example(
    inputs: &Inputs<'_>,
    method: Method<'_>,
    config: &EvalConfig,
) -> Result<Example, EvalError> {
    let long = long_conditions(inputs, config);
    let cond = long
        .get(long.len() / 2)
        .ok_or_else(|| EvalError::Input("no long condition in the test takes".into()))?;
    let motion = &inputs.test[cond.take];
    let generated = generate_as(method, motion, cond, config.context, None, config.reposed)?;
    let t = truth(motion, cond);
    Ok((
        t.each_ref().map(|f| positions(f)),
        generated.each_ref().map(|f| positions(f)),
    ))
}
