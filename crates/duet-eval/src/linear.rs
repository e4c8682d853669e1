//! The learned linear baseline: the floor a network must clear. Ridge regression, in closed
//! form, of each character's offsets from interpolation, fitted on the training takes.
//!
//! Each segment (from the last known frame to a keypose `n` frames later) is worked in the
//! keypose's own root frame. The offsets from the straight line are written on a sine basis,
//! `sin(k pi s)` for `k = 1..=K` over the segment's normalised time `s` in [0, 1], which
//! vanishes at both ends: the baseline leaves the last known frame continuously and lands on
//! the keypose exactly. The K coefficients of every joint channel are a linear function of
//! the last frame's offset from the keypose, its velocity, both times the gap length, and the
//! gap length itself.

use candle_core::{DType, Device, Tensor};
use duet_data::rng::SplitMix64;
use duet_motion::Transform;
use duet_motion::features::{CHANNELS, JointFeature, change_frame};
use duet_motion::root::BodyJoints;
use duet_motion::root::character_root;
use duet_nn::infer::Frame;

use crate::EvalError;
use crate::motion::PairMotion;

/// Sine basis functions per joint channel.
pub const BASIS: usize = 8;
/// Keypose gaps the fit samples (frames from the last known frame to the keypose).
pub const GAPS: (usize, usize) = (5, 120);
/// At most this many training segments (starts are spread evenly over the takes' frames).
const MAX_SEGMENTS: usize = 12_000;
/// Ridge penalties tried, per training segment, on standardised inputs; the one with the least
/// error on every tenth segment (held out of that fit) is refitted on all of them.
const RIDGE: [f64; 4] = [1e-3, 1e-2, 1e-1, 1.0];
/// Frames that map the gap length to 1.0 among the inputs.
const GAP_SCALE: f64 = 60.0;

/// A fitted linear in-betweener.
#[derive(Clone, Debug)]
pub struct LinearBaseline {
    /// (inputs, BASIS * J * C) row-major.
    weights: Vec<f64>,
    /// Per input: mean and scale it was standardised with.
    input_mean: Vec<f64>,
    input_scale: Vec<f64>,
    inputs: usize,
    outputs: usize,
    joints: usize,
    body: BodyJoints,
    /// Segments it was fitted on.
    pub segments: usize,
    /// The penalty chosen on the held-out segments (per segment, standardised inputs).
    pub ridge: f64,
}

/// Ridge weights `(X^T X + ridge n I)^-1 X^T Y` for `X` (n, d) and `Y` (n, o), in f64.
fn solve(x: &Tensor, y: &Tensor, ridge: f64) -> candle_core::Result<Tensor> {
    let (rows, n) = x.dims2()?;
    let xt = x.t()?.contiguous()?;
    let mut a: Vec<f64> = xt.matmul(x)?.flatten_all()?.to_vec1()?;
    for i in 0..n {
        a[i * n + i] += ridge * rows as f64;
    }
    Tensor::from_vec(invert(&a, n)?, (n, n), &Device::Cpu)?.matmul(&xt.matmul(y)?)
}

/// Features of `frame` in frame `to` (a transform to world), flattened.
fn flat(frame: &[JointFeature], to: &Transform) -> Vec<f64> {
    change_frame(frame, &Transform::IDENTITY, to)
        .iter()
        .flat_map(|f| f.to_array().map(f64::from))
        .collect()
}

/// The sine basis at normalised time `s`.
fn basis(s: f64) -> [f64; BASIS] {
    std::array::from_fn(|k| ((k + 1) as f64 * std::f64::consts::PI * s).sin())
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
        let g = frames as f64 / GAP_SCALE;
        let mut inputs = Vec::with_capacity(4 * offset.len() + 2);
        inputs.extend(&offset);
        inputs.extend(&velocity);
        inputs.extend(offset.iter().map(|o| o * g));
        inputs.extend(velocity.iter().map(|v| v * g));
        inputs.extend([g, g * g]);
        Self {
            inputs,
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

/// Inverse of a symmetric positive definite matrix (n x n, row-major) by Cholesky.
fn invert(a: &[f64], n: usize) -> candle_core::Result<Vec<f64>> {
    let mut l = vec![0f64; n * n];
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum();
            if i == j {
                l[i * n + i] = (a[i * n + i] - s).max(1e-12).sqrt();
            } else {
                l[i * n + j] = (a[i * n + j] - s) / l[j * n + j];
            }
        }
    }
    // L^-1 by forward substitution, column by column.
    let mut li = vec![0f64; n * n];
    for c in 0..n {
        for i in c..n {
            let s: f64 = (c..i).map(|k| l[i * n + k] * li[k * n + c]).sum();
            let e = if i == c { 1.0 } else { 0.0 };
            li[i * n + c] = (e - s) / l[i * n + i];
        }
    }
    // A^-1 = L^-T L^-1, as one product.
    let li = Tensor::from_vec(li, (n, n), &Device::Cpu)?;
    li.t()?.contiguous()?.matmul(&li)?.flatten_all()?.to_vec1()
}

impl LinearBaseline {
    /// Fits on every character of the training takes: segments every few frames, each to a
    /// keypose a seeded gap of [`GAPS`] frames later.
    pub fn fit(train: &[PairMotion], body: &BodyJoints, seed: u64) -> Result<Self, EvalError> {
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
        let inputs = 4 * width + 2;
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
        // A constant input (standardised inputs have mean 0, so it is barely penalised).
        let x = Tensor::from_vec(xs, (rows, inputs), &Device::Cpu)?;
        let x = Tensor::cat(
            &[&x, &Tensor::ones((rows, 1), DType::F64, &Device::Cpu)?],
            1,
        )?;
        let y = Tensor::from_vec(ys, (rows, outputs), &Device::Cpu)?;
        let held: Vec<u32> = (0..rows as u32).filter(|r| r % 10 == 9).collect();
        let kept: Vec<u32> = (0..rows as u32).filter(|r| r % 10 != 9).collect();
        let pick = |t: &Tensor, ids: &[u32]| -> candle_core::Result<Tensor> {
            t.index_select(&Tensor::from_vec(ids.to_vec(), ids.len(), &Device::Cpu)?, 0)
        };
        let (x_fit, y_fit) = (pick(&x, &kept)?, pick(&y, &kept)?);
        let (x_held, y_held) = (pick(&x, &held)?, pick(&y, &held)?);
        let mut best = (f64::INFINITY, RIDGE[0]);
        for ridge in RIDGE {
            let w = solve(&x_fit, &y_fit, ridge)?;
            let error: f64 = (x_held.matmul(&w)? - &y_held)?
                .sqr()?
                .sum_all()?
                .to_scalar()?;
            if error < best.0 {
                best = (error, ridge);
            }
        }
        let weights: Vec<f64> = solve(&x, &y, best.1)?.flatten_all()?.to_vec1()?;
        Ok(Self {
            weights,
            input_mean,
            input_scale,
            inputs,
            outputs,
            joints,
            body: *body,
            segments: rows,
            ridge: best.1,
        })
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
    ) -> Vec<Frame> {
        if frames == 0 {
            return Vec::new();
        }
        let segment = Segment::new(before, last, key, frames, &self.body);
        let x: Vec<f64> = segment
            .inputs
            .iter()
            .zip(&self.input_mean)
            .zip(&self.input_scale)
            .map(|((v, m), s)| (v - m) / s)
            .chain(std::iter::once(1.0))
            .collect();
        let width = self.outputs / BASIS;
        let mut coefficients = vec![0f64; self.outputs];
        for (i, xi) in x.iter().enumerate().take(self.inputs + 1) {
            let row = &self.weights[i * self.outputs..(i + 1) * self.outputs];
            for (c, w) in coefficients.iter_mut().zip(row) {
                *c += xi * w;
            }
        }
        (0..frames)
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
            .collect()
    }
}
