//! The motion encoder and decoder of the cross-space in-betweening (paper Sec. 4.1.1): 1D
//! convolutions over each joint's DCT coefficients, then residual graph convolutions over the
//! joints.

use candle_core::{Result, Tensor};
use candle_nn::{Linear, VarBuilder, linear};

use crate::config::{Activation, ModelConfig};
use crate::layers::{Conv1d, Dct, GraphBlock};

/// Channels per joint of a pose feature (position, forward, up).
pub const C: usize = duet_motion::features::CHANNELS;

/// Enc: (B, T, J, c) motion (with any per-frame channels riding along) and (B, J, C + 1) keypose
/// with the time left to reach it -> (B, J, F) joint features. The convolutions run over the
/// motion's lowest DCT coefficients.
#[derive(Debug, Clone)]
pub struct MotionEncoder {
    conv1: Conv1d,
    conv2: Conv1d,
    project: Linear,
    joint_embedding: Tensor,
    blocks: Vec<GraphBlock>,
    joints: usize,
    activation: Activation,
}

impl MotionEncoder {
    /// `motion_channels` counts every per-frame channel the encoder reads: C for one character's
    /// motion, 2C when two motions ride together, plus [`ModelConfig::time_channels`].
    pub fn new(vb: VarBuilder, config: &ModelConfig, motion_channels: usize) -> Result<Self> {
        let ch = config.conv_channels;
        let after_stride = config.kept_coefficients().div_ceil(2);
        let blocks = graph_blocks(&vb, config, config.gcn_blocks, config.hidden)?;
        Ok(Self {
            // The keypose's own features ride along every coefficient as extra channels.
            conv1: Conv1d::new(vb.pp("conv1"), motion_channels + C + 1, ch, 3, 1, 1)?,
            conv2: Conv1d::new(vb.pp("conv2"), ch, ch, 3, 1, 2)?,
            project: linear(ch * after_stride, config.hidden, vb.pp("project"))?,
            joint_embedding: vb.get_with_hints(
                (config.joints, config.hidden),
                "joint_embedding",
                candle_nn::Init::Randn {
                    mean: 0.0,
                    stdev: 0.02,
                },
            )?,
            blocks,
            joints: config.joints,
            activation: config.activation,
        })
    }

    /// Joint features (B, J, F) of `motion` (B, T, J, c).
    pub fn forward(
        &self,
        motion: &Tensor,
        keypose: &Tensor,
        dct: &Dct,
        train: bool,
    ) -> Result<Tensor> {
        let (b, _, j, c) = motion.dims4()?;
        let coefficients = dct.forward(&motion.permute((0, 2, 3, 1))?.contiguous()?)?; // (B, J, c, K)
        let t = dct.kept();
        // Channels last for the convolutions: (B*J, T, c + C), the keypose riding along every
        // coefficient.
        let kc = keypose.dim(2)?;
        let key = keypose
            .reshape((b, j, 1, kc))?
            .broadcast_as((b, j, t, kc))?;
        let x =
            Tensor::cat(&[&coefficients.transpose(2, 3)?, &key], 3)?.reshape((b * j, t, c + kc))?;
        let act = self.activation;
        let x = act.apply(&self.conv1.forward(&x)?)?;
        let x = act.apply(&self.conv2.forward(&x)?)?; // (B*J, K/2, ch)
        let x = crate::layers::dense(&self.project, &x.flatten_from(1)?)?.reshape((b, j, ()))?; // (B, J, F)
        let mut h = x.broadcast_add(&self.joint_embedding.unsqueeze(0)?)?;
        for block in &self.blocks {
            h = block.forward(&h, train)?;
        }
        debug_assert_eq!(j, self.joints);
        Ok(h)
    }
}

/// A head: joint features (B, J, F) -> DCT residuals (B, J, C, K) of the kept coefficients.
#[derive(Debug, Clone)]
pub struct CoefficientHead {
    out: Linear,
    coefficients: usize,
}

impl CoefficientHead {
    pub fn new(vb: VarBuilder, config: &ModelConfig) -> Result<Self> {
        let coefficients = config.kept_coefficients();
        // Start near zero: a fresh head predicts "no change" from the prior.
        let out = small_linear(vb.pp("out"), config.hidden, C * coefficients)?;
        Ok(Self { out, coefficients })
    }

    pub fn forward(&self, h: &Tensor) -> Result<Tensor> {
        let (b, j, _) = h.dims3()?;
        crate::layers::dense(&self.out, h)?.reshape((b, j, C, self.coefficients))
    }
}

/// Dec: residual graph blocks over modulated features, then a head.
#[derive(Debug, Clone)]
pub struct MotionDecoder {
    blocks: Vec<GraphBlock>,
    head: CoefficientHead,
}

impl MotionDecoder {
    pub fn new(vb: VarBuilder, config: &ModelConfig) -> Result<Self> {
        let blocks = graph_blocks(&vb, config, config.gcn_blocks, config.hidden)?;
        Ok(Self {
            blocks,
            head: CoefficientHead::new(vb.pp("head"), config)?,
        })
    }

    pub fn forward(&self, h: &Tensor, train: bool) -> Result<Tensor> {
        let mut h = h.clone();
        for block in &self.blocks {
            h = block.forward(&h, train)?;
        }
        self.head.forward(&h)
    }
}

/// Coefficients (B, J, C, K) back to motion (B, T, J, C).
pub fn to_motion(coefficients: &Tensor, dct: &Dct) -> Result<Tensor> {
    dct.inverse(coefficients)?
        .permute((0, 3, 1, 2))?
        .contiguous()
}

/// A linear layer whose weights start small (std 0.01) and bias at zero: a residual head that
/// begins as the identity. The variables themselves are initialised so, so they train and load.
pub fn small_linear(vb: VarBuilder, inputs: usize, outputs: usize) -> Result<Linear> {
    let weight = vb.get_with_hints(
        (outputs, inputs),
        "weight",
        candle_nn::Init::Randn {
            mean: 0.0,
            stdev: 0.01,
        },
    )?;
    let bias = vb.get_with_hints(outputs, "bias", candle_nn::Init::Const(0.0))?;
    Ok(Linear::new(weight, Some(bias)))
}

/// `count` residual graph blocks of `width`, named `gcn.0`, `gcn.1`, ...
pub fn graph_blocks(
    vb: &VarBuilder,
    config: &ModelConfig,
    count: usize,
    width: usize,
) -> Result<Vec<GraphBlock>> {
    (0..count)
        .map(|i| {
            GraphBlock::new(
                vb.pp(format!("gcn.{i}")),
                &config.parents,
                width,
                config.dropout,
                config.activation,
            )
        })
        .collect()
}
