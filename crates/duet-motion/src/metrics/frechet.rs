//! Fréchet distance between Gaussian fits of two feature sets (FID / FMD).

use super::eigen::symmetric_eigen;
use super::{MetricError, same_len};

/// Mean and unbiased (n - 1) covariance, row-major `d x d`, of a set of feature vectors.
fn mean_cov(set: &[Vec<f32>], d: usize) -> (Vec<f64>, Vec<f64>) {
    let n = set.len() as f64;
    let mut mean = vec![0.0; d];
    for x in set {
        for (m, &v) in mean.iter_mut().zip(x) {
            *m += f64::from(v);
        }
    }
    mean.iter_mut().for_each(|m| *m /= n);
    // Two passes (centre first): the one-pass E[x x^T] - mu mu^T form cancels catastrophically
    // for features with a large mean and small spread.
    let mut cov = vec![0.0; d * d];
    let mut centred = vec![0.0; d];
    for x in set {
        for ((c, &v), m) in centred.iter_mut().zip(x).zip(&mean) {
            *c = f64::from(v) - m;
        }
        for i in 0..d {
            for j in i..d {
                cov[i * d + j] += centred[i] * centred[j];
            }
        }
    }
    for i in 0..d {
        for j in i..d {
            let c = cov[i * d + j] / (n - 1.0);
            cov[i * d + j] = c;
            cov[j * d + i] = c;
        }
    }
    (mean, cov)
}

/// Row-major `d x d` matrix product.
fn matmul(a: &[f64], b: &[f64], d: usize) -> Vec<f64> {
    let mut out = vec![0.0; d * d];
    for i in 0..d {
        for k in 0..d {
            let aik = a[i * d + k];
            if aik == 0.0 {
                continue;
            }
            // i-k-j order walks both `b` and `out` along rows, which is cache friendly.
            for j in 0..d {
                out[i * d + j] += aik * b[k * d + j];
            }
        }
    }
    out
}

/// Checks a feature set and returns its dimension.
fn check_set(what: &'static str, set: &[Vec<f32>]) -> Result<usize, MetricError> {
    if set.len() < 2 {
        return Err(MetricError::TooFew {
            what,
            needed: 2,
            got: set.len(),
        });
    }
    let d = set[0].len();
    if d == 0 {
        return Err(MetricError::Empty { what });
    }
    for x in set {
        same_len(what, d, x.len())?;
        if !x.iter().all(|v| v.is_finite()) {
            return Err(MetricError::NonFinite { what });
        }
    }
    Ok(d)
}

/// Fréchet distance between Gaussians fitted to two sets of feature vectors (Heusel et al.
/// 2017, "GANs Trained by a Two Time-Scale Update Rule Converge to a Local Nash Equilibrium",
/// the FID; applied to motion features as FMD):
/// `|mu_a - mu_b|^2 + Tr(S_a + S_b - 2 (S_a S_b)^(1/2))`, with unbiased (n - 1) covariances,
/// all in f64.
///
/// `Tr((S_a S_b)^(1/2))` equals the sum of the square roots of the eigenvalues of the
/// symmetric PSD matrix `S_a^(1/2) S_b S_a^(1/2)` (similar to `S_a S_b`); computing it this
/// way avoids the non-symmetric matrix square root (and its complex round-off) of the
/// reference `scipy.linalg.sqrtm` code. Eigenvalues are clamped at 0 and a negative total
/// (round-off only) is clamped to 0. Needs >= 2 vectors per set, all of one dimension.
pub fn frechet_distance(a: &[Vec<f32>], b: &[Vec<f32>]) -> Result<f64, MetricError> {
    let d = check_set("frechet set a", a)?;
    same_len("frechet dimension", d, check_set("frechet set b", b)?)?;
    let (mu_a, cov_a) = mean_cov(a, d);
    let (mu_b, cov_b) = mean_cov(b, d);
    let mean_term: f64 = mu_a.iter().zip(&mu_b).map(|(x, y)| (x - y).powi(2)).sum();
    let trace = |m: &[f64]| (0..d).map(|i| m[i * d + i]).sum::<f64>();

    // S_a^(1/2) = V diag(sqrt(max(l, 0))) V^T; covariances are PSD up to round-off.
    let eig_a = symmetric_eigen(&cov_a, d)?;
    let roots: Vec<f64> = eig_a.values.iter().map(|l| l.max(0.0).sqrt()).collect();
    let mut sqrt_a = vec![0.0; d * d];
    for i in 0..d {
        for j in i..d {
            let v = &eig_a.vectors;
            let s: f64 = (0..d).map(|k| v[i * d + k] * roots[k] * v[j * d + k]).sum();
            sqrt_a[i * d + j] = s;
            sqrt_a[j * d + i] = s;
        }
    }
    let mut m = matmul(&matmul(&sqrt_a, &cov_b, d), &sqrt_a, d);
    // Symmetric in exact arithmetic; remove the round-off asymmetry before the eigensolver.
    for i in 0..d {
        for j in i + 1..d {
            let s = 0.5 * (m[i * d + j] + m[j * d + i]);
            m[i * d + j] = s;
            m[j * d + i] = s;
        }
    }
    let tr_covmean: f64 = symmetric_eigen(&m, d)?
        .values
        .iter()
        .map(|l| l.max(0.0).sqrt())
        .sum();
    let dist = mean_term + trace(&cov_a) + trace(&cov_b) - 2.0 * tr_covmean;
    Ok(dist.max(0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg_set(n: usize, d: usize, seed: u64) -> Vec<Vec<f32>> {
        let mut state = seed;
        (0..n)
            .map(|_| {
                (0..d)
                    .map(|_| {
                        state = state
                            .wrapping_mul(6364136223846793005)
                            .wrapping_add(1442695040888963407);
                        ((state >> 40) as f32 / (1u64 << 24) as f32) - 0.5
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn self_distance_is_zero() {
        let a = lcg_set(40, 5, 7);
        assert!(frechet_distance(&a, &a).unwrap() < 1e-9);
        // Rank-deficient covariance (3 points in 6-D) exercises the eigenvalue clamp.
        let r = lcg_set(3, 6, 9);
        assert!(frechet_distance(&r, &r).unwrap() < 1e-9);
    }

    #[test]
    fn one_d_shifted_means() {
        // Both sets have unbiased variance 2; means 0 and 3:
        // 9 + 2 + 2 - 2 sqrt(2 * 2) = 9.
        let a = vec![vec![-1.0], vec![1.0]];
        let b = vec![vec![2.0], vec![4.0]];
        assert!((frechet_distance(&a, &b).unwrap() - 9.0).abs() < 1e-12);
    }

    /// Points (+-x, 0), (0, +-y) shifted by `mu`: mean `mu`, covariance diag(2x^2/3, 2y^2/3).
    fn cross(x: f32, y: f32, mu: [f32; 2]) -> Vec<Vec<f32>> {
        [(x, 0.0), (-x, 0.0), (0.0, y), (0.0, -y)]
            .iter()
            .map(|&(px, py)| vec![px + mu[0], py + mu[1]])
            .collect()
    }

    #[test]
    fn two_d_diagonal_closed_form() {
        let a = cross(1.5, 0.5, [0.0, 1.0]);
        let b = cross(0.5, 2.0, [2.0, -1.0]);
        let var = |s: f64| 2.0 * s * s / 3.0;
        // Commuting (diagonal) covariances: sum (sqrt va - sqrt vb)^2 + |dmu|^2.
        let want = (var(1.5).sqrt() - var(0.5).sqrt()).powi(2)
            + (var(0.5).sqrt() - var(2.0).sqrt()).powi(2)
            + 4.0
            + 4.0;
        let got = frechet_distance(&a, &b).unwrap();
        assert!((got - want).abs() < 1e-9, "{got} vs {want}");
        // Symmetric in its arguments.
        assert!((frechet_distance(&b, &a).unwrap() - want).abs() < 1e-9);
    }

    #[test]
    fn dim_128_runs_and_is_positive() {
        let a = lcg_set(200, 128, 1);
        let b: Vec<Vec<f32>> = lcg_set(200, 128, 2)
            .into_iter()
            .map(|x| x.iter().map(|v| 2.0 * v + 0.1).collect())
            .collect();
        let d = frechet_distance(&a, &b).unwrap();
        // Means differ by 0.1 on 128 axes: the mean term alone is ~1.28.
        assert!(d > 1.0 && d.is_finite(), "{d}");
    }

    #[test]
    fn errors_not_panics() {
        let a = vec![vec![0.0, 1.0], vec![1.0, 0.0]];
        assert!(frechet_distance(&a, &a[..1]).is_err());
        assert!(frechet_distance(&[], &a).is_err());
        assert!(frechet_distance(&a, &[vec![1.0], vec![2.0]]).is_err());
        assert!(frechet_distance(&[vec![], vec![]], &[vec![], vec![]]).is_err());
        assert!(frechet_distance(&a, &[vec![0.0, 1.0], vec![1.0]]).is_err());
        assert!(frechet_distance(&a, &[vec![0.0, f32::NAN], vec![1.0, 0.0]]).is_err());
    }
}
