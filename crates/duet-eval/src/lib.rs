//! duet's evaluation harness: the paper's Table 1 for any checkpoint and data set.
//!
//! Every method (each checkpoint, the zero-velocity and interpolation baselines, the ground
//! truth) is run on the same conditions cut from the test takes, and scored with the same code:
//!
//! - [`conditions`] cuts the conditions: 20 context frames, then either one keypose right after
//!   30 or 50 frames (LaFAN1's protocol) or keyposes every 50 to 70 frames out to 200 frames;
//! - [`drawing`] chooses, on the validation takes, whether a model's arms and legs are drawn
//!   onto its own hands and feet;
//! - [`linear`] fits the learned linear baseline (ridge regression in closed form);
//! - [`methods`] generates a condition's frames with a method, chunk by chunk as the editor does;
//! - [`nets`] trains (once, then caches) the two networks the metrics need and that must not be
//!   the model under test: an interaction evaluator on pairwise joint distance windows and a
//!   motion autoencoder whose latent space FID is measured in;
//! - [`penetration`] measures how far the two characters pass into each other, on its own and
//!   beyond the ground truth's overlap on the same frame;
//! - [`pair_frame`] moves each window into the pair's frame for L2P as the LaFAN1 benchmark
//!   normalises it;
//! - [`harness`] computes the columns, [`report`] writes them as Markdown and JSON, and [`plot`]
//!   draws error against horizon and the interaction signal of a generated and a true window.

pub mod conditions;
pub mod drawing;
pub mod harness;
pub mod linear;
pub mod methods;
pub mod motion;
pub mod nets;
pub mod pair_frame;
pub mod penetration;
pub mod plot;
pub mod report;

pub use harness::{EvalConfig, Progress, evaluate};
pub use report::{MethodScores, Report};

/// What can go wrong while evaluating.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    Data(#[from] duet_data::DataError),
    #[error(transparent)]
    Metric(#[from] duet_motion::metrics::MetricError),
    #[error(transparent)]
    Inference(#[from] duet_nn::infer::InferenceError),
    #[error(transparent)]
    Candle(#[from] candle_core::Error),
    #[error("cannot read or write {path}: {source}")]
    Io {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    #[error("{0}")]
    Input(String),
    #[error("plot: {0}")]
    Plot(String),
}
