//! The whole model: generator, periodic autoencoder, discriminator and refiner, each in its own
//! variable map so each trains with its own optimiser (the PAE is pre-trained and then frozen).

use candle_core::{DType, Device, Result};
use candle_nn::{VarBuilder, VarMap};

use crate::config::ModelConfig;
use crate::inbetween::CrossSpaceInbetweener;
use crate::periodic::{InteractionDiscriminator, PeriodicAutoencoder};
use crate::refiner::MotionRefiner;

/// Prefixes of the four parts' tensors in a checkpoint.
pub const PARTS: [&str; 4] = ["gen", "pae", "disc", "refiner"];

pub struct Model {
    pub config: ModelConfig,
    pub generator: CrossSpaceInbetweener,
    pub pae: PeriodicAutoencoder,
    pub discriminator: InteractionDiscriminator,
    pub refiner: MotionRefiner,
    /// Variables of each part, in the order of [`PARTS`].
    pub vars: [VarMap; 4],
}

impl std::fmt::Debug for Model {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Model")
            .field("config", &self.config)
            .field("parameters", &self.parameters())
            .finish_non_exhaustive()
    }
}

impl Model {
    /// A freshly initialised model (small random weights).
    pub fn new(config: &ModelConfig, device: &Device) -> Result<Self> {
        let vars: [VarMap; 4] = std::array::from_fn(|_| VarMap::new());
        let vb = |k: usize| VarBuilder::from_varmap(&vars[k], DType::F32, device).pp(PARTS[k]);
        let judged = config.judged_frames(3);
        Ok(Self {
            generator: CrossSpaceInbetweener::new(vb(0), config)?,
            pae: PeriodicAutoencoder::new(vb(1), config, judged)?,
            discriminator: InteractionDiscriminator::new(vb(2), config)?,
            refiner: MotionRefiner::new(vb(3), config)?,
            config: config.clone(),
            vars,
        })
    }

    /// Parameters of the parts used at inference (generator and refiner), the figure the
    /// ablations keep within 10 % of each other.
    pub fn inference_parameters(&self) -> usize {
        count(&self.vars[0]) + count(&self.vars[3])
    }

    pub fn parameters(&self) -> usize {
        self.vars.iter().map(count).sum()
    }
}

fn count(vars: &VarMap) -> usize {
    vars.all_vars().iter().map(|v| v.elem_count()).sum()
}
