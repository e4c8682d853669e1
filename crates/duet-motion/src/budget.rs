//! The resource budget: the largest input duet takes in, in one place. Every reader and every
//! command checks against it before it allocates, so that a hostile or broken file (a device
//! such as `/dev/zero`, a forged frame count, a skeleton nested thousands deep, a checkpoint
//! that declares a 200000-wide layer) ends in a refusal that names the limit instead of an
//! abort. The README lists the same figures.
//!
//! The limits are far above anything real: the CMU salsa takes are 1-3 MB with 43 joints and
//! about 2000 frames; the shipped checkpoints are under 1 MB.

use std::io::Read;
use std::path::{Path, PathBuf};

/// Bytes of one BVH file.
pub const MAX_BVH_BYTES: u64 = 512 << 20;
/// Bytes of one checkpoint (`.safetensors`).
pub const MAX_CHECKPOINT_BYTES: u64 = 1 << 30;
/// Bytes of one JSON document: a scene, a training configuration, a split, a manifest, a keys
/// file.
pub const MAX_JSON_BYTES: u64 = 64 << 20;
/// Bytes of one other binary input (a glTF, a NumPy array).
pub const MAX_BINARY_BYTES: u64 = 1 << 30;
/// Joints of one skeleton.
pub const MAX_JOINTS: usize = 1024;
/// How deep joints nest (the chain from the root to the deepest joint).
pub const MAX_DEPTH: usize = 256;
/// Frames of one clip, read or resampled (a day at 30 frames per second is 2.6 million).
pub const MAX_FRAMES: usize = 1_000_000;
/// Frames times joints of one clip, read or resampled: about 1 GB of poses.
pub const MAX_JOINT_FRAMES: usize = 40_000_000;
/// How many frames resampling may make of each frame a file declares (30 to 480 fps is 16):
/// a BVH whose frame time says 10 s would otherwise turn a few megabytes into gigabytes when
/// a data set brings it to 30 fps.
pub const MAX_RESAMPLE_GROWTH: usize = 16;
/// Elements of one tensor in a checkpoint, and of the largest layer a checkpoint's
/// configuration may ask for.
pub const MAX_TENSOR_ELEMENTS: usize = 64 << 20;
/// Width or height of a rendered image (pixels).
pub const MAX_IMAGE_EDGE: u32 = 8192;
/// Pixels of a rendered image: its readback buffer stays under 128 MB.
pub const MAX_IMAGE_PIXELS: u64 = 32 << 20;

/// A limit of the budget was hit, or an input is not a file duet reads.
#[derive(Debug, thiserror::Error)]
pub enum BudgetError {
    #[error("{what} is {value}, at most {limit} is allowed")]
    Exceeded {
        what: String,
        value: u128,
        limit: u128,
    },
    #[error("{path} is not a regular file")]
    NotAFile { path: PathBuf },
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl BudgetError {
    /// Whether this is a read failure of the file itself (as opposed to a limit).
    pub fn is_io(&self) -> bool {
        matches!(self, BudgetError::Io { .. })
    }

    /// The cause without the file's name, for an error type of its own that names the file
    /// ("cannot read X: ..."): the I/O error itself, or the refusal.
    pub fn into_io(self) -> std::io::Error {
        match self {
            BudgetError::Io { source, .. } => source,
            BudgetError::NotAFile { .. } => {
                std::io::Error::new(std::io::ErrorKind::InvalidInput, "not a regular file")
            }
            e @ BudgetError::Exceeded { .. } => {
                std::io::Error::new(std::io::ErrorKind::InvalidData, e.to_string())
            }
        }
    }
}

/// Checks `value` against `limit`, naming `what` in the refusal.
pub fn check(what: impl Into<String>, value: u128, limit: u128) -> Result<(), BudgetError> {
    if value > limit {
        return Err(BudgetError::Exceeded {
            what: what.into(),
            value,
            limit,
        });
    }
    Ok(())
}

/// Checks a count (frames, joints, elements) against `limit`.
pub fn check_count(what: impl Into<String>, value: usize, limit: usize) -> Result<(), BudgetError> {
    check(what, value as u128, limit as u128)
}

/// Reads a whole file of at most `limit` bytes. Anything but a regular file (a device, a pipe,
/// a folder) is refused before a byte is read, and the read stops one byte past the limit, so a
/// file that grows while it is read cannot take more.
pub fn read_file(path: &Path, limit: u64) -> Result<Vec<u8>, BudgetError> {
    let io = |source| BudgetError::Io {
        path: path.to_owned(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(BudgetError::NotAFile {
            path: path.to_owned(),
        });
    }
    let exceeded = |value: u64| BudgetError::Exceeded {
        what: format!("{} in bytes", path.display()),
        value: u128::from(value),
        limit: u128::from(limit),
    };
    if meta.len() > limit {
        return Err(exceeded(meta.len()));
    }
    let file = std::fs::File::open(path).map_err(io)?;
    let mut bytes = Vec::with_capacity(usize::try_from(meta.len()).unwrap_or(0));
    file.take(limit + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > limit {
        return Err(exceeded(bytes.len() as u64));
    }
    Ok(bytes)
}

/// [`read_file`] as UTF-8 text.
pub fn read_text(path: &Path, limit: u64) -> Result<String, BudgetError> {
    let bytes = read_file(path, limit)?;
    String::from_utf8(bytes).map_err(|e| BudgetError::Io {
        path: path.to_owned(),
        source: std::io::Error::new(std::io::ErrorKind::InvalidData, e.utf8_error()),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("duet-budget-{name}-{}", std::process::id()))
    }

    #[test]
    fn reads_a_file_within_its_limit_and_refuses_a_larger_one() {
        let path = temp("file");
        std::fs::write(&path, b"0123456789").unwrap();
        assert_eq!(read_file(&path, 10).unwrap(), b"0123456789");
        let err = read_file(&path, 9).unwrap_err();
        assert!(err.to_string().contains("at most 9"), "{err}");
        assert!(!err.is_io());
        let _ = std::fs::remove_file(path);
    }

    #[test]
    fn devices_and_folders_are_not_files() {
        for path in ["/dev/zero", "/dev/urandom", "/"] {
            let path = Path::new(path);
            if path.exists() {
                let err = read_file(path, 1 << 20).unwrap_err();
                assert!(matches!(err, BudgetError::NotAFile { .. }), "{err}");
            }
        }
        let missing = read_file(Path::new("/no/such/file"), 10).unwrap_err();
        assert!(missing.is_io(), "{missing}");
    }

    #[test]
    fn limits_name_themselves() {
        let err = check_count("frames", 2_000_000, MAX_FRAMES).unwrap_err();
        assert_eq!(
            err.to_string(),
            "frames is 2000000, at most 1000000 is allowed"
        );
        assert!(check_count("frames", MAX_FRAMES, MAX_FRAMES).is_ok());
    }
}
