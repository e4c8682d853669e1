//! Normalized Power Spectrum Similarity, as computed by the LaFAN1 benchmark.

use glam::Quat;
use rustfft::FftPlanner;
use rustfft::num_complex::Complex;

use super::{MetricError, same_len};

/// Flattens global quaternions to NPSS features: per frame, `x, y, z, w` of each joint in
/// order. The LaFAN1 benchmark (Harvey et al. 2020) runs NPSS on global quaternions reshaped
/// this way; callers should make the quaternions temporally continuous (no sign flips between
/// frames) first, as the benchmark does, since a flip shows up as spurious high frequencies.
pub fn quaternion_features(seq: &[Vec<Quat>]) -> Vec<Vec<f32>> {
    seq.iter()
        .map(|frame| frame.iter().flat_map(|q| q.to_array()).collect())
        .collect()
}

/// Validates one (pred, truth) sequence pair and returns (frames, features).
fn check_pair(pred: &[Vec<f32>], truth: &[Vec<f32>]) -> Result<(usize, usize), MetricError> {
    let features = truth.first().map(Vec::len).ok_or(MetricError::Empty {
        what: "npss frames",
    })?;
    if features == 0 {
        return Err(MetricError::Empty {
            what: "npss features",
        });
    }
    same_len("npss frames", truth.len(), pred.len())?;
    for (p, t) in pred.iter().zip(truth) {
        same_len("npss features", features, t.len())?;
        same_len("npss features", features, p.len())?;
        if !p.iter().chain(t).all(|v| v.is_finite()) {
            return Err(MetricError::NonFinite { what: "npss input" });
        }
    }
    Ok((truth.len(), features))
}

/// Power of one feature's spectrum as the benchmark defines it: the square of the *real part*
/// of each DFT coefficient (not |X|^2). Returns the power per frequency and its total.
fn real_power(buf: &mut [Complex<f64>], fft: &dyn rustfft::Fft<f64>) -> (Vec<f64>, f64) {
    fft.process(buf);
    let power: Vec<f64> = buf.iter().map(|c| c.re * c.re).collect();
    let total = power.iter().sum();
    (power, total)
}

/// NPSS (Gopalakrishnan et al. 2019, "A Neural Temporal Model for Human Motion Prediction"),
/// exactly as the LaFAN1 benchmark's `fast_npss` computes it (Harvey et al. 2020).
///
/// Input: batch x time x features. For every (sequence, feature) the FFT is taken along time;
/// the power is `np.square(np.real(fft))` — the benchmark drops the imaginary part before
/// squaring, so the sine (odd) component of a signal carries no power. We replicate that so
/// results match published tables. Each power spectrum is normalised by its sum, cumulated over
/// frequency, and the EMD is the L1 norm of the difference of the two cumulative spectra. The
/// result is the average EMD weighted by the ground truth's total power per feature.
///
/// Zero power is guarded (the benchmark would produce NaN): a ground-truth feature with zero
/// power gets weight 0, and a predicted feature with zero power has an all-zero normalised
/// spectrum. If every weight is 0 the metric is undefined: it returns 0 when `pred == truth`
/// exactly and [`MetricError::ZeroPower`] otherwise.
pub fn npss(pred: &[Vec<Vec<f32>>], truth: &[Vec<Vec<f32>>]) -> Result<f32, MetricError> {
    if truth.is_empty() {
        return Err(MetricError::Empty {
            what: "npss sequences",
        });
    }
    same_len("npss sequences", truth.len(), pred.len())?;
    let shapes = pred
        .iter()
        .zip(truth)
        .map(|(p, t)| check_pair(p, t))
        .collect::<Result<Vec<_>, _>>()?;

    // f64 throughout: the cumulative spectra are compared to each other, and f32 round-off in
    // long FFTs would show up as a non-zero EMD for identical inputs.
    let mut planner = FftPlanner::<f64>::new();
    let mut weighted = 0.0f64;
    let mut total_weight = 0.0f64;
    for ((p, t), &(frames, features)) in pred.iter().zip(truth).zip(&shapes) {
        let fft = planner.plan_fft_forward(frames);
        let mut buf = vec![Complex::new(0.0, 0.0); frames];
        for j in 0..features {
            let fill = |buf: &mut [Complex<f64>], seq: &[Vec<f32>]| {
                for (c, frame) in buf.iter_mut().zip(seq) {
                    *c = Complex::new(f64::from(frame[j]), 0.0);
                }
            };
            fill(&mut buf, t);
            let (gt_power, gt_total) = real_power(&mut buf, fft.as_ref());
            if gt_total <= 0.0 {
                // Weight 0: this feature cannot contribute, so skip the prediction's FFT.
                continue;
            }
            fill(&mut buf, p);
            let (pred_power, pred_total) = real_power(&mut buf, fft.as_ref());
            let pred_scale = if pred_total > 0.0 {
                pred_total.recip()
            } else {
                0.0
            };
            let (mut cdf_gt, mut cdf_pred, mut emd) = (0.0f64, 0.0f64, 0.0f64);
            for (g, q) in gt_power.iter().zip(&pred_power) {
                cdf_gt += g / gt_total;
                cdf_pred += q * pred_scale;
                emd += (cdf_pred - cdf_gt).abs();
            }
            weighted += emd * gt_total;
            total_weight += gt_total;
        }
    }
    if total_weight > 0.0 {
        Ok((weighted / total_weight) as f32)
    } else if pred == truth {
        Ok(0.0)
    } else {
        Err(MetricError::ZeroPower)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One sequence of one feature.
    fn single(values: &[f32]) -> Vec<Vec<Vec<f32>>> {
        vec![values.iter().map(|&v| vec![v]).collect()]
    }

    fn cosine(cycles: f32, n: usize) -> Vec<f32> {
        (0..n)
            .map(|i| (std::f32::consts::TAU * cycles * i as f32 / n as f32).cos())
            .collect()
    }

    #[test]
    fn identical_is_zero() {
        let seq: Vec<Vec<f32>> = (0..20)
            .map(|i| {
                let t = i as f32 * 0.1;
                vec![t.sin() + 0.3, (2.0 * t).cos(), t * t]
            })
            .collect();
        let v = npss(&[seq.clone(), seq.clone()], &[seq.clone(), seq]).unwrap();
        assert!(v.abs() < 1e-7, "{v}");
    }

    #[test]
    fn different_frequencies_hand_computed() {
        // N = 16. cos(1 cycle): real DFT power split evenly between bins 1 and 15, so its CDF
        // is 0 at k=0, 0.5 for k=1..14, 1 at k=15. cos(3 cycles): power at bins 3 and 13, CDF
        // 0 for k=0..2, 0.5 for k=3..12, 1 for k=13..15. |diff| = 0.5 at k = 1, 2, 13, 14,
        // so EMD = 2.0, and with a single feature the weighted mean is 2.0.
        let v = npss(&single(&cosine(3.0, 16)), &single(&cosine(1.0, 16))).unwrap();
        assert!(v > 0.0);
        assert!((v - 2.0).abs() < 1e-5, "{v}");
    }

    #[test]
    fn tiny_two_features_hand_computed() {
        // N = 2: X0 = a + b, X1 = a - b.
        // Feature 0: truth [1, 1] -> power [4, 0], total 4, CDF [1, 1];
        //            pred [1, -1] -> power [0, 4], CDF [0, 1]; EMD = 1.
        // Feature 1: truth [1, 0] -> power [1, 1], total 2, CDF [0.5, 1];
        //            pred [0, 1] -> power [1, 1], same CDF; EMD = 0.
        // Weighted: (1 * 4 + 0 * 2) / (4 + 2) = 2/3.
        let truth = vec![vec![vec![1.0, 1.0], vec![1.0, 0.0]]];
        let pred = vec![vec![vec![1.0, 0.0], vec![-1.0, 1.0]]];
        let v = npss(&pred, &truth).unwrap();
        assert!((v - 2.0 / 3.0).abs() < 1e-6, "{v}");
    }

    #[test]
    fn zero_power_guards() {
        // Prediction with zero power: its CDF is all zero, truth [1, 1] has CDF [1, 1], EMD 2.
        let v = npss(&single(&[0.0, 0.0]), &single(&[1.0, 1.0])).unwrap();
        assert!((v - 2.0).abs() < 1e-6, "{v}");
        // A sampled sine [0, 1, 0, -1] is odd, so the real part of its DFT is zero: the
        // benchmark's definition gives it no power at all, hence every weight is 0.
        let sine = single(&[0.0, 1.0, 0.0, -1.0]);
        assert_eq!(npss(&sine, &sine).unwrap(), 0.0);
        assert_eq!(
            npss(&single(&[1.0, 0.0, 0.0, 0.0]), &sine),
            Err(MetricError::ZeroPower)
        );
    }

    #[test]
    fn quaternion_features_layout() {
        let q = Quat::from_xyzw(0.1, 0.2, 0.3, 0.9);
        let f = quaternion_features(&[vec![q, Quat::IDENTITY]]);
        assert_eq!(f, vec![vec![0.1, 0.2, 0.3, 0.9, 0.0, 0.0, 0.0, 1.0]]);
    }

    #[test]
    fn errors_not_panics() {
        assert!(npss(&[], &[]).is_err());
        assert!(npss(&[vec![]], &[vec![]]).is_err());
        assert!(npss(&single(&[1.0]), &single(&[1.0, 2.0])).is_err());
        assert!(npss(&[vec![vec![1.0, 2.0]]], &[vec![vec![1.0]]]).is_err());
        assert!(npss(&[vec![vec![]]], &[vec![vec![]]]).is_err());
        assert!(npss(&single(&[f32::NAN, 1.0]), &single(&[1.0, 2.0])).is_err());
        let ragged = vec![vec![vec![1.0, 2.0], vec![1.0]]];
        assert!(npss(&ragged, &ragged).is_err());
        assert!(npss(&single(&[1.0]), &[]).is_err());
    }
}
