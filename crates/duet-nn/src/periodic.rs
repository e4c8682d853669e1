//! Interaction periodicity (paper Sec. 4.2.1): pairwise joint distance dynamics between the two
//! characters, a Periodic Autoencoder (DeepPhase, Starke et al. 2022) that encodes them as
//! sinusoids, and the discriminator that judges interaction on the PAE's latent signal.

use candle_core::{D, Device, Result, Tensor};
use candle_nn::{Linear, VarBuilder, linear};

use crate::config::ModelConfig;
use crate::layers::Conv1d;

/// Per-frame deltas of squared distances between key joints of a and b (paper's d^t).
/// `a`, `b`: world positions (N, T, K, 3). Returns (N, K*K, T-1).
pub fn pjd_dynamics(a: &Tensor, b: &Tensor) -> Result<Tensor> {
    let (n, t, k, _) = a.dims4()?;
    let diff = a.unsqueeze(3)?.broadcast_sub(&b.unsqueeze(2)?)?; // (N, T, K, K, 3)
    let sq = diff.sqr()?.sum(D::Minus1)?.reshape((n, t, k * k))?;
    let deltas = (sq.narrow(1, 1, t - 1)? - sq.narrow(1, 0, t - 1)?)?;
    deltas.transpose(1, 2)?.contiguous()
}

/// The Periodic Autoencoder: convolutions to C_phi latent curves; per curve, frequency,
/// amplitude and offset from a differentiable Fourier transform (fixed cos/sin matrices) and a
/// phase from a fully connected layer as a normalised 2-vector (no atan2); the latent signal
/// `a sin(2 pi (f t + phi)) + b`; convolutions back.
#[derive(Debug, Clone)]
pub struct PeriodicAutoencoder {
    enc1: Conv1d,
    enc2: Conv1d,
    phase: Linear,
    dec1: Conv1d,
    dec2: Conv1d,
    cos: Tensor,
    sin: Tensor,
    frequencies: Tensor,
    time: Tensor,
    frames: usize,
}

/// The PAE's parameters of one window.
#[derive(Debug, Clone)]
pub struct PhaseCode {
    /// (N, C_phi, frames): the latent signal the discriminator sees.
    pub signal: Tensor,
    /// (N, C_phi, frames): reconstruction target's latent curves before the sinusoid fit.
    pub curves: Tensor,
}

impl PeriodicAutoencoder {
    pub fn new(vb: VarBuilder, config: &ModelConfig, frames: usize) -> Result<Self> {
        let d = config.key_joints.len().pow(2).max(1);
        let phi = config.phase_channels;
        let hidden = (d / 2).max(phi + 1);
        let device = vb.device().clone();
        let (cos, sin, frequencies) = fourier(frames, &device)?;
        // Centred time, in frames: the window's middle is t = 0, so an even window has no
        // favoured end.
        let centre = (frames as f32 - 1.0) / 2.0;
        let time: Vec<f32> = (0..frames).map(|i| i as f32 - centre).collect();
        Ok(Self {
            enc1: Conv1d::new(vb.pp("enc1"), d, hidden, 5, 2, 1)?,
            enc2: Conv1d::new(vb.pp("enc2"), hidden, phi, 5, 2, 1)?,
            phase: linear(frames, 2, vb.pp("phase"))?,
            dec1: Conv1d::new(vb.pp("dec1"), phi, hidden, 5, 2, 1)?,
            dec2: Conv1d::new(vb.pp("dec2"), hidden, d, 5, 2, 1)?,
            cos,
            sin,
            frequencies,
            time: Tensor::from_vec(time, (1, 1, frames), &device)?,
            frames,
        })
    }

    pub fn frames(&self) -> usize {
        self.frames
    }

    /// `pjd`: (N, D, frames), normalised.
    pub fn encode(&self, pjd: &Tensor) -> Result<PhaseCode> {
        let curves = self
            .enc2
            .forward_channels_first(&self.enc1.forward_channels_first(pjd)?.gelu()?)?; // (N, phi, T)
        let re = curves.broadcast_matmul(&self.cos)?; // (N, phi, K)
        let im = curves.broadcast_matmul(&self.sin)?;
        let power = (re.sqr()? + im.sqr()?)?;
        let total = (power.sum_keepdim(D::Minus1)? + 1e-8)?;
        // Power-weighted mean frequency (cycles per frame), amplitude, offset.
        let frequency = power
            .broadcast_mul(&self.frequencies)?
            .sum_keepdim(D::Minus1)?
            .broadcast_div(&total)?;
        let amplitude = (total.sqrt()? * (2.0 / self.frames as f64))?;
        let offset = curves.mean_keepdim(D::Minus1)?;
        let phase = crate::layers::dense(&self.phase, &curves)?; // (N, phi, 2)
        let norm = (phase.sqr()?.sum_keepdim(D::Minus1)? + 1e-8)?.sqrt()?;
        let phase = phase.broadcast_div(&norm)?;
        let (cos_phi, sin_phi) = (
            phase.narrow(D::Minus1, 0, 1)?,
            phase.narrow(D::Minus1, 1, 1)?,
        );
        let angle = (frequency.broadcast_mul(&self.time)? * std::f64::consts::TAU)?;
        // sin(x + phi) = sin x cos phi + cos x sin phi.
        let wave =
            (angle.sin()?.broadcast_mul(&cos_phi)? + angle.cos()?.broadcast_mul(&sin_phi)?)?;
        let signal = wave.broadcast_mul(&amplitude)?.broadcast_add(&offset)?;
        Ok(PhaseCode { signal, curves })
    }

    pub fn decode(&self, signal: &Tensor) -> Result<Tensor> {
        self.dec2
            .forward_channels_first(&self.dec1.forward_channels_first(signal)?.gelu()?)
    }

    /// Reconstruction through the sinusoidal bottleneck.
    pub fn forward(&self, pjd: &Tensor) -> Result<Tensor> {
        self.decode(&self.encode(pjd)?.signal)
    }
}

/// cos and sin matrices (T, K) for frequencies 1..=K (K = T/2) and those frequencies in cycles
/// per frame (1, 1, K).
fn fourier(frames: usize, device: &Device) -> Result<(Tensor, Tensor, Tensor)> {
    let k = (frames / 2).max(1);
    let mut cos = Vec::with_capacity(frames * k);
    let mut sin = Vec::with_capacity(frames * k);
    for t in 0..frames {
        for f in 1..=k {
            let a = std::f64::consts::TAU * (f * t) as f64 / frames as f64;
            cos.push(a.cos() as f32);
            sin.push(a.sin() as f32);
        }
    }
    let freqs: Vec<f32> = (1..=k).map(|f| f as f32 / frames as f32).collect();
    Ok((
        Tensor::from_vec(cos, (frames, k), device)?,
        Tensor::from_vec(sin, (frames, k), device)?,
        Tensor::from_vec(freqs, (1, 1, k), device)?,
    ))
}

/// The interaction discriminator D on the PAE's latent signal: real or generated interaction.
#[derive(Debug, Clone)]
pub struct InteractionDiscriminator {
    conv1: Conv1d,
    conv2: Conv1d,
    out: Linear,
}

impl InteractionDiscriminator {
    pub fn new(vb: VarBuilder, config: &ModelConfig) -> Result<Self> {
        let h = config.discriminator_hidden;
        Ok(Self {
            conv1: Conv1d::new(vb.pp("conv1"), config.phase_channels, h, 3, 1, 1)?,
            conv2: Conv1d::new(vb.pp("conv2"), h, h, 3, 1, 2)?,
            out: linear(h, 1, vb.pp("out"))?,
        })
    }

    /// Logits (N, 1) for signals (N, C_phi, T).
    pub fn forward(&self, signal: &Tensor) -> Result<Tensor> {
        let x = self.conv1.forward_channels_first(signal)?.gelu()?;
        let x = self.conv2.forward_channels_first(&x)?.gelu()?;
        crate::layers::dense(&self.out, &x.mean(D::Minus1)?)
    }
}
