//! Orthonormal DCT-II and its inverse as dense matrices, the time transform of the paper's
//! individual in-betweening (Sec. 4.1.1: "we convert the input motion into frequencies using
//! Discrete Cosine Transform").
//!
//! `X[k] = s_k * sum_n x[n] cos(pi (n + 1/2) k / N)` with `s_0 = sqrt(1/N)`, `s_k = sqrt(2/N)`.
//! The matrix is orthogonal, so the inverse (DCT-III) is its transpose.

/// An `n x n` row-major matrix: row `k` is the k-th cosine basis vector.
#[derive(Clone, Debug, PartialEq)]
pub struct DctMatrix {
    n: usize,
    data: Vec<f32>,
}

impl DctMatrix {
    pub fn new(n: usize) -> Self {
        let nf = n as f64;
        let mut data = Vec::with_capacity(n * n);
        for k in 0..n {
            let scale = if k == 0 {
                (1.0 / nf).sqrt()
            } else {
                (2.0 / nf).sqrt()
            };
            for i in 0..n {
                let angle = std::f64::consts::PI * (i as f64 + 0.5) * k as f64 / nf;
                data.push((scale * angle.cos()) as f32);
            }
        }
        Self { n, data }
    }

    pub fn size(&self) -> usize {
        self.n
    }

    /// Row-major DCT matrix (`coefficients = D * signal`).
    pub fn forward(&self) -> &[f32] {
        &self.data
    }

    /// Row-major inverse (the transpose).
    pub fn inverse(&self) -> Vec<f32> {
        let n = self.n;
        (0..n * n)
            .map(|idx| self.data[(idx % n) * n + idx / n])
            .collect()
    }

    /// DCT of one signal of length `n`.
    pub fn transform(&self, signal: &[f32]) -> Vec<f32> {
        let n = self.n;
        (0..n)
            .map(|k| {
                (0..n.min(signal.len()))
                    .map(|i| self.data[k * n + i] * signal[i])
                    .sum()
            })
            .collect()
    }

    /// Inverse DCT of `n` coefficients.
    pub fn inverse_transform(&self, coefficients: &[f32]) -> Vec<f32> {
        let n = self.n;
        (0..n)
            .map(|i| {
                (0..n.min(coefficients.len()))
                    .map(|k| self.data[k * n + i] * coefficients[k])
                    .sum()
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matrix_is_orthonormal_for_many_sizes() {
        for n in [1, 2, 7, 30, 64] {
            let d = DctMatrix::new(n);
            let inv = d.inverse();
            for r in 0..n {
                for c in 0..n {
                    let dot: f32 = (0..n)
                        .map(|k| d.forward()[r * n + k] * inv[k * n + c])
                        .sum();
                    let expected = if r == c { 1.0 } else { 0.0 };
                    assert!((dot - expected).abs() < 1e-5, "n={n} ({r},{c}) = {dot}");
                }
            }
        }
    }

    #[test]
    fn constant_signal_has_only_dc() {
        let d = DctMatrix::new(4);
        let c = d.transform(&[2.0; 4]);
        // sqrt(1/4) * 4 * 2 = 4
        assert!((c[0] - 4.0).abs() < 1e-6);
        assert!(c[1..].iter().all(|v| v.abs() < 1e-6));
        let back = d.inverse_transform(&c);
        assert!(back.iter().all(|v| (v - 2.0).abs() < 1e-6));
    }
}
