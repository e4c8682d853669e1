//! Why a dataset could not be opened or used. Every variant names the file(s) involved, since a
//! dataset is dozens of files and "frame counts differ" alone would leave the user searching.

use std::path::PathBuf;

use duet_motion::bvh::BvhError;

use crate::npy::NpyError;

#[derive(Debug, thiserror::Error)]
pub enum DataError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Bvh { path: PathBuf, source: BvhError },
    #[error(transparent)]
    Npy(#[from] NpyError),
    #[error("{path} is not valid JSON for {what}: {source}")]
    Json {
        path: PathBuf,
        what: &'static str,
        source: serde_json::Error,
    },
    #[error("{path}: {reason}")]
    Invalid { path: PathBuf, reason: String },
    #[error(
        "take {take}: {a} has {a_frames} frames but {b} has {b_frames}; \
         the two characters of a take must be recorded together"
    )]
    FrameCountMismatch {
        take: String,
        a: PathBuf,
        a_frames: usize,
        b: PathBuf,
        b_frames: usize,
    },
    #[error(
        "take {take}: {a} is {a_seconds:.2} s at {a_fps} fps but {b} is {b_seconds:.2} s at \
         {b_fps} fps (the files' Frame Time); the two characters of a take must cover the same \
         time: is one Frame Time wrong?"
    )]
    SourceRates {
        take: String,
        a: PathBuf,
        a_fps: f32,
        a_seconds: f32,
        b: PathBuf,
        b_fps: f32,
        b_seconds: f32,
    },
    #[error("take {take}: {a} runs at {a_fps} fps and {b} at {b_fps} fps; both must be 30 fps")]
    FrameRate {
        take: String,
        a: PathBuf,
        a_fps: f32,
        b: PathBuf,
        b_fps: f32,
    },
    #[error("{path}: frame {frame} holds a NaN or infinite value")]
    NonFinite { path: PathBuf, frame: usize },
    #[error("{path}: no joint '{joint}' ({why})")]
    MissingJoint {
        path: PathBuf,
        joint: String,
        why: &'static str,
    },
    #[error("{dir}: no dataset layout found (looked for {looked_for})")]
    UnknownLayout { dir: PathBuf, looked_for: String },
    #[error("{0}")]
    Parameter(String),
}

impl DataError {
    pub(crate) fn invalid(path: impl Into<PathBuf>, reason: impl Into<String>) -> Self {
        Self::Invalid {
            path: path.into(),
            reason: reason.into(),
        }
    }
}
