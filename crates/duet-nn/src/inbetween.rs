//! Cross-Space In-Betweening (paper Sec. 4.1): individual in-betweening in each character's
//! keypose space, then interaction modelling in the counterpart's space through a variational
//! latent and FiLM. One set of weights serves both characters: they ride in one batch, rows
//! `0..B` character a and `B..2B` character b, so the partner of row `i` is row `(i + B) % 2B`.

use candle_core::{D, Result, Tensor};
use candle_nn::{Linear, VarBuilder, linear};

use crate::config::{Ablation, ModelConfig};
use crate::encoder::{C, CoefficientHead, MotionDecoder, MotionEncoder, to_motion};
use crate::layers::Dct;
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
    /// (2B, 1): frames from the first predicted frame to the keypose, over [`TIME_SCALE`].
    pub time_to_key: Tensor,
}

/// Frames of time-to-keypose that map to 1.0 at the network's input.
pub const TIME_SCALE: f32 = 60.0;

/// The time-to-keypose input for `frames` frames left.
pub fn time_input(frames: f32) -> f32 {
    (frames / TIME_SCALE).clamp(0.0, 2.0)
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
    pub mu: Tensor,
    pub logvar: Tensor,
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
    dct: Dct,
}

impl CrossSpaceInbetweener {
    pub fn new(vb: VarBuilder, config: &ModelConfig) -> Result<Self> {
        let f = config.hidden;
        Ok(Self {
            encoder: MotionEncoder::new(vb.pp("enc"), config, C)?,
            coarse_head: CoefficientHead::new(vb.pp("coarse_head"), config)?,
            // Sees this character in the partner's space next to the partner in its own.
            relative_encoder: MotionEncoder::new(vb.pp("rel_enc"), config, 2 * C)?,
            mu: linear(f, config.latent, vb.pp("mu"))?,
            logvar: linear(f, config.latent, vb.pp("logvar"))?,
            film_hidden: linear(config.latent, f, vb.pp("film.0"))?,
            film_out: linear(f, 2 * f, vb.pp("film.1"))?,
            modulated_encoder: MotionEncoder::new(vb.pp("mod_enc"), config, C)?,
            decoder: MotionDecoder::new(vb.pp("dec"), config)?,
            dct: Dct::new(config.window(), vb.device())?,
            config: config.clone(),
        })
    }

    pub fn config(&self) -> &ModelConfig {
        &self.config
    }

    /// Pads the context to the window by repeating its last frame.
    fn pad(&self, context: &Tensor) -> Result<Tensor> {
        let (_, t, _, _) = context.dims4()?;
        let last = context.narrow(1, t - 1, 1)?;
        let repeats = self.config.window() - t;
        let tail = last.repeat((1, repeats, 1, 1))?;
        Tensor::cat(&[context, &tail], 1)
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
        let x = self.pad(&input.context)?;
        // The keypose and how long is left to reach it ride along every coefficient.
        let (rows, j, _) = input.keypose.dims3()?;
        let time = input
            .time_to_key
            .reshape((rows, 1, 1))?
            .broadcast_as((rows, j, 1))?;
        let keypose = Tensor::cat(&[&input.keypose, &time], 2)?;
        let (h, coefficients) = self.encoder.forward(&x, &keypose, &self.dct, train)?;
        let coarse = to_motion(&(coefficients + self.coarse_head.forward(&h)?)?, &self.dct)?;

        let (modulated_features, coarse_coefficients) = self
            .modulated_encoder
            .forward(&coarse, &keypose, &self.dct, train)?;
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
        let (hr, _) = self
            .relative_encoder
            .forward(&relative, &relative_key, &self.dct, train)?;
        let pooled = hr.mean(1)?; // (2B, F)
        let mu = crate::layers::dense(&self.mu, &pooled)?;
        let logvar = crate::layers::dense(&self.logvar, &pooled)?.clamp(-8.0, 8.0)?;
        let z = match noise {
            Some(eps) => (&mu + eps.broadcast_mul(&(&logvar * 0.5)?.exp()?)?)?,
            None => mu.clone(),
        };
        let film = crate::layers::dense(
            &self.film_out,
            &crate::layers::dense(&self.film_hidden, &z)?.gelu()?,
        )?; // (2B, 2F)
        let f = self.config.hidden;
        let gamma = film.narrow(D::Minus1, 0, f)?.unsqueeze(1)?;
        let beta = film.narrow(D::Minus1, f, f)?.unsqueeze(1)?;
        let modulated = if interaction {
            // FiLM: h * gamma + beta, written as h * (1 + gamma) so a fresh layer is the identity.
            modulated_features
                .broadcast_mul(&(gamma + 1.0)?)?
                .broadcast_add(&beta)?
        } else {
            modulated_features.broadcast_add(&beta)?
        };
        let refined_window = to_motion(
            &(coarse_coefficients + self.decoder.forward(&modulated, train)?)?,
            &self.dct,
        )?;
        let chunk = refined_window.narrow(1, self.config.context, self.config.chunk)?;
        Ok(StepOutput {
            coarse,
            refined_window,
            chunk,
            mu,
            logvar,
        })
    }
}
