//! A small cyclic Jacobi eigensolver for real symmetric matrices.

use super::{MetricError, same_len};

/// Sweeps after which we give up; cyclic Jacobi converges quadratically and needs ~6-12 sweeps
/// in practice, so hitting this means the input is pathological.
const MAX_SWEEPS: usize = 100;

/// Eigen-decomposition `A = V diag(values) V^T` of a symmetric matrix.
#[derive(Debug, Clone, PartialEq)]
pub struct SymmetricEigen {
    /// Eigenvalues in ascending order.
    pub values: Vec<f64>,
    /// Orthonormal eigenvectors, row-major `n x n`: column `k` belongs to `values[k]`.
    pub vectors: Vec<f64>,
}

/// Eigenvalues and eigenvectors of the symmetric `n x n` row-major `matrix` by the cyclic
/// Jacobi method (Golub & Van Loan, "Matrix Computations", 4th ed., §8.5.3; rotation formulas
/// as in Press et al., "Numerical Recipes", §11.1). Jacobi is slower than QR for large `n` but
/// simple and accurate to high relative precision, which matters for the near-zero eigenvalues
/// of the rank-deficient covariances that the Fréchet distance feeds it.
///
/// Errors if `matrix.len() != n * n`, `n == 0`, a value is non-finite, or the matrix is not
/// symmetric to within `1e-10` of its largest entry.
pub fn symmetric_eigen(matrix: &[f64], n: usize) -> Result<SymmetricEigen, MetricError> {
    if n == 0 {
        return Err(MetricError::Empty { what: "matrix" });
    }
    // `n * n` could overflow for a bogus `n`; no slice can be that long anyway.
    let entries = n.checked_mul(n).ok_or(MetricError::InvalidParameter {
        what: "matrix dimension",
        value: n as f64,
    })?;
    same_len("matrix entries", entries, matrix.len())?;
    if !matrix.iter().all(|v| v.is_finite()) {
        return Err(MetricError::NonFinite { what: "matrix" });
    }
    let max_abs = matrix.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for i in 0..n {
        for j in i + 1..n {
            if (matrix[i * n + j] - matrix[j * n + i]).abs() > 1e-10 * max_abs {
                return Err(MetricError::NotSymmetric);
            }
        }
    }
    let mut a = matrix.to_vec();
    // Work on the exactly symmetric part so that the one-sided updates below stay consistent.
    for i in 0..n {
        for j in i + 1..n {
            let m = 0.5 * (a[i * n + j] + a[j * n + i]);
            a[i * n + j] = m;
            a[j * n + i] = m;
        }
    }
    let mut vt = vec![0.0; n * n];
    for i in 0..n {
        vt[i * n + i] = 1.0;
    }
    let scale = a.iter().map(|x| x * x).sum::<f64>().sqrt();
    for sweep in 0..=MAX_SWEEPS {
        let off: f64 = (0..n)
            .flat_map(|p| (p + 1..n).map(move |q| (p, q)))
            .map(|(p, q)| a[p * n + q] * a[p * n + q])
            .sum();
        // Relative stopping rule: the off-diagonal mass is at round-off level of the matrix.
        if off.sqrt() <= f64::EPSILON * scale {
            return Ok(sorted(&a, &vt, n));
        }
        if sweep == MAX_SWEEPS {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                rotate(&mut a, &mut vt, n, p, q, sweep);
            }
        }
    }
    Err(MetricError::NoConvergence { sweeps: MAX_SWEEPS })
}

/// One Jacobi rotation zeroing `a[p][q]` (`p < q`), accumulated into the transposed
/// eigenvectors `vt`.
fn rotate(a: &mut [f64], vt: &mut [f64], n: usize, p: usize, q: usize, sweep: usize) {
    let apq = a[p * n + q];
    if apq == 0.0 {
        return;
    }
    let (app, aqq) = (a[p * n + p], a[q * n + q]);
    // Late in the iteration an element below the diagonals' round-off changes nothing but can
    // underflow through the rotation; Numerical Recipes zeroes it instead.
    let tiny = 100.0 * apq.abs();
    if sweep > 3 && app.abs() + tiny == app.abs() && aqq.abs() + tiny == aqq.abs() {
        a[p * n + q] = 0.0;
        a[q * n + p] = 0.0;
        return;
    }
    let theta = (aqq - app) / (2.0 * apq);
    // Smaller root of t^2 + 2 t theta - 1 = 0, so the rotation angle is at most 45 degrees;
    // for huge theta, theta^2 would overflow, and t ~ 1 / (2 theta).
    let t = if theta.abs() > 1e150 {
        0.5 / theta
    } else {
        theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt())
    };
    let c = (t * t + 1.0).sqrt().recip();
    let s = t * c;
    // Rows are contiguous, columns are strided: rotate rows p and q (by symmetry they hold
    // the same values as columns p and q), then mirror them into the columns.
    rotate_rows(a, n, p, q, c, s);
    a[p * n + p] = app - t * apq;
    a[q * n + q] = aqq + t * apq;
    a[p * n + q] = 0.0;
    a[q * n + p] = 0.0;
    for k in 0..n {
        a[k * n + p] = a[p * n + k];
        a[k * n + q] = a[q * n + k];
    }
    // The eigenvectors are kept transposed (one per row) for the same reason.
    rotate_rows(vt, n, p, q, c, s);
}

/// Replaces rows `p < q` of the row-major `n x n` `m` by `c row_p - s row_q` and
/// `s row_p + c row_q`.
fn rotate_rows(m: &mut [f64], n: usize, p: usize, q: usize, c: f64, s: f64) {
    let (head, tail) = m.split_at_mut(q * n);
    let row_p = &mut head[p * n..(p + 1) * n];
    let row_q = &mut tail[..n];
    for (x, y) in row_p.iter_mut().zip(row_q.iter_mut()) {
        let (xp, yq) = (*x, *y);
        *x = c * xp - s * yq;
        *y = s * xp + c * yq;
    }
}

/// Packs the diagonal of the converged matrix and the eigenvectors in ascending order.
fn sorted(a: &[f64], vt: &[f64], n: usize) -> SymmetricEigen {
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| a[i * n + i].total_cmp(&a[j * n + j]));
    let values = order.iter().map(|&i| a[i * n + i]).collect();
    let mut vectors = vec![0.0; n * n];
    for (col, &src) in order.iter().enumerate() {
        for row in 0..n {
            vectors[row * n + col] = vt[src * n + row];
        }
    }
    SymmetricEigen { values, vectors }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Checks A v_k = lambda_k v_k and V^T V = I.
    fn check_decomposition(m: &[f64], n: usize, e: &SymmetricEigen, tol: f64) {
        for k in 0..n {
            for i in 0..n {
                let av: f64 = (0..n).map(|j| m[i * n + j] * e.vectors[j * n + k]).sum();
                assert!((av - e.values[k] * e.vectors[i * n + k]).abs() < tol);
            }
            for l in 0..n {
                let dot: f64 = (0..n)
                    .map(|i| e.vectors[i * n + k] * e.vectors[i * n + l])
                    .sum();
                let want = if k == l { 1.0 } else { 0.0 };
                assert!((dot - want).abs() < tol);
            }
        }
    }

    #[test]
    fn known_3x3() {
        // Tridiagonal [2 1 0; 1 2 1; 0 1 2]: eigenvalues 2 - sqrt 2, 2, 2 + sqrt 2 with
        // eigenvectors (1, -sqrt 2, 1)/2, (1, 0, -1)/sqrt 2, (1, sqrt 2, 1)/2.
        let m = [2.0, 1.0, 0.0, 1.0, 2.0, 1.0, 0.0, 1.0, 2.0];
        let e = symmetric_eigen(&m, 3).unwrap();
        let r2 = 2f64.sqrt();
        for (got, want) in e.values.iter().zip([2.0 - r2, 2.0, 2.0 + r2]) {
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        }
        // The middle eigenvector up to sign.
        let mid = [e.vectors[1], e.vectors[4], e.vectors[7]];
        let sign = mid[0].signum();
        for (got, want) in mid.iter().zip([1.0 / r2, 0.0, -1.0 / r2]) {
            assert!((got * sign - want).abs() < 1e-12);
        }
        check_decomposition(&m, 3, &e, 1e-12);
    }

    #[test]
    fn diagonal_and_degenerate() {
        let e = symmetric_eigen(&[3.0, 0.0, 0.0, -1.0], 2).unwrap();
        assert_eq!(e.values, vec![-1.0, 3.0]);
        let z = symmetric_eigen(&[0.0; 9], 3).unwrap();
        assert_eq!(z.values, vec![0.0; 3]);
        // Rank one: u u^T with u = (1, 2, 2): eigenvalues 0, 0, 9.
        let u = [1.0, 2.0, 2.0];
        let m: Vec<f64> = (0..9).map(|i| u[i / 3] * u[i % 3]).collect();
        let e = symmetric_eigen(&m, 3).unwrap();
        assert!(e.values[0].abs() < 1e-12 && e.values[1].abs() < 1e-12);
        assert!((e.values[2] - 9.0).abs() < 1e-12);
        check_decomposition(&m, 3, &e, 1e-12);
    }

    #[test]
    fn larger_random_matrix() {
        let n = 48;
        let mut state = 12345u64;
        let mut rand = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut m = vec![0.0; n * n];
        for i in 0..n {
            for j in i..n {
                let x = rand();
                m[i * n + j] = x;
                m[j * n + i] = x;
            }
        }
        let e = symmetric_eigen(&m, n).unwrap();
        assert!(e.values.windows(2).all(|w| w[0] <= w[1]));
        check_decomposition(&m, n, &e, 1e-10);
    }

    #[test]
    fn errors_not_panics() {
        assert!(symmetric_eigen(&[], 0).is_err());
        assert!(symmetric_eigen(&[1.0, 2.0, 3.0], 2).is_err());
        assert_eq!(
            symmetric_eigen(&[1.0, 2.0, 3.0, 4.0], 2),
            Err(MetricError::NotSymmetric)
        );
        assert!(symmetric_eigen(&[f64::NAN], 1).is_err());
        assert!(symmetric_eigen(&[1.0], usize::MAX).is_err());
    }
}
