//! From training windows (`duet_data::windows`) to tensors, and the normalisation statistics
//! of a training split.

use candle_core::{Device, Result, Tensor};
use duet_data::windows::{ROOT_CHANNELS, Windows};
use duet_motion::Transform;
use duet_motion::features::JointFeature;
use glam::{Quat, Vec3};

use crate::encoder::C;
use crate::normalise::{NormalisationStats, Normaliser, column_stats};
use crate::space::{Rigid, rigid_rows};

/// A batch, both characters stacked: rows `0..B` character a, `B..2B` character b.
#[derive(Debug, Clone)]
pub struct Batch {
    /// (2B, context, J, C) normalised offsets from the keypose.
    pub context: Tensor,
    /// (2B, target, J, C) normalised offsets.
    pub target: Tensor,
    /// (2B, J, C) normalised keypose, and the same raw.
    pub keypose: Tensor,
    pub keypose_raw: Tensor,
    pub to_partner: Rigid,
    pub to_world: Rigid,
    /// Per row: frames from the first target frame to the keyframe.
    pub frames_to_key: Vec<f32>,
    pub size: usize,
}

fn root(values: &[f32]) -> Transform {
    Transform::new(
        duet_motion::normalize_or_identity(Quat::from_xyzw(
            values[3], values[4], values[5], values[6],
        )),
        Vec3::new(values[0], values[1], values[2]),
    )
}

/// Window `n`, character `c`'s entry of a root table (`keypose_root` or `partner_root`).
pub fn root_at(table: &[f32], n: usize, c: usize) -> Transform {
    let at = (n * 2 + c) * ROOT_CHANNELS;
    root(&table[at..at + ROOT_CHANNELS])
}

/// Character `c`'s features of window `n` frame `t` moved into its partner's keypose space.
fn relative_row(windows: &Windows, n: usize, t: usize, c: usize) -> Vec<f32> {
    let to_partner = root_at(&windows.partner_root, n, c).inverse();
    windows
        .frame(n, t, c)
        .chunks_exact(C)
        .flat_map(|f| {
            let mut a = [0f32; C];
            a.copy_from_slice(f);
            JointFeature::from_slice(&a)
                .transformed(&to_partner)
                .to_array()
        })
        .collect()
}

/// World positions of `joints` of window `n`, character `c`, at frame `t`.
pub fn world_positions(
    windows: &Windows,
    n: usize,
    t: usize,
    c: usize,
    joints: &[usize],
) -> Vec<Vec3> {
    let to_world = root_at(&windows.keypose_root, n, c);
    let frame = windows.frame(n, t, c);
    joints
        .iter()
        .map(|&j| {
            to_world.transform_point(Vec3::new(frame[j * C], frame[j * C + 1], frame[j * C + 2]))
        })
        .collect()
}

impl NormalisationStats {
    /// Statistics of the training windows: offsets, keyposes, counterpart-space frames, and the
    /// scale of pairwise-distance deltas between `key_joints`.
    pub fn from_windows(windows: &Windows, key_joints: &[usize]) -> Self {
        let width = windows.pose_len();
        let frames = windows.config.frames();
        let mut offsets = Vec::with_capacity(windows.len() * frames * 2);
        let mut relative = Vec::with_capacity(windows.len() * frames * 2);
        let mut deltas: Vec<f32> = Vec::new();
        for n in 0..windows.len() {
            for c in 0..2 {
                let key = windows.keypose(n, c);
                for t in 0..frames {
                    let f = windows.frame(n, t, c);
                    offsets.push(f.iter().zip(key).map(|(a, b)| a - b).collect::<Vec<f32>>());
                    relative.push(relative_row(windows, n, t, c));
                }
            }
            let mut previous: Option<Vec<f32>> = None;
            for t in windows.config.context.saturating_sub(1)..frames {
                let (a, b) = (
                    world_positions(windows, n, t, 0, key_joints),
                    world_positions(windows, n, t, 1, key_joints),
                );
                let sq: Vec<f32> = a
                    .iter()
                    .flat_map(|p| b.iter().map(|q| p.distance_squared(*q)))
                    .collect();
                if let Some(prev) = &previous {
                    deltas.extend(sq.iter().zip(prev).map(|(x, y)| x - y));
                }
                previous = Some(sq);
            }
        }
        let (offset_mean, offset_std) = column_stats(offsets.iter().map(Vec::as_slice), width);
        let keys: Vec<&[f32]> = (0..windows.len())
            .flat_map(|n| [windows.keypose(n, 0), windows.keypose(n, 1)])
            .collect();
        let (keypose_mean, keypose_std) = column_stats(keys.into_iter(), width);
        let (relative_mean, relative_std) = column_stats(relative.iter().map(Vec::as_slice), width);
        let n = deltas.len().max(1) as f64;
        let mean = deltas.iter().map(|&d| f64::from(d)).sum::<f64>() / n;
        let var = deltas
            .iter()
            .map(|&d| (f64::from(d) - mean).powi(2))
            .sum::<f64>()
            / n;
        Self {
            offset_mean,
            offset_std,
            keypose_mean,
            keypose_std,
            relative_mean,
            relative_std,
            pjd_std: (var.sqrt() as f32).max(1e-4),
        }
    }
}

/// Builds the batch of windows `indices`.
pub fn make_batch(
    windows: &Windows,
    indices: &[usize],
    norm: &Normaliser,
    device: &Device,
) -> Result<Batch> {
    let (context, target) = (windows.config.context, windows.config.target);
    let j = windows.joints;
    let b = indices.len();
    let mut ctx = Vec::with_capacity(2 * b * context * j * C);
    let mut tgt = Vec::with_capacity(2 * b * target * j * C);
    let mut key = Vec::with_capacity(2 * b * j * C);
    let mut frames_to_key = Vec::with_capacity(2 * b);
    let (mut partner_r, mut partner_t, mut world_r, mut world_t) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for c in 0..2 {
        for &n in indices {
            let k = windows.keypose(n, c);
            for t in 0..context + target {
                let dest = if t < context { &mut ctx } else { &mut tgt };
                dest.extend(windows.frame(n, t, c).iter().zip(k).map(|(a, b)| a - b));
            }
            key.extend_from_slice(k);
            let spec = &windows.specs[n];
            frames_to_key.push(spec.keyframe as f32 - (spec.start + context) as f32);
            let (r, t) = rigid_rows(&root_at(&windows.partner_root, n, c).inverse());
            partner_r.extend(r);
            partner_t.extend(t);
            let (r, t) = rigid_rows(&root_at(&windows.keypose_root, n, c));
            world_r.extend(r);
            world_t.extend(t);
        }
    }
    let keypose_raw = Tensor::from_vec(key, (2 * b, j, C), device)?;
    Ok(Batch {
        context: norm.normalise_offsets(&Tensor::from_vec(ctx, (2 * b, context, j, C), device)?)?,
        target: norm.normalise_offsets(&Tensor::from_vec(tgt, (2 * b, target, j, C), device)?)?,
        keypose: norm.normalise_keypose(&keypose_raw)?,
        keypose_raw,
        to_partner: Rigid::new(partner_r, partner_t, device)?,
        to_world: Rigid::new(world_r, world_t, device)?,
        frames_to_key,
        size: b,
    })
}
