//! Building blocks: residual graph convolution over joints with a learnable adjacency
//! (Kipf and Welling 2017, as the paper's GCN), and the DCT as fixed matrices.

use candle_core::{DType, Device, Module, Result, Tensor};
use candle_nn::{Dropout, Linear, VarBuilder, linear};
use duet_motion::dct::DctMatrix;

/// The adjacency a graph starts from: self loops and skeleton edges, symmetrically normalised
/// (D^-1/2 A D^-1/2).
pub fn skeleton_adjacency(parents: &[Option<usize>]) -> Vec<f32> {
    let n = parents.len();
    let mut a = vec![0f32; n * n];
    for (j, parent) in parents.iter().enumerate() {
        a[j * n + j] = 1.0;
        if let Some(p) = *parent
            && p < n
        {
            a[j * n + p] = 1.0;
            a[p * n + j] = 1.0;
        }
    }
    let degree: Vec<f32> = (0..n)
        .map(|i| a[i * n..(i + 1) * n].iter().sum::<f32>().max(1.0))
        .collect();
    for i in 0..n {
        for j in 0..n {
            a[i * n + j] /= (degree[i] * degree[j]).sqrt();
        }
    }
    a
}

/// One residual block: `h + dropout(gelu(norm(A h W)))`, A learnable (J x J).
#[derive(Debug, Clone)]
pub struct GraphBlock {
    skeleton: Tensor,
    delta: Tensor,
    weight: Linear,
    norm: Norm,
    dropout: Dropout,
}

impl GraphBlock {
    pub fn new(
        vb: VarBuilder,
        parents: &[Option<usize>],
        width: usize,
        dropout: f32,
    ) -> Result<Self> {
        let n = parents.len();
        let init = Tensor::from_vec(skeleton_adjacency(parents), (n, n), vb.device())?;
        // A = A_skeleton + delta: delta is learned and starts at zero, so a fresh block mixes
        // along the skeleton and training may connect any two joints (a punch links fist and
        // hips). Stored as the delta, so a checkpoint always means the same graph.
        let delta = vb.get_with_hints((n, n), "adj", candle_nn::Init::Const(0.0))?;
        Ok(Self {
            skeleton: init,
            delta,
            weight: linear(width, width, vb.pp("w"))?,
            norm: Norm::new(vb.pp("norm"), width)?,
            dropout: Dropout::new(dropout),
        })
    }

    /// `h`: (B, J, F).
    pub fn forward(&self, h: &Tensor, train: bool) -> Result<Tensor> {
        // Summed on every call: the optimiser updates `delta` in place.
        let adjacency = (&self.skeleton + &self.delta)?;
        let mixed = adjacency.unsqueeze(0)?.broadcast_matmul(h)?; // (B, J, F)
        let out = self.norm.forward(&self.weight.forward(&mixed)?)?.gelu()?;
        h + self.dropout.forward(&out, train)?
    }
}

/// Orthonormal DCT-II of length `n` and its inverse as constant tensors.
#[derive(Debug, Clone)]
pub struct Dct {
    /// (n, n), rows are basis vectors: `coefficients = signal @ forward_t`.
    forward_t: Tensor,
    /// (n, n): `signal = coefficients @ inverse_t`.
    inverse_t: Tensor,
    n: usize,
}

impl Dct {
    pub fn new(n: usize, device: &Device) -> Result<Self> {
        let d = DctMatrix::new(n);
        let forward = Tensor::from_vec(d.forward().to_vec(), (n, n), device)?;
        Ok(Self {
            forward_t: forward.t()?.contiguous()?,
            inverse_t: forward,
            n,
        })
    }

    /// DCT along the last axis (length n).
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        x.broadcast_matmul(&self.forward_t)
    }

    /// Inverse DCT along the last axis.
    pub fn inverse(&self, c: &Tensor) -> Result<Tensor> {
        c.broadcast_matmul(&self.inverse_t)
    }

    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }
}

/// Kullback-Leibler divergence of N(mu, exp(logvar)) from N(0, 1), mean over all entries
/// (paper Eq. for L_kl: -0.5 (1 + sigma - mu^2 - e^sigma)).
pub fn kl_divergence(mu: &Tensor, logvar: &Tensor) -> Result<Tensor> {
    let inner = ((logvar.affine(1.0, 1.0)? - mu.sqr()?)? - logvar.exp()?)?;
    inner.mean_all()?.affine(-0.5, 0.0)
}

/// A tensor of zeros shaped like `x` in f32.
pub fn zeros_like(x: &Tensor) -> Result<Tensor> {
    Tensor::zeros(x.shape(), DType::F32, x.device())
}

/// Layer normalisation over the last axis, written with plain tensor operations: candle-nn's
/// fused `LayerNorm` kernel has no backward pass, which would stop every gradient at it.
#[derive(Debug, Clone)]
pub struct Norm {
    weight: Tensor,
    bias: Tensor,
}

impl Norm {
    pub fn new(vb: VarBuilder, width: usize) -> Result<Self> {
        Ok(Self {
            weight: vb.get_with_hints(width, "weight", candle_nn::Init::Const(1.0))?,
            bias: vb.get_with_hints(width, "bias", candle_nn::Init::Const(0.0))?,
        })
    }

    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let mean = x.mean_keepdim(candle_core::D::Minus1)?;
        let centred = x.broadcast_sub(&mean)?;
        let var = centred.sqr()?.mean_keepdim(candle_core::D::Minus1)?;
        let normed = centred.broadcast_div(&(var + 1e-5)?.sqrt()?)?;
        normed
            .broadcast_mul(&self.weight)?
            .broadcast_add(&self.bias)
    }
}
