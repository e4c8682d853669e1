//! The Motion Refiner (paper Sec. 4.2.2): an autoencoder with graph convolutions over one
//! character's 10-frame chunk that pulls drifted predictions back towards the motion manifold.
//! Trained with its own optimiser on the generator's detached chunks against ground truth.

use candle_core::{Result, Tensor};
use candle_nn::{Linear, VarBuilder, linear};

use crate::config::ModelConfig;
use crate::encoder::C;
use crate::layers::GraphBlock;

#[derive(Debug, Clone)]
pub struct MotionRefiner {
    encode: Linear,
    joint_embedding: Tensor,
    blocks: Vec<GraphBlock>,
    decode: Linear,
    chunk: usize,
    activation: crate::config::Activation,
}

impl MotionRefiner {
    pub fn new(vb: VarBuilder, config: &ModelConfig) -> Result<Self> {
        let width = config.chunk * C;
        let h = config.refiner_hidden;
        let decode = crate::encoder::small_linear(vb.pp("decode"), h, width)?;
        Ok(Self {
            encode: linear(width, h, vb.pp("encode"))?,
            joint_embedding: vb.get_with_hints(
                (config.joints, h),
                "joint_embedding",
                candle_nn::Init::Randn {
                    mean: 0.0,
                    stdev: 0.02,
                },
            )?,
            blocks: crate::encoder::graph_blocks(&vb, config, 2, h)?,
            decode,
            chunk: config.chunk,
            activation: config.activation,
        })
    }

    /// Chunk (N, chunk, J, C) -> refined chunk, a residual correction scaled frame by frame by
    /// `weight` (N, chunk, 1, 1) when given: the generator's residual weight, zero at the
    /// keypose's frame, so the refiner cannot move a keypose either.
    pub fn forward(&self, chunk: &Tensor, weight: Option<&Tensor>, train: bool) -> Result<Tensor> {
        let (n, t, j, c) = chunk.dims4()?;
        // Bounded like the generator's inputs and residuals (`inbetween::INPUT_LIMIT`).
        let limit = crate::inbetween::INPUT_LIMIT;
        let per_joint = chunk
            .clamp(-limit, limit)?
            .permute((0, 2, 1, 3))?
            .reshape((n, j, t * c))?;
        let mut h = self
            .activation
            .apply(&crate::layers::dense(&self.encode, &per_joint)?)?
            .broadcast_add(&self.joint_embedding.unsqueeze(0)?)?;
        for block in &self.blocks {
            h = block.forward(&h, train)?;
        }
        let correction = crate::layers::dense(&self.decode, &h)?
            .reshape((n, j, self.chunk, c))?
            .permute((0, 2, 1, 3))?
            .clamp(-limit, limit)?;
        match weight {
            Some(w) => chunk + correction.broadcast_mul(w)?,
            None => chunk + correction,
        }
    }
}
