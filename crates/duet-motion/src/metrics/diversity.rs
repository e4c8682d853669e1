//! Sample diversity of a stochastic generator.

use super::{MetricError, finite_vec3, same_len};
use glam::Vec3;

/// Diversity: the mean, over all unordered pairs of samples `a < b` generated for the same
/// condition, of the mean over frames and joints of the Euclidean distance `|p_a - p_b|`
/// (Tang et al. 2023, "RSMT: Real-time Stylized Motion Transition", as used by "Motion
/// In-Betweening for Densely Interacting Characters"). Each sample is frames x joints; all
/// samples must share that shape. Needs >= 2 samples.
pub fn diversity(samples: &[Vec<Vec<Vec3>>]) -> Result<f32, MetricError> {
    if samples.len() < 2 {
        return Err(MetricError::TooFew {
            what: "diversity samples",
            needed: 2,
            got: samples.len(),
        });
    }
    let first = &samples[0];
    let joints = first.first().map(Vec::len).ok_or(MetricError::Empty {
        what: "diversity frames",
    })?;
    if joints == 0 {
        return Err(MetricError::Empty {
            what: "diversity joints",
        });
    }
    for s in samples {
        same_len("diversity frames", first.len(), s.len())?;
        for frame in s {
            same_len("diversity joints", joints, frame.len())?;
            for &p in frame {
                finite_vec3("diversity positions", p)?;
            }
        }
    }
    let per_pair = (first.len() * joints) as f64;
    let mut total = 0.0f64;
    let mut pairs = 0usize;
    for (i, a) in samples.iter().enumerate() {
        for b in &samples[i + 1..] {
            let sum: f64 = a
                .iter()
                .flatten()
                .zip(b.iter().flatten())
                .map(|(&p, &q)| f64::from(p.distance(q)))
                .sum();
            total += sum / per_pair;
            pairs += 1;
        }
    }
    Ok((total / pairs as f64) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(offset: Vec3) -> Vec<Vec<Vec3>> {
        (0..4)
            .map(|i| {
                vec![
                    Vec3::new(i as f32, 1.0, 0.0) + offset,
                    Vec3::Y * 2.0 + offset,
                ]
            })
            .collect()
    }

    #[test]
    fn identical_is_zero() {
        let s = sample(Vec3::ZERO);
        assert_eq!(diversity(&[s.clone(), s.clone(), s]).unwrap(), 0.0);
    }

    #[test]
    fn offset_one_metre() {
        let v = diversity(&[sample(Vec3::ZERO), sample(Vec3::X)]).unwrap();
        assert!((v - 1.0).abs() < 1e-6, "{v}");
    }

    #[test]
    fn three_samples_hand_computed() {
        // Offsets 0, 1 m along x and 2 m along z: pair distances 1, 2 and sqrt(1 + 4) = sqrt 5
        // on every frame and joint, so the mean is (3 + sqrt 5) / 3 = 1.745356.
        let v = diversity(&[sample(Vec3::ZERO), sample(Vec3::X), sample(Vec3::Z * 2.0)]).unwrap();
        assert!((v - (3.0 + 5f32.sqrt()) / 3.0).abs() < 1e-6, "{v}");
    }

    #[test]
    fn errors_not_panics() {
        assert!(diversity(&[]).is_err());
        assert!(diversity(&[sample(Vec3::ZERO)]).is_err());
        assert!(diversity(&[vec![], vec![]]).is_err());
        assert!(diversity(&[vec![vec![]], vec![vec![]]]).is_err());
        let mut short = sample(Vec3::ZERO);
        short.pop();
        assert!(diversity(&[sample(Vec3::ZERO), short]).is_err());
        let mut ragged = sample(Vec3::ZERO);
        ragged[1].pop();
        assert!(diversity(&[sample(Vec3::ZERO), ragged]).is_err());
        let mut nan = sample(Vec3::ZERO);
        nan[0][0] = Vec3::NAN;
        assert!(diversity(&[sample(Vec3::ZERO), nan]).is_err());
    }
}
