//! The motion encoder and decoder of the cross-space in-betweening (paper Sec. 4.1.1): 1D
//! convolutions over each joint's DCT coefficients, then residual graph convolutions over the
//! joints.

use candle_core::{Result, Tensor};
use candle_nn::{Linear, VarBuilder, linear};

use crate::config::ModelConfig;
use crate::layers::{Conv1d, Dct, GraphBlock};

/// Channels per joint of a pose feature (position, forward, up).
pub const C: usize = duet_motion::features::CHANNELS;

/// Enc: (B, T, J, C) motion and (B, J, C + 1) keypose with the time left to reach it -> (B, J, F)
/// joint features, plus the motion's
/// DCT coefficients (B, J, C, T) that heads add their residuals to.
#[derive(Debug, Clone)]
pub struct MotionEncoder {
    conv1: Conv1d,
    conv2: Conv1d,
    project: Linear,
    joint_embedding: Tensor,
    blocks: Vec<GraphBlock>,
    joints: usize,
}

impl MotionEncoder {
    /// `motion_channels` is C for one character's motion, 2C when two motions ride together.
    pub fn new(vb: VarBuilder, config: &ModelConfig, motion_channels: usize) -> Result<Self> {
        let window = config.window();
        let ch = config.conv_channels;
        let after_stride = window.div_ceil(2);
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
        })
    }

    /// Returns (features (B, J, F), coefficients (B, J, C, T)).
    pub fn forward(
        &self,
        motion: &Tensor,
        keypose: &Tensor,
        dct: &Dct,
        train: bool,
    ) -> Result<(Tensor, Tensor)> {
        let (b, t, j, c) = motion.dims4()?;
        let coefficients = dct.forward(&motion.permute((0, 2, 3, 1))?.contiguous()?)?; // (B, J, c, T)
        // Channels last for the convolutions: (B*J, T, c + C), the keypose riding along every
        // coefficient.
        let kc = keypose.dim(2)?;
        let key = keypose
            .reshape((b, j, 1, kc))?
            .broadcast_as((b, j, t, kc))?;
        let x =
            Tensor::cat(&[&coefficients.transpose(2, 3)?, &key], 3)?.reshape((b * j, t, c + kc))?;
        let x = self.conv1.forward(&x)?.gelu()?;
        let x = self.conv2.forward(&x)?.gelu()?; // (B*J, T/2, ch)
        let x = crate::layers::dense(&self.project, &x.flatten_from(1)?)?.reshape((b, j, ()))?; // (B, J, F)
        let mut h = x.broadcast_add(&self.joint_embedding.unsqueeze(0)?)?;
        for block in &self.blocks {
            h = block.forward(&h, train)?;
        }
        debug_assert_eq!(j, self.joints);
        Ok((h, coefficients))
    }
}

/// A head: joint features (B, J, F) -> DCT residuals (B, J, C, T).
#[derive(Debug, Clone)]
pub struct CoefficientHead {
    out: Linear,
    window: usize,
}

impl CoefficientHead {
    pub fn new(vb: VarBuilder, config: &ModelConfig) -> Result<Self> {
        let window = config.window();
        // Start near zero: a fresh head predicts "no change", a good first guess.
        let out = small_linear(vb.pp("out"), config.hidden, C * window)?;
        Ok(Self { out, window })
    }

    pub fn forward(&self, h: &Tensor) -> Result<Tensor> {
        let (b, j, _) = h.dims3()?;
        crate::layers::dense(&self.out, h)?.reshape((b, j, C, self.window))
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

/// Coefficients (B, J, C, T) back to motion (B, T, J, C).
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
            )
        })
        .collect()
}
