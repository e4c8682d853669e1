//! Building blocks: residual graph convolution over joints with a learnable adjacency
//! (Kipf and Welling 2017, as the paper's GCN), and the DCT as fixed matrices.

use candle_core::{DType, Device, Result, Tensor};
use candle_nn::{Dropout, Linear, VarBuilder, linear};
use duet_motion::dct::DctMatrix;

use crate::config::Activation;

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

/// One residual block: `h + dropout(act(norm(A h W + mean_j(h) W_g)))`, A learnable (J x J),
/// the whole-body term `W_g` optional.
#[derive(Debug, Clone)]
pub struct GraphBlock {
    skeleton: Tensor,
    delta: Tensor,
    weight: Linear,
    /// Whole-body mixing: every joint reads the mean of all joints' features through its own
    /// weights, so a block sees the body at once instead of only its skeleton neighbours.
    global: Option<Linear>,
    norm: Norm,
    dropout: Dropout,
    activation: Activation,
}

impl GraphBlock {
    pub fn new(
        vb: VarBuilder,
        parents: &[Option<usize>],
        width: usize,
        dropout: f32,
        activation: Activation,
        global: bool,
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
            global: if global {
                Some(linear(width, width, vb.pp("global"))?)
            } else {
                None
            },
            norm: Norm::new(vb.pp("norm"), width)?,
            dropout: Dropout::new(dropout),
            activation,
        })
    }

    /// `h`: (B, J, F).
    pub fn forward(&self, h: &Tensor, train: bool) -> Result<Tensor> {
        // Summed on every call: the optimiser updates `delta` in place.
        let adjacency = (&self.skeleton + &self.delta)?;
        let (b, j, f) = h.dims3()?;
        // One (J x J) @ (J x B*F) product instead of B small ones.
        let by_joint = h.transpose(0, 1)?.contiguous()?.reshape((j, b * f))?;
        let mixed = adjacency
            .matmul(&by_joint)?
            .reshape((j, b, f))?
            .transpose(0, 1)?
            .contiguous()?; // (B, J, F)
        let mut pre = dense(&self.weight, &mixed)?;
        if let Some(global) = &self.global {
            pre = crate::fused::broadcast_add(&pre, &dense(global, &h.mean_keepdim(1)?)?)?;
        }
        let out = self.activation.apply(&self.norm.forward(&pre)?)?;
        h + self.dropout.forward(&out, train)?
    }
}

/// Orthonormal DCT-II of length `n`, truncated to its `keep` lowest coefficients, and its
/// inverse, as constant tensors. With `keep == n` the pair is exact; with fewer, the inverse
/// of a truncated spectrum is the band-limited signal (smooth by construction).
#[derive(Debug, Clone)]
pub struct Dct {
    /// (n, keep), columns are basis vectors: `coefficients = signal @ forward_t`.
    forward_t: Tensor,
    /// (keep, n): `signal = coefficients @ inverse_t`.
    inverse_t: Tensor,
    n: usize,
}

impl Dct {
    pub fn new(n: usize, device: &Device) -> Result<Self> {
        Self::truncated(n, n, device)
    }

    /// The `keep` lowest coefficients of a length-`n` DCT (`keep` is clamped to 1..=n).
    pub fn truncated(n: usize, keep: usize, device: &Device) -> Result<Self> {
        let d = DctMatrix::new(n);
        let keep = keep.clamp(1, n.max(1));
        let forward = Tensor::from_vec(d.forward().to_vec(), (n, n), device)?.narrow(0, 0, keep)?;
        Ok(Self {
            forward_t: forward.t()?.contiguous()?,
            inverse_t: forward.contiguous()?,
            n,
        })
    }

    /// Coefficients kept.
    pub fn kept(&self) -> usize {
        self.inverse_t.dims().first().copied().unwrap_or(0)
    }

    /// DCT along the last axis (length n).
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        crate::fused::matmul_constant(x, &self.forward_t)
    }

    /// DCT along axis 1 of (B, n, R): (B, keep, R), one product per batch row, no transpose.
    pub fn along_axis1(&self, x: &Tensor) -> Result<Tensor> {
        crate::fused::matmul_constant_axis1(&self.inverse_t, x)
    }

    /// Inverse DCT along the last axis.
    pub fn inverse(&self, c: &Tensor) -> Result<Tensor> {
        crate::fused::matmul_constant(c, &self.inverse_t)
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

/// KL(q || p) between diagonal Gaussians given by means and log-variances, averaged over
/// every element: what pulls a conditional VAE's prior towards its posterior.
pub fn kl_between(
    mu_q: &Tensor,
    logvar_q: &Tensor,
    mu_p: &Tensor,
    logvar_p: &Tensor,
) -> Result<Tensor> {
    let ratio = ((logvar_q.exp()? + (mu_q - mu_p)?.sqr()?)? / logvar_p.exp()?)?;
    ((logvar_p - logvar_q)? + ratio)?
        .affine(1.0, -1.0)?
        .mean_all()?
        .affine(0.5, 0.0)
}

/// A tensor of zeros shaped like `x` in f32.
pub fn zeros_like(x: &Tensor) -> Result<Tensor> {
    Tensor::zeros(x.shape(), DType::F32, x.device())
}

/// Layer normalisation over the last axis, through [`crate::fused::layer_norm`]: candle-nn's
/// fused `LayerNorm` kernel has no backward pass, which would stop every gradient at it, and
/// written with tensor operations it is ten graph nodes.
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
        crate::fused::layer_norm(x, &self.weight, &self.bias)
    }
}

/// A 1D convolution over channels-last sequences, computed as one matrix product followed by
/// shifted sums: `y[t] = b + sum_k W_k x[t + k - padding]`. candle's CPU kernel for the
/// transposed convolution that a convolution's backward pass needs is a direct loop, and
/// unfolding the input (im2col) moves k times the data; one product and k additions of the
/// (smaller) output are cheap both ways; the sums are one fused kernel each way
/// ([`crate::fused::shift_sum`]).
#[derive(Debug, Clone)]
pub struct Conv1d {
    /// (in, kernel * out): the kernel's taps side by side.
    weight: Tensor,
    bias: Tensor,
    kernel: usize,
    padding: usize,
    stride: usize,
}

impl Conv1d {
    pub fn new(
        vb: VarBuilder,
        inputs: usize,
        outputs: usize,
        kernel: usize,
        padding: usize,
        stride: usize,
    ) -> Result<Self> {
        let bound = 1.0 / ((inputs * kernel) as f64).sqrt();
        Ok(Self {
            weight: vb.get_with_hints(
                (inputs, kernel * outputs),
                "weight",
                candle_nn::Init::Uniform {
                    lo: -bound,
                    up: bound,
                },
            )?,
            bias: vb.get_with_hints(
                outputs,
                "bias",
                candle_nn::Init::Uniform {
                    lo: -bound,
                    up: bound,
                },
            )?,
            kernel,
            padding,
            stride: stride.max(1),
        })
    }

    /// (N, T, ..., in) -> (N, T_out, ..., out): the convolution runs along axis 1, every other
    /// axis between it and the channels is carried through.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let inputs = x.dims().last().copied().unwrap_or(0);
        self.sum_taps(&self.taps(x, 0..inputs)?)
    }

    /// Every tap of input channels `rows` at every position: (N, L, ..., rows) -> (N, L, ...,
    /// kernel * out). Taps of several inputs add up (the convolution is linear), so a part of
    /// the input that is the same at every position (a keypose) is multiplied once and
    /// broadcast, instead of being copied to every position first.
    pub fn taps(&self, x: &Tensor, rows: std::ops::Range<usize>) -> Result<Tensor> {
        matmul_last(x, &self.weight.narrow(0, rows.start, rows.len())?)
    }

    /// The convolution's output from its taps ([`Conv1d::taps`]), which must cover every
    /// position: shifted sums along axis 1 over the zero padding, the stride, the bias.
    pub fn sum_taps(&self, taps: &Tensor) -> Result<Tensor> {
        crate::fused::shift_sum(taps, &self.bias, self.kernel, self.padding, self.stride)
    }

    /// The same on channels-first input: (N, in, T) -> (N, out, T_out).
    pub fn forward_channels_first(&self, x: &Tensor) -> Result<Tensor> {
        self.forward(&x.transpose(1, 2)?.contiguous()?)?
            .transpose(1, 2)?
            .contiguous()
    }
}

/// `x @ w` over the last axis of `x` of any rank, as one 2D product: candle runs a batched
/// product as many small ones, each paying the thread pool's overhead.
pub fn matmul_last(x: &Tensor, w: &Tensor) -> Result<Tensor> {
    let dims = x.dims().to_vec();
    let k = dims.last().copied().unwrap_or(1);
    let rows = x.contiguous()?.reshape(((), k))?.matmul(w)?;
    let mut out = dims;
    if let Some(last) = out.last_mut() {
        *last = w.dim(1)?;
    }
    rows.reshape(out)
}

/// A linear layer applied to the last axis of any rank, through [`matmul_last`].
pub fn dense(layer: &Linear, x: &Tensor) -> Result<Tensor> {
    let y = matmul_last(x, &layer.weight().t()?)?;
    match layer.bias() {
        Some(b) => crate::fused::add_bias(&y, b),
        None => Ok(y),
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use candle_core::Device;
    use candle_nn::VarMap;

    /// The largest absolute difference between two tensors of one shape.
    pub(crate) fn max_abs_difference(a: &Tensor, b: &Tensor) -> f32 {
        (a - b)
            .unwrap()
            .abs()
            .unwrap()
            .max_all()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap()
    }

    /// Our convolution (one product, shifted sums) against candle's own `conv1d` on the same
    /// weights: same values for every kernel, padding and stride the networks use.
    #[test]
    fn conv1d_matches_candles_convolution() {
        let device = Device::Cpu;
        for (inputs, outputs, kernel, padding, stride) in
            [(3, 4, 3, 1, 1), (4, 5, 3, 1, 2), (2, 3, 5, 2, 1)]
        {
            let vars = VarMap::new();
            let vb = VarBuilder::from_varmap(&vars, DType::F32, &device);
            let conv = Conv1d::new(vb, inputs, outputs, kernel, padding, stride).unwrap();
            let (n, t) = (2, 11);
            let x = Tensor::randn(0f32, 1.0, (n, t, inputs), &device).unwrap();
            let ours = conv.forward(&x).unwrap();
            // candle's layout: input (N, in, T), kernel (out, in, K) with kernel[o, i, k] the
            // weight of tap k, which we store at weight[i, k * out + o].
            let w = conv
                .weight
                .reshape((inputs, kernel, outputs))
                .unwrap()
                .permute((2, 0, 1))
                .unwrap()
                .contiguous()
                .unwrap();
            let theirs = x
                .transpose(1, 2)
                .unwrap()
                .contiguous()
                .unwrap()
                .conv1d(&w, padding, stride, 1, 1)
                .unwrap()
                .broadcast_add(&conv.bias.reshape((outputs, 1)).unwrap())
                .unwrap()
                .transpose(1, 2)
                .unwrap();
            assert_eq!(
                ours.dims(),
                theirs.dims(),
                "k {kernel} p {padding} s {stride}"
            );
            let diff = max_abs_difference(&ours, &theirs);
            assert!(diff < 1e-5, "k {kernel} p {padding} s {stride}: {diff}");
        }
    }

    /// How much joint `far`'s output of one graph block moves when joint 0's input does, on a
    /// chain of six joints.
    fn reach(global: bool, far: usize) -> f32 {
        let device = Device::Cpu;
        let parents: Vec<Option<usize>> = (0..6usize).map(|j| j.checked_sub(1)).collect();
        let vars = VarMap::new();
        let vb = VarBuilder::from_varmap(&vars, DType::F32, &device);
        let block = GraphBlock::new(vb, &parents, 8, 0.0, Activation::Relu, global).unwrap();
        let h = Tensor::randn(0f32, 1.0, (1, 6, 8), &device).unwrap();
        let bump = Tensor::cat(
            &[
                &Tensor::ones((1, 1, 8), DType::F32, &device).unwrap(),
                &Tensor::zeros((1, 5, 8), DType::F32, &device).unwrap(),
            ],
            1,
        )
        .unwrap();
        let moved = (&h + bump).unwrap();
        let (a, b) = (
            block.forward(&h, false).unwrap(),
            block.forward(&moved, false).unwrap(),
        );
        max_abs_difference(&a.narrow(1, far, 1).unwrap(), &b.narrow(1, far, 1).unwrap())
    }

    /// One block mixes along the skeleton's edges only: joint 3 is three bones from joint 0 and
    /// does not hear of it. With the whole-body term every joint does.
    #[test]
    fn the_whole_body_term_reaches_joints_the_skeleton_edges_do_not() {
        assert!(reach(false, 1) > 1e-3, "a neighbour must hear");
        assert_eq!(reach(false, 3), 0.0);
        assert_eq!(reach(false, 5), 0.0);
        assert!(reach(true, 3) > 1e-3, "{}", reach(true, 3));
        assert!(reach(true, 5) > 1e-3, "{}", reach(true, 5));
    }

    /// Taps of the wrong rank, or a sequence shorter than an unpadded kernel, are errors.
    #[test]
    fn a_convolution_of_the_wrong_shape_is_an_error() {
        let device = Device::Cpu;
        let vars = VarMap::new();
        let vb = VarBuilder::from_varmap(&vars, DType::F32, &device);
        let conv = Conv1d::new(vb, 2, 4, 3, 0, 1).unwrap();
        let flat = Tensor::zeros(12, DType::F32, &device).unwrap();
        assert!(conv.sum_taps(&flat).is_err());
        let short = Tensor::zeros((1, 2, 2), DType::F32, &device).unwrap();
        assert!(conv.forward(&short).is_err());
        let enough = Tensor::zeros((1, 3, 2), DType::F32, &device).unwrap();
        assert_eq!(conv.forward(&enough).unwrap().dims(), &[1, 1, 4]);
    }
}
