//! Normalisation of the network's inputs and outputs, with statistics from the training split
//! stored in the checkpoint.

use candle_core::{Device, Result, Tensor};
use serde::{Deserialize, Serialize};

/// Per-feature mean and std (J x C each) of the three kinds of features the network sees.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NormalisationStats {
    /// Offsets of frames from the keypose, in the keypose space.
    pub offset_mean: Vec<f32>,
    pub offset_std: Vec<f32>,
    /// Keyposes in their own space.
    pub keypose_mean: Vec<f32>,
    pub keypose_std: Vec<f32>,
    /// Frames of a character in its partner's keypose space.
    pub relative_mean: Vec<f32>,
    pub relative_std: Vec<f32>,
    /// One scale for pairwise-distance deltas.
    pub pjd_std: f32,
}

impl NormalisationStats {
    /// The statistics a model with `prior` needs. The interpolation prior's offsets are scaled
    /// but not centred (each column divided by its root mean square), so the keypose itself is
    /// exactly 0 and a zero residual means "arrive at the keypose".
    pub fn for_prior(mut self, prior: crate::config::Prior) -> Self {
        if prior == crate::config::Prior::Interpolation {
            for (mean, std) in self.offset_mean.iter_mut().zip(&mut self.offset_std) {
                *std = (*std * *std + *mean * *mean).sqrt().max(STD_FLOOR);
                *mean = 0.0;
            }
        }
        self
    }

    /// The typical size of a position offset from the keypose: the mean scale of the position
    /// channels, what drawn-position losses are divided by.
    pub fn position_scale(&self) -> f32 {
        let c = crate::encoder::C;
        let scales: Vec<f32> = self
            .offset_std
            .chunks_exact(c)
            .flat_map(|joint| joint[..3].iter().copied())
            .collect();
        (scales.iter().sum::<f32>() / scales.len().max(1) as f32).max(STD_FLOOR)
    }
}

/// The statistics as tensors shaped (1, 1, J, C) for broadcasting over (N, T, J, C).
#[derive(Debug, Clone)]
pub struct Normaliser {
    offset_mean: Tensor,
    offset_std: Tensor,
    keypose_mean: Tensor,
    keypose_std: Tensor,
    relative_mean: Tensor,
    relative_std: Tensor,
    pub pjd_std: f32,
}

impl Normaliser {
    pub fn new(stats: &NormalisationStats, joints: usize, device: &Device) -> Result<Self> {
        let t = |v: &[f32]| Tensor::from_vec(v.to_vec(), (1, 1, joints, crate::encoder::C), device);
        Ok(Self {
            offset_mean: t(&stats.offset_mean)?,
            offset_std: t(&stats.offset_std)?,
            keypose_mean: t(&stats.keypose_mean)?,
            keypose_std: t(&stats.keypose_std)?,
            relative_mean: t(&stats.relative_mean)?,
            relative_std: t(&stats.relative_std)?,
            pjd_std: stats.pjd_std,
        })
    }

    pub fn normalise_offsets(&self, x: &Tensor) -> Result<Tensor> {
        x.broadcast_sub(&self.offset_mean)?
            .broadcast_div(&self.offset_std)
    }

    pub fn denormalise_offsets(&self, x: &Tensor) -> Result<Tensor> {
        x.broadcast_mul(&self.offset_std)?
            .broadcast_add(&self.offset_mean)
    }

    /// A change of raw offsets (N, T, J, C) in normalised units: scaled, never centred.
    pub fn normalise_offset_delta(&self, x: &Tensor) -> Result<Tensor> {
        x.broadcast_div(&self.offset_std)
    }

    /// Keyposes (N, J, C).
    pub fn normalise_keypose(&self, k: &Tensor) -> Result<Tensor> {
        k.unsqueeze(1)?
            .broadcast_sub(&self.keypose_mean)?
            .broadcast_div(&self.keypose_std)?
            .squeeze(1)
    }

    pub fn normalise_relative(&self, x: &Tensor) -> Result<Tensor> {
        x.broadcast_sub(&self.relative_mean)?
            .broadcast_div(&self.relative_std)
    }

    /// Normalised offsets (N, T, J, C) plus raw keyposes (N, J, C) -> absolute features.
    pub fn offsets_to_absolute(&self, x: &Tensor, keypose_raw: &Tensor) -> Result<Tensor> {
        self.denormalise_offsets(x)?
            .broadcast_add(&keypose_raw.unsqueeze(1)?)
    }
}

/// Mean and std (floored) per column of rows of equal width.
pub fn column_stats<'a>(
    rows: impl Iterator<Item = &'a [f32]>,
    width: usize,
) -> (Vec<f32>, Vec<f32>) {
    let mut sum = vec![0f64; width];
    let mut sq = vec![0f64; width];
    let mut n = 0usize;
    for row in rows {
        for (k, v) in row.iter().take(width).enumerate() {
            sum[k] += f64::from(*v);
            sq[k] += f64::from(*v) * f64::from(*v);
        }
        n += 1;
    }
    let n = n.max(1) as f64;
    let mean: Vec<f32> = sum.iter().map(|s| (s / n) as f32).collect();
    let std = sq
        .iter()
        .zip(&sum)
        .map(|(q, s)| ((q / n - (s / n) * (s / n)).max(0.0).sqrt() as f32).max(STD_FLOOR))
        .collect();
    (mean, std)
}

/// Smallest std: a feature that never varies (a direction on a fixed joint) must not divide by 0.
pub const STD_FLOOR: f32 = 1e-2;
