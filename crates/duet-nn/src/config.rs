//! Every size of the networks lives here, and is stored in each checkpoint.

use serde::{Deserialize, Serialize};

/// Which part of the method to leave out (the paper's ablation table).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Ablation {
    #[default]
    None,
    /// No cross-space transform and no FiLM: each character is in-betweened alone.
    NoInteraction,
    /// No interaction discriminator (no adversarial loss).
    NoGan,
    /// No motion refiner at inference.
    NoRefiner,
}

impl Ablation {
    pub fn name(self) -> &'static str {
        match self {
            Ablation::None => "none",
            Ablation::NoInteraction => "no-interaction",
            Ablation::NoGan => "no-gan",
            Ablation::NoRefiner => "no-refiner",
        }
    }
}

/// What the future frames of the window hold before the network adds its residuals.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Prior {
    /// The last context frame repeated (zero velocity): the first models' prior, kept so their
    /// checkpoints still load. Residuals are free at every frame.
    Hold,
    /// Interpolation from the last context frame to the keypose at its frame; residuals are
    /// weighted to vanish there, so the keypose's frame is the keypose by construction.
    #[default]
    Interpolation,
}

impl Prior {
    /// The prior of checkpoints written before the field existed.
    fn legacy() -> Self {
        Prior::Hold
    }
}

/// The nonlinearity of the encoders, decoder, refiner and FiLM.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Activation {
    /// What the first models used; its CPU kernel costs an `erf` per element.
    Gelu,
    /// A quarter of GELU's cost per element on the CPU, with no measurable loss of quality
    /// (docs/RESULTS.md).
    #[default]
    Relu,
}

impl Activation {
    fn legacy() -> Self {
        Activation::Gelu
    }

    pub fn apply(self, x: &candle_core::Tensor) -> candle_core::Result<candle_core::Tensor> {
        match self {
            Activation::Gelu => x.gelu(),
            Activation::Relu => crate::fused::relu(x),
        }
    }
}

/// Sizes of the networks. `joints` and the skeleton edges come from the data set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ModelConfig {
    /// Joints the network sees (J).
    pub joints: usize,
    /// Parent of each joint within the network's joints (the graph's initial edges).
    pub parents: Vec<Option<usize>>,
    /// Context frames (T = 20).
    pub context: usize,
    /// Frames predicted per step (l = 10).
    pub chunk: usize,
    /// Per-joint feature width of the encoders and decoder.
    pub hidden: usize,
    /// Channels of the 1D convolutions over DCT coefficients.
    pub conv_channels: usize,
    /// Residual graph-convolution blocks per encoder and in the decoder.
    pub gcn_blocks: usize,
    /// Interaction latent (z) width.
    pub latent: usize,
    pub dropout: f32,
    /// Key joints for pairwise distances, indices into the network's joints.
    pub key_joints: Vec<usize>,
    /// Periodic autoencoder phase channels (C_phi = 15).
    pub phase_channels: usize,
    /// Hidden width of the discriminator.
    pub discriminator_hidden: usize,
    /// Per-joint width of the motion refiner.
    pub refiner_hidden: usize,
    pub ablation: Ablation,
    /// Checkpoints without the field are the first models: zero-velocity prior.
    #[serde(default = "Prior::legacy")]
    pub prior: Prior,
    #[serde(default = "Activation::legacy")]
    pub activation: Activation,
    /// DCT coefficients of the window the encoders read and the heads write (the lowest ones);
    /// 0 keeps all of them (the first models).
    #[serde(default)]
    pub coefficients: usize,
    /// Train the interaction latent as a conditional VAE: a posterior encoder sees the true
    /// chunk during training and the inputs' own (prior) estimate is pulled towards it by the
    /// KL term, so sampled z carry what differs between plausible futures. Inference samples
    /// the prior either way. Off in every checkpoint written before it existed.
    #[serde(default)]
    pub posterior: bool,
    /// Every graph block also mixes the mean of all joints' features into each joint (a
    /// whole-body term next to the skeleton's edges). Off in checkpoints written before it.
    #[serde(default)]
    pub global_mixing: bool,
    /// Draw the arms and legs onto the network's own hand, foot, elbow and knee positions
    /// (`duet_motion::reach`) instead of from rotations alone. Not a part of the network: it
    /// says how its output is drawn, chosen per checkpoint on the validation takes (`duet
    /// drawing`). Off in checkpoints written before it.
    #[serde(default)]
    pub reach_limbs: bool,
    /// Rank of the learned linear prior under the interpolation prior's residuals
    /// ([`crate::linear_prior`]); 0, as in checkpoints written before it, has none.
    #[serde(default)]
    pub linear_prior: usize,
    /// With a linear prior: its share of every frame the model puts out, the network's frames
    /// the rest. Above 0 the network runs on plain interpolation, as a network trained without
    /// the prior does, and its mean in-between is blended with the prior's own (the
    /// interpolation bent by the prior) after the refiner: two predictors that make different
    /// errors, averaged (`duet blend` attaches a fitted prior to a trained model). A sampled
    /// latent's departure from the mean is kept whole. 0, as in every checkpoint written
    /// before it, puts the bend under the network's residuals instead.
    #[serde(default)]
    pub prior_blend: f32,
}

impl Default for ModelConfig {
    fn default() -> Self {
        Self {
            joints: 0,
            parents: Vec::new(),
            context: 20,
            chunk: 10,
            hidden: 64,
            conv_channels: 16,
            gcn_blocks: 2,
            latent: 32,
            dropout: 0.1,
            key_joints: Vec::new(),
            phase_channels: 15,
            discriminator_hidden: 32,
            refiner_hidden: 48,
            ablation: Ablation::None,
            prior: Prior::Interpolation,
            activation: Activation::Relu,
            coefficients: 16,
            posterior: false,
            global_mixing: false,
            reach_limbs: false,
            linear_prior: 0,
            prior_blend: 0.0,
        }
    }
}

impl ModelConfig {
    /// Frames the networks see at once: context plus chunk, padded (20 + 10 = 30).
    pub fn window(&self) -> usize {
        self.context + self.chunk
    }

    /// DCT coefficients the encoders read and the heads write.
    pub fn kept_coefficients(&self) -> usize {
        match self.coefficients {
            0 => self.window(),
            k => k.min(self.window()),
        }
    }

    /// Extra per-frame channels the encoders read next to the motion: the time to the keypose
    /// (none for the first models).
    pub fn time_channels(&self) -> usize {
        match self.prior {
            Prior::Hold => 0,
            Prior::Interpolation => 1,
        }
    }

    /// Frames of PJD dynamics judged by the discriminator (P x l = 30).
    pub fn judged_frames(&self, steps: usize) -> usize {
        steps * self.chunk
    }
}

/// How training runs. Defaults follow the paper where it speaks (Adam, lr 1e-4, P = 3) and
/// are chosen for a 2-core CPU where it does not.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    pub steps: usize,
    pub batch: usize,
    /// The paper's Adam learning rate is 1e-4 over 100 epochs; we train for minutes, not
    /// days, so we start higher and decay.
    pub learning_rate: f64,
    pub final_learning_rate: f64,
    /// Autoregressive steps per sample (P = 3).
    pub rollout: usize,
    pub lambda_mse: f64,
    /// Weight of the coarse (stage 1) prediction's own error.
    pub lambda_coarse: f64,
    pub lambda_kl: f64,
    pub lambda_adv: f64,
    /// Weight of the joint positions as drawn (forward kinematics from the predicted rotations),
    /// over the squared position scale of the data.
    pub lambda_drawn: f64,
    /// Weight of the drawn feet's speed on the frames where the data's feet are planted.
    pub lambda_foot: f64,
    /// Weight of the drawn feet's own sliding, counted as the foot-sliding metric counts it:
    /// each foot's horizontal speed times its contact weight at its own drawn height, wherever
    /// that is (the foot term above only sees the frames where the data's feet are planted).
    /// 0 (every run before it) is off.
    pub lambda_contact: f64,
    /// The adversarial weight grows linearly from 0 to `lambda_adv` over these steps, so the
    /// discriminator judges motion that is already near the data.
    pub adversarial_warmup: usize,
    /// Probability of feeding back the model's own output, drawn per window, grows linearly to
    /// this (1: training ends fully free-running, as inference is).
    pub scheduled_sampling_max: f64,
    /// Steps of periodic-autoencoder pre-training on ground-truth PJD.
    pub pae_steps: usize,
    pub checkpoint_every: usize,
    /// Steps between validations (0: once per pass over the training windows). The checkpoint
    /// at `--out` is the one with the best validation error as drawn.
    pub validate_every: usize,
    /// At most this many validation windows, evenly spread (0: all).
    pub validation_windows: usize,
    pub seed: u64,
    /// Decoupled (AdamW) weight decay of the generator and the refiner: each step multiplies
    /// their weights by `1 - learning_rate * weight_decay`. 0 (the first runs) is plain Adam.
    pub weight_decay: f64,
    /// Exponential moving average of the generator's and refiner's weights with this decay per
    /// step (0: off, as in the first runs). When on, validation scores the averaged weights and
    /// the best checkpoint holds them; the `.last` checkpoint keeps the raw weights a resumed run
    /// continues from (its average starts afresh from them).
    pub ema: f64,
    /// With a posterior (`ModelConfig::posterior`): the probability, per training window, that
    /// both characters run on the prior's mean latent instead of the posterior's sample, so
    /// that the mean, which the editor shows until the user samples and which L2P scores,
    /// learns the best single guess while sampled latents still carry the future's variety.
    /// 0 (every run before it) always samples the posterior.
    pub mean_latent: f64,
    /// With a linear prior (`ModelConfig::linear_prior`): the least ridge penalty its fit may
    /// choose. At inference the prior plans from frames the network made, off the data it was
    /// fitted on, and a weakly penalised map amplifies what it has not seen: when it re-planned
    /// at every step, the sparring fit's own choice (1e-3) fed a 50-step run back into itself
    /// until every value hit its bound.
    pub linear_prior_penalty: f64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            steps: 1500,
            batch: 32,
            learning_rate: 1e-3,
            final_learning_rate: 1e-4,
            rollout: 3,
            lambda_mse: 1.0,
            lambda_coarse: 0.5,
            lambda_kl: 1e-3,
            lambda_adv: 0.05,
            lambda_drawn: 1.0,
            lambda_foot: 0.5,
            lambda_contact: 0.0,
            adversarial_warmup: 0,
            scheduled_sampling_max: 0.5,
            pae_steps: 300,
            checkpoint_every: 250,
            validate_every: 0,
            validation_windows: 0,
            seed: 0,
            weight_decay: 0.0,
            ema: 0.0,
            mean_latent: 0.0,
            linear_prior_penalty: 0.1,
        }
    }
}

impl ModelConfig {
    /// The default sizes for a data set's joints: the graph from its parents, the key joints
    /// for pairwise distances from its body parts (hips, head, hands, feet).
    pub fn for_joint_map(map: &duet_data::JointMap) -> Self {
        let mut key_joints = vec![map.body.hips];
        key_joints.extend(map.parts.head.first());
        key_joints.extend(&map.parts.hands);
        // Ankles rather than toes: one joint per foot.
        key_joints.extend(
            map.parts
                .feet
                .iter()
                .step_by(map.parts.feet.len().div_ceil(2).max(1))
                .take(2),
        );
        key_joints.sort_unstable();
        key_joints.dedup();
        Self {
            joints: map.len(),
            parents: map.parents.clone(),
            key_joints,
            ..Self::default()
        }
    }
}

/// A configuration value out of the range duet trains and runs with.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("{field} is {value}; it must be {range}")]
pub struct ConfigError {
    pub field: &'static str,
    pub value: String,
    pub range: String,
}

/// Checks that `value` lies in `lo..=hi`.
fn in_range<T>(field: &'static str, value: T, lo: T, hi: T) -> Result<(), ConfigError>
where
    T: PartialOrd + std::fmt::Display + Copy,
{
    // Written so that a NaN fails too.
    if value >= lo && value <= hi {
        Ok(())
    } else {
        Err(ConfigError {
            field,
            value: value.to_string(),
            range: format!("from {lo} to {hi}"),
        })
    }
}

impl ModelConfig {
    /// The largest sizes a configuration may ask for: a model within them allocates a few
    /// hundred megabytes at most, whatever a checkpoint's metadata claims.
    pub const MAX_WIDTH: usize = 2048;
    pub const MAX_FRAMES: usize = 1024;
    pub const MAX_BLOCKS: usize = 16;
    /// The largest rank of the linear prior (its factors grow with it and the joints).
    pub const MAX_PRIOR_RANK: usize = 512;

    /// Refuses sizes that are zero, out of range, or inconsistent (a parent or key joint past
    /// the joints), before anything is allocated from them.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let w = Self::MAX_WIDTH;
        in_range("joints", self.joints, 2, duet_motion::budget::MAX_JOINTS)?;
        in_range("context", self.context, 2, Self::MAX_FRAMES)?;
        in_range("chunk", self.chunk, 1, Self::MAX_FRAMES)?;
        in_range("hidden", self.hidden, 1, w)?;
        in_range("conv_channels", self.conv_channels, 1, w)?;
        in_range("gcn_blocks", self.gcn_blocks, 0, Self::MAX_BLOCKS)?;
        in_range("latent", self.latent, 1, w)?;
        in_range("dropout", self.dropout, 0.0, 0.9)?;
        in_range("phase_channels", self.phase_channels, 1, 256)?;
        in_range("discriminator_hidden", self.discriminator_hidden, 1, w)?;
        in_range("refiner_hidden", self.refiner_hidden, 1, w)?;
        in_range("coefficients", self.coefficients, 0, self.window())?;
        in_range("linear_prior", self.linear_prior, 0, Self::MAX_PRIOR_RANK)?;
        in_range("prior_blend", self.prior_blend, 0.0, 1.0)?;
        if self.prior_blend > 0.0 && self.linear_prior == 0 {
            return Err(ConfigError {
                field: "prior_blend",
                value: self.prior_blend.to_string(),
                range: "0 without a linear prior".into(),
            });
        }
        if self.linear_prior > 0 && self.prior != Prior::Interpolation {
            return Err(ConfigError {
                field: "linear_prior",
                value: self.linear_prior.to_string(),
                range: "0 unless the prior is interpolation".into(),
            });
        }
        if self.parents.len() != self.joints {
            return Err(ConfigError {
                field: "parents",
                value: format!("{} entries", self.parents.len()),
                range: format!("one per joint ({})", self.joints),
            });
        }
        let last = self.joints - 1;
        for (j, p) in self.parents.iter().enumerate() {
            if let Some(p) = *p {
                in_range("a parent index", p, 0, last)?;
                if p >= j {
                    return Err(ConfigError {
                        field: "parents",
                        value: format!("{p} for joint {j}"),
                        range: "an earlier joint".into(),
                    });
                }
            }
        }
        if self.key_joints.is_empty() {
            return Err(ConfigError {
                field: "key_joints",
                value: "empty".into(),
                range: "at least one joint".into(),
            });
        }
        for &k in &self.key_joints {
            in_range("a key joint index", k, 0, last)?;
        }
        Ok(())
    }
}

impl TrainConfig {
    /// Refuses values that would train nothing, divide by zero, or allocate without bound.
    pub fn validate(&self) -> Result<(), ConfigError> {
        in_range("steps", self.steps, 1, 10_000_000)?;
        in_range("batch", self.batch, 1, 1024)?;
        in_range("learning_rate", self.learning_rate, 1e-9, 1.0)?;
        in_range("final_learning_rate", self.final_learning_rate, 0.0, 1.0)?;
        in_range("rollout", self.rollout, 1, 64)?;
        for (field, v) in [
            ("lambda_mse", self.lambda_mse),
            ("lambda_coarse", self.lambda_coarse),
            ("lambda_kl", self.lambda_kl),
            ("lambda_adv", self.lambda_adv),
            ("lambda_drawn", self.lambda_drawn),
            ("lambda_foot", self.lambda_foot),
            ("lambda_contact", self.lambda_contact),
        ] {
            in_range(field, v, 0.0, 1e6)?;
        }
        in_range(
            "scheduled_sampling_max",
            self.scheduled_sampling_max,
            0.0,
            1.0,
        )?;
        in_range("pae_steps", self.pae_steps, 0, 10_000_000)?;
        in_range("checkpoint_every", self.checkpoint_every, 1, 10_000_000)?;
        in_range("validate_every", self.validate_every, 0, 10_000_000)?;
        in_range("validation_windows", self.validation_windows, 0, 100_000)?;
        in_range("weight_decay", self.weight_decay, 0.0, 100.0)?;
        // Below 1, so the average moves; 0 turns it off.
        in_range("ema", self.ema, 0.0, 0.9999)?;
        in_range("mean_latent", self.mean_latent, 0.0, 1.0)?;
        in_range("linear_prior_penalty", self.linear_prior_penalty, 0.0, 1e6)?;
        Ok(())
    }
}
