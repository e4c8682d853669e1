//! Biovision Hierarchy (BVH) files: reading, writing, and conversion to clips.
//!
//! The reader accepts any channel order per joint (0 to 6 channels, no repeats), `End Site`
//! blocks, CRLF line endings and names with spaces. Every error names the line it was found on.
//! Position channels replace the joint's offset component they name (the convention of most
//! exporters and of Blender's importer); rotation channels compose in file order, so
//! `Zrotation Xrotation Yrotation` is `Rz * Rx * Ry`.

mod euler;
mod read;
mod write;

use std::path::{Path, PathBuf};

pub use read::{BvhFile, parse};
pub use write::{write, write_file};

use crate::pose::{Clip, UpAxis};
use crate::skeleton::SkeletonError;

/// What can go wrong reading a BVH file.
#[derive(Debug, thiserror::Error)]
pub enum BvhError {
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
    #[error("line {line}: {kind}")]
    Syntax { line: usize, kind: SyntaxError },
    #[error("invalid skeleton: {0}")]
    Skeleton(#[from] SkeletonError),
    #[error("invalid load option: {0}")]
    Option(String),
    #[error(transparent)]
    Budget(#[from] crate::budget::BudgetError),
    #[error("{path} is UTF-16 text; save it as UTF-8 or ASCII, as BVH files are")]
    Utf16 { path: PathBuf },
}

/// The ways a BVH file can be malformed.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SyntaxError {
    #[error("the file is empty")]
    Empty,
    #[error("expected {expected}, found '{found}'")]
    Expected {
        expected: &'static str,
        found: String,
    },
    #[error("the file ends inside {0}")]
    UnexpectedEnd(&'static str),
    #[error("unknown channel '{0}'")]
    UnknownChannel(String),
    #[error("channel '{0}' appears twice on one joint")]
    RepeatedChannel(String),
    #[error("CHANNELS declares {declared} channels but lists {found}")]
    ChannelCount { declared: usize, found: usize },
    #[error("'{0}' is not a number")]
    NotANumber(String),
    #[error("'{0}' is not a finite number")]
    NonFinite(String),
    #[error("'{0}' is beyond ±10000000, the largest value a BVH file may hold")]
    TooLarge(String),
    #[error("frame {frame} has {found} values, the hierarchy has {expected} channels")]
    ValueCount {
        frame: usize,
        expected: usize,
        found: usize,
    },
    #[error("the file declares 0 frames")]
    NoFrames,
    #[error("the file declares {declared} frames but holds {found}")]
    FrameCount { declared: usize, found: usize },
    #[error("frame time {0} s is outside 0.00001..10 s")]
    BadFrameTime(f64),
    #[error("a joint has two End Sites")]
    TwoEndSites,
    #[error("only one ROOT per file is supported")]
    SecondRoot,
    /// A limit of [`crate::budget`]: too many joints, nested too deep, too many values.
    #[error("{0}")]
    Limit(String),
}

impl BvhError {
    pub(crate) fn syntax(line: usize, kind: SyntaxError) -> Self {
        Self::Syntax { line, kind }
    }

    /// The line number for syntax errors.
    pub fn line(&self) -> Option<usize> {
        match self {
            Self::Syntax { line, .. } => Some(*line),
            _ => None,
        }
    }
}

/// Unit handling at load.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum UnitScale {
    /// Multiply every length by this factor.
    Factor(f32),
    /// Guess from the rest height: over 300 units is millimetres, over 20 centimetres, else metres.
    Auto,
}

/// How to bring a file into duet's conventions (metres, Y up, a chosen frame rate).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoadOptions {
    pub scale: UnitScale,
    pub up: UpAxis,
    /// Resample to this rate; `None` keeps the file's rate.
    pub fps: Option<f32>,
}

impl Default for LoadOptions {
    fn default() -> Self {
        Self {
            scale: UnitScale::Factor(1.0),
            up: UpAxis::Y,
            fps: None,
        }
    }
}

impl LoadOptions {
    /// The options the network's datasets use: native units, resampled to 30 fps.
    pub fn at_30_fps() -> Self {
        Self {
            fps: Some(30.0),
            ..Self::default()
        }
    }
}

/// The unit factor `Auto` picks for a rest height in file units.
pub fn guess_unit_scale(rest_height: f32) -> f32 {
    if rest_height > 300.0 {
        0.001
    } else if rest_height > 20.0 {
        0.01
    } else {
        1.0
    }
}

/// Reads a BVH file from disk into a clip, converting units, axes and frame rate as asked.
pub fn read_file(path: impl AsRef<Path>, options: &LoadOptions) -> Result<Clip, BvhError> {
    let path = path.as_ref();
    let bytes = crate::budget::read_file(path, crate::budget::MAX_BVH_BYTES)?;
    if is_utf16(&bytes) {
        return Err(BvhError::Utf16 {
            path: path.to_owned(),
        });
    }
    let text = String::from_utf8_lossy(&bytes);
    from_str(&text, options)
}

/// UTF-16 text: a byte-order mark, or a NUL in every other byte of the start (ASCII text
/// saved as UTF-16 without a mark).
fn is_utf16(bytes: &[u8]) -> bool {
    if bytes.starts_with(&[0xFF, 0xFE]) || bytes.starts_with(&[0xFE, 0xFF]) {
        return true;
    }
    let head = &bytes[..bytes.len().min(64)];
    head.len() >= 8
        && (head.iter().step_by(2).all(|&b| b == 0)
            || head.iter().skip(1).step_by(2).all(|&b| b == 0))
}

/// Parses BVH text into a clip, converting units, axes and frame rate as asked.
pub fn from_str(text: &str, options: &LoadOptions) -> Result<Clip, BvhError> {
    let file = parse(text)?;
    let mut clip = file.to_clip();
    let factor = match options.scale {
        // Within a millionth and a million: what duet writes at any scale it reads back.
        UnitScale::Factor(f) if (1e-6..=1e6).contains(&f) => f,
        UnitScale::Factor(f) => {
            return Err(BvhError::Option(format!(
                "scale {f} is outside 0.000001..1000000"
            )));
        }
        UnitScale::Auto => guess_unit_scale(clip.skeleton.rest_height()),
    };
    if factor != 1.0 {
        clip.scale(factor);
    }
    if options.up != UpAxis::Y {
        clip.rotate_basis(options.up.to_y_up());
        clip.source.up = options.up;
    }
    if let Some(fps) = options.fps {
        // A frame rate under 0.1 would write a frame time over 10 s, which no reader takes.
        if !(0.1..=1000.0).contains(&fps) {
            return Err(BvhError::Option(format!(
                "frame rate {fps} is outside 0.1..1000"
            )));
        }
        clip = clip.try_resampled(fps)?;
    }
    Ok(clip)
}
