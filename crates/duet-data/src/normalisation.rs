//! Per-feature normalisation statistics: a mean and a standard deviation for each of the `J x C`
//! pose channels, pooled over frames, windows and both characters (the network shares weights
//! between them). Computed on the training split only, so that validation and test numbers do
//! not leak into training; serialisable so a checkpoint can carry them.

use serde::{Deserialize, Serialize};

use crate::error::DataError;
use crate::windows::Windows;

/// The smallest standard deviation used: a channel that never moves (a unit vector pinned by the
/// keypose space, a joint locked in the data) would otherwise divide by zero.
pub const STD_FLOOR: f32 = 1e-3;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NormStats {
    pub mean: Vec<f32>,
    /// Floored at [`STD_FLOOR`].
    pub std: Vec<f32>,
}

impl NormStats {
    /// Statistics of every pose in the windows: context, target and keypose frames.
    pub fn from_windows(windows: &Windows) -> Result<Self, DataError> {
        let width = windows.pose_len();
        Self::from_rows(
            [&windows.context, &windows.target, &windows.keypose]
                .into_iter()
                .flat_map(|d| d.chunks_exact(width.max(1))),
            width,
        )
    }

    /// Statistics of rows of `width` features (accumulated in f64: a few million rows of f32
    /// sums lose digits).
    pub fn from_rows<'a>(
        rows: impl IntoIterator<Item = &'a [f32]>,
        width: usize,
    ) -> Result<Self, DataError> {
        let mut sum = vec![0f64; width];
        let mut sq = vec![0f64; width];
        let mut count = 0usize;
        for row in rows {
            if row.len() != width {
                return Err(DataError::Parameter(format!(
                    "normalisation: a row has {} features, expected {width}",
                    row.len()
                )));
            }
            for (k, &v) in row.iter().enumerate() {
                if !v.is_finite() {
                    return Err(DataError::Parameter(format!(
                        "normalisation: row {count} feature {k} is not finite"
                    )));
                }
                sum[k] += f64::from(v);
                sq[k] += f64::from(v) * f64::from(v);
            }
            count += 1;
        }
        if count == 0 || width == 0 {
            return Err(DataError::Parameter(
                "normalisation: no training data (is the training split empty?)".into(),
            ));
        }
        let n = count as f64;
        let mean: Vec<f64> = sum.iter().map(|s| s / n).collect();
        let std = sq
            .iter()
            .zip(&mean)
            .map(|(s, m)| ((s / n - m * m).max(0.0).sqrt() as f32).max(STD_FLOOR))
            .collect();
        Ok(Self {
            mean: mean.into_iter().map(|m| m as f32).collect(),
            std,
        })
    }

    pub fn width(&self) -> usize {
        self.mean.len()
    }

    /// `(x - mean) / std` in place, over consecutive rows of [`Self::width`] features.
    pub fn normalise(&self, data: &mut [f32]) -> Result<(), DataError> {
        self.apply(data, |v, m, s| (v - m) / s)
    }

    /// `x * std + mean` in place.
    pub fn denormalise(&self, data: &mut [f32]) -> Result<(), DataError> {
        self.apply(data, |v, m, s| v * s + m)
    }

    fn apply(&self, data: &mut [f32], f: impl Fn(f32, f32, f32) -> f32) -> Result<(), DataError> {
        let w = self.width();
        if w == 0 || !data.len().is_multiple_of(w) {
            return Err(DataError::Parameter(format!(
                "normalisation: {} values are not rows of {w} features",
                data.len()
            )));
        }
        for row in data.chunks_exact_mut(w) {
            for ((v, m), s) in row.iter_mut().zip(&self.mean).zip(&self.std) {
                *v = f(*v, *m, *s);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_std_floor_and_round_trip() {
        let rows: Vec<[f32; 3]> = vec![[1.0, 5.0, 2.0], [3.0, 5.0, 4.0], [5.0, 5.0, 0.0]];
        let stats = NormStats::from_rows(rows.iter().map(|r| r.as_slice()), 3).unwrap();
        assert_eq!(stats.mean, vec![3.0, 5.0, 2.0]);
        let s0 = (8.0f32 / 3.0).sqrt();
        assert!((stats.std[0] - s0).abs() < 1e-6);
        assert_eq!(stats.std[1], STD_FLOOR);
        let mut data: Vec<f32> = rows.iter().flatten().copied().collect();
        let original = data.clone();
        stats.normalise(&mut data).unwrap();
        assert!((data[0] + 2.0 / s0).abs() < 1e-5);
        stats.denormalise(&mut data).unwrap();
        for (a, b) in data.iter().zip(&original) {
            assert!((a - b).abs() < 1e-5);
        }
        let json = serde_json::to_string(&stats).unwrap();
        assert_eq!(serde_json::from_str::<NormStats>(&json).unwrap(), stats);
    }

    #[test]
    fn bad_input_is_an_error() {
        assert!(NormStats::from_rows(std::iter::empty(), 3).is_err());
        assert!(NormStats::from_rows([[1.0f32, 2.0].as_slice()], 3).is_err());
        assert!(NormStats::from_rows([[1.0f32, f32::NAN, 0.0].as_slice()], 3).is_err());
        let stats = NormStats::from_rows([[1.0f32, 2.0, 3.0].as_slice()], 3).unwrap();
        assert!(stats.normalise(&mut [0.0; 4]).is_err());
    }
}
