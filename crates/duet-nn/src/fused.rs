//! Fused CPU kernels for the layers training spends its time in.
//!
//! candle differentiates every elementary operation on its own: a layer normalisation written
//! with tensor operations is ten graph nodes, and each node's backward pass allocates a zeroed
//! gradient, adds to it, and sums every broadcast operand back to its shape (a strided
//! reduction, candle's slowest CPU kernel). A ReLU's backward alone is five passes over its
//! input. The operations here do the same arithmetic as one node each, forward and backward in
//! one loop, and are checked against candle's own composition, values and gradients alike
//! (tests below).
//!
//! Every kernel works on contiguous `f32` CPU tensors (inputs are made contiguous first, which
//! is free when they already are); any other dtype or device is an error, never a wrong result.
//!
//! [`set_enabled`]`(false)` runs the same layers as candle compositions instead (what every
//! model ran before these kernels), so `duet bench --train` can time both in one process.

use std::sync::atomic::{AtomicBool, Ordering};

use candle_core::{
    CpuStorage, CustomOp1, CustomOp2, CustomOp3, D, Layout, Result, Shape, Storage, Tensor, bail,
};

static ENABLED: AtomicBool = AtomicBool::new(true);

/// Chooses the fused kernels (the default) or candle's compositions for every layer of every
/// model in this process. The results agree to float rounding; only the speed differs.
pub fn set_enabled(on: bool) {
    ENABLED.store(on, Ordering::Relaxed);
}

/// Whether the layers run the fused kernels.
pub fn enabled() -> bool {
    ENABLED.load(Ordering::Relaxed)
}

/// Epsilon of [`layer_norm`], added to the variance.
pub const NORM_EPS: f32 = 1e-5;

/// The elements of a contiguous f32 CPU storage as laid out.
fn elements<'a>(storage: &'a CpuStorage, layout: &Layout) -> Result<&'a [f32]> {
    let data = storage.as_slice::<f32>()?;
    match layout.contiguous_offsets() {
        Some((start, end)) => Ok(&data[start..end]),
        None => bail!("fused kernels need contiguous input"),
    }
}

/// Runs `f` on the elements of `t` (made contiguous first).
fn with_elements<R>(t: &Tensor, f: impl FnOnce(&[f32]) -> Result<R>) -> Result<R> {
    let t = t.contiguous()?;
    let (storage, layout) = t.storage_and_layout();
    match &*storage {
        Storage::Cpu(cpu) => f(elements(cpu, layout)?),
        _ => bail!("fused kernels run on the CPU"),
    }
}

/// `(rows, width)` of a tensor whose last axis is `width` wide.
fn rows_of(shape: &Shape, width: usize) -> Result<usize> {
    let last = shape.dims().last().copied().unwrap_or(1);
    if last != width || width == 0 {
        bail!("last axis {last} does not match a width of {width}")
    }
    Ok(shape.elem_count() / width)
}

fn tensor_like(data: Vec<f32>, like: &Tensor) -> Result<Tensor> {
    Tensor::from_vec(data, like.shape(), like.device())
}

/// `max(x, 0)`, with the gradient passed where `x >= 0`, as candle's own ReLU.
pub fn relu(x: &Tensor) -> Result<Tensor> {
    if enabled() { fused_relu(x) } else { x.relu() }
}

/// ReLU is clamping to `[0, inf)`: the same forward pass, and the gradient passed where
/// `x >= 0`, as candle's own ReLU passes it.
fn fused_relu(x: &Tensor) -> Result<Tensor> {
    fused_clamp(x, 0.0, f32::INFINITY)
}

/// `x` clamped to `[lo, hi]`, the gradient passed where `lo <= x <= hi`, as candle's own
/// `clamp` with scalar bounds (which, composed of a maximum and a minimum against broadcast
/// scalars, also computes a gradient for each bound).
pub fn clamp(x: &Tensor, lo: f32, hi: f32) -> Result<Tensor> {
    if enabled() {
        fused_clamp(x, lo, hi)
    } else {
        x.clamp(lo, hi)
    }
}

fn fused_clamp(x: &Tensor, lo: f32, hi: f32) -> Result<Tensor> {
    if lo.is_nan() || hi.is_nan() || lo > hi {
        bail!("cannot clamp to [{lo}, {hi}]")
    }
    x.contiguous()?.apply_op1(Clamp { lo, hi })
}

struct Clamp {
    lo: f32,
    hi: f32,
}

impl CustomOp1 for Clamp {
    fn name(&self) -> &'static str {
        "duet-clamp"
    }

    fn cpu_fwd(&self, storage: &CpuStorage, layout: &Layout) -> Result<(CpuStorage, Shape)> {
        let x = elements(storage, layout)?;
        let y = x.iter().map(|&v| v.max(self.lo).min(self.hi)).collect();
        Ok((CpuStorage::F32(y), layout.shape().clone()))
    }

    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad: &Tensor) -> Result<Option<Tensor>> {
        let grad = grad.contiguous()?;
        let passed = with_elements(arg, |x| {
            with_elements(&grad, |g| {
                Ok(x.iter()
                    .zip(g)
                    .map(|(&x, &g)| {
                        if (self.lo..=self.hi).contains(&x) {
                            g
                        } else {
                            0.0
                        }
                    })
                    .collect::<Vec<f32>>())
            })
        })?;
        Ok(Some(tensor_like(passed, arg)?))
    }
}

/// A product with a constant matrix `c` (never trained: the DCT's basis), differentiated for
/// `x` only. candle differentiates both operands of every product, so a constant's gradient
/// (as many multiplications as the product itself) would be computed and thrown away.
#[derive(Clone)]
enum ConstantProduct {
    /// `x @ c` over the last axis of `x` (any rank).
    Last(Tensor),
    /// `c @ x[b]` for every `b` of `x` (B, n, R), `c` (keep, n): along axis 1.
    Axis1(Tensor),
}

impl ConstantProduct {
    /// The product on `x` detached from the graph, then tied back to `x` by this op.
    fn apply(self, x: &Tensor) -> Result<Tensor> {
        if !enabled() {
            return self.product(x);
        }
        let product = self.product(&x.detach())?;
        x.apply_op2(&product, self)
    }

    fn product(&self, x: &Tensor) -> Result<Tensor> {
        match self {
            Self::Last(c) => crate::layers::matmul_last(x, c),
            Self::Axis1(c) => {
                let (b, _, _) = x.dims3()?;
                let (keep, n) = c.dims2()?;
                c.broadcast_as((b, keep, n))?.matmul(&x.contiguous()?)
            }
        }
    }
}

/// `x @ c` for a constant `c` (see [`ConstantProduct`]).
pub fn matmul_constant(x: &Tensor, c: &Tensor) -> Result<Tensor> {
    ConstantProduct::Last(c.detach()).apply(x)
}

/// `c @ x[b]` for every row `b` of `x` (B, n, R) and a constant `c` (keep, n).
pub fn matmul_constant_axis1(c: &Tensor, x: &Tensor) -> Result<Tensor> {
    ConstantProduct::Axis1(c.detach()).apply(x)
}

impl CustomOp2 for ConstantProduct {
    fn name(&self) -> &'static str {
        "duet-constant-product"
    }

    /// The product itself, computed beforehand on the detached input: passed through.
    fn cpu_fwd(
        &self,
        _s1: &CpuStorage,
        _l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        Ok((
            CpuStorage::F32(elements(s2, l2)?.to_vec()),
            l2.shape().clone(),
        ))
    }

    fn bwd(
        &self,
        _x: &Tensor,
        _product: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let dx = match self {
            Self::Last(c) => crate::layers::matmul_last(grad, &c.t()?.contiguous()?)?,
            Self::Axis1(c) => {
                let (b, _, _) = grad.dims3()?;
                let ct = c.t()?.contiguous()?;
                let (n, keep) = ct.dims2()?;
                ct.broadcast_as((b, n, keep))?.matmul(&grad.contiguous()?)?
            }
        };
        Ok((Some(dx), None))
    }
}

/// Sums over the rows of a `(rows, width)` buffer: the gradient of a bias added to every row.
fn column_sums(g: &[f32], width: usize) -> Vec<f32> {
    let mut sums = vec![0f32; width];
    for row in g.chunks_exact(width) {
        for (s, &v) in sums.iter_mut().zip(row) {
            *s += v;
        }
    }
    sums
}

/// `x + bias` with `bias` (W) added along the last axis of `x` (..., W): a
/// [`broadcast_add`] of the bias shaped (1, .., 1, W).
pub fn add_bias(x: &Tensor, bias: &Tensor) -> Result<Tensor> {
    let mut dims = vec![1; x.rank().saturating_sub(1)];
    dims.push(bias.elem_count());
    broadcast_add(x, &bias.reshape(dims)?)
}

/// `x + y` with `y` broadcast along any axes of `x` (of the same rank, `y` 1 or `x`'s size
/// along each); any other pair of shapes goes to candle's `broadcast_add`. candle sums a
/// broadcast operand's gradient back with a strided reduction per broadcast axis; this adds
/// the gradient up in one pass.
pub fn broadcast_add(x: &Tensor, y: &Tensor) -> Result<Tensor> {
    let (dx, dy) = (x.dims(), y.dims());
    let fits = dx.len() == dy.len() && dx.iter().zip(dy).all(|(&a, &b)| b == a || b == 1);
    if enabled() && fits {
        fused_broadcast_add(x, y)
    } else {
        x.broadcast_add(y)
    }
}

fn fused_broadcast_add(x: &Tensor, y: &Tensor) -> Result<Tensor> {
    x.contiguous()?.apply_op2(&y.contiguous()?, BroadcastAdd)
}

struct BroadcastAdd;

/// Calls `f(x_offset, y_offset, along)` for every row of `x` (its last axis, contiguous) with
/// where the row meets `y`: a row of `y` as long when `along`, else one element of `y`
/// repeated (`y` broadcast along the last axis).
fn broadcast_runs(x: &[usize], y: &[usize], mut f: impl FnMut(usize, usize, bool)) {
    let rank = x.len();
    if rank == 0 {
        f(0, 0, false);
        return;
    }
    // y's element stride along each axis (0 where it is broadcast).
    let mut strides = vec![0usize; rank];
    let mut step = 1;
    for i in (0..rank).rev() {
        strides[i] = if y[i] == 1 { 0 } else { step };
        step *= y[i];
    }
    let run = x[rank - 1];
    let outer: usize = x[..rank - 1].iter().product();
    let mut index = vec![0usize; rank - 1];
    let mut y_offset = 0;
    for row in 0..outer {
        f(row * run, y_offset, y[rank - 1] != 1);
        // The next row's y offset: an odometer over the outer axes.
        for axis in (0..rank - 1).rev() {
            index[axis] += 1;
            y_offset += strides[axis];
            if index[axis] < x[axis] {
                break;
            }
            y_offset -= strides[axis] * index[axis];
            index[axis] = 0;
        }
    }
}

impl CustomOp2 for BroadcastAdd {
    fn name(&self) -> &'static str {
        "duet-broadcast-add"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (x, y) = (elements(s1, l1)?, elements(s2, l2)?);
        let (dx, dy) = (l1.dims(), l2.dims());
        if dx.len() != dy.len() || dx.iter().zip(dy).any(|(&a, &b)| b != a && b != 1) {
            bail!("cannot broadcast {dy:?} onto {dx:?}")
        }
        let mut out = x.to_vec();
        let run = dx.last().copied().unwrap_or(1);
        broadcast_runs(dx, dy, |o, yo, along| {
            let row = &mut out[o..o + run];
            if along {
                for (v, &y) in row.iter_mut().zip(&y[yo..yo + run]) {
                    *v += y;
                }
            } else {
                for v in row {
                    *v += y[yo];
                }
            }
        });
        Ok((CpuStorage::F32(out), l1.shape().clone()))
    }

    fn bwd(
        &self,
        x: &Tensor,
        y: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let (dx, dy) = (x.dims(), y.dims());
        let run = dx.last().copied().unwrap_or(1);
        let sums = with_elements(grad, |g| {
            let mut sums = vec![0f32; y.elem_count()];
            broadcast_runs(dx, dy, |o, yo, along| {
                let row = &g[o..o + run];
                if along {
                    for (s, &g) in sums[yo..yo + run].iter_mut().zip(row) {
                        *s += g;
                    }
                } else {
                    sums[yo] += row.iter().sum::<f32>();
                }
            });
            Ok(sums)
        })?;
        Ok((Some(grad.clone()), Some(tensor_like(sums, y)?)))
    }
}

/// Layer normalisation over the last axis, `(x - mean) / sqrt(var + eps) * weight + bias`
/// (biased variance), with `weight` and `bias` (W) for `x` (..., W).
pub fn layer_norm(x: &Tensor, weight: &Tensor, bias: &Tensor) -> Result<Tensor> {
    if enabled() {
        fused_layer_norm(x, weight, bias)
    } else {
        composed_layer_norm(x, weight, bias)
    }
}

fn fused_layer_norm(x: &Tensor, weight: &Tensor, bias: &Tensor) -> Result<Tensor> {
    x.contiguous()?
        .apply_op3(&weight.contiguous()?, &bias.contiguous()?, LayerNorm)
}

fn composed_layer_norm(x: &Tensor, weight: &Tensor, bias: &Tensor) -> Result<Tensor> {
    let mean = x.mean_keepdim(D::Minus1)?;
    let centred = x.broadcast_sub(&mean)?;
    let var = centred.sqr()?.mean_keepdim(D::Minus1)?;
    let normed = centred.broadcast_div(&(var + f64::from(NORM_EPS))?.sqrt()?)?;
    normed.broadcast_mul(weight)?.broadcast_add(bias)
}

struct LayerNorm;

/// A row's mean and `1 / sqrt(var + eps)`.
fn moments(row: &[f32]) -> (f32, f32) {
    let n = row.len() as f32;
    let mean = row.iter().sum::<f32>() / n;
    let var = row.iter().map(|&v| (v - mean) * (v - mean)).sum::<f32>() / n;
    (mean, 1.0 / (var + NORM_EPS).sqrt())
}

impl CustomOp3 for LayerNorm {
    fn name(&self) -> &'static str {
        "duet-layer-norm"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (x, w, b) = (elements(s1, l1)?, elements(s2, l2)?, elements(s3, l3)?);
        if w.len() != b.len() {
            bail!("layer norm weight {} and bias {} differ", w.len(), b.len())
        }
        rows_of(l1.shape(), w.len())?;
        let mut y = vec![0f32; x.len()];
        for (row, out) in x.chunks_exact(w.len()).zip(y.chunks_exact_mut(w.len())) {
            let (mean, inv) = moments(row);
            for (((o, &v), &w), &b) in out.iter_mut().zip(row).zip(w).zip(b) {
                *o = (v - mean) * inv * w + b;
            }
        }
        Ok((CpuStorage::F32(y), l1.shape().clone()))
    }

    fn bwd(
        &self,
        x: &Tensor,
        weight: &Tensor,
        bias: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let width = weight.elem_count();
        let w = weight.contiguous()?.flatten_all()?.to_vec1::<f32>()?;
        let (dx, dw, db) = with_elements(x, |x| {
            with_elements(grad, |g| {
                let mut dx = vec![0f32; x.len()];
                let mut dw = vec![0f32; width];
                let mut db = vec![0f32; width];
                let mut dxhat = vec![0f32; width];
                let n = width as f32;
                for ((row, g), out) in x
                    .chunks_exact(width)
                    .zip(g.chunks_exact(width))
                    .zip(dx.chunks_exact_mut(width))
                {
                    let (mean, inv) = moments(row);
                    let (mut sum, mut dot) = (0f32, 0f32);
                    for i in 0..width {
                        let xhat = (row[i] - mean) * inv;
                        dw[i] += g[i] * xhat;
                        db[i] += g[i];
                        dxhat[i] = g[i] * w[i];
                        sum += dxhat[i];
                        dot += dxhat[i] * xhat;
                    }
                    let (sum, dot) = (sum / n, dot / n);
                    for i in 0..width {
                        let xhat = (row[i] - mean) * inv;
                        out[i] = inv * (dxhat[i] - sum - xhat * dot);
                    }
                }
                Ok((dx, dw, db))
            })
        })?;
        Ok((
            Some(tensor_like(dx, x)?),
            Some(tensor_like(dw, weight)?),
            Some(tensor_like(db, bias)?),
        ))
    }
}

/// The shifted sums of a 1D convolution's taps along axis 1, plus its bias.
///
/// `taps` is `(N, L, M.., kernel * out)`, every tap of every input position side by side (tap
/// `k` in columns `k * out..(k + 1) * out`); the result is `(N, T, M.., out)` with
/// `y[t] = bias + sum_k taps[t * stride + k - padding, k]` over the positions inside the
/// sequence (zero padding) and `T = ceil((L + 2 padding + 1 - kernel) / stride)`.
pub fn shift_sum(
    taps: &Tensor,
    bias: &Tensor,
    kernel: usize,
    padding: usize,
    stride: usize,
) -> Result<Tensor> {
    let shift = ShiftSum::new(taps, bias, kernel, padding, stride)?;
    if enabled() {
        shift.fused(taps, bias)
    } else {
        shift.composed(taps, bias)
    }
}

#[derive(Clone, Copy)]
struct ShiftSum {
    n: usize,
    l: usize,
    /// Positions between the sequence axis and the channels, carried through.
    inner: usize,
    kernel: usize,
    outputs: usize,
    padding: usize,
    stride: usize,
    /// Positions of the padded sequence a kernel fits at (before the stride).
    full: usize,
}

impl ShiftSum {
    fn new(
        taps: &Tensor,
        bias: &Tensor,
        kernel: usize,
        padding: usize,
        stride: usize,
    ) -> Result<Self> {
        let dims = taps.dims();
        let outputs = bias.elem_count();
        let &[n, l, .., last] = dims else {
            bail!("convolution taps must be (N, L, ..., taps), not {dims:?}")
        };
        if kernel == 0 || outputs == 0 || last != kernel * outputs {
            bail!("taps of width {last} are not {kernel} taps of {outputs} outputs")
        }
        let Some(full) = (l + 2 * padding + 1)
            .checked_sub(kernel)
            .filter(|&full| full > 0)
        else {
            bail!(
                "a sequence of {l} padded by {padding} on each side is shorter than the kernel of {kernel}"
            )
        };
        let stride = stride.max(1);
        Ok(Self {
            n,
            l,
            inner: dims[2..dims.len() - 1].iter().product(),
            kernel,
            outputs,
            padding,
            stride,
            full,
        })
    }

    /// Output positions.
    fn kept(&self) -> usize {
        self.full.div_ceil(self.stride)
    }

    fn fused(self, taps: &Tensor, bias: &Tensor) -> Result<Tensor> {
        let dims = taps.dims();
        let mut out = dims[..dims.len() - 1].to_vec();
        out[1] = self.kept();
        out.push(self.outputs);
        taps.contiguous()?
            .apply_op2(&bias.contiguous()?, self)?
            .reshape(out)
    }

    /// The same with candle operations: pad, shift by views, sum, subsample, add the bias.
    fn composed(self, taps: &Tensor, bias: &Tensor) -> Result<Tensor> {
        let dims = taps.dims();
        let mut shape = dims[..dims.len() - 1].to_vec();
        shape.extend([self.kernel, self.outputs]);
        let taps = taps.reshape(shape)?;
        let tap_axis = taps.rank() - 2;
        let padded = taps.pad_with_zeros(1, self.padding, self.padding)?;
        let tap = |k: usize| -> Result<Tensor> {
            padded
                .narrow(1, k, self.full)?
                .narrow(tap_axis, k, 1)?
                .squeeze(tap_axis)
        };
        let mut sum = tap(0)?;
        for k in 1..self.kernel {
            sum = (sum + tap(k)?)?;
        }
        if self.stride > 1 {
            let keep: Vec<u32> = (0..self.full)
                .step_by(self.stride)
                .map(|i| i as u32)
                .collect();
            let keep = Tensor::from_vec(keep.clone(), keep.len(), taps.device())?;
            sum = sum.contiguous()?.index_select(&keep, 1)?;
        }
        sum.broadcast_add(bias)
    }

    /// Every (output position, input position, tap) the convolution links, as element offsets
    /// of one batch row: `f(output_offset, tap_offset)` with both pointing at `outputs`
    /// contiguous channels.
    fn for_each_link(&self, mut f: impl FnMut(usize, usize)) {
        let (inner, out, kernel) = (self.inner, self.outputs, self.kernel);
        for t in 0..self.kept() {
            for k in 0..kernel {
                let Some(i) = (t * self.stride + k).checked_sub(self.padding) else {
                    continue;
                };
                if i >= self.l {
                    continue;
                }
                for m in 0..inner {
                    f((t * inner + m) * out, ((i * inner + m) * kernel + k) * out);
                }
            }
        }
    }
}

impl CustomOp2 for ShiftSum {
    fn name(&self) -> &'static str {
        "duet-shift-sum"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (taps, bias) = (elements(s1, l1)?, elements(s2, l2)?);
        let row_in = self.l * self.inner * self.kernel * self.outputs;
        let row_out = self.kept() * self.inner * self.outputs;
        if taps.len() != self.n * row_in || bias.len() != self.outputs {
            bail!("shift-sum input does not match its shape")
        }
        let mut y = vec![0f32; self.n * row_out];
        for (src, dst) in taps.chunks_exact(row_in).zip(y.chunks_exact_mut(row_out)) {
            for position in dst.chunks_exact_mut(self.outputs) {
                position.copy_from_slice(bias);
            }
            self.for_each_link(|o, i| {
                for (d, &s) in dst[o..o + self.outputs]
                    .iter_mut()
                    .zip(&src[i..i + self.outputs])
                {
                    *d += s;
                }
            });
        }
        Ok((
            CpuStorage::F32(y),
            Shape::from((self.n, self.kept() * self.inner * self.outputs)),
        ))
    }

    fn bwd(
        &self,
        taps: &Tensor,
        bias: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let row_in = self.l * self.inner * self.kernel * self.outputs;
        let row_out = self.kept() * self.inner * self.outputs;
        let (dtaps, dbias) = with_elements(grad, |g| {
            let mut dtaps = vec![0f32; self.n * row_in];
            for (src, dst) in g.chunks_exact(row_out).zip(dtaps.chunks_exact_mut(row_in)) {
                self.for_each_link(|o, i| {
                    for (d, &s) in dst[i..i + self.outputs]
                        .iter_mut()
                        .zip(&src[o..o + self.outputs])
                    {
                        *d += s;
                    }
                });
            }
            Ok((dtaps, column_sums(g, self.outputs)))
        })?;
        Ok((
            Some(tensor_like(dtaps, taps)?),
            Some(tensor_like(dbias, bias)?),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{DType, Device, Var};

    fn random(shape: &[usize], seed: u64) -> Var {
        let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        let data: Vec<f32> = (0..shape.iter().product::<usize>())
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0
            })
            .collect();
        Var::from_tensor(&Tensor::from_vec(data, shape, &Device::Cpu).unwrap()).unwrap()
    }

    fn max_difference(a: &Tensor, b: &Tensor) -> f32 {
        assert_eq!(a.dims(), b.dims());
        (a - b)
            .unwrap()
            .abs()
            .unwrap()
            .flatten_all()
            .unwrap()
            .max(0)
            .unwrap()
            .to_scalar::<f32>()
            .unwrap()
    }

    /// Values and the gradients of `vars` of `fused` and `reference` agree within `tol`, for a
    /// loss that weighs every output differently (so a gradient sent to the wrong element
    /// shows).
    fn agree(vars: &[&Var], fused: impl Fn() -> Tensor, reference: impl Fn() -> Tensor, tol: f32) {
        let (a, b) = (fused(), reference());
        assert!(max_difference(&a, &b) < tol, "values differ");
        let weights = random(a.dims(), 99);
        let loss = |y: &Tensor| (y * weights.as_tensor()).unwrap().sum_all().unwrap();
        let (ga, gb) = (loss(&a).backward().unwrap(), loss(&b).backward().unwrap());
        for (i, v) in vars.iter().enumerate() {
            let (da, db) = (ga.get(v).unwrap(), gb.get(v).unwrap());
            let d = max_difference(da, db);
            assert!(d < tol, "gradient {i} differs by {d}");
        }
    }

    #[test]
    fn relu_matches_candles() {
        let x = random(&[4, 7, 9], 1);
        agree(
            &[&x],
            || fused_relu(&x).unwrap(),
            || x.relu().unwrap(),
            1e-7,
        );
    }

    #[test]
    fn clamp_matches_candles() {
        // Values on both sides of both bounds.
        let x = Var::from_tensor(&(random(&[5, 8, 3], 11).as_tensor() * 3.0).unwrap()).unwrap();
        agree(
            &[&x],
            || fused_clamp(&x, -1.5, 2.0).unwrap(),
            || x.clamp(-1.5f32, 2.0f32).unwrap(),
            1e-7,
        );
    }

    #[test]
    fn add_bias_matches_a_broadcast_add() {
        let (x, b) = (random(&[3, 5, 6], 2), random(&[6], 3));
        agree(
            &[&x, &b],
            || add_bias(&x, &b).unwrap(),
            || x.broadcast_add(&b).unwrap(),
            1e-5,
        );
    }

    #[test]
    fn broadcast_add_matches_candles_on_every_broadcast_pattern() {
        let x = random(&[3, 4, 5, 6], 12);
        for (i, dims) in [
            [3, 4, 5, 6],
            [3, 1, 5, 6],
            [1, 4, 1, 6],
            [3, 4, 5, 1],
            [1, 1, 1, 1],
            [3, 1, 1, 1],
        ]
        .iter()
        .enumerate()
        {
            let y = random(dims, 20 + i as u64);
            agree(
                &[&x, &y],
                || fused_broadcast_add(&x, &y).unwrap(),
                || x.broadcast_add(&y).unwrap(),
                1e-5,
            );
        }
        // Shapes it does not take go to candle, which broadcasts both sides.
        let (a, b) = (random(&[3, 1, 2], 30), random(&[1, 4, 2], 31));
        assert_eq!(broadcast_add(&a, &b).unwrap().dims(), &[3, 4, 2]);
        assert!(fused_broadcast_add(&a, &b).is_err());
    }

    #[test]
    fn constant_products_match_candles() {
        let (x, c) = (random(&[2, 3, 7], 40), random(&[7, 4], 41));
        agree(
            &[&x],
            || ConstantProduct::Last(c.detach()).apply(&x).unwrap(),
            || crate::layers::matmul_last(&x, &c).unwrap(),
            1e-5,
        );
        let (x, c) = (random(&[2, 7, 5], 42), random(&[3, 7], 43));
        agree(
            &[&x],
            || ConstantProduct::Axis1(c.detach()).apply(&x).unwrap(),
            || c.broadcast_as((2, 3, 7)).unwrap().matmul(&x).unwrap(),
            1e-5,
        );
    }

    #[test]
    fn layer_norm_matches_its_composition() {
        let (x, w, b) = (random(&[3, 4, 16], 4), random(&[16], 5), random(&[16], 6));
        agree(
            &[&x, &w, &b],
            || fused_layer_norm(&x, &w, &b).unwrap(),
            || composed_layer_norm(&x, &w, &b).unwrap(),
            1e-4,
        );
    }

    #[test]
    fn shift_sum_matches_padded_shifted_views() {
        // (N, L, kernel * out) and (N, L, M, kernel * out); strides 1 and 2, with and without
        // padding.
        for (dims, kernel, padding, stride) in [
            (vec![2, 9, 3 * 4], 3, 1, 1),
            (vec![2, 9, 5, 3 * 4], 3, 1, 2),
            (vec![1, 8, 5 * 2], 5, 0, 1),
            (vec![3, 6, 2, 4 * 3], 4, 2, 3),
        ] {
            let outputs = dims[dims.len() - 1] / kernel;
            let (taps, bias) = (random(&dims, 7), random(&[outputs], 8));
            let shift = || ShiftSum::new(&taps, &bias, kernel, padding, stride).unwrap();
            agree(
                &[&taps, &bias],
                || shift().fused(&taps, &bias).unwrap(),
                || shift().composed(&taps, &bias).unwrap(),
                1e-5,
            );
        }
    }

    #[test]
    fn wrong_shapes_and_dtypes_are_errors() {
        let x = Tensor::zeros((2, 3), DType::F32, &Device::Cpu).unwrap();
        let b = Tensor::zeros(4, DType::F32, &Device::Cpu).unwrap();
        assert!(add_bias(&x, &b).is_err());
        assert!(layer_norm(&x, &b, &b).is_err());
        assert!(shift_sum(&x, &b, 3, 0, 1).is_err());
        let short = Tensor::zeros((1, 2, 6), DType::F32, &Device::Cpu).unwrap();
        assert!(
            shift_sum(
                &short,
                &Tensor::zeros(2, DType::F32, &Device::Cpu).unwrap(),
                3,
                0,
                1
            )
            .is_err()
        );
        assert!(fused_relu(&x.to_dtype(DType::F64).unwrap()).is_err());
        assert!(fused_clamp(&x, 1.0, -1.0).is_err());
    }
}
