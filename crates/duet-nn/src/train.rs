//! Training (paper Sec. 4.1.3 and 5.1): the periodic autoencoder first, on ground-truth PJD,
//! then the generator with P autoregressive steps and scheduled sampling against MSE + KL +
//! adversarial losses, the discriminator against it, and the refiner on the generator's
//! detached chunks, each with its own Adam.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use candle_core::{DType, Device, Tensor};
use candle_nn::loss::mse;

use crate::losses::bce_with_logits;
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use duet_data::rng::SplitMix64;
use duet_data::windows::Windows;

use crate::batch::{Batch, make_batch};
use crate::checkpoint::{self, CheckpointError, CheckpointMeta, TrainState};
use crate::config::{Ablation, TrainConfig};
use crate::layers::kl_divergence;
use crate::losses::phase_signal;
use crate::model::Model;
use crate::normalise::Normaliser;

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Candle(#[from] candle_core::Error),
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error("cannot write {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{0}")]
    Data(String),
    #[error("training diverged at step {0}: the loss is not finite")]
    Diverged(usize),
}

/// One step's figures, reported to the caller (progress bar, CSV).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepReport {
    pub step: usize,
    pub total_steps: usize,
    pub loss: f32,
    pub mse: f32,
    pub coarse: f32,
    pub kl: f32,
    pub adversarial: f32,
    pub discriminator: f32,
    pub refiner: f32,
    pub learning_rate: f64,
    pub sampling: f64,
    pub samples_per_second: f32,
    pub validation: Option<f32>,
}

impl StepReport {
    pub const CSV_HEADER: &'static str = "step,loss,mse,coarse,kl,adversarial,discriminator,refiner,learning_rate,scheduled_sampling,samples_per_second,validation";

    pub fn csv(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            self.step,
            self.loss,
            self.mse,
            self.coarse,
            self.kl,
            self.adversarial,
            self.discriminator,
            self.refiner,
            self.learning_rate,
            self.sampling,
            self.samples_per_second,
            self.validation.map_or(String::new(), |v| v.to_string())
        )
    }
}

/// What a training run needs besides the model.
#[derive(Debug)]
pub struct TrainRun<'a> {
    pub train: &'a Windows,
    pub validation: &'a Windows,
    pub config: &'a TrainConfig,
    pub meta: CheckpointMeta,
    pub out: &'a Path,
    pub csv: Option<&'a Path>,
}

fn adam(vars: Vec<candle_core::Var>, lr: f64) -> candle_core::Result<AdamW> {
    AdamW::new(
        vars,
        ParamsAdamW {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 0.0,
        },
    )
}

fn scalar(t: &Tensor) -> candle_core::Result<f32> {
    t.to_dtype(DType::F32)?.to_scalar::<f32>()
}

/// Rolls the generator out for `steps` chunks from the batch's context. `sampling` is the
/// probability of feeding back its own chunk instead of the ground truth (1 at validation).
pub fn rollout(
    model: &Model,
    batch: &Batch,
    norm: &Normaliser,
    steps: usize,
    sampling: f64,
    rng: &mut SplitMix64,
    train: bool,
) -> candle_core::Result<Rollout> {
    let config = &model.config;
    let mut context = batch.context.clone();
    let mut chunks = Vec::with_capacity(steps);
    let (mut mse_sum, mut coarse_sum, mut kl_sum) =
        (None::<Tensor>, None::<Tensor>, None::<Tensor>);
    let add = |acc: Option<Tensor>, x: Tensor| -> candle_core::Result<Option<Tensor>> {
        Ok(Some(match acc {
            Some(a) => (a + x)?,
            None => x,
        }))
    };
    for p in 0..steps {
        let input = crate::inbetween::StepInput {
            context: context.clone(),
            keypose: batch.keypose.clone(),
            keypose_raw: batch.keypose_raw.clone(),
            to_partner: batch.to_partner.clone(),
            time_to_key: batch.time_to_key(p, model.config.chunk, batch.context.device())?,
        };
        let noise = if train {
            Some(Tensor::randn(
                0f32,
                1.0,
                (context.dim(0)?, config.latent),
                context.device(),
            )?)
        } else {
            None
        };
        let out = model.generator.step(&input, norm, noise.as_ref(), train)?;
        let truth = batch.target.narrow(1, p * config.chunk, config.chunk)?;
        mse_sum = add(mse_sum, mse(&out.chunk, &truth)?)?;
        let coarse_truth = Tensor::cat(&[&context, &truth], 1)?;
        coarse_sum = add(coarse_sum, mse(&out.coarse, &coarse_truth)?)?;
        kl_sum = add(kl_sum, kl_divergence(&out.mu, &out.logvar)?)?;
        let own = (rng.unit() as f64) < sampling;
        let next = if own { out.chunk.detach() } else { truth };
        let keep = context.dim(1)? - config.chunk;
        context = Tensor::cat(&[&context.narrow(1, config.chunk, keep)?, &next], 1)?;
        chunks.push(out.chunk);
    }
    let n = steps.max(1) as f64;
    let zero = || Tensor::zeros((), DType::F32, batch.context.device());
    Ok(Rollout {
        frames: Tensor::cat(&chunks, 1)?,
        mse: (mse_sum.map_or_else(zero, Ok)? / n)?,
        coarse: (coarse_sum.map_or_else(zero, Ok)? / n)?,
        kl: (kl_sum.map_or_else(zero, Ok)? / n)?,
    })
}

/// The generated frames of a rollout and its losses.
#[derive(Debug)]
pub struct Rollout {
    /// (2B, steps * chunk, J, C).
    pub frames: Tensor,
    pub mse: Tensor,
    pub coarse: Tensor,
    pub kl: Tensor,
}

fn sample_indices(rng: &mut SplitMix64, n: usize, batch: usize) -> Vec<usize> {
    (0..batch)
        .map(|_| rng.int(0, n.saturating_sub(1)))
        .collect()
}

/// Pre-trains the periodic autoencoder on ground-truth PJD of the training windows.
pub fn train_pae(
    model: &Model,
    windows: &Windows,
    norm: &Normaliser,
    config: &TrainConfig,
    rng: &mut SplitMix64,
) -> Result<f32, TrainError> {
    let mut opt = adam(model.vars[1].all_vars(), 1e-3)?;
    let mut last = f32::NAN;
    for _ in 0..config.pae_steps {
        let batch = make_batch(
            windows,
            &sample_indices(rng, windows.len(), config.batch),
            norm,
            &Device::Cpu,
        )?;
        let context_frames = batch.context.dim(1)?;
        let last_frame = batch.context.narrow(1, context_frames - 1, 1)?;
        let frames = Tensor::cat(
            &[&last_frame, &batch.target.narrow(1, 0, model.pae.frames())?],
            1,
        )?;
        let (a, b) = crate::losses::key_positions(model, &batch, &frames, norm)?;
        let pjd = (crate::periodic::pjd_dynamics(&a, &b)? / f64::from(norm.pjd_std))?;
        let loss = mse(&model.pae.forward(&pjd)?, &pjd)?;
        last = scalar(&loss)?;
        if !last.is_finite() {
            return Err(TrainError::Data(format!(
                "the periodic autoencoder diverged (PJD scale {})",
                norm.pjd_std
            )));
        }
        opt.backward_step(&loss)?;
    }
    Ok(last)
}

/// Mean chunk MSE of a full rollout on the validation windows, feeding back the model's own
/// output as at inference.
pub fn validate(
    model: &Model,
    windows: &Windows,
    norm: &Normaliser,
    config: &TrainConfig,
) -> Result<f32, TrainError> {
    let mut rng = SplitMix64::new(config.seed ^ 0x5eed);
    let mut total = 0.0;
    let mut count = 0;
    for start in (0..windows.len()).step_by(config.batch.max(1)) {
        let indices: Vec<usize> = (start..(start + config.batch).min(windows.len())).collect();
        let batch = make_batch(windows, &indices, norm, &Device::Cpu)?;
        let out = rollout(model, &batch, norm, config.rollout, 1.0, &mut rng, false)?;
        total += scalar(&out.mse)? * indices.len() as f32;
        count += indices.len();
    }
    Ok(if count > 0 {
        total / count as f32
    } else {
        f32::NAN
    })
}

/// Trains from `model`'s current weights for `config.steps` steps after `start_step`.
pub fn train(
    model: &Model,
    run: &mut TrainRun,
    start_step: usize,
    report: &mut dyn FnMut(&StepReport),
) -> Result<TrainState, TrainError> {
    let config = run.config.clone();
    if run.train.is_empty() {
        return Err(TrainError::Data("no training windows".into()));
    }
    let device = Device::Cpu;
    let norm = Normaliser::new(&run.meta.stats, model.config.joints, &device)?;
    let mut rng = SplitMix64::new(config.seed.wrapping_add(start_step as u64));
    let use_gan = model.config.ablation != Ablation::NoGan;
    if start_step == 0 && use_gan {
        train_pae(model, run.train, &norm, &config, &mut rng)?;
    }
    let mut gen_opt = adam(model.vars[0].all_vars(), config.learning_rate)?;
    let mut disc_opt = adam(model.vars[2].all_vars(), config.learning_rate)?;
    let mut ref_opt = adam(model.vars[3].all_vars(), config.learning_rate)?;
    let mut csv = match run.csv {
        Some(path) => {
            let exists = path.exists() && start_step > 0;
            let file = std::fs::OpenOptions::new()
                .create(true)
                .append(exists)
                .write(true)
                .truncate(!exists)
                .open(path)
                .map_err(|source| TrainError::Io {
                    path: path.to_owned(),
                    source,
                })?;
            let mut file = std::io::BufWriter::new(file);
            if !exists {
                let _ = writeln!(file, "{}", StepReport::CSV_HEADER);
            }
            Some((file, path.to_owned()))
        }
        None => None,
    };
    let started = Instant::now();
    let total = start_step + config.steps;
    let epoch = (run.train.len() / config.batch.max(1)).max(1);
    let mut state = run.meta.state.clone();
    let earlier_seconds = state.wall_seconds;
    // A fresh run decays from `learning_rate`; a resumed one from where its checkpoint stopped,
    // so resuming never jumps the rate back up. Both end at `final_learning_rate`.
    let first_lr = match state.learning_rate {
        Some(lr) if start_step > 0 => lr,
        _ => config.learning_rate,
    };
    for step in start_step + 1..=total {
        let progress = step as f64 / total.max(1) as f64;
        let own = (step - start_step) as f64 / config.steps.max(1) as f64;
        // Cosine decay of the learning rate over this run's steps; scheduled sampling grows
        // linearly with the whole training's progress.
        let lr = config.final_learning_rate
            + 0.5
                * (first_lr - config.final_learning_rate)
                * (1.0 + (std::f64::consts::PI * own).cos());
        for opt in [&mut gen_opt, &mut disc_opt, &mut ref_opt] {
            opt.set_learning_rate(lr);
        }
        let sampling = config.scheduled_sampling_max * progress;
        let tick = Instant::now();
        let batch = make_batch(
            run.train,
            &sample_indices(&mut rng, run.train.len(), config.batch),
            &norm,
            &device,
        )?;
        let out = rollout(
            model,
            &batch,
            &norm,
            config.rollout,
            sampling,
            &mut rng,
            true,
        )?;
        let mut loss = ((&out.mse * config.lambda_mse)? + (&out.coarse * config.lambda_coarse)?)?;
        loss = (loss + (&out.kl * config.lambda_kl)?)?;
        let (mut adv_value, mut disc_value) = (0.0, 0.0);
        let judged = model.pae.frames().min(out.frames.dim(1)?);
        if use_gan && judged == model.pae.frames() {
            let fake = phase_signal(model, &batch, &out.frames.narrow(1, 0, judged)?, &norm)?;
            let ones = Tensor::ones((batch.size, 1), DType::F32, &device)?;
            let adversarial = bce_with_logits(&model.discriminator.forward(&fake)?, &ones)?;
            adv_value = scalar(&adversarial)?;
            loss = (loss + (adversarial * config.lambda_adv)?)?;
            let real =
                phase_signal(model, &batch, &batch.target.narrow(1, 0, judged)?, &norm)?.detach();
            let zeros = Tensor::zeros((batch.size, 1), DType::F32, &device)?;
            let d_real = bce_with_logits(&model.discriminator.forward(&real)?, &ones)?;
            let d_fake = bce_with_logits(&model.discriminator.forward(&fake.detach())?, &zeros)?;
            let d_loss = ((d_real + d_fake)? * 0.5)?;
            disc_value = scalar(&d_loss)?;
            disc_opt.backward_step(&d_loss)?;
        }
        let loss_value = scalar(&loss)?;
        if !loss_value.is_finite() {
            return Err(TrainError::Diverged(step));
        }
        gen_opt.backward_step(&loss)?;
        // The refiner learns to correct the generator's own chunks.
        let chunk = model.config.chunk;
        let mut ref_loss_sum = 0.0;
        for p in 0..config.rollout {
            let generated = out.frames.narrow(1, p * chunk, chunk)?.detach();
            let truth = batch.target.narrow(1, p * chunk, chunk)?;
            let ref_loss = mse(&model.refiner.forward(&generated, true)?, &truth)?;
            ref_loss_sum += scalar(&ref_loss)?;
            ref_opt.backward_step(&ref_loss)?;
        }
        let elapsed = tick.elapsed().as_secs_f32().max(1e-6);
        let validation = if step % epoch == 0 || step == total {
            Some(validate(model, run.validation, &norm, &config)?)
        } else {
            None
        };
        let figures = StepReport {
            step,
            total_steps: total,
            loss: loss_value,
            mse: scalar(&out.mse)?,
            coarse: scalar(&out.coarse)?,
            kl: scalar(&out.kl)?,
            adversarial: adv_value,
            discriminator: disc_value,
            refiner: ref_loss_sum / config.rollout.max(1) as f32,
            learning_rate: lr,
            sampling,
            samples_per_second: config.batch as f32 / elapsed,
            validation,
        };
        report(&figures);
        if let Some((file, path)) = &mut csv {
            writeln!(file, "{}", figures.csv()).map_err(|source| TrainError::Io {
                path: path.clone(),
                source,
            })?;
        }
        if validation.is_some() {
            state.validation_loss = validation;
        }
        state.step = step;
        state.wall_seconds = earlier_seconds + started.elapsed().as_secs_f32();
        state.train = config.clone();
        state.learning_rate = Some(lr);
        if step % config.checkpoint_every.max(1) == 0 || step == total {
            run.meta.state = state.clone();
            checkpoint::save(run.out, model, &run.meta)?;
            if let Some((file, path)) = &mut csv {
                file.flush().map_err(|source| TrainError::Io {
                    path: path.clone(),
                    source,
                })?;
            }
        }
    }
    Ok(state)
}
