//! The pieces of the training objective shared by training and validation.

use candle_core::{D, Result, Tensor};

use crate::batch::Batch;
use crate::model::Model;
use crate::normalise::Normaliser;

/// World positions of the key joints, (2B, T, K, 3) -> split as (a, b) each (B, T, K, 3).
pub fn key_positions(
    model: &Model,
    batch: &Batch,
    frames: &Tensor,
    norm: &Normaliser,
) -> Result<(Tensor, Tensor)> {
    let absolute = norm.offsets_to_absolute(frames, &batch.keypose_raw)?;
    let world = batch.to_world.apply(&absolute)?;
    let ids: Vec<u32> = model.config.key_joints.iter().map(|&k| k as u32).collect();
    let ids = Tensor::from_vec(ids.clone(), ids.len(), frames.device())?;
    let positions = world
        .index_select(&ids, 2)?
        .narrow(D::Minus1, 0, 3)?
        .contiguous()?;
    let b = batch.size;
    Ok((positions.narrow(0, 0, b)?, positions.narrow(0, b, b)?))
}

/// The PAE latent signal of a 30-frame stretch that follows the last context frame.
pub fn phase_signal(
    model: &Model,
    batch: &Batch,
    frames: &Tensor,
    norm: &Normaliser,
) -> Result<Tensor> {
    let context_frames = batch.context.dim(1)?;
    let last = batch.context.narrow(1, context_frames - 1, 1)?;
    let with_last = Tensor::cat(&[&last, frames], 1)?;
    let (a, b) = key_positions(model, batch, &with_last, norm)?;
    let pjd = (crate::periodic::pjd_dynamics(&a, &b)? / f64::from(norm.pjd_std))?;
    Ok(model.pae.encode(&pjd)?.signal)
}
