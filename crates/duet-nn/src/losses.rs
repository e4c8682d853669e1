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

/// Binary cross-entropy on logits in the stable form `max(x, 0) - x y + ln(1 + e^-|x|)`,
/// averaged. candle's `binary_cross_entropy_with_logit` takes the log of a sigmoid, which
/// saturates to `ln 0 = -inf` once a discriminator is confident and turns the loss into NaN.
pub fn bce_with_logits(logits: &Tensor, targets: &Tensor) -> Result<Tensor> {
    let softplus = (logits.relu()? + (logits.abs()?.neg()?.exp()? + 1.0)?.log()?)?;
    (softplus - logits.broadcast_mul(targets)?)?.mean_all()
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    #[test]
    fn bce_stays_finite_where_the_sigmoid_saturates() {
        let logits = Tensor::new(&[[-200f32], [0.0], [200.0]], &Device::Cpu)
            .unwrap_or_else(|e| panic!("{e}"));
        let ones = Tensor::ones((3, 1), candle_core::DType::F32, &Device::Cpu)
            .unwrap_or_else(|e| panic!("{e}"));
        let loss = bce_with_logits(&logits, &ones)
            .and_then(|l| l.to_scalar::<f32>())
            .unwrap_or_else(|e| panic!("{e}"));
        // (200 + ln 2 + 0) / 3: the confident wrong answer costs its logit.
        assert!((loss - (200.0 + 2f32.ln()) / 3.0).abs() < 1e-3, "{loss}");
        let reference = candle_nn::loss::binary_cross_entropy_with_logit(&logits, &ones)
            .and_then(|l| l.to_scalar::<f32>())
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(
            !reference.is_finite(),
            "candle's own form saturates: {reference}"
        );
    }
}
