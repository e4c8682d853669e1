//! The two networks the metrics need, trained on the training takes only and never on the model
//! under test, then cached so every evaluation of a data set uses the same ones:
//!
//! - [`InteractionEvaluator`]: a classifier of pairwise-joint-distance (PJD) windows, real
//!   (ground truth) against fakes from other generators: the interpolation baseline, the two
//!   characters out of sync (real motion of each, partner shifted in time), and a deliberately
//!   weakened model (ground truth low-passed in time, the over-smoothing a weak network shows).
//!   Its mean real-probability is the paper's interaction score (after Wang et al. 2022).
//! - [`MotionAutoencoder`]: an autoencoder of 30-frame windows of both characters in the first
//!   character's root frame; FID is the Frechet distance of its latent codes.
//!
//! Both are small MLPs initialised from a SplitMix64 stream, so training is reproducible from the
//! seed. They are stored as `.safetensors` under a path keyed by the data set, its training takes
//! and the seed.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use duet_data::rng::SplitMix64;
use duet_motion::baselines::interpolate_features;
use duet_motion::features::Frame;
use duet_motion::pairwise_distance::pjd_deltas;
use duet_motion::root::{BodyJoints, character_root};
use duet_nn::losses::bce_with_logits;
use glam::Vec3;

use crate::EvalError;
use crate::motion::{PairMotion, positions};

/// Frames per window of both networks.
pub const WINDOW: usize = 30;
/// Bump when the networks or their inputs change, so old caches are not reused.
const VERSION: u32 = 2;

/// A stack of dense layers with ReLU between them.
#[derive(Clone, Debug)]
pub(crate) struct Mlp {
    layers: Vec<(Var, Var)>,
}

impl Mlp {
    pub(crate) fn new(sizes: &[usize], rng: &mut SplitMix64) -> candle_core::Result<Self> {
        let mut layers = Vec::new();
        for w in sizes.windows(2) {
            let (inp, out) = (w[0], w[1]);
            // Kaiming-uniform for ReLU.
            let bound = (6.0 / inp as f32).sqrt();
            let weights: Vec<f32> = (0..inp * out).map(|_| rng.range(-bound, bound)).collect();
            let weight = Var::from_tensor(&Tensor::from_vec(weights, (inp, out), &Device::Cpu)?)?;
            let bias = Var::from_tensor(&Tensor::zeros(out, DType::F32, &Device::Cpu)?)?;
            layers.push((weight, bias));
        }
        Ok(Self { layers })
    }

    fn from_tensors(tensors: &HashMap<String, Tensor>, prefix: &str) -> Result<Self, EvalError> {
        let mut layers = Vec::new();
        while let (Some(w), Some(b)) = (
            tensors.get(&format!("{prefix}.{}.weight", layers.len())),
            tensors.get(&format!("{prefix}.{}.bias", layers.len())),
        ) {
            layers.push((Var::from_tensor(w)?, Var::from_tensor(b)?));
        }
        if layers.is_empty() {
            return Err(EvalError::Input(format!(
                "no layers '{prefix}' in the cached network"
            )));
        }
        Ok(Self { layers })
    }

    fn store(&self, prefix: &str, out: &mut HashMap<String, Tensor>) {
        for (i, (w, b)) in self.layers.iter().enumerate() {
            out.insert(format!("{prefix}.{i}.weight"), w.as_tensor().clone());
            out.insert(format!("{prefix}.{i}.bias"), b.as_tensor().clone());
        }
    }

    /// Zeroes the last layer, so that the network starts as the constant 0.
    pub(crate) fn zero_output(&self) -> candle_core::Result<()> {
        if let Some((w, b)) = self.layers.last() {
            w.set(&w.as_tensor().zeros_like()?)?;
            b.set(&b.as_tensor().zeros_like()?)?;
        }
        Ok(())
    }

    /// A copy of the current weights that further training leaves alone.
    pub(crate) fn snapshot(&self) -> candle_core::Result<Self> {
        let copy = |v: &Var| Var::from_tensor(&v.as_tensor().copy()?);
        let layers = self
            .layers
            .iter()
            .map(|(w, b)| Ok((copy(w)?, copy(b)?)))
            .collect::<candle_core::Result<_>>()?;
        Ok(Self { layers })
    }

    pub(crate) fn vars(&self) -> Vec<Var> {
        self.layers
            .iter()
            .flat_map(|(w, b)| [w.clone(), b.clone()])
            .collect()
    }

    pub(crate) fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let mut h = x.clone();
        for (i, (w, b)) in self.layers.iter().enumerate() {
            h = h.matmul(w.as_tensor())?.broadcast_add(b.as_tensor())?;
            if i + 1 < self.layers.len() {
                h = h.relu()?;
            }
        }
        Ok(h)
    }
}

/// Per-feature mean and standard deviation of a set of rows.
#[derive(Clone, Debug)]
pub(crate) struct Standardiser {
    mean: Vec<f32>,
    std: Vec<f32>,
}

impl Standardiser {
    pub(crate) fn fit(rows: &[Vec<f32>]) -> Self {
        let width = rows.first().map_or(0, Vec::len);
        let n = rows.len().max(1) as f64;
        let mut mean = vec![0f64; width];
        for row in rows {
            for (m, v) in mean.iter_mut().zip(row) {
                *m += f64::from(*v) / n;
            }
        }
        let mut var = vec![0f64; width];
        for row in rows {
            for ((s, v), m) in var.iter_mut().zip(row).zip(&mean) {
                *s += (f64::from(*v) - m).powi(2) / n;
            }
        }
        Self {
            mean: mean.iter().map(|&m| m as f32).collect(),
            std: var.iter().map(|&v| (v.sqrt() as f32).max(1e-6)).collect(),
        }
    }

    /// A standardised row back in its own units.
    pub(crate) fn restore(&self, row: &[f32]) -> Vec<f32> {
        row.iter()
            .zip(&self.mean)
            .zip(&self.std)
            .map(|((v, m), s)| v * s + m)
            .collect()
    }

    pub(crate) fn tensor(&self, rows: &[&Vec<f32>]) -> candle_core::Result<Tensor> {
        let width = self.mean.len();
        let mut data = Vec::with_capacity(rows.len() * width);
        for row in rows {
            data.extend(
                row.iter()
                    .zip(&self.mean)
                    .zip(&self.std)
                    .map(|((v, m), s)| (v - m) / s),
            );
        }
        Tensor::from_vec(data, (rows.len(), width), &Device::Cpu)
    }

    fn store(&self, prefix: &str, out: &mut HashMap<String, Tensor>) -> candle_core::Result<()> {
        let n = self.mean.len();
        out.insert(
            format!("{prefix}.mean"),
            Tensor::from_vec(self.mean.clone(), n, &Device::Cpu)?,
        );
        out.insert(
            format!("{prefix}.std"),
            Tensor::from_vec(self.std.clone(), n, &Device::Cpu)?,
        );
        Ok(())
    }

    fn from_tensors(tensors: &HashMap<String, Tensor>, prefix: &str) -> Result<Self, EvalError> {
        let get = |name: &str| -> Result<Vec<f32>, EvalError> {
            let t = tensors
                .get(&format!("{prefix}.{name}"))
                .ok_or_else(|| EvalError::Input(format!("no '{prefix}.{name}' in the cache")))?;
            Ok(t.to_vec1()?)
        };
        Ok(Self {
            mean: get("mean")?,
            std: get("std")?,
        })
    }
}

pub(crate) fn adam(vars: Vec<Var>, lr: f64) -> candle_core::Result<AdamW> {
    AdamW::new(
        vars,
        ParamsAdamW {
            lr,
            weight_decay: 0.0,
            ..ParamsAdamW::default()
        },
    )
}

/// A stable key for a cache file: FNV-1a of the description.
pub fn cache_key(description: &str) -> String {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for byte in description.bytes() {
        hash ^= u64::from(byte);
        hash = hash.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{hash:016x}")
}

/// What identifies a training set: the data set's name, its training takes and their lengths,
/// the joints, and the seed.
pub fn describe(dataset: &str, train: &[PairMotion], joints: usize, seed: u64) -> String {
    let takes: Vec<String> = train
        .iter()
        .map(|m| format!("{}:{}", m.id, m.len()))
        .collect();
    format!(
        "v{VERSION} {dataset} joints {joints} seed {seed} takes {} content {}",
        takes.join(","),
        content_fingerprint(train)
    )
}

/// A fingerprint of the motion itself (every frame's first joint, every 16th frame whole), so
/// two data sets with the same names and lengths (two seeds of the sparring generator) do not
/// share cached networks.
fn content_fingerprint(train: &[PairMotion]) -> String {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for motion in train {
        for frames in &motion.frames {
            for (f, frame) in frames.iter().enumerate() {
                let joints = if f % 16 == 0 { frame.len() } else { 1 };
                for j in frame.iter().take(joints) {
                    for v in j.to_array() {
                        for byte in v.to_bits().to_le_bytes() {
                            hash ^= u64::from(byte);
                            hash = hash.wrapping_mul(0x0100_0000_01b3);
                        }
                    }
                }
            }
        }
    }
    format!("{hash:016x}")
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> EvalError + '_ {
    move |source| EvalError::Io {
        path: path.to_owned(),
        source,
    }
}

fn save_atomic(path: &Path, tensors: &HashMap<String, Tensor>) -> Result<(), EvalError> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
    }
    // candle writes the file itself: to the atomic file's temporary name, renamed when whole
    // (and removed, with the target untouched, when anything fails).
    let file = duet_motion::output::AtomicFile::create(path).map_err(io(path))?;
    candle_core::safetensors::save(tensors, file.temp_path())?;
    file.commit().map_err(io(path))
}

fn load(path: &Path) -> Option<HashMap<String, Tensor>> {
    candle_core::safetensors::load(path, &Device::Cpu).ok()
}

/// Training summary of a network (for the report).
#[derive(Clone, Debug, serde::Serialize)]
pub struct NetInfo {
    pub path: PathBuf,
    /// Whether it came from the cache.
    pub cached: bool,
    pub key: String,
    /// Final training loss (BCE or MSE); `None` when loaded from the cache.
    pub final_loss: Option<f32>,
}

// ---------------------------------------------------------------------------------------------
// Interaction evaluator
// ---------------------------------------------------------------------------------------------

/// Both characters' joint positions over one window (frames x joints each).
pub type PairWindow = (Vec<Vec<Vec3>>, Vec<Vec<Vec3>>);

/// Classifies PJD windows of the two characters as real or generated.
#[derive(Debug)]
pub struct InteractionEvaluator {
    net: Mlp,
    norm: Standardiser,
    key_joints: Vec<usize>,
}

/// PJD deltas of a window of both characters' positions, flattened.
fn pjd_row(a: &[Vec<Vec3>], b: &[Vec<Vec3>], key_joints: &[usize]) -> Vec<f32> {
    pjd_deltas(a, b, key_joints, key_joints)
        .into_iter()
        .flatten()
        .collect()
}

/// Positions low-passed in time with a centred box of `2 * radius + 1` frames.
fn blurred(frames: &[Vec<Vec3>], radius: usize) -> Vec<Vec<Vec3>> {
    (0..frames.len())
        .map(|t| {
            let lo = t.saturating_sub(radius);
            let hi = (t + radius + 1).min(frames.len());
            let n = (hi - lo) as f32;
            (0..frames[t].len())
                .map(|j| frames[lo..hi].iter().map(|f| f[j]).sum::<Vec3>() / n)
                .collect()
        })
        .collect()
}

fn interpolated(frames: &[Frame], start: usize, len: usize) -> Vec<Vec<Vec3>> {
    positions(&interpolate_features(
        &frames[start - 1],
        &frames[start + len],
        len,
    ))
}

/// Training rows of the evaluator from the training takes: (real, fake).
fn evaluator_rows(
    train: &[PairMotion],
    key_joints: &[usize],
    rng: &mut SplitMix64,
) -> (Vec<Vec<f32>>, Vec<Vec<f32>>) {
    let (mut real, mut fake) = (Vec::new(), Vec::new());
    for motion in train {
        let pos = motion.frames.each_ref().map(|f| positions(f));
        let smooth = pos.each_ref().map(|p| blurred(p, 7));
        let n = motion.len();
        let mut s = 1;
        while s + WINDOW + 1 < n {
            let w = s..s + WINDOW;
            real.push(pjd_row(&pos[0][w.clone()], &pos[1][w.clone()], key_joints));
            match rng.below(3) {
                0 => {
                    let [a, b] = [0, 1].map(|c| interpolated(&motion.frames[c], s, WINDOW));
                    fake.push(pjd_row(&a, &b, key_joints));
                }
                1 => {
                    let shift = rng.int(15, 60);
                    let other = if s + shift + WINDOW < n {
                        s + shift
                    } else {
                        s.saturating_sub(shift)
                    };
                    if other != s {
                        let o = other..other + WINDOW;
                        fake.push(pjd_row(&pos[0][w.clone()], &pos[1][o], key_joints));
                    }
                }
                _ => fake.push(pjd_row(&smooth[0][w.clone()], &smooth[1][w], key_joints)),
            }
            s += 5;
        }
    }
    (real, fake)
}

impl InteractionEvaluator {
    /// Trains on the training takes. Deterministic for a seed.
    pub fn train(
        train: &[PairMotion],
        key_joints: &[usize],
        seed: u64,
        steps: usize,
    ) -> Result<(Self, f32), EvalError> {
        let mut rng = SplitMix64::new(seed ^ 0x1e7a_c710);
        let (real, fake) = evaluator_rows(train, key_joints, &mut rng);
        if real.len() < 8 || fake.len() < 8 {
            return Err(EvalError::Input(
                "the training takes are too short to train the interaction evaluator".into(),
            ));
        }
        let mut all = real.clone();
        all.extend(fake.iter().cloned());
        let norm = Standardiser::fit(&all);
        let width = norm.mean.len();
        let net = Mlp::new(&[width, 128, 64, 1], &mut rng)?;
        let mut opt = adam(net.vars(), 1e-3)?;
        let half = 64;
        let mut loss_value = f32::NAN;
        for _ in 0..steps {
            let mut rows: Vec<&Vec<f32>> = Vec::with_capacity(2 * half);
            rows.extend((0..half).map(|_| &real[rng.below(real.len())]));
            rows.extend((0..half).map(|_| &fake[rng.below(fake.len())]));
            let x = norm.tensor(&rows)?;
            let mut labels = vec![1f32; half];
            labels.extend(vec![0f32; half]);
            let y = Tensor::from_vec(labels, (2 * half, 1), &Device::Cpu)?;
            let loss = bce_with_logits(&net.forward(&x)?, &y)?;
            opt.backward_step(&loss)?;
            loss_value = loss.to_scalar::<f32>()?;
        }
        Ok((
            Self {
                net,
                norm,
                key_joints: key_joints.to_vec(),
            },
            loss_value,
        ))
    }

    /// Loads from `dir` when cached for this description, else trains and stores.
    pub fn load_or_train(
        dir: &Path,
        description: &str,
        train: &[PairMotion],
        key_joints: &[usize],
        seed: u64,
        steps: usize,
    ) -> Result<(Self, NetInfo), EvalError> {
        let key = cache_key(&format!("interaction {description} keys {key_joints:?}"));
        let path = dir.join(format!("interaction-{key}.safetensors"));
        if let Some(tensors) = load(&path)
            && let (Ok(net), Ok(norm)) = (
                Mlp::from_tensors(&tensors, "net"),
                Standardiser::from_tensors(&tensors, "norm"),
            )
            && norm.mean.len() == (WINDOW - 1) * key_joints.len().pow(2)
        {
            let info = NetInfo {
                path,
                cached: true,
                key,
                final_loss: None,
            };
            let evaluator = Self {
                net,
                norm,
                key_joints: key_joints.to_vec(),
            };
            return Ok((evaluator, info));
        }
        let (evaluator, loss) = Self::train(train, key_joints, seed, steps)?;
        let mut tensors = HashMap::new();
        evaluator.net.store("net", &mut tensors);
        evaluator.norm.store("norm", &mut tensors)?;
        save_atomic(&path, &tensors)?;
        Ok((
            evaluator,
            NetInfo {
                path,
                cached: false,
                key,
                final_loss: Some(loss),
            },
        ))
    }

    /// Real-probability of each window of both characters' positions (each `WINDOW` frames).
    pub fn probabilities(&self, windows: &[PairWindow]) -> Result<Vec<f32>, EvalError> {
        if windows.is_empty() {
            return Ok(Vec::new());
        }
        let rows: Vec<Vec<f32>> = windows
            .iter()
            .map(|(a, b)| pjd_row(a, b, &self.key_joints))
            .collect();
        if rows.iter().any(|r| r.len() != self.norm.mean.len()) {
            return Err(EvalError::Input(format!(
                "interaction windows must be {WINDOW} frames"
            )));
        }
        let refs: Vec<&Vec<f32>> = rows.iter().collect();
        let logits = self.net.forward(&self.norm.tensor(&refs)?)?;
        Ok(candle_nn::ops::sigmoid(&logits)?.flatten_all()?.to_vec1()?)
    }

    /// Windows of `WINDOW` frames every `stride` frames over a generated sequence.
    pub fn windows_of(frames: &[Vec<Frame>; 2], stride: usize) -> Vec<PairWindow> {
        let [a, b] = frames.each_ref().map(|f| positions(f));
        let mut out = Vec::new();
        let mut s = 0;
        while s + WINDOW <= a.len().min(b.len()) {
            out.push((a[s..s + WINDOW].to_vec(), b[s..s + WINDOW].to_vec()));
            s += stride.max(1);
        }
        out
    }
}

// ---------------------------------------------------------------------------------------------
// Motion autoencoder
// ---------------------------------------------------------------------------------------------

/// Latent width of the motion autoencoder (the FID feature).
pub const LATENT: usize = 16;

/// Encodes a window of both characters into [`LATENT`] numbers.
#[derive(Debug)]
pub struct MotionAutoencoder {
    encoder: Mlp,
    decoder: Mlp,
    norm: Standardiser,
    body: BodyJoints,
}

/// Both characters' joint positions over a window, every other frame (15 fps is plenty for
/// motion-level features and halves the cost), in the first character's root frame at the
/// window's first frame (so the code does not depend on where the pair stands or faces).
pub fn window_row(a: &[Vec<Vec3>], b: &[Vec<Vec3>], body: &BodyJoints) -> Vec<f32> {
    let Some(first) = a.first() else {
        return Vec::new();
    };
    let to_local = character_root(first, body).inverse();
    a.iter()
        .zip(b)
        .step_by(2)
        .flat_map(|(fa, fb)| fa.iter().chain(fb))
        .flat_map(|p| to_local.transform_point(*p).to_array())
        .collect()
}

impl MotionAutoencoder {
    pub fn train(
        train: &[PairMotion],
        body: &BodyJoints,
        seed: u64,
        steps: usize,
    ) -> Result<(Self, f32), EvalError> {
        let mut rng = SplitMix64::new(seed ^ 0xae_f1d);
        let mut rows = Vec::new();
        for motion in train {
            let pos = motion.frames.each_ref().map(|f| positions(f));
            let mut s = 0;
            while s + WINDOW <= motion.len() {
                rows.push(window_row(
                    &pos[0][s..s + WINDOW],
                    &pos[1][s..s + WINDOW],
                    body,
                ));
                s += 5;
            }
        }
        if rows.len() < 8 {
            return Err(EvalError::Input(
                "the training takes are too short to train the motion autoencoder".into(),
            ));
        }
        let norm = Standardiser::fit(&rows);
        let width = norm.mean.len();
        let encoder = Mlp::new(&[width, 128, LATENT], &mut rng)?;
        let decoder = Mlp::new(&[LATENT, 128, width], &mut rng)?;
        let mut vars = encoder.vars();
        vars.extend(decoder.vars());
        let mut opt = adam(vars, 1e-3)?;
        let mut loss_value = f32::NAN;
        for _ in 0..steps {
            let batch: Vec<&Vec<f32>> = (0..64).map(|_| &rows[rng.below(rows.len())]).collect();
            let x = norm.tensor(&batch)?;
            let loss = (decoder.forward(&encoder.forward(&x)?)? - &x)?
                .sqr()?
                .mean_all()?;
            opt.backward_step(&loss)?;
            loss_value = loss.to_scalar::<f32>()?;
        }
        Ok((
            Self {
                encoder,
                decoder,
                norm,
                body: *body,
            },
            loss_value,
        ))
    }

    pub fn load_or_train(
        dir: &Path,
        description: &str,
        train: &[PairMotion],
        body: &BodyJoints,
        seed: u64,
        steps: usize,
    ) -> Result<(Self, NetInfo), EvalError> {
        let key = cache_key(&format!("autoencoder {description} body {body:?}"));
        let path = dir.join(format!("autoencoder-{key}.safetensors"));
        if let Some(tensors) = load(&path)
            && let (Ok(encoder), Ok(decoder), Ok(norm)) = (
                Mlp::from_tensors(&tensors, "encoder"),
                Mlp::from_tensors(&tensors, "decoder"),
                Standardiser::from_tensors(&tensors, "norm"),
            )
        {
            let info = NetInfo {
                path,
                cached: true,
                key,
                final_loss: None,
            };
            let net = Self {
                encoder,
                decoder,
                norm,
                body: *body,
            };
            return Ok((net, info));
        }
        let (net, loss) = Self::train(train, body, seed, steps)?;
        let mut tensors = HashMap::new();
        net.encoder.store("encoder", &mut tensors);
        net.decoder.store("decoder", &mut tensors);
        net.norm.store("norm", &mut tensors)?;
        save_atomic(&path, &tensors)?;
        Ok((
            net,
            NetInfo {
                path,
                cached: false,
                key,
                final_loss: Some(loss),
            },
        ))
    }

    /// Latent codes of consecutive non-overlapping windows of a sequence of both characters.
    pub fn codes(&self, frames: &[Vec<Frame>; 2]) -> Result<Vec<Vec<f32>>, EvalError> {
        let [a, b] = frames.each_ref().map(|f| positions(f));
        let n = a.len().min(b.len());
        let rows: Vec<Vec<f32>> = (0..n / WINDOW)
            .map(|w| {
                let r = w * WINDOW..(w + 1) * WINDOW;
                window_row(&a[r.clone()], &b[r], &self.body)
            })
            .collect();
        if rows.is_empty() {
            return Ok(Vec::new());
        }
        if rows.iter().any(|r| r.len() != self.norm.mean.len()) {
            return Err(EvalError::Input(
                "the motion has another joint count than the autoencoder".into(),
            ));
        }
        let refs: Vec<&Vec<f32>> = rows.iter().collect();
        let codes = self.encoder.forward(&self.norm.tensor(&refs)?)?;
        Ok(codes.to_vec2()?)
    }

    /// Mean squared reconstruction error of normalised windows (how well it fits).
    pub fn reconstruction_error(&self, frames: &[Vec<Frame>; 2]) -> Result<f32, EvalError> {
        let [a, b] = frames.each_ref().map(|f| positions(f));
        let rows: Vec<Vec<f32>> = (0..a.len().min(b.len()) / WINDOW)
            .map(|w| {
                let r = w * WINDOW..(w + 1) * WINDOW;
                window_row(&a[r.clone()], &b[r], &self.body)
            })
            .collect();
        if rows.is_empty() {
            return Err(EvalError::Input("no full window to reconstruct".into()));
        }
        let refs: Vec<&Vec<f32>> = rows.iter().collect();
        let x = self.norm.tensor(&refs)?;
        let y = self.decoder.forward(&self.encoder.forward(&x)?)?;
        Ok((y - x)?.sqr()?.mean_all()?.to_scalar::<f32>()?)
    }
}
