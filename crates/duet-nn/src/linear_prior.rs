//! The learned linear prior: a ridge regression, fitted in closed form on the training takes
//! before the network trains, of how a segment bends away from the straight line to its
//! keypose. The network's residuals are added on top of it, so what the network has to learn
//! is only what a linear map of the last two frames and the keypose cannot say.
//!
//! A segment runs from the last known frame to a keypose `n` frames later, in the keypose's
//! own space (the network's). Its offsets from the straight line are written on a sine basis,
//! `sin(k pi s)` for `k = 1..=BASIS` over the segment's normalised time `s` in [0, 1], which
//! vanishes at both ends: the prior leaves the last frame continuously and lands on the
//! keypose exactly. The coefficients are a linear map of the last frame's offset from the
//! keypose, its velocity and the keypose, each alone and times the gap, and of the gap and its
//! square ([`inputs`] builds them). `duet_eval::linear` fits the map; the network stores it as
//! two factors of a low rank, which keeps a checkpoint small (a full map of the 52-joint
//! sparring rig would hold 10 million weights).

use candle_core::{Result, Tensor};
use candle_nn::{Init, VarBuilder};

use crate::encoder::C;

/// Sine basis functions per joint channel.
pub const BASIS: usize = 8;
/// Keypose gaps the fit samples (frames from the last known frame to the keypose). Longer gaps
/// read as the longest at the inputs; the basis still spans the whole gap.
pub const GAPS: (usize, usize) = (5, 120);
/// Frames that map the gap length to 1.0 among the inputs.
pub const GAP_SCALE: f64 = 60.0;
/// Inputs per joint channel: the offset from the keypose, the velocity and the keypose, each
/// alone and times the gap length.
pub const INPUTS_PER_CHANNEL: usize = 6;
/// The most standard deviations from its mean an input may read. The map is fitted on data, and
/// a linear map's gains off the data are unbounded: a frame unlike any it was fitted on (a rest
/// pose, a fast snap onto a keypose the network made) would bend the whole segment by as much,
/// and each segment after it more.
pub const INPUT_BOUND: f32 = 3.0;
/// Prefix of the prior's tensors in the generator's variables: fitted, never trained.
pub const PREFIX: &str = "linear_prior";

/// Inputs of a segment with `joint_channels` values per frame (joints x channels).
pub fn input_count(joint_channels: usize) -> usize {
    INPUTS_PER_CHANNEL * joint_channels + 2
}

/// The sine basis at normalised time `s`.
pub fn basis(s: f64) -> [f64; BASIS] {
    std::array::from_fn(|k| ((k + 1) as f64 * std::f64::consts::PI * s).sin())
}

/// The gap as the inputs read it.
pub fn gap_input(frames: usize) -> f64 {
    frames.clamp(GAPS.0, GAPS.1) as f64 / GAP_SCALE
}

/// A segment's inputs, unstandardised: `offset` (last frame minus keypose), `velocity` (last
/// frame minus the one before) and `key`, flat in the keypose's space, for a gap of `frames`.
pub fn inputs(offset: &[f64], velocity: &[f64], key: &[f64], frames: usize) -> Vec<f64> {
    let g = gap_input(frames);
    let mut out = Vec::with_capacity(input_count(offset.len()));
    for channels in [offset, velocity, key] {
        out.extend(channels.iter());
        out.extend(channels.iter().map(|v| v * g));
    }
    out.extend([g, g * g]);
    out
}

/// A fitted map in the factored form the network stores.
#[derive(Clone, Debug, PartialEq)]
pub struct LinearPriorWeights {
    /// Per input, the mean and scale it is standardised with.
    pub mean: Vec<f32>,
    pub scale: Vec<f32>,
    /// (inputs + 1, rank) row-major, the last row the constant's.
    pub down: Vec<f32>,
    /// (rank, BASIS * joints * C) row-major: coefficient `k` of joint channel `w` at
    /// column `k * joints * C + w`.
    pub up: Vec<f32>,
}

/// The prior's tensors. Zero until fitted weights are set, when it adds nothing to
/// interpolation.
#[derive(Debug, Clone)]
pub struct LinearPrior {
    /// (1, inputs) each.
    mean: Tensor,
    scale: Tensor,
    down: Tensor,
    up: Tensor,
    width: usize,
}

impl LinearPrior {
    pub fn new(vb: VarBuilder, joints: usize, rank: usize) -> Result<Self> {
        let width = joints * C;
        let inputs = input_count(width);
        Ok(Self {
            mean: vb.get_with_hints((1, inputs), "mean", Init::Const(0.0))?,
            scale: vb.get_with_hints((1, inputs), "scale", Init::Const(1.0))?,
            down: vb.get_with_hints((inputs + 1, rank), "down", Init::Const(0.0))?,
            up: vb.get_with_hints((rank, BASIS * width), "up", Init::Const(0.0))?,
            width,
        })
    }

    /// The prior's bend away from the straight line over the next `chunk` predicted frames,
    /// (N, chunk, J, C) in raw features, from the last two known frames `last` and `before` and
    /// the keypose `key` (N, J, C each, raw features in the keypose's space), with the keypose
    /// `frames_to_key[n]` frames after the first predicted frame. Zero at the keypose's frame
    /// and after it.
    pub fn bend(
        &self,
        last: &Tensor,
        before: &Tensor,
        key: &Tensor,
        frames_to_key: &[f32],
        chunk: usize,
    ) -> Result<Tensor> {
        let (rows, joints, channels) = last.dims3()?;
        let device = last.device();
        let flat = |t: &Tensor| t.reshape((rows, joints * channels));
        let offset = flat(&(last - key)?)?;
        let velocity = flat(&(last - before)?)?;
        let key = flat(key)?;
        // Gaps: the keypose's frame counts, so a keypose `d` frames on ends a gap of `d + 1`.
        let gaps: Vec<usize> = frames_to_key
            .iter()
            .map(|&d| (d.max(0.0) as usize).saturating_add(1))
            .collect();
        let g: Vec<f32> = gaps.iter().map(|&n| gap_input(n) as f32).collect();
        let g = Tensor::from_vec(g, (rows, 1), device)?;
        let mut parts = Vec::with_capacity(INPUTS_PER_CHANNEL + 1);
        for channels in [&offset, &velocity, &key] {
            parts.push(channels.clone());
            parts.push(channels.broadcast_mul(&g)?);
        }
        parts.push(Tensor::cat(&[&g, &g.sqr()?], 1)?);
        let x = Tensor::cat(&parts, 1)?
            .broadcast_sub(&self.mean)?
            .broadcast_div(&self.scale)?
            .clamp(-INPUT_BOUND, INPUT_BOUND)?;
        let x = Tensor::cat(&[&x, &Tensor::ones((rows, 1), x.dtype(), device)?], 1)?;
        let coefficients = x
            .matmul(&self.down)?
            .matmul(&self.up)?
            .reshape((rows, BASIS, self.width))?;
        let mut at = Vec::with_capacity(rows * chunk * BASIS);
        for (&d, &gap) in frames_to_key.iter().zip(&gaps) {
            for i in 0..chunk {
                if (i as f32) < d {
                    at.extend(basis((i + 1) as f64 / gap as f64).map(|b| b as f32));
                } else {
                    at.extend([0.0; BASIS]);
                }
            }
        }
        Tensor::from_vec(at, (rows, chunk, BASIS), device)?
            .matmul(&coefficients)?
            .reshape((rows, chunk, joints, channels))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // a test fails loudly by design
    use super::*;
    use candle_core::{DType, Device};
    use candle_nn::VarMap;

    /// A prior of rank 2 for one joint whose factors are all `value`.
    fn prior(value: f32) -> LinearPrior {
        let map = VarMap::new();
        let prior = LinearPrior::new(
            VarBuilder::from_varmap(&map, DType::F32, &Device::Cpu),
            1,
            2,
        )
        .unwrap();
        for (name, var) in map.data().lock().unwrap().iter() {
            if name == "down" || name == "up" {
                var.set(
                    &var.ones_like()
                        .unwrap()
                        .affine(f64::from(value), 0.0)
                        .unwrap(),
                )
                .unwrap();
            }
        }
        prior
    }

    /// The largest bend of a segment whose last frame is `offset` from the keypose at rest.
    fn largest_bend(prior: &LinearPrior, offset: f32) -> f32 {
        let key = Tensor::zeros((1, 1, C), DType::F32, &Device::Cpu).unwrap();
        let last = (key.ones_like().unwrap() * f64::from(offset)).unwrap();
        let bend = prior.bend(&last, &last, &key, &[20.0], 10).unwrap();
        bend.abs()
            .unwrap()
            .flatten_all()
            .unwrap()
            .max(0)
            .unwrap()
            .to_scalar()
            .unwrap()
    }

    #[test]
    fn a_frame_far_off_the_fitted_data_bends_the_segment_no_more_than_the_bound_allows() {
        let prior = prior(0.01);
        // Inside the bound the bend grows with the offset.
        let near = largest_bend(&prior, 0.5);
        let twice = largest_bend(&prior, 1.0);
        assert!(near > 1e-4 && twice > near * 1.2, "{near} then {twice}");
        // Past it every input reads its bound: a keypose 50 m away bends as one 500 m away.
        let far = largest_bend(&prior, 50.0);
        let farther = largest_bend(&prior, 500.0);
        assert!(far > twice, "{far}");
        assert!((far - farther).abs() < 1e-5, "{far} then {farther}");
    }
}
