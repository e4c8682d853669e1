//! The whole model: generator, periodic autoencoder, discriminator and refiner, each in its own
//! variable map so each trains with its own optimiser (the PAE is pre-trained and then frozen).

use candle_core::{DType, Device, Result, Tensor};
use candle_nn::{VarBuilder, VarMap};

use crate::config::{Ablation, ModelConfig};
use crate::inbetween::CrossSpaceInbetweener;
use crate::linear_prior::LinearPriorWeights;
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

    /// Parameters the model runs at inference, as its ablation runs it: the generator and the
    /// refiner, less the refiner in `no-refiner` and less FiLM's scale (half of its output
    /// layer) in `no-interaction`, which only shifts. The discriminator and the periodic
    /// autoencoder only train.
    pub fn inference_parameters(&self) -> usize {
        let refiner = match self.config.ablation {
            Ablation::NoRefiner => 0,
            _ => count(&self.vars[3]),
        };
        let unused_scale = match self.config.ablation {
            // film.1 maps hidden -> (scale, shift), each `hidden` wide, weights and bias.
            Ablation::NoInteraction => self.config.hidden * (self.config.hidden + 1),
            _ => 0,
        };
        count(&self.vars[0]) - unused_scale - self.posterior_parameters() + refiner
    }

    /// Parameters of the latent's posterior encoder: trained, never run at inference.
    pub fn posterior_parameters(&self) -> usize {
        self.vars[0].data().lock().map_or(0, |vars| {
            vars.iter()
                .filter(|(name, _)| name.starts_with("gen.post_"))
                .map(|(_, v)| v.elem_count())
                .sum()
        })
    }

    /// `config` with the generator's width chosen so that its ablation runs as many parameters
    /// at inference as the full model does (the paper compares ablations of "a similar number
    /// of parameters"): the width whose count is nearest the full model's.
    pub fn budget_matched(config: &ModelConfig) -> Result<ModelConfig> {
        let count_with = |ablation, hidden| -> Result<usize> {
            let c = ModelConfig {
                ablation,
                hidden,
                ..config.clone()
            };
            Ok(Model::new(&c, &Device::Cpu)?.inference_parameters())
        };
        let full = count_with(Ablation::None, config.hidden)?;
        let mut best = (usize::MAX, config.hidden);
        // Wider only: every ablation runs a subset of the full model.
        for hidden in config.hidden..=config.hidden * 4 + 64 {
            let n = count_with(config.ablation, hidden)?;
            best = best.min((n.abs_diff(full), hidden));
            if n >= full {
                break;
            }
        }
        Ok(ModelConfig {
            hidden: best.1,
            ..config.clone()
        })
    }

    /// The generator's variables that train: all but the fitted linear prior's.
    pub fn trained_generator_vars(&self) -> Vec<candle_core::Var> {
        let prior = format!("{}.{}.", PARTS[0], crate::linear_prior::PREFIX);
        self.vars[0].data().lock().map_or_else(
            |_| Vec::new(),
            |vars| {
                vars.iter()
                    .filter(|(name, _)| !name.starts_with(&prior))
                    .map(|(_, v)| v.clone())
                    .collect()
            },
        )
    }

    /// A model of `config` holding this model's weights: for a configuration that only adds
    /// variables (a linear prior), which start as [`Model::new`] makes them. Refuses one that
    /// drops a variable of this model or changes its shape.
    pub fn extended(&self, config: &ModelConfig) -> Result<Self> {
        let model = Self::new(config, &Device::Cpu)?;
        let poisoned = || candle_core::Error::Msg("a variable map is poisoned".into());
        for (from, to) in self.vars.iter().zip(&model.vars) {
            let from = from.data().lock().map_err(|_| poisoned())?;
            let to = to.data().lock().map_err(|_| poisoned())?;
            for (name, var) in from.iter() {
                let target = to.get(name).ok_or_else(|| {
                    candle_core::Error::Msg(format!("the new configuration has no '{name}'"))
                })?;
                if target.dims() != var.dims() {
                    return Err(candle_core::Error::Msg(format!(
                        "the new configuration gives '{name}' shape {:?}, not {:?}",
                        target.dims(),
                        var.dims()
                    )));
                }
                target.set(var.as_tensor())?;
            }
        }
        Ok(model)
    }

    /// Sets the fitted linear prior ([`crate::linear_prior`]). Refuses weights of another
    /// size, and a model without the prior.
    pub fn set_linear_prior(&self, weights: &LinearPriorWeights) -> Result<()> {
        let vars = self.vars[0].data().lock().map_err(|_| {
            candle_core::Error::Msg("the generator's variables are poisoned".into())
        })?;
        for (name, values) in [
            ("mean", &weights.mean),
            ("scale", &weights.scale),
            ("down", &weights.down),
            ("up", &weights.up),
        ] {
            let key = format!("{}.{}.{name}", PARTS[0], crate::linear_prior::PREFIX);
            let var = vars.get(&key).ok_or_else(|| {
                candle_core::Error::Msg(format!("the model has no linear prior ('{key}')"))
            })?;
            if var.elem_count() != values.len() {
                return Err(candle_core::Error::Msg(format!(
                    "the linear prior's '{name}' has {} values, the model needs {}",
                    values.len(),
                    var.elem_count()
                )));
            }
            var.set(&Tensor::from_slice(values, var.dims(), var.device())?)?;
        }
        Ok(())
    }

    pub fn parameters(&self) -> usize {
        self.vars.iter().map(count).sum()
    }
}

fn count(vars: &VarMap) -> usize {
    vars.all_vars().iter().map(|v| v.elem_count()).sum()
}
