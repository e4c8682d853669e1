//! The networks of duet (paper Sec. 4), written with candle and run on the CPU by default.
//!
//! - [`inbetween`]: Cross-Space In-Betweening, the generator (Sec. 4.1);
//! - [`periodic`]: pairwise distance dynamics, the Periodic Autoencoder and the interaction
//!   discriminator (Sec. 4.2.1);
//! - [`refiner`]: the Motion Refiner (Sec. 4.2.2);
//! - [`checkpoint`]: one `.safetensors` file per model, config and statistics in its metadata.

pub mod average;
pub mod batch;
pub mod checkpoint;
pub mod config;
pub mod encoder;
pub mod fused;
pub mod inbetween;
pub mod infer;
pub mod kinematics;
pub mod layers;
pub mod linear_prior;
pub mod losses;
pub mod model;
pub mod normalise;
pub mod periodic;
pub mod refiner;
pub mod space;
pub mod train;

pub use config::{Ablation, Activation, ModelConfig, Prior, TrainConfig};
pub use model::Model;
