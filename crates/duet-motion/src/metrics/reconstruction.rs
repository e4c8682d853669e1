//! L2P and L2Q reconstruction errors from the LaFAN1 benchmark.

use glam::{DVec3, Quat, Vec3};
use serde::{Deserialize, Serialize};

use super::{MetricError, finite_vec3, same_len};

/// Smallest standard deviation used for normalisation: a joint coordinate that never moves in
/// the training data (e.g. a root height locked to the floor) would otherwise divide by zero.
pub const STD_FLOOR: f32 = 1e-6;

/// Per-joint, per-axis mean and standard deviation of world positions over a training set, used
/// to normalise positions before L2P.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PositionStats {
    /// Mean position of each joint.
    pub mean: Vec<Vec3>,
    /// Population standard deviation of each joint coordinate, floored at [`STD_FLOOR`].
    pub std: Vec<Vec3>,
}

impl PositionStats {
    /// Computes per-joint per-axis mean and population standard deviation over every frame of
    /// every sequence, as the LaFAN1 benchmark does with `np.mean`/`np.std` over batch and time
    /// (Harvey et al. 2020, "Robust Motion In-betweening", `lafan1/benchmarks.py`). The std is
    /// floored at [`STD_FLOOR`] so a feature without variance cannot blow up L2P.
    pub fn from_sequences(sequences: &[Vec<Vec<Vec3>>]) -> Result<Self, MetricError> {
        let joints = sequences
            .iter()
            .flat_map(|s| s.first())
            .map(Vec::len)
            .next()
            .ok_or(MetricError::Empty {
                what: "stats frames",
            })?;
        if joints == 0 {
            return Err(MetricError::Empty {
                what: "stats joints",
            });
        }
        // Accumulate in f64 and use two passes: training sets have millions of samples and a
        // one-pass f32 variance would lose most of its digits.
        let mut sum = vec![DVec3::ZERO; joints];
        let mut count = 0usize;
        for frame in sequences.iter().flatten() {
            same_len("stats joints", joints, frame.len())?;
            for (acc, &p) in sum.iter_mut().zip(frame) {
                finite_vec3("stats positions", p)?;
                *acc += p.as_dvec3();
            }
            count += 1;
        }
        let n = count as f64;
        let mean: Vec<DVec3> = sum.iter().map(|s| *s / n).collect();
        let mut sq = vec![DVec3::ZERO; joints];
        for frame in sequences.iter().flatten() {
            for ((acc, &p), m) in sq.iter_mut().zip(frame).zip(&mean) {
                let d = p.as_dvec3() - *m;
                *acc += d * d;
            }
        }
        let std = sq
            .iter()
            .map(|s| (*s / n).to_array().map(f64::sqrt))
            .map(|a| DVec3::from_array(a).as_vec3().max(Vec3::splat(STD_FLOOR)))
            .collect();
        Ok(Self {
            mean: mean.iter().map(|m| m.as_vec3()).collect(),
            std,
        })
    }
}

/// Checks that `pred` and `truth` are non-empty batches of equal shape, sequence by sequence
/// and frame by frame, and returns the total number of frames.
fn check_batch<T>(pred: &[Vec<Vec<T>>], truth: &[Vec<Vec<T>>]) -> Result<usize, MetricError> {
    if truth.is_empty() {
        return Err(MetricError::Empty { what: "sequences" });
    }
    same_len("sequences", truth.len(), pred.len())?;
    let mut frames = 0;
    for (p, t) in pred.iter().zip(truth) {
        if t.is_empty() {
            return Err(MetricError::Empty { what: "frames" });
        }
        same_len("frames", t.len(), p.len())?;
        for (pf, tf) in p.iter().zip(t) {
            if tf.is_empty() {
                return Err(MetricError::Empty { what: "joints" });
            }
            same_len("joints", tf.len(), pf.len())?;
        }
        frames += t.len();
    }
    Ok(frames)
}

/// L2P: global position error after per-joint-coordinate normalisation by training statistics,
/// as in Harvey et al. 2020, "Robust Motion In-betweening" (LaFAN1 benchmark,
/// `np.mean(np.sqrt(np.sum((pred_pos - gt_pos) ** 2.0, axis=(2, 3))))`).
///
/// Per frame: the L2 norm over all joints and axes of the normalised difference; the result is
/// the mean over all frames of all sequences (identical to the benchmark's mean over batch and
/// time when all sequences have the same length).
pub fn l2p(
    pred: &[Vec<Vec<Vec3>>],
    truth: &[Vec<Vec<Vec3>>],
    stats: &PositionStats,
) -> Result<f32, MetricError> {
    let frames = check_batch(pred, truth)?;
    let joints = stats.mean.len();
    same_len("stats std joints", joints, stats.std.len())?;
    for (m, s) in stats.mean.iter().zip(&stats.std) {
        finite_vec3("stats", *m)?;
        finite_vec3("stats", *s)?;
    }
    // Hand-built stats may contain a zero std; apply the same floor as `from_sequences`.
    let inv_std: Vec<Vec3> = stats
        .std
        .iter()
        .map(|s| s.abs().max(Vec3::splat(STD_FLOOR)).recip())
        .collect();
    let mut total = 0.0f64;
    for (pf, tf) in pred.iter().flatten().zip(truth.iter().flatten()) {
        same_len("joints vs stats", joints, tf.len())?;
        let mut sq = 0.0f64;
        for ((&p, &t), &inv) in pf.iter().zip(tf).zip(&inv_std) {
            finite_vec3("pred positions", p)?;
            finite_vec3("truth positions", t)?;
            // (p - mean)/std - (t - mean)/std == (p - t)/std: the mean cancels exactly, and
            // skipping it avoids cancellation error on positions far from the origin.
            let d = ((p - t) * inv).as_dvec3();
            sq += d.length_squared();
        }
        total += sq.sqrt();
    }
    Ok((total / frames as f64) as f32)
}

/// MPJPE: mean per-joint position error, the Euclidean distance between each predicted joint
/// and its ground truth, averaged over every joint of every frame of every sequence, in the
/// positions' own units (no normalisation, no alignment).
pub fn mpjpe(pred: &[Vec<Vec<Vec3>>], truth: &[Vec<Vec<Vec3>>]) -> Result<f32, MetricError> {
    check_batch(pred, truth)?;
    let (mut total, mut count) = (0.0f64, 0usize);
    for (pf, tf) in pred.iter().flatten().zip(truth.iter().flatten()) {
        for (&p, &t) in pf.iter().zip(tf) {
            finite_vec3("pred positions", p)?;
            finite_vec3("truth positions", t)?;
            total += (p.as_dvec3() - t.as_dvec3()).length();
            count += 1;
        }
    }
    Ok((total / count as f64) as f32)
}

/// L2Q: global quaternion error, as in Harvey et al. 2020, "Robust Motion In-betweening"
/// (LaFAN1 benchmark, `np.mean(np.sqrt(np.sum((pred_quats - gt_quats) ** 2.0, axis=(2, 3))))`).
///
/// Per frame: the L2 norm over all joints of the 4-vector difference; averaged over all frames
/// of all sequences. `q` and `-q` are the same rotation, so each predicted quaternion is first
/// flipped into the ground truth's hemisphere (dot >= 0); the benchmark achieves the same by
/// removing quaternion discontinuities before comparing.
pub fn l2q(pred: &[Vec<Vec<Quat>>], truth: &[Vec<Vec<Quat>>]) -> Result<f32, MetricError> {
    let frames = check_batch(pred, truth)?;
    let mut total = 0.0f64;
    for (pf, tf) in pred.iter().flatten().zip(truth.iter().flatten()) {
        let mut sq = 0.0f64;
        for (&p, &t) in pf.iter().zip(tf) {
            if !p.is_finite() || !t.is_finite() {
                return Err(MetricError::NonFinite {
                    what: "quaternions",
                });
            }
            let p = if p.dot(t) < 0.0 { -p } else { p };
            let (pa, ta) = (p.to_array(), t.to_array());
            sq += pa
                .iter()
                .zip(&ta)
                .map(|(a, b)| f64::from(a - b).powi(2))
                .sum::<f64>();
        }
        total += sq.sqrt();
    }
    Ok((total / frames as f64) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f32, b: f32) -> bool {
        (a - b).abs() < 1e-5
    }

    fn unit_stats(joints: usize) -> PositionStats {
        PositionStats {
            mean: vec![Vec3::ZERO; joints],
            std: vec![Vec3::ONE; joints],
        }
    }

    #[test]
    fn l2p_identical_is_zero() {
        let seq = vec![vec![Vec3::new(1.0, 2.0, 3.0), Vec3::X]; 4];
        let batch = [seq];
        let v = l2p(&batch, &batch, &unit_stats(2)).unwrap();
        assert_eq!(v, 0.0);
    }

    #[test]
    fn l2p_hand_computed() {
        // One joint, std 2 on every axis, prediction offset by 2 m along x on every frame:
        // normalised difference = (2/2, 0, 0) = (1, 0, 0), per-frame norm sqrt(1) = 1,
        // mean over frames = 1.
        let stats = PositionStats {
            mean: vec![Vec3::new(5.0, 1.0, -3.0)],
            std: vec![Vec3::splat(2.0)],
        };
        let truth = vec![
            vec![Vec3::new(0.5, 1.0, 0.0)],
            vec![Vec3::new(1.0, 1.0, 2.0)],
        ];
        let pred: Vec<Vec<Vec3>> = truth.iter().map(|f| vec![f[0] + 2.0 * Vec3::X]).collect();
        let v = l2p(&[pred], &[truth], &stats).unwrap();
        assert!(close(v, 1.0), "{v}");
    }

    #[test]
    fn stats_mean_std_and_floor() {
        // x takes 0 and 4: mean 2, population std 2. y is constant 1: std floored.
        let seq = vec![
            vec![Vec3::new(0.0, 1.0, 0.0)],
            vec![Vec3::new(4.0, 1.0, 2.0)],
        ];
        let s = PositionStats::from_sequences(&[seq]).unwrap();
        assert!(close(s.mean[0].x, 2.0) && close(s.mean[0].y, 1.0) && close(s.mean[0].z, 1.0));
        assert!(close(s.std[0].x, 2.0) && close(s.std[0].z, 1.0));
        assert_eq!(s.std[0].y, STD_FLOOR);
    }

    #[test]
    fn mpjpe_is_the_mean_joint_distance() {
        // Two joints: one off by (3, 4, 0) = 5, one exact, on every frame: mean 2.5.
        let truth = vec![vec![vec![Vec3::ZERO, Vec3::ONE]; 3]];
        let pred = vec![vec![vec![Vec3::new(3.0, 4.0, 0.0), Vec3::ONE]; 3]];
        assert!(close(mpjpe(&pred, &truth).unwrap(), 2.5));
        assert_eq!(mpjpe(&truth, &truth).unwrap(), 0.0);
        assert!(mpjpe(&pred, &[]).is_err());
    }

    #[test]
    fn l2q_identical_and_sign() {
        let q = Quat::from_rotation_x(0.7) * Quat::from_rotation_y(-0.3);
        let seq = vec![vec![q, Quat::IDENTITY]; 3];
        assert_eq!(
            l2q(std::slice::from_ref(&seq), std::slice::from_ref(&seq)).unwrap(),
            0.0
        );
        let neg: Vec<Vec<Quat>> = seq
            .iter()
            .map(|f| f.iter().map(|q| -*q).collect())
            .collect();
        assert!(l2q(&[neg], &[seq]).unwrap() < 1e-6);
    }

    #[test]
    fn l2q_quarter_turn() {
        // 90 deg about Y: (0, sin 45, 0, cos 45) = (0, s, 0, s), s = 1/sqrt 2; identity
        // (0, 0, 0, 1). dot = s > 0, no flip. diff = (0, s, 0, s - 1):
        // |diff|^2 = 1/2 + (1 - s)^2 = 1/2 + 3/2 - sqrt 2 = 2 - sqrt 2, norm = 0.765367.
        let pred = vec![vec![vec![Quat::from_rotation_y(
            std::f32::consts::FRAC_PI_2,
        )]]];
        let truth = vec![vec![vec![Quat::IDENTITY]]];
        let v = l2q(&pred, &truth).unwrap();
        assert!(close(v, (2.0 - 2f32.sqrt()).sqrt()), "{v}");
        assert!(close(v, 0.765_367));
    }

    #[test]
    fn errors_not_panics() {
        let a = vec![vec![Vec3::ZERO]; 2];
        let b = vec![vec![Vec3::ZERO]; 3];
        let s = unit_stats(1);
        assert!(matches!(
            l2p(std::slice::from_ref(&a), &[b], &s),
            Err(MetricError::ShapeMismatch { .. })
        ));
        assert!(matches!(l2p(&[], &[], &s), Err(MetricError::Empty { .. })));
        assert!(
            l2p(
                std::slice::from_ref(&a),
                std::slice::from_ref(&a),
                &unit_stats(2)
            )
            .is_err()
        );
        assert!(
            l2p(
                std::slice::from_ref(&a),
                &[vec![vec![Vec3::ZERO, Vec3::ZERO]; 2]],
                &s
            )
            .is_err()
        );
        assert!(l2p(std::slice::from_ref(&a), &[vec![vec![Vec3::NAN]; 2]], &s).is_err());
        assert!(l2p(&[vec![]], &[vec![]], &s).is_err());
        assert!(l2q(&[vec![vec![Quat::IDENTITY]]], &[vec![vec![]]]).is_err());
        assert!(l2q(&[], &[]).is_err());
        assert!(PositionStats::from_sequences(&[]).is_err());
        assert!(PositionStats::from_sequences(&[vec![vec![Vec3::ZERO], vec![]]]).is_err());
    }
}
