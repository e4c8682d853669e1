//! Training (paper Sec. 4.1.3 and 5.1): the periodic autoencoder first, on ground-truth PJD,
//! then the generator with P autoregressive steps and scheduled sampling against MSE + KL +
//! adversarial losses, the discriminator against it, and the refiner on the generator's
//! detached chunks, each with its own Adam.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use candle_core::{DType, Device, Tensor};
use candle_nn::loss::mse;

use crate::losses::bce_with_logits;
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use duet_data::rng::SplitMix64;
use duet_data::windows::{WindowSource, Windows};
use duet_motion::metrics::FOOT_CONTACT_HEIGHT;

use crate::average::WeightAverage;
use crate::batch::{Batch, make_batch};
use crate::checkpoint::{self, CheckpointError, CheckpointMeta, TrainState};
use crate::config::{Ablation, TrainConfig};
use crate::kinematics::DrawnSkeleton;
use crate::layers::kl_divergence;
use crate::losses::phase_signal;
use crate::model::Model;
use crate::normalise::Normaliser;

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Candle(#[from] candle_core::Error),
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error("cannot write {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{0}")]
    Data(String),
    #[error("training diverged at step {0}: the loss is not finite")]
    Diverged(usize),
}

/// One step's figures, reported to the caller (progress bar, CSV).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepReport {
    pub step: usize,
    pub total_steps: usize,
    pub loss: f32,
    pub mse: f32,
    pub coarse: f32,
    pub kl: f32,
    pub adversarial: f32,
    pub discriminator: f32,
    pub refiner: f32,
    pub learning_rate: f64,
    pub sampling: f64,
    pub samples_per_second: f32,
    pub validation: Option<f32>,
    /// Validation L2P-like error as drawn.
    pub validation_drawn: Option<f32>,
    pub drawn: f32,
    pub foot: f32,
    /// The drawn feet's own sliding where they are on the ground.
    pub contact: f32,
    /// The interpolation prior's feature MSE and drawn loss on the same batch.
    pub prior_mse: f32,
    pub prior_drawn: f32,
    /// This report is the interpolation baseline's validation before training, not a step.
    pub baseline: bool,
}

impl StepReport {
    pub const CSV_HEADER: &'static str = "step,loss,mse,coarse,kl,adversarial,discriminator,refiner,learning_rate,scheduled_sampling,samples_per_second,validation,drawn,foot,validation_drawn,prior_mse,prior_drawn,contact";

    pub fn csv(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            self.step,
            self.loss,
            self.mse,
            self.coarse,
            self.kl,
            self.adversarial,
            self.discriminator,
            self.refiner,
            self.learning_rate,
            self.sampling,
            self.samples_per_second,
            self.validation.map_or(String::new(), |v| v.to_string()),
            self.drawn,
            self.foot,
            self.validation_drawn
                .map_or(String::new(), |v| v.to_string()),
            self.prior_mse,
            self.prior_drawn,
            self.contact
        )
    }
}

/// What a training run needs besides the model.
#[derive(Debug)]
pub struct TrainRun<'a> {
    /// The fixed training windows: the periodic autoencoder's, and the generator's unless
    /// `source` draws them afresh.
    pub train: &'a Windows,
    /// Draws every batch of the generator's windows anew (`WindowConfig::redraw`).
    pub source: Option<&'a WindowSource>,
    pub validation: &'a Windows,
    pub config: &'a TrainConfig,
    pub meta: CheckpointMeta,
    pub out: &'a Path,
    pub csv: Option<&'a Path>,
}

fn adam(vars: Vec<candle_core::Var>, lr: f64, weight_decay: f64) -> candle_core::Result<AdamW> {
    AdamW::new(
        vars,
        ParamsAdamW {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay,
        },
    )
}

fn scalar(t: &Tensor) -> candle_core::Result<f32> {
    t.to_dtype(DType::F32)?.to_scalar::<f32>()
}

/// What the generator's losses need besides the batch: the skeleton the motion is drawn with
/// and the joints that carry the feet.
#[derive(Debug, Clone)]
pub struct Objective {
    pub drawn: Option<DrawnSkeleton>,
    /// Foot joints, indices into the network's joints.
    pub feet: Vec<usize>,
    /// The data's position offset scale (foot speeds are measured in it).
    pub position_scale: f32,
    /// (1, 1, J, 3): what each drawn joint's error is divided by on each axis before squaring:
    /// the data's offset scale of that joint and axis, floored at a tenth of the overall scale.
    /// Like L2P's per-joint statistics it weighs a vertical error of the hips or a foot (which
    /// barely move up and down) far above the same error along the floor.
    pub position_std: Tensor,
    pub lambda_drawn: f64,
    pub lambda_foot: f64,
    pub lambda_contact: f64,
    /// `TrainConfig::mean_latent`.
    pub mean_latent: f64,
}

/// A foot moving less than this share of the position scale per frame in the data is planted.
const PLANTED_SPEED: f32 = 0.02;

impl Objective {
    pub fn new(meta: &CheckpointMeta, config: &TrainConfig) -> candle_core::Result<Self> {
        let reduced = meta.joint_map.reduced_skeleton(&meta.skeleton);
        let need_drawn =
            config.lambda_drawn > 0.0 || config.lambda_foot > 0.0 || config.lambda_contact > 0.0;
        Ok(Self {
            // Drawn as the editor draws this model: a model that reaches its limbs is trained
            // and validated with them reaching.
            drawn: if need_drawn && reduced.len() == meta.config.joints {
                let drawn = DrawnSkeleton::new(&reduced, &Device::Cpu)?;
                Some(if meta.config.reach_limbs {
                    drawn.reaching(&reduced, &meta.joint_map.limbs(&meta.skeleton))?
                } else {
                    drawn
                })
            } else {
                None
            },
            feet: meta.joint_map.parts.feet.clone(),
            position_scale: meta.stats.position_scale(),
            position_std: {
                let floor = 0.1 * meta.stats.position_scale();
                let c = crate::encoder::C;
                let std: Vec<f32> = meta
                    .stats
                    .offset_std
                    .chunks_exact(c)
                    .flat_map(|joint| joint[..3].iter().map(|s| s.max(floor)))
                    .collect();
                let joints = std.len() / 3;
                Tensor::from_vec(std, (1, 1, joints, 3), &Device::Cpu)?
            },
            lambda_drawn: config.lambda_drawn,
            lambda_foot: config.lambda_foot,
            lambda_contact: config.lambda_contact,
            mean_latent: config.mean_latent,
        })
    }
}

/// Sliding as the foot-sliding metric counts it (`duet_motion::metrics::foot_sliding`), on the
/// drawn feet themselves: each foot's horizontal speed over `scale`, times its contact weight
/// `clamp(2 - 2^(h / H), 0, 1)` at its own height `h` above `rest`, averaged over the frames
/// where `mask` is 1. `feet` and `velocity` are (rows, frames, feet, 3) in metres, `rest` is
/// (rows, 1, feet, 1). The weight is held constant: the term stops a foot that is on the ground
/// from moving, it does not lift it off the ground to hide the motion.
fn contact_sliding(
    feet: &Tensor,
    velocity: &Tensor,
    rest: &Tensor,
    mask: &Tensor,
    scale: f64,
) -> candle_core::Result<Tensor> {
    // A floor under the speed keeps its square root differentiable at rest.
    const FLOOR: f64 = 1e-4;
    let height = feet.narrow(3, 1, 1)?.broadcast_sub(rest)?.relu()?;
    let contact = (height * (std::f64::consts::LN_2 / f64::from(FOOT_CONTACT_HEIGHT)))?
        .exp()?
        .affine(-1.0, 2.0)?
        .clamp(0f32, 1f32)?
        .detach();
    let horizontal = Tensor::cat(&[velocity.narrow(3, 0, 1)?, velocity.narrow(3, 2, 1)?], 3)?;
    let speed = ((horizontal / scale)?.sqr()?.sum_keepdim(3)? + FLOOR * FLOOR)?
        .sqrt()?
        .affine(1.0, -FLOOR)?;
    let total = (speed * contact)?.broadcast_mul(mask)?.sum_all()?;
    let count = (mask.sum_all()? * feet.dim(2)? as f64)?.maximum(1.0)?;
    total.div(&count)
}

/// Mean of `(a - b)^2` over the entries where `mask` (broadcast to the shape) is 1.
fn masked_mse(a: &Tensor, b: &Tensor, mask: &Tensor) -> candle_core::Result<Tensor> {
    let per_frame = a.dims().iter().skip(2).product::<usize>().max(1) as f64;
    let sq = (a - b)?.sqr()?.broadcast_mul(mask)?.sum_all()?;
    let count = (mask.sum_all()? * per_frame)?.maximum(1.0)?;
    sq.div(&count)
}

/// How a rollout runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Free {
    /// Chunks generated.
    pub steps: usize,
    /// Probability, per window, of feeding back the model's own chunk (1: fully free-running).
    pub sampling: f64,
    /// Dropout on and the latent sampled (training) or not (validation).
    pub train: bool,
    /// Score and feed back the interpolation prior instead of the network's chunk: the
    /// interpolation baseline on the same windows.
    pub prior_only: bool,
}

/// The losses of one rollout step, each a scalar tensor.
#[derive(Debug)]
struct StepLosses {
    features: Tensor,
    /// The same for the interpolation prior alone (no gradient).
    prior_features: Tensor,
    coarse: Tensor,
    drawn: Option<Tensor>,
    prior_drawn: Option<Tensor>,
    foot: Option<Tensor>,
    contact: Option<Tensor>,
    /// L2P-like error as drawn over the scored frames (see [`Rollout::drawn_distance`]).
    drawn_distance: Option<Tensor>,
}

/// Rolls the generator out for `steps` chunks from the batch's context. `sampling` is the
/// probability, drawn per window, of feeding back its own chunk instead of the ground truth (1
/// at validation). Frames past a window's keypose are in no loss: the keypose is reached there,
/// and what follows it belongs to the next keypose.
pub fn rollout(
    model: &Model,
    batch: &Batch,
    norm: &Normaliser,
    objective: &Objective,
    how: Free,
    rng: &mut SplitMix64,
) -> candle_core::Result<Rollout> {
    let Free {
        steps,
        sampling,
        train,
        prior_only,
    } = how;
    let config = &model.config;
    let device = batch.context.device().clone();
    let chunk = config.chunk;
    let rows = 2 * batch.size;
    let mut context = batch.context.clone();
    let mut chunks = Vec::with_capacity(steps);
    let mut losses: Vec<StepLosses> = Vec::with_capacity(steps);
    let mut kl_sum = None::<Tensor>;
    let mut previous_drawn: Option<(Tensor, Tensor)> = None;
    let feet = if objective.feet.is_empty() {
        None
    } else {
        let ids: Vec<u32> = objective.feet.iter().map(|&f| f as u32).collect();
        Some(Tensor::from_vec(ids.clone(), ids.len(), &device)?)
    };
    // Each foot's planted height in each window: its lowest point in the data over the window.
    // Only training uses the contact term, so validation does not compute it.
    let rest = match &feet {
        Some(ids) if train && objective.lambda_contact > 0.0 && objective.drawn.is_some() => {
            let window = Tensor::cat(&[&batch.context, &batch.target], 1)?;
            let heights = norm
                .offsets_to_absolute(&window, &batch.keypose_raw)?
                .narrow(3, 1, 1)?
                .contiguous()?
                .index_select(ids, 2)?;
            Some(heights.min_keepdim(1)?)
        }
        _ => None,
    };
    // One coin per window for the whole rollout, both characters alike (see
    // `TrainConfig::mean_latent`); without a posterior every latent is the prior's already.
    let mean_latent = if train && config.posterior && objective.mean_latent > 0.0 {
        let coins: Vec<f32> = (0..batch.size)
            .map(|_| f32::from(u8::from(f64::from(rng.unit()) < objective.mean_latent)))
            .collect();
        Some(Tensor::from_vec(
            [coins.clone(), coins].concat(),
            (rows, 1),
            &device,
        )?)
    } else {
        None
    };
    // The linear prior's plan for the whole window, from its true context, once.
    let plan = model.generator.plan(
        &batch.context,
        &batch.keypose_raw,
        norm,
        &batch.frames_to_key,
        steps * chunk,
    )?;
    for p in 0..steps {
        let frames_to_key: Vec<f32> = batch
            .frames_to_key
            .iter()
            .map(|f| f - (p * chunk) as f32)
            .collect();
        // Scored frames: up to and including the keypose's.
        let scored: Vec<f32> = frames_to_key
            .iter()
            .flat_map(|&d| (0..chunk).map(move |i| f32::from(u8::from(i as f32 <= d))))
            .collect();
        let mask = Tensor::from_vec(scored, (rows, chunk, 1, 1), &device)?;
        let truth = batch.target.narrow(1, p * chunk, chunk)?;
        let input = crate::inbetween::StepInput {
            context: context.clone(),
            keypose: batch.keypose.clone(),
            keypose_raw: batch.keypose_raw.clone(),
            to_partner: batch.to_partner.clone(),
            frames_to_key,
            // The posterior sees the truth in training only: validation samples the prior.
            truth: train.then(|| truth.clone()),
            mean_latent: mean_latent.clone(),
            plan: plan
                .as_ref()
                .map(|plan| crate::inbetween::plan_window(plan, p * chunk, chunk))
                .transpose()?,
        };
        let noise = if train {
            Some(Tensor::randn(0f32, 1.0, (rows, config.latent), &device)?)
        } else {
            None
        };
        let mut out = model.generator.step(&input, norm, noise.as_ref(), train)?;
        if prior_only {
            out.chunk = out.prior.clone();
        }
        let coarse_truth = Tensor::cat(&[&context, &truth], 1)?;
        let context_mask = Tensor::ones((rows, config.context, 1, 1), DType::F32, &device)?;
        let coarse_mask = Tensor::cat(&[&context_mask, &mask], 1)?;
        let mut step = StepLosses {
            features: masked_mse(&out.chunk, &truth, &mask)?,
            prior_features: masked_mse(&out.prior, &truth, &mask)?.detach(),
            coarse: masked_mse(&out.coarse, &coarse_truth, &coarse_mask)?,
            drawn: None,
            prior_drawn: None,
            foot: None,
            contact: None,
            drawn_distance: None,
        };
        if let Some(drawn) = &objective.drawn {
            let scale = f64::from(objective.position_scale);
            let predicted =
                drawn.positions(&norm.offsets_to_absolute(&out.chunk, &batch.keypose_raw)?)?;
            let actual = norm
                .offsets_to_absolute(&truth, &batch.keypose_raw)?
                .narrow(3, 0, 3)?;
            let std = &objective.position_std;
            step.drawn = Some(masked_mse(
                &predicted.broadcast_div(std)?,
                &actual.broadcast_div(std)?,
                &mask,
            )?);
            // The prior's figures, to tell what the network adds to interpolation.
            let prior =
                drawn.positions(&norm.offsets_to_absolute(&out.prior, &batch.keypose_raw)?)?;
            step.prior_drawn = Some(
                masked_mse(
                    &prior.broadcast_div(std)?,
                    &actual.broadcast_div(std)?,
                    &mask,
                )?
                .detach(),
            );
            // L2P's form: per frame, the norm over every joint and axis of the scaled error.
            let per_frame = (&predicted - &actual)?
                .broadcast_div(std)?
                .sqr()?
                .sum_keepdim(3)?
                .sum_keepdim(2)?
                .sqrt()?
                .broadcast_mul(&mask)?
                .sum_all()?;
            step.drawn_distance = Some(per_frame.div(&mask.sum_all()?.maximum(1.0)?)?);
            let feet_loss = objective.lambda_foot > 0.0 || rest.is_some();
            if let (Some(ids), true) = (&feet, feet_loss) {
                let (pf, af) = (
                    predicted.contiguous()?.index_select(ids, 2)?,
                    actual.contiguous()?.index_select(ids, 2)?,
                );
                // Speeds from the frame before the chunk (the last context frame, or the
                // previous chunk) through the chunk.
                let (pp, ap) = match &previous_drawn {
                    Some((pp, ap)) => (pp.clone(), ap.clone()),
                    None => {
                        let last = context.narrow(1, config.context - 1, 1)?;
                        let abs = norm.offsets_to_absolute(&last, &batch.keypose_raw)?;
                        let first = abs.narrow(3, 0, 3)?.contiguous()?.index_select(ids, 2)?;
                        (first.clone(), first)
                    }
                };
                let pv = (&pf - Tensor::cat(&[&pp, &pf.narrow(1, 0, chunk - 1)?], 1)?)?;
                let av = (&af - Tensor::cat(&[&ap, &af.narrow(1, 0, chunk - 1)?], 1)?)?;
                let planted = av
                    .sqr()?
                    .sum_keepdim(3)?
                    .sqrt()?
                    .lt(PLANTED_SPEED * objective.position_scale)?
                    .to_dtype(DType::F32)?
                    .broadcast_mul(&mask)?;
                if objective.lambda_foot > 0.0 {
                    step.foot = Some(masked_mse(
                        &(&pv / scale)?,
                        &pv.zeros_like()?,
                        &planted.detach(),
                    )?);
                }
                if let Some(rest) = &rest {
                    step.contact = Some(contact_sliding(&pf, &pv, rest, &mask, scale)?);
                }
                previous_drawn = Some((pf.narrow(1, chunk - 1, 1)?, af.narrow(1, chunk - 1, 1)?));
            }
        }
        losses.push(step);
        let kl = match &out.posterior {
            Some((mu_q, logvar_q)) => {
                crate::layers::kl_between(mu_q, logvar_q, &out.mu, &out.logvar)?
            }
            None => kl_divergence(&out.mu, &out.logvar)?,
        };
        kl_sum = Some(match kl_sum {
            Some(k) => (k + kl)?,
            None => kl,
        });
        // Scheduled sampling, one coin per window: both characters of a window feed back the
        // same kind of frames, so their interaction stays consistent.
        let coins: Vec<f32> = (0..batch.size)
            .map(|_| f32::from(u8::from(f64::from(rng.unit()) < sampling)))
            .collect();
        let own = Tensor::from_vec([coins.clone(), coins].concat(), (rows, 1, 1, 1), &device)?;
        let next = (out.chunk.detach().broadcast_mul(&own)?
            + truth.broadcast_mul(&own.affine(-1.0, 1.0)?)?)?;
        let keep = context.dim(1)? - chunk;
        context = Tensor::cat(&[&context.narrow(1, chunk, keep)?, &next], 1)?;
        chunks.push((out.chunk, out.weight));
    }
    let n = steps.max(1) as f64;
    let mean =
        |pick: &dyn Fn(&StepLosses) -> Option<&Tensor>| -> candle_core::Result<Option<Tensor>> {
            let picked: Vec<&Tensor> = losses.iter().filter_map(pick).collect();
            if picked.is_empty() {
                return Ok(None);
            }
            let mut sum = picked[0].clone();
            for t in &picked[1..] {
                sum = (sum + *t)?;
            }
            Ok(Some((sum / picked.len() as f64)?))
        };
    let zero = || Tensor::zeros((), DType::F32, &device);
    let (frames, weights): (Vec<Tensor>, Vec<Tensor>) = chunks.into_iter().unzip();
    Ok(Rollout {
        frames: Tensor::cat(&frames, 1)?,
        weights: Tensor::cat(&weights, 1)?,
        mse: mean(&|l| Some(&l.features))?.map_or_else(zero, Ok)?,
        prior_mse: mean(&|l| Some(&l.prior_features))?.map_or_else(zero, Ok)?,
        prior_drawn: mean(&|l| l.prior_drawn.as_ref())?,
        coarse: mean(&|l| Some(&l.coarse))?.map_or_else(zero, Ok)?,
        kl: (kl_sum.map_or_else(zero, Ok)? / n)?,
        drawn: mean(&|l| l.drawn.as_ref())?,
        foot: mean(&|l| l.foot.as_ref())?,
        contact: mean(&|l| l.contact.as_ref())?,
        drawn_distance: mean(&|l| l.drawn_distance.as_ref())?,
    })
}

/// The generated frames of a rollout and its losses.
#[derive(Debug)]
pub struct Rollout {
    /// (2B, steps * chunk, J, C).
    pub frames: Tensor,
    /// (2B, steps * chunk, 1, 1): the residual weight of every generated frame.
    pub weights: Tensor,
    pub mse: Tensor,
    /// The feature MSE of the interpolation prior alone on the same frames.
    pub prior_mse: Tensor,
    /// The drawn loss of the prior alone.
    pub prior_drawn: Option<Tensor>,
    pub coarse: Tensor,
    pub kl: Tensor,
    /// Drawn joint positions against the data, each joint and axis over its offset scale.
    pub drawn: Option<Tensor>,
    /// Drawn feet's squared speed where the data's are planted, over the squared scale.
    pub foot: Option<Tensor>,
    /// The drawn feet's own sliding (see `contact_sliding`), over the scale.
    pub contact: Option<Tensor>,
    /// The error as drawn in L2P's form: per frame, the norm over all joints and axes of the
    /// error divided by that joint and axis's offset scale; the mean over the scored frames.
    pub drawn_distance: Option<Tensor>,
}

fn sample_indices(rng: &mut SplitMix64, n: usize, batch: usize) -> Vec<usize> {
    (0..batch)
        .map(|_| rng.int(0, n.saturating_sub(1)))
        .collect()
}

/// Pre-trains the periodic autoencoder on ground-truth PJD of the training windows.
pub fn train_pae(
    model: &Model,
    windows: &Windows,
    norm: &Normaliser,
    config: &TrainConfig,
    rng: &mut SplitMix64,
) -> Result<f32, TrainError> {
    let mut opt = adam(model.vars[1].all_vars(), 1e-3, 0.0)?;
    let mut last = f32::NAN;
    for _ in 0..config.pae_steps {
        let batch = make_batch(
            windows,
            &sample_indices(rng, windows.len(), config.batch),
            norm,
            &Device::Cpu,
        )?;
        let context_frames = batch.context.dim(1)?;
        let last_frame = batch.context.narrow(1, context_frames - 1, 1)?;
        let frames = Tensor::cat(
            &[&last_frame, &batch.target.narrow(1, 0, model.pae.frames())?],
            1,
        )?;
        let (a, b) = crate::losses::key_positions(model, &batch, &frames, norm)?;
        let pjd = (crate::periodic::pjd_dynamics(&a, &b)? / f64::from(norm.pjd_std))?;
        let loss = mse(&model.pae.forward(&pjd)?, &pjd)?;
        last = scalar(&loss)?;
        if !last.is_finite() {
            return Err(TrainError::Data(format!(
                "the periodic autoencoder diverged (PJD scale {})",
                norm.pjd_std
            )));
        }
        opt.backward_step(&loss)?;
    }
    Ok(last)
}

/// Validation figures of a full free-running rollout, as at inference.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Validation {
    /// Chunk MSE of the normalised features.
    pub mse: f32,
    /// The L2P-like error as drawn ([`Rollout::drawn_distance`]), where the data has a
    /// skeleton.
    pub drawn: Option<f32>,
}

impl Validation {
    /// What checkpoints are chosen by: the drawn distance, else the feature MSE.
    pub fn score(&self) -> f32 {
        self.drawn.unwrap_or(self.mse)
    }
}

/// At most `n` of the windows' indices, evenly spread (all of them for `n == 0`).
fn spread(len: usize, n: usize) -> Vec<usize> {
    if n == 0 || len <= n {
        (0..len).collect()
    } else {
        (0..n).map(|i| i * len / n).collect()
    }
}

/// A full rollout on the validation windows, feeding back the model's own output as at
/// inference (with `prior_only`, the interpolation prior's, the baseline to beat).
pub fn validate(
    model: &Model,
    windows: &Windows,
    norm: &Normaliser,
    objective: &Objective,
    config: &TrainConfig,
    prior_only: bool,
) -> Result<Validation, TrainError> {
    let mut rng = SplitMix64::new(config.seed ^ 0x5eed);
    let (mut mse, mut drawn, mut count) = (0.0, 0.0, 0usize);
    let mut has_drawn = false;
    let chosen = spread(windows.len(), config.validation_windows);
    for indices in chosen.chunks(config.batch.max(1)) {
        let batch = make_batch(windows, indices, norm, &Device::Cpu)?;
        let how = Free {
            steps: config.rollout,
            sampling: 1.0,
            train: false,
            prior_only,
        };
        let out = rollout(model, &batch, norm, objective, how, &mut rng)?;
        mse += scalar(&out.mse)? * indices.len() as f32;
        if let Some(d) = &out.drawn_distance {
            drawn += scalar(d)? * indices.len() as f32;
            has_drawn = true;
        }
        count += indices.len();
    }
    let n = count.max(1) as f32;
    Ok(if count > 0 {
        Validation {
            mse: mse / n,
            drawn: has_drawn.then_some(drawn / n),
        }
    } else {
        Validation {
            mse: f32::NAN,
            drawn: None,
        }
    })
}

/// Runs `f` on the weights a run scores and keeps: their running average when there is one,
/// else the trained weights themselves.
fn kept_weights<T>(
    average: Option<&WeightAverage>,
    f: impl FnOnce() -> Result<T, TrainError>,
) -> Result<T, TrainError> {
    match average {
        Some(average) => average.with_average(f),
        None => f(),
    }
}

/// Where a run keeps its latest checkpoint, beside the best one at `out`: `NAME.last.safetensors`.
pub fn last_checkpoint(out: &Path) -> PathBuf {
    out.with_extension("last.safetensors")
}

/// Trains from `model`'s current weights for `config.steps` steps after `start_step`.
pub fn train(
    model: &Model,
    run: &mut TrainRun,
    start_step: usize,
    report: &mut dyn FnMut(&StepReport),
) -> Result<TrainState, TrainError> {
    let config = run.config.clone();
    if run.train.is_empty() {
        return Err(TrainError::Data("no training windows".into()));
    }
    let device = Device::Cpu;
    let norm = Normaliser::new(&run.meta.stats, model.config.joints, &device)?;
    let mut rng = SplitMix64::new(config.seed.wrapping_add(start_step as u64));
    let use_gan = model.config.ablation != Ablation::NoGan;
    if start_step == 0 && use_gan {
        train_pae(model, run.train, &norm, &config, &mut rng)?;
    }
    let decay = config.weight_decay;
    let mut gen_opt = adam(model.trained_generator_vars(), config.learning_rate, decay)?;
    let mut disc_opt = adam(model.vars[2].all_vars(), config.learning_rate, 0.0)?;
    let mut ref_opt = adam(model.vars[3].all_vars(), config.learning_rate, decay)?;
    // What is scored and kept as the best: the trained weights, or their running average.
    let mut average = if config.ema > 0.0 {
        let mut vars = model.trained_generator_vars();
        vars.extend(model.vars[3].all_vars());
        Some(WeightAverage::new(vars, config.ema)?)
    } else {
        None
    };
    let mut csv = match run.csv {
        Some(path) => {
            let exists = path.exists() && start_step > 0;
            let file = std::fs::OpenOptions::new()
                .create(true)
                .append(exists)
                .write(true)
                .truncate(!exists)
                .open(path)
                .map_err(|source| TrainError::Io {
                    path: path.to_owned(),
                    source,
                })?;
            let mut file = std::io::BufWriter::new(file);
            if !exists {
                let _ = writeln!(file, "{}", StepReport::CSV_HEADER);
            }
            Some((file, path.to_owned()))
        }
        None => None,
    };
    let started = Instant::now();
    let total = start_step + config.steps;
    let epoch = (run.train.len() / config.batch.max(1)).max(1);
    let mut state = run.meta.state.clone();
    let earlier_seconds = state.wall_seconds;
    let objective = Objective::new(&run.meta, &config)?;
    let baseline = validate(model, run.validation, &norm, &objective, &config, true)?;
    report(&StepReport {
        step: start_step,
        total_steps: start_step + config.steps,
        validation: Some(baseline.mse),
        validation_drawn: baseline.drawn,
        baseline: true,
        ..StepReport::default()
    });
    // A resumed run must beat the best checkpoint of the run it continues.
    let mut best: Option<f32> = if start_step > 0 {
        state.best_score
    } else {
        None
    };
    let last = last_checkpoint(run.out);
    // A fresh run decays from `learning_rate`; a resumed one from where its checkpoint stopped,
    // so resuming never jumps the rate back up. Both end at `final_learning_rate`.
    let first_lr = match state.learning_rate {
        Some(lr) if start_step > 0 => lr,
        _ => config.learning_rate,
    };
    for step in start_step + 1..=total {
        let progress = step as f64 / total.max(1) as f64;
        let own = (step - start_step) as f64 / config.steps.max(1) as f64;
        // Cosine decay of the learning rate over this run's steps; scheduled sampling grows
        // linearly with the whole training's progress.
        let lr = config.final_learning_rate
            + 0.5
                * (first_lr - config.final_learning_rate)
                * (1.0 + (std::f64::consts::PI * own).cos());
        for opt in [&mut gen_opt, &mut disc_opt, &mut ref_opt] {
            opt.set_learning_rate(lr);
        }
        let sampling = config.scheduled_sampling_max * progress;
        let tick = Instant::now();
        let batch = match run.source {
            Some(source) => {
                let drawn = source.draw(&mut rng, config.batch);
                make_batch(
                    &drawn,
                    &(0..drawn.len()).collect::<Vec<_>>(),
                    &norm,
                    &device,
                )?
            }
            None => make_batch(
                run.train,
                &sample_indices(&mut rng, run.train.len(), config.batch),
                &norm,
                &device,
            )?,
        };
        let how = Free {
            steps: config.rollout,
            sampling,
            train: true,
            prior_only: false,
        };
        let out = rollout(model, &batch, &norm, &objective, how, &mut rng)?;
        let mut loss = ((&out.mse * config.lambda_mse)? + (&out.coarse * config.lambda_coarse)?)?;
        loss = (loss + (&out.kl * config.lambda_kl)?)?;
        if let Some(drawn) = &out.drawn {
            loss = (loss + (drawn * config.lambda_drawn)?)?;
        }
        if let Some(foot) = &out.foot {
            loss = (loss + (foot * config.lambda_foot)?)?;
        }
        if let Some(contact) = &out.contact {
            loss = (loss + (contact * config.lambda_contact)?)?;
        }
        let (mut adv_value, mut disc_value) = (0.0, 0.0);
        let judged = model.pae.frames().min(out.frames.dim(1)?);
        let gan = use_gan && judged == model.pae.frames();
        let lambda_adv = config.lambda_adv
            * match config.adversarial_warmup {
                0 => 1.0,
                w => (step as f64 / w as f64).min(1.0),
            };
        let fake = if gan {
            let fake = phase_signal(model, &batch, &out.frames.narrow(1, 0, judged)?, &norm)?;
            let ones = Tensor::ones((batch.size, 1), DType::F32, &device)?;
            let adversarial = bce_with_logits(&model.discriminator.forward(&fake)?, &ones)?;
            adv_value = scalar(&adversarial)?;
            loss = (loss + (adversarial * lambda_adv)?)?;
            Some(fake.detach())
        } else {
            None
        };
        let loss_value = scalar(&loss)?;
        if !loss_value.is_finite() {
            return Err(TrainError::Diverged(step));
        }
        // The generator first: its gradients must see the discriminator it was judged by.
        gen_opt.backward_step(&loss)?;
        if let Some(fake) = fake {
            let real =
                phase_signal(model, &batch, &batch.target.narrow(1, 0, judged)?, &norm)?.detach();
            let ones = Tensor::ones((batch.size, 1), DType::F32, &device)?;
            let zeros = Tensor::zeros((batch.size, 1), DType::F32, &device)?;
            let d_real = bce_with_logits(&model.discriminator.forward(&real)?, &ones)?;
            let d_fake = bce_with_logits(&model.discriminator.forward(&fake)?, &zeros)?;
            let d_loss = ((d_real + d_fake)? * 0.5)?;
            disc_value = scalar(&d_loss)?;
            disc_opt.backward_step(&d_loss)?;
        }
        // The refiner learns to correct the generator's own chunks, where it may move them:
        // every chunk of the rollout in one batch.
        let chunk = model.config.chunk;
        let (rows, frames, j, c) = out.frames.dims4()?;
        let steps = frames / chunk;
        let as_chunks = |t: &Tensor, channels: usize| {
            t.contiguous()?
                .reshape((rows * steps, chunk, t.dim(2)?, channels))
        };
        let generated = as_chunks(&out.frames.detach(), c)?;
        let weight = as_chunks(&out.weights, 1)?;
        let truth = as_chunks(&batch.target.narrow(1, 0, steps * chunk)?, c)?;
        debug_assert_eq!(truth.dim(2)?, j);
        let free = weight.gt(0f32)?.to_dtype(DType::F32)?;
        let refined = model.refiner.forward(&generated, Some(&weight), true)?;
        let ref_loss = masked_mse(&refined, &truth, &free)?;
        let ref_loss_value = scalar(&ref_loss)?;
        ref_opt.backward_step(&ref_loss)?;
        if let Some(average) = &mut average {
            average.update()?;
        }
        let elapsed = tick.elapsed().as_secs_f32().max(1e-6);
        let every = match config.validate_every {
            0 => epoch,
            n => n,
        };
        let validation = if step % every == 0 || step == total {
            let score = || validate(model, run.validation, &norm, &objective, &config, false);
            Some(kept_weights(average.as_ref(), score)?)
        } else {
            None
        };
        let figures = StepReport {
            step,
            total_steps: total,
            loss: loss_value,
            mse: scalar(&out.mse)?,
            coarse: scalar(&out.coarse)?,
            kl: scalar(&out.kl)?,
            adversarial: adv_value,
            discriminator: disc_value,
            refiner: ref_loss_value,
            learning_rate: lr,
            sampling,
            samples_per_second: config.batch as f32 / elapsed,
            validation: validation.map(|v| v.mse),
            validation_drawn: validation.and_then(|v| v.drawn),
            drawn: out.drawn.as_ref().map(scalar).transpose()?.unwrap_or(0.0),
            foot: out.foot.as_ref().map(scalar).transpose()?.unwrap_or(0.0),
            contact: out.contact.as_ref().map(scalar).transpose()?.unwrap_or(0.0),
            prior_mse: scalar(&out.prior_mse)?,
            prior_drawn: out
                .prior_drawn
                .as_ref()
                .map(scalar)
                .transpose()?
                .unwrap_or(0.0),
            baseline: false,
        };
        report(&figures);
        if let Some((file, path)) = &mut csv {
            writeln!(file, "{}", figures.csv()).map_err(|source| TrainError::Io {
                path: path.clone(),
                source,
            })?;
        }
        state.step = step;
        state.wall_seconds = earlier_seconds + started.elapsed().as_secs_f32();
        state.train = config.clone();
        state.learning_rate = Some(lr);
        if let Some(v) = validation {
            state.validation_loss = Some(v.mse);
            state.validation_drawn = v.drawn;
        }
        // `--out` holds the best model on validation, the `.last` file the latest (to resume).
        let improved = validation.is_some_and(|v| best.is_none_or(|b| v.score() < b));
        if let Some(v) = validation.filter(|_| improved) {
            best = Some(v.score());
            state.best_score = best;
            state.best_step = Some(step);
            run.meta.state = state.clone();
            let save = || checkpoint::save(run.out, model, &run.meta).map_err(TrainError::from);
            kept_weights(average.as_ref(), save)?;
        }
        if step % config.checkpoint_every.max(1) == 0 || step == total {
            run.meta.state = state.clone();
            checkpoint::save(&last, model, &run.meta)?;
            if let Some((file, path)) = &mut csv {
                file.flush().map_err(|source| TrainError::Io {
                    path: path.clone(),
                    source,
                })?;
            }
        }
    }
    Ok(state)
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Var;

    /// One row, `frames` frames, one foot: positions at `height` above a rest of 0.1 m, moving
    /// by `step` per frame.
    fn foot(frames: usize, height: f32, step: [f32; 3]) -> (Tensor, Tensor, Tensor) {
        let positions: Vec<f32> = (0..frames)
            .flat_map(|t| {
                let t = t as f32;
                [step[0] * t, 0.1 + height + step[1] * t, step[2] * t]
            })
            .collect();
        let feet = Tensor::from_vec(positions, (1, frames, 1, 3), &Device::Cpu).unwrap();
        let velocity =
            Tensor::from_vec(step.repeat(frames), (1, frames, 1, 3), &Device::Cpu).unwrap();
        let rest = Tensor::from_vec(vec![0.1f32], (1, 1, 1, 1), &Device::Cpu).unwrap();
        (feet, velocity, rest)
    }

    fn sliding(frames: usize, height: f32, step: [f32; 3], mask: &[f32]) -> f32 {
        let (feet, velocity, rest) = foot(frames, height, step);
        let mask = Tensor::from_vec(mask.to_vec(), (1, frames, 1, 1), &Device::Cpu).unwrap();
        let value = contact_sliding(&feet, &velocity, &rest, &mask, 0.5).unwrap();
        value.to_scalar::<f32>().unwrap()
    }

    #[test]
    fn a_planted_foot_slides_at_its_horizontal_speed_over_the_scale() {
        // 3 and 4 cm per frame along the floor is 5 cm, over a scale of 0.5.
        let v = sliding(4, 0.0, [0.03, 0.0, 0.04], &[1.0; 4]);
        assert!((v - 0.1).abs() < 1e-3, "{v}");
    }

    #[test]
    fn the_contact_weight_follows_the_metric_and_ignores_vertical_motion() {
        let half = sliding(4, FOOT_CONTACT_HEIGHT / 2.0, [0.05, 0.0, 0.0], &[1.0; 4]);
        let expected = (2.0 - 0.5f32.exp2()) * 0.1;
        assert!((half - expected).abs() < 1e-3, "{half} against {expected}");
        // Above the contact height a foot is in the air: it may move.
        let lifted = sliding(4, 2.0 * FOOT_CONTACT_HEIGHT, [0.05, 0.0, 0.0], &[1.0; 4]);
        assert!(lifted.abs() < 1e-6, "{lifted}");
        // A foot going straight up does not slide.
        let rising = sliding(1, 0.0, [0.0, 0.004, 0.0], &[1.0]);
        assert!(rising.abs() < 1e-4, "{rising}");
    }

    #[test]
    fn only_the_scored_frames_count() {
        let (feet, velocity, rest) = foot(4, 0.0, [0.05, 0.0, 0.0]);
        // Frames 2 and 3 in the air.
        let lifted = Tensor::cat(
            &[
                feet.narrow(1, 0, 2).unwrap(),
                (feet.narrow(1, 2, 2).unwrap() + 1.0).unwrap(),
            ],
            1,
        )
        .unwrap();
        let all = Tensor::ones((1, 4, 1, 1), DType::F32, &Device::Cpu).unwrap();
        let first =
            Tensor::from_vec(vec![1f32, 1.0, 0.0, 0.0], (1, 4, 1, 1), &Device::Cpu).unwrap();
        let scored = |mask: &Tensor| {
            contact_sliding(&lifted, &velocity, &rest, mask, 0.5)
                .unwrap()
                .to_scalar::<f32>()
                .unwrap()
        };
        assert!((scored(&all) - 0.05).abs() < 1e-3, "{}", scored(&all));
        assert!((scored(&first) - 0.1).abs() < 1e-3, "{}", scored(&first));
    }

    #[test]
    fn the_term_stops_a_planted_foot_instead_of_lifting_it() {
        let (feet, velocity, rest) = foot(2, FOOT_CONTACT_HEIGHT / 2.0, [0.05, 0.0, 0.0]);
        let (feet, velocity) = (
            Var::from_tensor(&feet).unwrap(),
            Var::from_tensor(&velocity).unwrap(),
        );
        let mask = Tensor::ones((1, 2, 1, 1), DType::F32, &Device::Cpu).unwrap();
        let value = contact_sliding(&feet, &velocity, &rest, &mask, 0.5).unwrap();
        let grads = value.backward().unwrap();
        let height = grads
            .get(&feet)
            .map(|g| g.abs().unwrap().sum_all().unwrap());
        let height = height.map_or(0.0, |g| g.to_scalar::<f32>().unwrap());
        assert_eq!(height, 0.0, "the height gets a gradient");
        let speed = grads
            .get(&velocity)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        // Along the motion, positive; nothing vertical.
        assert!(
            speed[0] > 0.1 && speed[1] == 0.0 && speed[3] > 0.1,
            "{speed:?}"
        );
    }
}
