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
        }
    }
}

impl ModelConfig {
    /// Frames the networks see at once: context plus chunk, padded (20 + 10 = 30).
    pub fn window(&self) -> usize {
        self.context + self.chunk
    }

    /// Frames of PJD dynamics judged by the discriminator (P x l = 30).
    pub fn judged_frames(&self, steps: usize) -> usize {
        steps * self.chunk
    }
}

/// How training runs. Defaults follow the paper where it speaks (Adam, lr 1e-4, P = 3) and
/// are chosen for a 2-core CPU where it does not.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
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
    /// Probability of feeding back the model's own output grows linearly to this.
    pub scheduled_sampling_max: f64,
    /// Steps of periodic-autoencoder pre-training on ground-truth PJD.
    pub pae_steps: usize,
    pub checkpoint_every: usize,
    pub seed: u64,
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
            scheduled_sampling_max: 0.5,
            pae_steps: 300,
            checkpoint_every: 250,
            seed: 0,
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
