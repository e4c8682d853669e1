//! The learned linear baseline: the floor a network must clear. Ridge regression, in closed
//! form, of each character's offsets from interpolation, fitted on the training takes; and
//! the same ridge corrected by an MLP on the same inputs ([`LinearBaseline::fit_mlp`]), which
//! asks whether that floor is low only because it is linear.
//!
//! Each segment (from the last known frame to a keypose `n` frames later) is worked in the
//! keypose's own root frame. The offsets from the straight line are written on a sine basis,
//! `sin(k pi s)` for `k = 1..=K` over the segment's normalised time `s` in [0, 1], which
//! vanishes at both ends: the baseline leaves the last known frame continuously and lands on
//! the keypose exactly. The K coefficients of every joint channel are a linear function of
//! the last frame's offset from the keypose, its velocity, the keypose itself, each of them
//! also times the gap length, and the gap length itself. (Without the keypose among the
//! inputs the fit only knows how far each joint has to go, not what pose it goes to: on
//! the sparring validation bout that scored L2P@30 5.392 against 4.454 with it.)

use candle_core::{DType, Device, Tensor};
use candle_nn::Optimizer;
use duet_data::rng::SplitMix64;
use duet_motion::Transform;
use duet_motion::features::Frame;
use duet_motion::features::{CHANNELS, JointFeature, change_frame};
use duet_motion::root::BodyJoints;
use duet_motion::root::character_root;
use duet_nn::linear_prior::{BASIS, GAPS, LinearPriorWeights, basis, input_count, inputs};

use crate::EvalError;
use crate::motion::PairMotion;
use crate::nets::{Mlp, Standardiser, adam};

/// At most this many training segments (starts are spread evenly over the takes' frames).
const MAX_SEGMENTS: usize = 12_000;
/// Ridge penalties tried, per training segment, on standardised inputs; the one with the least
/// error on held-out blocks of segments (every tenth block of [`HELD_BLOCK`], left out of that
/// fit) is refitted on all of them.
const RIDGE: [f64; 6] = [1e-4, 1e-3, 1e-2, 1e-1, 1.0, 10.0];
/// Passes of the subspace iteration that finds the factored prior's output directions.
const SUBSPACE_PASSES: usize = 8;

/// A fitted learned in-betweener: ridge regression (the `linear` floor) or, with
/// [`LinearBaseline::fit_mlp`], the ridge corrected by a small MLP on the same inputs (`mlp`).
#[derive(Clone, Debug)]
pub struct LinearBaseline {
    /// (inputs + 1, BASIS * J * C) row-major, the last row the constant's.
    ridge_weights: Vec<f64>,
    /// The MLP of what the ridge leaves, predicting it standardised by the `Standardiser`.
    network: Option<(Mlp, Standardiser)>,
    /// Per input: mean and scale it was standardised with.
    input_mean: Vec<f64>,
    input_scale: Vec<f64>,
    /// The most standard deviations an input may read: a network's prior's bound
    /// ([`duet_nn::linear_prior::INPUT_BOUND`]); none for the fitted floor, which reads its
    /// inputs as they are.
    input_bound: Option<f64>,
    inputs: usize,
    outputs: usize,
    joints: usize,
    body: BodyJoints,
    /// Segments it was fitted on (0 for a network's prior, [`LinearBaseline::from_prior`]).
    pub segments: usize,
    /// The penalty chosen on the held-out segments (per segment, standardised inputs); NaN
    /// for a network's prior.
    pub ridge: f64,
}

/// Settings of [`LinearBaseline::fit_mlp`].
#[derive(Clone, Copy, Debug)]
pub struct MlpSettings {
    /// Width of each of the two hidden layers.
    pub hidden: usize,
    /// At most this many passes over the training segments.
    pub epochs: usize,
    /// Stop after this many passes without a better held-out error.
    pub patience: usize,
    pub batch: usize,
    pub learning_rate: f64,
}

impl Default for MlpSettings {
    fn default() -> Self {
        Self {
            hidden: 512,
            epochs: 200,
            patience: 10,
            batch: 128,
            learning_rate: 1e-3,
        }
    }
}

/// The training segments of [`LinearBaseline`], inputs standardised.
struct SegmentSet {
    /// (rows, inputs) row-major, standardised.
    xs: Vec<f64>,
    /// (rows, outputs) row-major: the sine coefficients of the offsets from the line.
    ys: Vec<f64>,
    rows: usize,
    inputs: usize,
    outputs: usize,
    joints: usize,
    input_mean: Vec<f64>,
    input_scale: Vec<f64>,
}

/// Consecutive segments the fits hold out together (about six seconds of a take at the
/// segment stride of salsa): neighbouring segments share most of their frames, so holding out
/// single ones would score the fit on motion it was trained on.
const HELD_BLOCK: usize = 100;

/// The normal equations of a least-squares fit of `Y` (rows, o) on `X` (rows, d), in f64:
/// formed once, solved for every penalty tried.
struct Normal {
    /// `X^T X`, (d, d) row-major.
    gram: Vec<f64>,
    /// `X^T Y`, (d, o).
    xty: Tensor,
    rows: usize,
}

impl Normal {
    fn new(x: &Tensor, y: &Tensor) -> candle_core::Result<Self> {
        let xt = x.t()?.contiguous()?;
        Ok(Self {
            gram: xt.matmul(x)?.flatten_all()?.to_vec1()?,
            xty: xt.matmul(y)?,
            rows: x.dim(0)?,
        })
    }

    /// The equations of both sets of rows together.
    fn plus(&self, other: &Self) -> candle_core::Result<Self> {
        Ok(Self {
            gram: self
                .gram
                .iter()
                .zip(&other.gram)
                .map(|(a, b)| a + b)
                .collect(),
            xty: (&self.xty + &other.xty)?,
            rows: self.rows + other.rows,
        })
    }

    /// Ridge weights `(X^T X + ridge rows I)^-1 X^T Y`, (d, o).
    fn solve(&self, ridge: f64) -> candle_core::Result<Tensor> {
        let n = self.xty.dim(0)?;
        let mut a = self.gram.clone();
        for i in 0..n {
            a[i * n + i] += ridge * self.rows as f64;
        }
        Tensor::from_vec(invert(&a, n)?, (n, n), &Device::Cpu)?.matmul(&self.xty)
    }
}

/// Features of `frame` in frame `to` (a transform to world), flattened.
fn flat(frame: &[JointFeature], to: &Transform) -> Vec<f64> {
    change_frame(frame, &Transform::IDENTITY, to)
        .iter()
        .flat_map(|f| f.to_array().map(f64::from))
        .collect()
}

/// One segment in its keypose's frame: the inputs, the straight line, and the keypose.
struct Segment {
    inputs: Vec<f64>,
    /// Last known frame's offsets from the keypose.
    last: Vec<f64>,
    key: Vec<f64>,
    root: Transform,
    frames: usize,
}

impl Segment {
    fn new(
        before: &[JointFeature],
        last: &[JointFeature],
        key: &[JointFeature],
        frames: usize,
        body: &BodyJoints,
    ) -> Self {
        let positions: Vec<glam::Vec3> = key.iter().map(|f| f.position).collect();
        let root = character_root(&positions, body);
        let (b, l, k) = (flat(before, &root), flat(last, &root), flat(key, &root));
        let offset: Vec<f64> = l.iter().zip(&k).map(|(x, y)| x - y).collect();
        let velocity: Vec<f64> = l.iter().zip(&b).map(|(x, y)| x - y).collect();
        Self {
            inputs: inputs(&offset, &velocity, &k, frames),
            last: offset,
            key: k,
            root,
            frames,
        }
    }

    /// Normalised time of generated frame `i` (the keypose is frame `frames - 1`, at s = 1).
    fn time(&self, i: usize) -> f64 {
        (i + 1) as f64 / self.frames.max(1) as f64
    }

    /// The straight line at frame `i`, in the keypose's frame.
    fn line(&self, i: usize) -> impl Iterator<Item = f64> + '_ {
        let s = self.time(i);
        self.key
            .iter()
            .zip(&self.last)
            .map(move |(k, o)| k + (1.0 - s) * o)
    }
}

/// Least-squares coefficients on the sine basis of residuals (frames x width).
fn project(residuals: &[Vec<f64>], segment: &Segment) -> Vec<f64> {
    let width = residuals.first().map_or(0, Vec::len);
    let mut gram = [[0f64; BASIS]; BASIS];
    let mut rhs = vec![[0f64; BASIS]; width];
    for (i, r) in residuals.iter().enumerate() {
        let b = basis(segment.time(i));
        for p in 0..BASIS {
            for q in 0..BASIS {
                gram[p][q] += b[p] * b[q];
            }
            for (w, v) in r.iter().enumerate() {
                rhs[w][p] += b[p] * v;
            }
        }
    }
    for (p, row) in gram.iter_mut().enumerate() {
        row[p] += 1e-6;
    }
    let inverse = invert(&gram.iter().flatten().copied().collect::<Vec<_>>(), BASIS)
        .unwrap_or_else(|_| vec![0.0; BASIS * BASIS]);
    let mut out = vec![0f64; BASIS * width];
    for w in 0..width {
        for p in 0..BASIS {
            out[p * width + w] = (0..BASIS).map(|q| inverse[p * BASIS + q] * rhs[w][q]).sum();
        }
    }
    out
}

/// The dot product of `a` and `b`, summed in four lanes (which the compiler can keep in
/// vector registers; one running sum would wait on every add).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut lanes = [0f64; 4];
    let (a4, b4) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = a4
        .remainder()
        .iter()
        .zip(b4.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in a4.zip(b4) {
        for ((lane, x), y) in lanes.iter_mut().zip(x).zip(y) {
            *lane += x * y;
        }
    }
    lanes.iter().sum::<f64>() + tail
}

/// Inverse of a symmetric positive definite matrix (n x n, row-major) by Cholesky.
fn invert(a: &[f64], n: usize) -> candle_core::Result<Vec<f64>> {
    let mut l = vec![0f64; n * n];
    for i in 0..n {
        for j in 0..=i {
            let s = dot(&l[i * n..i * n + j], &l[j * n..j * n + j]);
            if i == j {
                l[i * n + i] = (a[i * n + i] - s).max(1e-12).sqrt();
            } else {
                l[i * n + j] = (a[i * n + j] - s) / l[j * n + j];
            }
        }
    }
    // L^-1 by forward substitution, a row at a time (row i of L^-1 is (e_i - the sum of
    // L[i][k] times row k, k < i) / L[i][i], and row k is zero past column k).
    let mut li = vec![0f64; n * n];
    for i in 0..n {
        let (done, rest) = li.split_at_mut(i * n);
        let row = &mut rest[..n];
        row[i] = 1.0;
        for k in 0..i {
            let f = l[i * n + k];
            for (r, z) in row[..=k].iter_mut().zip(&done[k * n..=k * n + k]) {
                *r -= f * z;
            }
        }
        let d = l[i * n + i];
        row[..=i].iter_mut().for_each(|r| *r /= d);
    }
    // A^-1 = L^-T L^-1, as one product.
    let li = Tensor::from_vec(li, (n, n), &Device::Cpu)?;
    li.t()?.contiguous()?.matmul(&li)?.flatten_all()?.to_vec1()
}

impl SegmentSet {
    /// Segments of every character of the training takes, every few frames, each to a keypose
    /// a seeded gap of [`GAPS`] frames later.
    fn collect(train: &[PairMotion], body: &BodyJoints, seed: u64) -> Result<Self, EvalError> {
        let mut rng = SplitMix64::new(seed ^ 0x11ea_4ba5);
        let joints = train
            .first()
            .and_then(|m| m.frames[0].first())
            .map_or(0, Vec::len);
        let width = joints * CHANNELS;
        let (mut xs, mut ys) = (Vec::new(), Vec::new());
        let mut rows = 0;
        let total: usize = train.iter().map(|m| 2 * m.len()).sum();
        let stride = total.div_ceil(MAX_SEGMENTS).max(1);
        for motion in train {
            for frames in &motion.frames {
                let mut start = 2;
                while start + GAPS.0 < frames.len() {
                    let gap = rng.int(GAPS.0, GAPS.1).min(frames.len() - start);
                    let key = start - 1 + gap;
                    if key >= frames.len() {
                        break;
                    }
                    let segment = Segment::new(
                        &frames[start - 2],
                        &frames[start - 1],
                        &frames[key],
                        gap,
                        body,
                    );
                    let residuals: Vec<Vec<f64>> = (0..gap)
                        .map(|i| {
                            flat(&frames[start + i], &segment.root)
                                .iter()
                                .zip(segment.line(i))
                                .map(|(t, l)| t - l)
                                .collect()
                        })
                        .collect();
                    xs.extend_from_slice(&segment.inputs);
                    ys.extend(project(&residuals, &segment));
                    rows += 1;
                    start += stride;
                }
            }
        }
        let inputs = input_count(width);
        let outputs = BASIS * width;
        if rows < 20 || joints == 0 {
            return Err(EvalError::Input(
                "the training takes are too short to fit the linear baseline".into(),
            ));
        }
        // Standardise the inputs so that one penalty fits all of them.
        let mut input_mean = vec![0f64; inputs];
        let mut input_scale = vec![0f64; inputs];
        for row in xs.chunks_exact(inputs) {
            for (m, v) in input_mean.iter_mut().zip(row) {
                *m += v;
            }
        }
        input_mean.iter_mut().for_each(|m| *m /= rows as f64);
        for row in xs.chunks_exact(inputs) {
            for ((s, v), m) in input_scale.iter_mut().zip(row).zip(&input_mean) {
                *s += (v - m) * (v - m);
            }
        }
        input_scale
            .iter_mut()
            .for_each(|s| *s = (*s / rows as f64).sqrt().max(1e-6));
        for row in xs.chunks_exact_mut(inputs) {
            for ((v, m), s) in row.iter_mut().zip(&input_mean).zip(&input_scale) {
                *v = (*v - m) / s;
            }
        }
        Ok(Self {
            xs,
            ys,
            rows,
            inputs,
            outputs,
            joints,
            input_mean,
            input_scale,
        })
    }

    /// Every tenth block of [`HELD_BLOCK`] segments (fewer for a set under a thousand, so that
    /// ten blocks remain) is held out to choose the ridge penalty and the MLP's epoch.
    fn held_out(row: usize, rows: usize) -> bool {
        let block = (rows / 100).clamp(1, HELD_BLOCK);
        (row / block) % 10 == 9
    }

    /// The inputs with the constant appended, (rows, inputs + 1), and the coefficients.
    fn tensors(&self) -> candle_core::Result<(Tensor, Tensor)> {
        // A constant input (standardised inputs have mean 0, so it is barely penalised).
        let x = Tensor::from_vec(self.xs.clone(), (self.rows, self.inputs), &Device::Cpu)?;
        let x = Tensor::cat(
            &[&x, &Tensor::ones((self.rows, 1), DType::F64, &Device::Cpu)?],
            1,
        )?;
        let y = Tensor::from_vec(self.ys.clone(), (self.rows, self.outputs), &Device::Cpu)?;
        Ok((x, y))
    }

    /// Ridge weights, (inputs + 1, outputs), from [`Self::tensors`]' `x` and `y`, with the
    /// penalty of least error on the held-out segments (of those at least `least`; `least`
    /// itself when it is past them all), refitted on all of them (whose normal equations come
    /// back too).
    fn ridge(x: &Tensor, y: &Tensor, least: f64) -> candle_core::Result<(Tensor, f64, Normal)> {
        let rows = x.dim(0)?;
        let (held, kept): (Vec<u32>, Vec<u32>) =
            (0..rows as u32).partition(|&r| Self::held_out(r as usize, rows));
        let fit = Normal::new(&rows_of(x, &kept)?, &rows_of(y, &kept)?)?;
        let (x_held, y_held) = (rows_of(x, &held)?, rows_of(y, &held)?);
        let tried: Vec<f64> = RIDGE.into_iter().filter(|&r| r >= least).collect();
        let mut best = (f64::INFINITY, tried.first().copied().unwrap_or(least));
        for ridge in tried {
            let w = fit.solve(ridge)?;
            let error: f64 = (x_held.matmul(&w)? - &y_held)?
                .sqr()?
                .sum_all()?
                .to_scalar()?;
            if error < best.0 {
                best = (error, ridge);
            }
        }
        let all = fit.plus(&Normal::new(&x_held, &y_held)?)?;
        Ok((all.solve(best.1)?, best.1, all))
    }
}

/// `weights` (d, o) as `down` (d, r) times `up` (r, o), `up`'s rows orthonormal and spanning
/// the top `r` directions of the fitted outputs `X W`, whose second moment is `W^T G W` with
/// `G` the normal equations' `X^T X`.
fn factor(
    weights: &Tensor,
    normal: &Normal,
    rank: usize,
    seed: u64,
) -> Result<(Tensor, Tensor), EvalError> {
    let (d, o) = weights.dims2()?;
    let rank = rank.clamp(1, o.min(d));
    let gram = Tensor::from_slice(&normal.gram, (d, d), &Device::Cpu)?;
    let mut rng = SplitMix64::new(seed ^ 0x5eed_fac7);
    let start: Vec<f64> = (0..o * rank).map(|_| f64::from(rng.unit()) - 0.5).collect();
    let mut q = orthonormal_columns(start, o, rank);
    let wt = weights.t()?.contiguous()?;
    for _ in 0..SUBSPACE_PASSES {
        let qt = Tensor::from_vec(q, (o, rank), &Device::Cpu)?;
        let z = wt.matmul(&gram.matmul(&weights.matmul(&qt)?)?)?;
        q = orthonormal_columns(z.flatten_all()?.to_vec1()?, o, rank);
    }
    let q = Tensor::from_vec(q, (o, rank), &Device::Cpu)?;
    Ok((weights.matmul(&q)?, q.t()?.contiguous()?))
}

/// The columns of `a` (rows x cols, row-major) made orthonormal, in order (modified
/// Gram-Schmidt); a column that depends on those before it becomes zero.
fn orthonormal_columns(a: Vec<f64>, rows: usize, cols: usize) -> Vec<f64> {
    let mut columns: Vec<Vec<f64>> = (0..cols)
        .map(|c| (0..rows).map(|r| a[r * cols + c]).collect())
        .collect();
    for c in 0..cols {
        let (done, rest) = columns.split_at_mut(c);
        let column = &mut rest[0];
        for previous in done.iter() {
            let along = dot(column, previous);
            column
                .iter_mut()
                .zip(previous)
                .for_each(|(v, p)| *v -= along * p);
        }
        let norm = dot(column, column).sqrt();
        let scale = if norm > 1e-12 { 1.0 / norm } else { 0.0 };
        column.iter_mut().for_each(|v| *v *= scale);
    }
    (0..rows * cols)
        .map(|i| columns[i % cols][i / cols])
        .collect()
}

fn rows_of(t: &Tensor, ids: &[u32]) -> candle_core::Result<Tensor> {
    t.index_select(&Tensor::from_vec(ids.to_vec(), ids.len(), t.device())?, 0)
}

impl LinearBaseline {
    /// Fits ridge regression on every character of the training takes (see [`SegmentSet`]),
    /// its penalty chosen on held-out segments.
    pub fn fit(train: &[PairMotion], body: &BodyJoints, seed: u64) -> Result<Self, EvalError> {
        let set = SegmentSet::collect(train, body, seed)?;
        let (x, y) = set.tensors()?;
        let (weights, ridge, _) = SegmentSet::ridge(&x, &y, 0.0)?;
        Ok(Self::new(
            set,
            body,
            weights.flatten_all()?.to_vec1()?,
            None,
            ridge,
        ))
    }

    /// Fits the ridge regression of [`LinearBaseline::fit`] and factors it to `rank`, the
    /// network's linear prior ([`duet_nn::linear_prior`]): the map onto the `rank` output
    /// directions that carry most of its fitted coefficients over the training segments,
    /// found by subspace iteration. Its penalty is at least `least_penalty`. Returns the
    /// factored map as a baseline (to score it as the network will run it) and its weights.
    pub fn fit_prior(
        train: &[PairMotion],
        body: &BodyJoints,
        seed: u64,
        rank: usize,
        least_penalty: f64,
    ) -> Result<(Self, LinearPriorWeights), EvalError> {
        // Written so that a NaN is refused too: no penalty would be tried, and the map solved
        // at the bad value itself.
        if !(least_penalty >= 0.0 && least_penalty.is_finite()) {
            return Err(EvalError::Input(format!(
                "the linear prior's least penalty is {least_penalty}; it must be finite and at \
                 least 0"
            )));
        }
        let set = SegmentSet::collect(train, body, seed)?;
        let (x, y) = set.tensors()?;
        let (weights, ridge, normal) = SegmentSet::ridge(&x, &y, least_penalty)?;
        drop((x, y));
        let (down, up) = factor(&weights, &normal, rank, seed)?;
        let product = down.matmul(&up)?.flatten_all()?.to_vec1()?;
        let f32s = |t: &Tensor| -> candle_core::Result<Vec<f32>> {
            t.to_dtype(DType::F32)?.flatten_all()?.to_vec1()
        };
        let prior = LinearPriorWeights {
            mean: set.input_mean.iter().map(|&v| v as f32).collect(),
            scale: set.input_scale.iter().map(|&v| v as f32).collect(),
            down: f32s(&down)?,
            up: f32s(&up)?,
        };
        Ok((Self::new(set, body, product, None, ridge), prior))
    }

    /// The in-betweener a network's linear prior runs (its bend on the straight line, without
    /// the network's residuals), from the prior's weights: what [`LinearBaseline::fit_prior`]
    /// returns next to them, for any weights.
    pub fn from_prior(weights: &LinearPriorWeights, body: &BodyJoints) -> Result<Self, EvalError> {
        let inputs = weights.mean.len();
        let per_joint = duet_nn::linear_prior::INPUTS_PER_CHANNEL * CHANNELS;
        let joints = inputs.saturating_sub(2) / per_joint;
        let outputs = BASIS * joints * CHANNELS;
        let rank = weights.up.len() / outputs.max(1);
        if joints == 0
            || input_count(joints * CHANNELS) != inputs
            || weights.scale.len() != inputs
            || weights.down.len() != (inputs + 1) * rank
            || weights.up.len() != rank * outputs
        {
            return Err(EvalError::Input(format!(
                "the linear prior's weights do not fit together ({inputs} inputs, {} and {} factor values)",
                weights.down.len(),
                weights.up.len()
            )));
        }
        let f64s = |v: &[f32]| v.iter().map(|&x| f64::from(x)).collect::<Vec<_>>();
        let down = Tensor::from_vec(f64s(&weights.down), (inputs + 1, rank), &Device::Cpu)?;
        let up = Tensor::from_vec(f64s(&weights.up), (rank, outputs), &Device::Cpu)?;
        Ok(Self {
            ridge_weights: down.matmul(&up)?.flatten_all()?.to_vec1()?,
            network: None,
            input_mean: f64s(&weights.mean),
            input_scale: f64s(&weights.scale),
            input_bound: Some(f64::from(duet_nn::linear_prior::INPUT_BOUND)),
            inputs,
            outputs,
            joints,
            body: *body,
            segments: 0,
            ridge: f64::NAN,
        })
    }

    /// Fits the ridge regression of [`LinearBaseline::fit`], then an MLP (two hidden ReLU
    /// layers, its output layer starting at zero) to what the ridge leaves of the
    /// coefficients, standardised, with Adam. It keeps the epoch with the least error on
    /// held-out blocks of segments, the ridge alone counting as epoch 0, and stops when
    /// `patience` epochs bring no better one: on the training takes it is never worse than
    /// the ridge.
    pub fn fit_mlp(
        train: &[PairMotion],
        body: &BodyJoints,
        seed: u64,
        settings: &MlpSettings,
    ) -> Result<Self, EvalError> {
        let set = SegmentSet::collect(train, body, seed)?;
        let (x, y) = set.tensors()?;
        let (weights, ridge, _) = SegmentSet::ridge(&x, &y, 0.0)?;
        let residual = (&y - x.matmul(&weights)?)?.to_dtype(DType::F32)?;
        let rows: Vec<Vec<f32>> = residual.to_vec2()?;
        let output = Standardiser::fit(&rows);
        let y = output.tensor(&rows.iter().collect::<Vec<_>>())?;
        let x = x.narrow(1, 0, set.inputs)?.to_dtype(DType::F32)?;
        let (held, mut kept): (Vec<u32>, Vec<u32>) =
            (0..set.rows as u32).partition(|&r| SegmentSet::held_out(r as usize, set.rows));
        let (x_held, y_held) = (rows_of(&x, &held)?, rows_of(&y, &held)?);
        let mut rng = SplitMix64::new(seed ^ 0x3a1b_9e77);
        let net = Mlp::new(
            &[set.inputs, settings.hidden, settings.hidden, set.outputs],
            &mut rng,
        )?;
        net.zero_output()?;
        let mut opt = adam(net.vars(), settings.learning_rate)?;
        let held_error = |net: &Mlp| -> candle_core::Result<f64> {
            let e = (net.forward(&x_held)? - &y_held)?.sqr()?.mean_all()?;
            Ok(f64::from(e.to_scalar::<f32>()?))
        };
        let mut best = (held_error(&net)?, net.snapshot()?);
        let mut since_best = 0;
        for _ in 0..settings.epochs {
            // Fisher-Yates with the seeded stream, so a fit is reproducible.
            for i in (1..kept.len()).rev() {
                kept.swap(i, rng.below(i + 1));
            }
            for batch in kept.chunks(settings.batch.max(1)) {
                let loss = (net.forward(&rows_of(&x, batch)?)? - rows_of(&y, batch)?)?
                    .sqr()?
                    .mean_all()?;
                opt.backward_step(&loss)?;
            }
            let error = held_error(&net)?;
            if error < best.0 {
                best = (error, net.snapshot()?);
                since_best = 0;
            } else {
                // A diverged epoch counts as no better.
                since_best += 1;
                if since_best >= settings.patience {
                    break;
                }
            }
        }
        let weights = weights.flatten_all()?.to_vec1()?;
        Ok(Self::new(set, body, weights, Some((best.1, output)), ridge))
    }

    fn new(
        set: SegmentSet,
        body: &BodyJoints,
        ridge_weights: Vec<f64>,
        network: Option<(Mlp, Standardiser)>,
        ridge: f64,
    ) -> Self {
        Self {
            ridge_weights,
            network,
            input_mean: set.input_mean,
            input_scale: set.input_scale,
            input_bound: None,
            inputs: set.inputs,
            outputs: set.outputs,
            joints: set.joints,
            body: *body,
            segments: set.rows,
            ridge,
        }
    }

    /// Whether an MLP corrects the ridge regression ([`LinearBaseline::fit_mlp`]).
    pub fn has_mlp(&self) -> bool {
        self.network.is_some()
    }

    /// The ridge regression alone, without the MLP that corrects it: what
    /// [`LinearBaseline::fit`] returns on the same takes and seed, without fitting it again.
    pub fn ridge_only(&self) -> Self {
        Self {
            network: None,
            ..self.clone()
        }
    }

    /// The sine coefficients of a segment with standardised inputs `x` (the constant last).
    fn coefficients(&self, x: &[f64]) -> Result<Vec<f64>, EvalError> {
        let mut coefficients = vec![0f64; self.outputs];
        for (i, xi) in x.iter().enumerate().take(self.inputs + 1) {
            let row = &self.ridge_weights[i * self.outputs..(i + 1) * self.outputs];
            for (c, w) in coefficients.iter_mut().zip(row) {
                *c += xi * w;
            }
        }
        if let Some((net, output)) = &self.network {
            let row: Vec<f32> = x.iter().take(self.inputs).map(|&v| v as f32).collect();
            let input = Tensor::from_vec(row, (1, self.inputs), &Device::Cpu)?;
            let out: Vec<f32> = net.forward(&input)?.flatten_all()?.to_vec1()?;
            for (c, r) in coefficients.iter_mut().zip(output.restore(&out)) {
                *c += f64::from(r);
            }
        }
        Ok(coefficients)
    }

    pub fn joints(&self) -> usize {
        self.joints
    }

    /// `frames` frames from the last known frame (`last`, with `before` the one before it) to
    /// `key`, the keypose itself last.
    pub fn segment(
        &self,
        before: &[JointFeature],
        last: &[JointFeature],
        key: &[JointFeature],
        frames: usize,
    ) -> Result<Vec<Frame>, EvalError> {
        if frames == 0 {
            return Ok(Vec::new());
        }
        let segment = Segment::new(before, last, key, frames, &self.body);
        let x: Vec<f64> = segment
            .inputs
            .iter()
            .zip(&self.input_mean)
            .zip(&self.input_scale)
            .map(|((v, m), s)| {
                let x = (v - m) / s;
                self.input_bound.map_or(x, |b| x.clamp(-b, b))
            })
            .chain(std::iter::once(1.0))
            .collect();
        let width = self.outputs / BASIS;
        let coefficients = self.coefficients(&x)?;
        Ok((0..frames)
            .map(|i| {
                let b = basis(segment.time(i));
                let values: Vec<f32> = segment
                    .line(i)
                    .enumerate()
                    .map(|(w, l)| {
                        let r: f64 = (0..BASIS).map(|k| b[k] * coefficients[k * width + w]).sum();
                        (l + r) as f32
                    })
                    .collect();
                let own: Vec<JointFeature> = values
                    .chunks_exact(CHANNELS)
                    .map(|c| {
                        let mut a = [0f32; CHANNELS];
                        a.copy_from_slice(c);
                        JointFeature::from_slice(&a)
                    })
                    .collect();
                change_frame(&own, &segment.root, &Transform::IDENTITY)
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_prior_fit_refuses_a_penalty_that_is_not_a_finite_non_negative_number() {
        let body = BodyJoints {
            hips: 0,
            left_hip: 0,
            right_hip: 0,
            left_shoulder: 0,
            right_shoulder: 0,
        };
        for bad in [f64::NAN, f64::INFINITY, -0.5] {
            let err = LinearBaseline::fit_prior(&[], &body, 7, 8, bad)
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default();
            assert!(err.contains("least penalty is"), "{bad}: {err}");
        }
    }

    #[test]
    fn the_inverse_of_a_positive_definite_matrix_times_it_is_the_identity() {
        let n = 37;
        let mut rng = SplitMix64::new(4);
        let b: Vec<f64> = (0..n * n)
            .map(|_| rng.int(0, 2000) as f64 / 1000.0 - 1.0)
            .collect();
        // A = B B^T + I is symmetric positive definite.
        let mut a = vec![0f64; n * n];
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] = (0..n).map(|k| b[i * n + k] * b[j * n + k]).sum::<f64>()
                    + if i == j { 1.0 } else { 0.0 };
            }
        }
        let inverse = invert(&a, n).unwrap();
        for i in 0..n {
            for j in 0..n {
                let p: f64 = (0..n).map(|k| a[i * n + k] * inverse[k * n + j]).sum();
                let e = if i == j { 1.0 } else { 0.0 };
                assert!((p - e).abs() < 1e-9, "({i}, {j}): {p}");
            }
        }
    }

    /// A map of rank 3 factored at rank 3 is the map itself; at rank 2 it loses the least
    /// of the fitted outputs, and still some.
    #[test]
    fn a_map_factored_at_its_own_rank_is_the_map() {
        let (rows, d, o) = (60, 9, 7);
        let mut rng = SplitMix64::new(8);
        let mut values =
            |n: usize| -> Vec<f64> { (0..n).map(|_| f64::from(rng.unit()) - 0.5).collect() };
        let x = Tensor::from_vec(values(rows * d), (rows, d), &Device::Cpu).unwrap();
        let a = Tensor::from_vec(values(d * 3), (d, 3), &Device::Cpu).unwrap();
        let b = Tensor::from_vec(values(3 * o), (3, o), &Device::Cpu).unwrap();
        let w = a.matmul(&b).unwrap();
        let normal = Normal::new(&x, &x.matmul(&w).unwrap()).unwrap();
        let lost = |rank: usize| -> f64 {
            let (down, up) = factor(&w, &normal, rank, 1).unwrap();
            let fitted = x.matmul(&w).unwrap();
            let kept = x.matmul(&down.matmul(&up).unwrap()).unwrap();
            let sum = |t: Tensor| {
                t.sqr()
                    .unwrap()
                    .sum_all()
                    .unwrap()
                    .to_scalar::<f64>()
                    .unwrap()
            };
            sum((&fitted - kept).unwrap()) / sum(fitted)
        };
        assert!(lost(3) < 1e-12, "{}", lost(3));
        let two = lost(2);
        assert!(two > 1e-4 && two < 0.5, "{two}");
    }
}
