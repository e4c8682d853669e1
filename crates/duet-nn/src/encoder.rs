//! The motion encoder and decoder of the cross-space in-betweening (paper Sec. 4.1.1): 1D
//! convolutions over each joint's DCT coefficients, then residual graph convolutions over the
//! joints.

use candle_core::{Result, Tensor};
use candle_nn::{Linear, VarBuilder, linear};

use crate::config::{Activation, ModelConfig};
use crate::fused;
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

    /// Joint features (B, J, F) of `motion` (B, T, J, c), with `time` (B, T), when the encoder
    /// reads a time channel, the per-frame channel that follows the motion's (the same for
    /// every joint).
    ///
    /// The first convolution is linear in what it reads, so its input is never assembled: the
    /// taps of the motion's coefficients, of the time channel's coefficients (once per row,
    /// broadcast over the joints) and of the keypose (once per joint, broadcast over the
    /// coefficients) are added, the same values as convolving their concatenation.
    pub fn forward(
        &self,
        motion: &Tensor,
        time: Option<&Tensor>,
        keypose: &Tensor,
        dct: &Dct,
        train: bool,
    ) -> Result<Tensor> {
        let (b, t, j, c) = motion.dims4()?;
        let k = dct.kept();
        // Every joint's and channel's DCT along time in one product per row: (B, K, J, c).
        let coefficients = dct
            .along_axis1(&motion.reshape((b, t, j * c))?)?
            .reshape((b, k, j, c))?;
        let mut taps = self.conv1.taps(&coefficients, 0..c)?; // (B, K, J, taps)
        let mut next = c;
        if let Some(time) = time {
            let time = dct
                .along_axis1(&time.reshape((b, t, 1))?)?
                .reshape((b, k, 1, 1))?;
            taps = fused::broadcast_add(&taps, &self.conv1.taps(&time, next..next + 1)?)?;
            next += 1;
        }
        let kc = keypose.dim(2)?;
        let key = self
            .conv1
            .taps(&keypose.reshape((b, 1, j, kc))?, next..next + kc)?;
        let taps = fused::broadcast_add(&taps, &key)?;
        let act = self.activation;
        let x = act.apply(&self.conv1.sum_taps(&taps)?)?;
        let x = act.apply(&self.conv2.forward(&x)?)?; // (B, K/2, J, ch)
        let x = x.permute((0, 2, 1, 3))?.contiguous()?.reshape((b, j, ()))?;
        let x = crate::layers::dense(&self.project, &x)?; // (B, J, F)
        let mut h = fused::broadcast_add(&x, &self.joint_embedding.unsqueeze(0)?)?;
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
                config.global_mixing,
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layers::tests::max_abs_difference;
    use candle_core::{DType, Device};
    use candle_nn::VarMap;

    /// The encoder's first convolution, fed its parts separately, gives what convolving the
    /// assembled input gives: every joint's DCT coefficients with the time channel's next to
    /// them and the keypose copied to every coefficient, one joint after another.
    #[test]
    fn the_encoder_equals_convolving_its_assembled_input() {
        let device = Device::Cpu;
        let config = ModelConfig {
            joints: 5,
            parents: vec![None, Some(0), Some(1), Some(0), Some(3)],
            ..ModelConfig::default()
        };
        let (b, t, j) = (3, config.window(), config.joints);
        for (channels, with_time) in [(C, true), (2 * C, true), (C, false)] {
            let vars = VarMap::new();
            let vb = VarBuilder::from_varmap(&vars, DType::F32, &device);
            let encoder =
                MotionEncoder::new(vb, &config, channels + usize::from(with_time)).unwrap();
            let dct = Dct::truncated(t, config.kept_coefficients(), &device).unwrap();
            let motion = Tensor::randn(0f32, 1.0, (b, t, j, channels), &device).unwrap();
            let time = Tensor::randn(0f32, 1.0, (b, t), &device).unwrap();
            let keypose = Tensor::randn(0f32, 1.0, (b, j, C + 1), &device).unwrap();
            let time = with_time.then_some(&time);
            let ours = encoder
                .forward(&motion, time, &keypose, &dct, false)
                .unwrap();

            // The same, assembled: time as the last motion channel, then per joint the
            // coefficients with the keypose beside each.
            let mut full = motion.clone();
            if let Some(time) = time {
                let time = time
                    .reshape((b, t, 1, 1))
                    .unwrap()
                    .broadcast_as((b, t, j, 1));
                full = Tensor::cat(&[&full, &time.unwrap()], 3).unwrap();
            }
            let c = full.dim(3).unwrap();
            let k = dct.kept();
            let coefficients = dct
                .forward(&full.permute((0, 2, 3, 1)).unwrap().contiguous().unwrap())
                .unwrap()
                .transpose(2, 3)
                .unwrap(); // (B, J, K, c)
            let key = keypose
                .reshape((b, j, 1, C + 1))
                .unwrap()
                .broadcast_as((b, j, k, C + 1))
                .unwrap();
            let x = Tensor::cat(&[&coefficients, &key], 3)
                .unwrap()
                .reshape((b * j, k, c + C + 1))
                .unwrap();
            let act = config.activation;
            let x = act.apply(&encoder.conv1.forward(&x).unwrap()).unwrap();
            let x = act.apply(&encoder.conv2.forward(&x).unwrap()).unwrap();
            let x = crate::layers::dense(&encoder.project, &x.flatten_from(1).unwrap())
                .unwrap()
                .reshape((b, j, ()))
                .unwrap();
            let mut h = x
                .broadcast_add(&encoder.joint_embedding.unsqueeze(0).unwrap())
                .unwrap();
            for block in &encoder.blocks {
                h = block.forward(&h, false).unwrap();
            }
            let diff = max_abs_difference(&ours, &h);
            assert!(diff < 1e-4, "{channels} channels, time {with_time}: {diff}");
        }
    }
}
