//! Cross-Space In-Betweening (paper Sec. 4.1): individual in-betweening in each character's
//! keypose space, then interaction modelling in the counterpart's space through a variational
//! latent and FiLM. One set of weights serves both characters: they ride in one batch, rows
//! `0..B` character a and `B..2B` character b, so the partner of row `i` is row `(i + B) % 2B`.

use candle_core::{D, Device, Result, Tensor};
use candle_nn::{Linear, VarBuilder, linear};

use crate::config::{Ablation, ModelConfig, Prior};
use crate::encoder::{C, CoefficientHead, MotionDecoder, MotionEncoder, to_motion};
use crate::layers::Dct;
use crate::linear_prior::LinearPrior;
use crate::normalise::Normaliser;
use crate::space::Rigid;

/// What one step sees. All motion is normalised offsets from the keypose, in the character's
/// own keypose space.
#[derive(Debug, Clone)]
pub struct StepInput {
    /// (2B, context, J, C).
    pub context: Tensor,
    /// (2B, J, C): the keypose's absolute features in its own space, normalised.
    pub keypose: Tensor,
    /// (2B, J, C): the same, not normalised (to rebuild absolute poses).
    pub keypose_raw: Tensor,
    /// Own keypose space -> partner's keypose space, per row.
    pub to_partner: Rigid,
    /// Per row: the keypose's frame counted from the first predicted frame (0: the first
    /// predicted frame is the keypose; negative: the keypose lies behind, and the chunk holds it).
    pub frames_to_key: Vec<f32>,
    /// (2B, chunk, J, C): the true chunk, in training only, for the latent's posterior.
    pub truth: Option<Tensor>,
    /// (2B, 1), with `truth`: 1 where a row's latent is the prior's mean instead of the
    /// posterior's sample (`TrainConfig::mean_latent`); absent, every row samples the posterior.
    pub mean_latent: Option<Tensor>,
    /// With a linear prior: its plan for the segment this step is in, (2B, chunk + 1, J, C) raw
    /// in the keypose's space, the bend at the last known frame and then at each predicted frame
    /// ([`plan_window`] cuts it from [`CrossSpaceInbetweener::plan`]). Absent, the segment
    /// starts at this step and is planned from its context.
    pub plan: Option<Tensor>,
}

/// [`CrossSpaceInbetweener::plan`] with the model's `linear` prior.
fn plan_segment(
    linear: &LinearPrior,
    context: &Tensor,
    keypose_raw: &Tensor,
    norm: &Normaliser,
    frames_to_key: &[f32],
    frames: usize,
) -> Result<Tensor> {
    let t = context.dim(1)?;
    let raw = |frame: usize| {
        norm.offsets_to_absolute(&context.narrow(1, frame, 1)?, keypose_raw)?
            .squeeze(1)
    };
    // Planned from data (or, at inference, from frames already made): no gradient runs through
    // it, and the network's later frames never feed back into it.
    let bend = linear
        .bend(
            &raw(t - 1)?,
            &raw(t - 2)?,
            keypose_raw,
            frames_to_key,
            frames,
        )?
        .detach();
    let last = bend.narrow(1, 0, 1)?.zeros_like()?;
    Tensor::cat(&[&last, &bend], 1)
}

/// The part of a segment's `plan` (from [`CrossSpaceInbetweener::plan`]) that a step `elapsed`
/// frames into the segment reads, (N, chunk + 1, J, C): zero past the plan's end, where the
/// keypose has been reached and the plan bends nothing.
pub fn plan_window(plan: &Tensor, elapsed: usize, chunk: usize) -> Result<Tensor> {
    let (rows, frames, joints, channels) = plan.dims4()?;
    let wanted = chunk + 1;
    let start = elapsed.min(frames);
    let have = (frames - start).min(wanted);
    let mut parts = Vec::with_capacity(2);
    if have > 0 {
        parts.push(plan.narrow(1, start, have)?);
    }
    if have < wanted {
        parts.push(Tensor::zeros(
            (rows, wanted - have, joints, channels),
            plan.dtype(),
            plan.device(),
        )?);
    }
    Tensor::cat(&parts, 1)
}

/// The posterior of the interaction latent (training only): an encoder of the window with the
/// true chunk in it, and its mean and log-variance layers.
#[derive(Debug, Clone)]
struct Posterior {
    encoder: MotionEncoder,
    mu: Linear,
    logvar: Linear,
}

/// Frames of time-to-keypose that map to 1.0 at the network's input.
pub const TIME_SCALE: f32 = 60.0;

/// The time-to-keypose input for `frames` frames left.
pub fn time_input(frames: f32) -> f32 {
    (frames / TIME_SCALE).clamp(0.0, 2.0)
}

/// The largest normalised value an encoder reads and a residual adds (50 standard deviations of
/// the training data). The data never comes near it; a keypose placed 20 m away, or a network
/// fed its own drifting output for thousands of frames, does, and the bound keeps every step's
/// output finite (the modulation multiplies features, so unbounded inputs grow without limit).
pub const INPUT_LIMIT: f32 = 50.0;

/// Frames over which the residual weight falls from 1 to 0 before the keypose's frame.
pub const ARRIVAL_FRAMES: f32 = 10.0;

/// The weight of the network's residual at predicted frame `i` (0-based) for a keypose at
/// `frames_to_key`: 1 until [`ARRIVAL_FRAMES`] before the keypose, then a quarter sine down to
/// exactly 0 at its frame and after it.
pub fn residual_weight(i: f32, frames_to_key: f32) -> f32 {
    let left = frames_to_key - i;
    if left <= 0.0 {
        0.0
    } else {
        (std::f32::consts::FRAC_PI_2 * (left / ARRIVAL_FRAMES).min(1.0)).sin()
    }
}

/// The interpolation prior's blend at predicted frame `i`: the share of the last context
/// frame's offset left (1 at the last context frame, 0 at the keypose and after it).
pub fn prior_blend(i: f32, frames_to_key: f32) -> f32 {
    if i >= frames_to_key {
        0.0
    } else {
        (frames_to_key - i) / (frames_to_key + 1.0)
    }
}

/// The per-row timing of one step as tensors.
#[derive(Debug, Clone)]
struct Timing {
    /// (2B, 1): the time-to-keypose scalar that rides with the keypose.
    scalar: Tensor,
    /// (2B, chunk, 1, 1): [`prior_blend`] of each predicted frame.
    blend: Tensor,
    /// (2B, window, 1, 1): the residual weight, 1 on context frames.
    weight: Tensor,
    /// (2B, window): frames to the keypose of every window frame, over [`TIME_SCALE`].
    frames: Tensor,
}

impl Timing {
    fn new(config: &ModelConfig, frames_to_key: &[f32], device: &Device) -> Result<Self> {
        let rows = frames_to_key.len();
        let (context, chunk, window) = (config.context, config.chunk, config.window());
        let hold = config.prior == Prior::Hold;
        let (mut blend, mut weight, mut frames) = (
            Vec::with_capacity(rows * chunk),
            Vec::with_capacity(rows * window),
            Vec::with_capacity(rows * window),
        );
        for &d in frames_to_key {
            for t in 0..window {
                // Predicted-frame index: negative on the context.
                let i = t as f32 - context as f32;
                frames.push(((d - i) / TIME_SCALE).clamp(-1.0, 3.0));
                weight.push(if hold || t < context {
                    1.0
                } else {
                    residual_weight(i, d)
                });
            }
            blend.extend((0..chunk).map(|i| prior_blend(i as f32, d)));
        }
        let scalar: Vec<f32> = frames_to_key.iter().map(|&d| time_input(d)).collect();
        Ok(Self {
            scalar: Tensor::from_vec(scalar, (rows, 1), device)?,
            blend: Tensor::from_vec(blend, (rows, chunk, 1, 1), device)?,
            weight: Tensor::from_vec(weight, (rows, window, 1, 1), device)?,
            frames: Tensor::from_vec(frames, (rows, window), device)?,
        })
    }
}

/// What one step gives back.
#[derive(Debug, Clone)]
pub struct StepOutput {
    /// Stage 1, (2B, window, J, C): context reconstructed and the next chunk, coarse.
    pub coarse: Tensor,
    /// Stage 2, (2B, window, J, C).
    pub refined_window: Tensor,
    /// The new chunk, (2B, chunk, J, C): the last `chunk` frames of the window.
    pub chunk: Tensor,
    /// The prior the residuals were added to, (2B, chunk, J, C).
    pub prior: Tensor,
    /// The residual weight of the chunk's frames, (2B, chunk, 1, 1): what the refiner's
    /// correction is scaled by.
    pub weight: Tensor,
    /// The latent's prior (from the inputs): what inference samples.
    pub mu: Tensor,
    pub logvar: Tensor,
    /// The latent's posterior mean and log-variance (training with a posterior only).
    pub posterior: Option<(Tensor, Tensor)>,
    /// With a prior blend (`ModelConfig::prior_blend`): the linear prior's own in-between over
    /// the chunk, (2B, chunk, J, C), which the output is blended with after the refiner.
    pub floor: Option<Tensor>,
}

/// The generator G.
#[derive(Debug, Clone)]
pub struct CrossSpaceInbetweener {
    config: ModelConfig,
    encoder: MotionEncoder,
    coarse_head: CoefficientHead,
    relative_encoder: MotionEncoder,
    mu: Linear,
    logvar: Linear,
    film_hidden: Linear,
    film_out: Linear,
    modulated_encoder: MotionEncoder,
    decoder: MotionDecoder,
    posterior: Option<Posterior>,
    /// Fitted, not trained: see [`crate::linear_prior`].
    linear_prior: Option<LinearPrior>,
    dct: Dct,
}

impl CrossSpaceInbetweener {
    pub fn new(vb: VarBuilder, config: &ModelConfig) -> Result<Self> {
        let f = config.hidden;
        Ok(Self {
            encoder: MotionEncoder::new(vb.pp("enc"), config, C + config.time_channels())?,
            coarse_head: CoefficientHead::new(vb.pp("coarse_head"), config)?,
            // Sees this character in the partner's space next to the partner in its own.
            relative_encoder: MotionEncoder::new(
                vb.pp("rel_enc"),
                config,
                2 * C + config.time_channels(),
            )?,
            mu: linear(f, config.latent, vb.pp("mu"))?,
            logvar: linear(f, config.latent, vb.pp("logvar"))?,
            film_hidden: linear(config.latent, f, vb.pp("film.0"))?,
            film_out: linear(f, 2 * f, vb.pp("film.1"))?,
            modulated_encoder: MotionEncoder::new(
                vb.pp("mod_enc"),
                config,
                C + config.time_channels(),
            )?,
            decoder: MotionDecoder::new(vb.pp("dec"), config)?,
            posterior: if config.posterior {
                Some(Posterior {
                    encoder: MotionEncoder::new(
                        vb.pp("post_enc"),
                        config,
                        C + config.time_channels(),
                    )?,
                    mu: linear(f, config.latent, vb.pp("post_mu"))?,
                    logvar: linear(f, config.latent, vb.pp("post_logvar"))?,
                })
            } else {
                None
            },
            linear_prior: (config.linear_prior > 0)
                .then(|| {
                    LinearPrior::new(
                        vb.pp(crate::linear_prior::PREFIX),
                        config.joints,
                        config.linear_prior,
                    )
                })
                .transpose()?,
            dct: Dct::truncated(config.window(), config.kept_coefficients(), vb.device())?,
            config: config.clone(),
        })
    }

    pub fn config(&self) -> &ModelConfig {
        &self.config
    }

    /// The window the residuals are added to: the context, then the prior's future frames.
    /// Returns (window, prior chunk, and with a prior blend the linear prior's own chunk,
    /// which the window then leaves out).
    fn prior(
        &self,
        input: &StepInput,
        norm: &Normaliser,
        timing: &Timing,
    ) -> Result<(Tensor, Tensor, Option<Tensor>)> {
        let context = &input.context;
        let (_, t, _, _) = context.dims4()?;
        let last = context.narrow(1, t - 1, 1)?;
        let future = match self.config.prior {
            // The last frame repeated.
            Prior::Hold => last.repeat((1, self.config.window() - t, 1, 1))?,
            // Offsets from the keypose shrink linearly to 0 at its frame: positions move on a
            // straight line and forward and up vectors blend (normalised when drawn).
            Prior::Interpolation => last.broadcast_mul(&timing.blend)?,
        };
        let bent = match &self.linear_prior {
            Some(linear) => {
                let planned;
                let plan = match &input.plan {
                    Some(plan) => plan,
                    None => {
                        planned = plan_segment(
                            linear,
                            context,
                            &input.keypose_raw,
                            norm,
                            &input.frames_to_key,
                            self.config.chunk,
                        )?;
                        &planned
                    }
                };
                // The plan's bend over this chunk, less the share of its bend at the last known
                // frame that interpolation already carries in `last`: on the plan, the prior
                // is the plan; off it, the difference shrinks linearly to 0 at the keypose.
                let chunk = self.config.chunk;
                let bend = (plan.narrow(1, 1, chunk)?
                    - plan.narrow(1, 0, 1)?.broadcast_mul(&timing.blend)?)?;
                // In the network's units; bounded like every residual.
                let bend = norm.normalise_offset_delta(&bend)?;
                Some((&future + crate::fused::clamp(&bend, -INPUT_LIMIT, INPUT_LIMIT)?)?)
            }
            None => None,
        };
        let (future, floor) = match bent {
            // Blended: the network sees the interpolation it was trained on.
            Some(bent) if self.config.prior_blend > 0.0 => (future, Some(bent)),
            Some(bent) => (bent, None),
            None => (future, None),
        };
        Ok((Tensor::cat(&[context, &future], 1)?, future, floor))
    }

    /// The linear prior's plan for a segment that starts after the last frame of `context`
    /// (2B, context, J, C, normalised), towards `keypose_raw` at `frames_to_key[n]` frames after
    /// the first predicted frame: its bend away from the straight line over `frames` predicted
    /// frames, behind a zero frame for the last known one, (2B, 1 + frames, J, C) raw. `None`
    /// for a model without a linear prior. Steps of the segment read it with [`plan_window`].
    pub fn plan(
        &self,
        context: &Tensor,
        keypose_raw: &Tensor,
        norm: &Normaliser,
        frames_to_key: &[f32],
        frames: usize,
    ) -> Result<Option<Tensor>> {
        self.linear_prior
            .as_ref()
            .map(|linear| plan_segment(linear, context, keypose_raw, norm, frames_to_key, frames))
            .transpose()
    }

    /// Runs `encoder` on `motion` (N, window, J, c) within [`INPUT_LIMIT`], with the per-frame
    /// time channel when the model has one, and `keypose`.
    fn encode(
        &self,
        encoder: &MotionEncoder,
        motion: &Tensor,
        keypose: &Tensor,
        timing: &Timing,
        train: bool,
    ) -> Result<Tensor> {
        let motion = crate::fused::clamp(motion, -INPUT_LIMIT, INPUT_LIMIT)?;
        let time = (self.config.time_channels() > 0).then_some(&timing.frames);
        encoder.forward(&motion, time, keypose, &self.dct, train)
    }

    /// One autoregressive step. `noise`, when given, samples z = mu + eps sigma (training, or
    /// diversity at inference); without it z = mu.
    pub fn step(
        &self,
        input: &StepInput,
        norm: &Normaliser,
        noise: Option<&Tensor>,
        train: bool,
    ) -> Result<StepOutput> {
        let device = input.context.device();
        let timing = Timing::new(&self.config, &input.frames_to_key, device)?;
        let (x, prior, floor) = self.prior(input, norm, &timing)?;
        let residual = |coefficients: &Tensor| -> Result<Tensor> {
            crate::fused::clamp(
                &to_motion(coefficients, &self.dct)?,
                -INPUT_LIMIT,
                INPUT_LIMIT,
            )?
            .broadcast_mul(&timing.weight)
        };
        // The keypose and how long is left to reach it ride along every coefficient.
        let (rows, j, _) = input.keypose.dims3()?;
        let time = timing
            .scalar
            .reshape((rows, 1, 1))?
            .broadcast_as((rows, j, 1))?;
        let keypose = Tensor::cat(&[&input.keypose, &time], 2)?;
        let h = self.encode(&self.encoder, &x, &keypose, &timing, train)?;
        let coarse = (&x + residual(&self.coarse_head.forward(&h)?)?)?;

        let modulated_features =
            self.encode(&self.modulated_encoder, &coarse, &keypose, &timing, train)?;
        let rows = coarse.dim(0)?;
        let half = rows / 2;
        let partner = |t: &Tensor| -> Result<Tensor> {
            Tensor::cat(
                &[&t.narrow(0, half, rows - half)?, &t.narrow(0, 0, half)?],
                0,
            )
        };

        let interaction = self.config.ablation != Ablation::NoInteraction;
        let (relative, relative_key) = if interaction {
            // T: to absolute poses in the own keypose space, then into the partner's space.
            let absolute = norm.offsets_to_absolute(&coarse, &input.keypose_raw)?;
            let in_partner_space = norm.normalise_relative(&input.to_partner.apply(&absolute)?)?;
            let partner_motion = partner(&coarse)?;
            (
                Tensor::cat(&[&in_partner_space, &partner_motion], 3)?,
                partner(&keypose)?,
            )
        } else {
            // The ablation sees only the character itself: no counterpart, no cross-space.
            (Tensor::cat(&[&coarse, &coarse], 3)?, keypose.clone())
        };
        let hr = self.encode(
            &self.relative_encoder,
            &relative,
            &relative_key,
            &timing,
            train,
        )?;
        let pooled = hr.mean(1)?; // (2B, F)
        let mu = crate::layers::dense(&self.mu, &pooled)?;
        let logvar = crate::layers::dense(&self.logvar, &pooled)?.clamp(-8.0, 8.0)?;
        // In training with a posterior, z comes from the encoder that saw the true chunk.
        let posterior = match (&self.posterior, &input.truth) {
            (Some(post), Some(truth)) => {
                let window = Tensor::cat(&[&input.context, truth], 1)?;
                let hq = self.encode(&post.encoder, &window, &keypose, &timing, train)?;
                let pooled = hq.mean(1)?;
                Some((
                    crate::layers::dense(&post.mu, &pooled)?,
                    crate::layers::dense(&post.logvar, &pooled)?.clamp(-8.0, 8.0)?,
                ))
            }
            _ => None,
        };
        let (z_mu, z_logvar) = posterior.as_ref().map_or((&mu, &logvar), |(m, l)| (m, l));
        let z = match noise {
            Some(eps) => (z_mu + eps.broadcast_mul(&(z_logvar * 0.5)?.exp()?)?)?,
            None => z_mu.clone(),
        };
        let z = match (&posterior, &input.mean_latent) {
            (Some(_), Some(on_mean)) => {
                (z.broadcast_mul(&on_mean.affine(-1.0, 1.0)?)? + mu.broadcast_mul(on_mean)?)?
            }
            _ => z,
        };
        let film = crate::layers::dense(
            &self.film_out,
            &self
                .config
                .activation
                .apply(&crate::layers::dense(&self.film_hidden, &z)?)?,
        )?; // (2B, 2F)
        let f = self.config.hidden;
        let gamma = film.narrow(D::Minus1, 0, f)?.unsqueeze(1)?;
        let beta = film.narrow(D::Minus1, f, f)?.unsqueeze(1)?;
        let modulated = if interaction {
            // FiLM: h * gamma + beta, written as h * (1 + gamma) so a fresh layer is the identity.
            crate::fused::broadcast_add(&modulated_features.broadcast_mul(&(gamma + 1.0)?)?, &beta)?
        } else {
            crate::fused::broadcast_add(&modulated_features, &beta)?
        };
        let refined_window = (&coarse + residual(&self.decoder.forward(&modulated, train)?)?)?;
        let (context, chunk) = (self.config.context, self.config.chunk);
        Ok(StepOutput {
            chunk: refined_window.narrow(1, context, chunk)?,
            weight: timing.weight.narrow(1, context, chunk)?,
            coarse,
            refined_window,
            prior,
            mu,
            logvar,
            posterior,
            floor,
        })
    }
}
