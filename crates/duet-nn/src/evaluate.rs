//! A first yardstick: mean joint position error of 30-frame in-betweens against the ground truth,
//! for the model and for the zero-velocity and interpolation baselines, on the same windows.
//! The full table of the paper (L2Q, NPSS, FID, interaction) belongs to `duet eval`.

use candle_core::{Device, Tensor};
use duet_data::windows::Windows;
use duet_motion::baselines::interpolate_features;
use duet_motion::features::JointFeature;
use glam::Vec3;

use crate::batch::{Batch, make_batch};
use crate::encoder::C;
use crate::inbetween::StepInput;
use crate::model::Model;
use crate::normalise::Normaliser;
use crate::train::TrainError;

/// Mean joint position errors in metres (world space, all joints, both characters).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scores {
    pub windows: usize,
    pub frames: usize,
    pub model_m: f32,
    pub interpolation_m: f32,
    pub zero_velocity_m: f32,
}

/// Generated frames of a batch, feeding back the model's own chunks through the refiner, as the
/// editor does. Returns normalised offsets (2B, steps * chunk, J, C).
pub fn generate(
    model: &Model,
    batch: &Batch,
    norm: &Normaliser,
    steps: usize,
    refine: bool,
) -> candle_core::Result<Tensor> {
    let chunk = model.config.chunk;
    let mut context = batch.context.clone();
    let mut out = Vec::with_capacity(steps);
    for p in 0..steps {
        let input = StepInput {
            context: context.clone(),
            keypose: batch.keypose.clone(),
            keypose_raw: batch.keypose_raw.clone(),
            to_partner: batch.to_partner.clone(),
            time_to_key: batch.time_to_key(p, model.config.chunk, batch.context.device())?,
        };
        let step = model.generator.step(&input, norm, None, false)?;
        let next = if refine {
            model.refiner.forward(&step.chunk, false)?
        } else {
            step.chunk
        };
        let keep = context.dim(1)? - chunk;
        context = Tensor::cat(&[&context.narrow(1, chunk, keep)?, &next], 1)?;
        out.push(next);
    }
    Tensor::cat(&out, 1)
}

fn world_positions(
    batch: &Batch,
    frames: &Tensor,
    norm: &Normaliser,
) -> candle_core::Result<Vec<f32>> {
    let absolute = norm.offsets_to_absolute(frames, &batch.keypose_raw)?;
    batch.to_world.apply(&absolute)?.flatten_all()?.to_vec1()
}

fn features(values: &[f32]) -> Vec<JointFeature> {
    values
        .chunks_exact(C)
        .map(|f| {
            let mut a = [0f32; C];
            a.copy_from_slice(f);
            JointFeature::from_slice(&a)
        })
        .collect()
}

/// Scores on windows whose keyframe lies right after the 30 target frames (sample them with
/// `key_min = key_max = context + target`). `refine` runs the refiner on every chunk.
pub fn score(
    model: &Model,
    windows: &Windows,
    norm: &Normaliser,
    refine: bool,
) -> Result<Scores, TrainError> {
    let config = &model.config;
    let frames = windows.config.target.min(3 * config.chunk);
    let steps = frames / config.chunk;
    let j = windows.joints;
    let (mut model_sum, mut interp_sum, mut zero_sum, mut count) = (0f64, 0f64, 0f64, 0usize);
    for start in (0..windows.len()).step_by(16) {
        let indices: Vec<usize> = (start..(start + 16).min(windows.len())).collect();
        let batch = make_batch(windows, &indices, norm, &Device::Cpu)?;
        let generated =
            world_positions(&batch, &generate(model, &batch, norm, steps, refine)?, norm)?;
        let truth = world_positions(&batch, &batch.target.narrow(1, 0, frames)?, norm)?;
        let b = indices.len();
        for c in 0..2 {
            for (row, &n) in indices.iter().enumerate() {
                let r = c * b + row;
                let to_world = crate::batch::root_at(&windows.keypose_root, n, c);
                let last = features(windows.frame(n, windows.config.context - 1, c));
                let key = features(windows.keypose(n, c));
                let interpolated = interpolate_features(&last, &key, frames);
                for t in 0..frames {
                    for joint in 0..j {
                        let at = ((r * frames + t) * j + joint) * C;
                        let p = |v: &[f32]| Vec3::new(v[at], v[at + 1], v[at + 2]);
                        let truth_p = p(&truth);
                        model_sum += f64::from(p(&generated).distance(truth_p));
                        interp_sum += f64::from(
                            to_world
                                .transform_point(interpolated[t][joint].position)
                                .distance(truth_p),
                        );
                        zero_sum += f64::from(
                            to_world
                                .transform_point(last[joint].position)
                                .distance(truth_p),
                        );
                        count += 1;
                    }
                }
            }
        }
    }
    let mean = |s: f64| {
        if count > 0 {
            (s / count as f64) as f32
        } else {
            f32::NAN
        }
    };
    Ok(Scores {
        windows: windows.len(),
        frames,
        model_m: mean(model_sum),
        interpolation_m: mean(interp_sum),
        zero_velocity_m: mean(zero_sum),
    })
}
