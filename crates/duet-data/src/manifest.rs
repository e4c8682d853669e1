//! The generic two-person BVH layout: a folder with a `manifest.json` naming the pairs. It is
//! what the procedural sparring generator writes, and the way to bring any paired BVH data in.
//!
//! ```json
//! {
//!   "name": "sparring",
//!   "pairs": [
//!     {"take": "000", "a": "000_a.bvh", "b": "000_b.bvh"},
//!     {"take": "001", "a": {"path": "mocap/001_a.bvh", "scale": 0.01, "up": "z"}, "b": "001_b.bvh"}
//!   ],
//!   "joints": ["Hips", "Spine", "..."]
//! }
//! ```
//!
//! - `name`: the dataset's name.
//! - `pairs`: one entry per take; `take` is its id (unique), `a` and `b` the two characters'
//!   files, relative to the manifest's folder. A file is either a plain path (metres, Y up) or an
//!   object with `path`, an optional `scale` (file units to metres, default 1) and an optional
//!   `up` axis (`"y"` or `"z"`, default `"y"`). Files are resampled to 30 fps.
//! - `joints` (optional): the joints the network sees, root first; by default the CMU 21 when
//!   the skeleton has the CMU names, else every joint.

use std::path::{Path, PathBuf};

use duet_motion::UpAxis;
use duet_motion::bvh::UnitScale;
use serde::{Deserialize, Serialize};

use crate::bvh_pairs::read_clip;
use crate::error::DataError;
use crate::take::Take;

/// The manifest's file name.
pub const MANIFEST_FILE: &str = "manifest.json";

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub name: String,
    pub pairs: Vec<PairEntry>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joints: Option<Vec<String>>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PairEntry {
    pub take: String,
    pub a: FileEntry,
    pub b: FileEntry,
}

/// One character's file: a plain path, or a path with its units and up axis.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum FileEntry {
    Path(String),
    Detailed {
        path: String,
        #[serde(default = "one")]
        scale: f32,
        #[serde(default)]
        up: Up,
    },
}

fn one() -> f32 {
    1.0
}

/// The up axis as the manifest spells it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Up {
    #[default]
    Y,
    Z,
}

impl FileEntry {
    pub fn path(&self) -> &str {
        match self {
            Self::Path(p) | Self::Detailed { path: p, .. } => p,
        }
    }

    fn scale(&self) -> f32 {
        match self {
            Self::Path(_) => 1.0,
            Self::Detailed { scale, .. } => *scale,
        }
    }

    fn up(&self) -> UpAxis {
        match self {
            Self::Detailed { up: Up::Z, .. } => UpAxis::Z,
            _ => UpAxis::Y,
        }
    }
}

impl Manifest {
    /// Reads and checks `dir/manifest.json`: at least one pair, unique take ids, positive scales.
    pub fn read(dir: &Path) -> Result<Self, DataError> {
        let path = dir.join(MANIFEST_FILE);
        let text = duet_motion::budget::read_text(&path, duet_motion::budget::MAX_JSON_BYTES)
            .map_err(|e| DataError::Io {
                path: path.clone(),
                source: e.into_io(),
            })?;
        let manifest: Manifest = serde_json::from_str(&text).map_err(|source| DataError::Json {
            path: path.clone(),
            what: "a pair manifest",
            source,
        })?;
        if manifest.pairs.is_empty() {
            return Err(DataError::invalid(&path, "the manifest lists no pairs"));
        }
        for (i, pair) in manifest.pairs.iter().enumerate() {
            if manifest.pairs[..i].iter().any(|p| p.take == pair.take) {
                return Err(DataError::invalid(
                    &path,
                    format!("take '{}' is listed twice", pair.take),
                ));
            }
            for file in [&pair.a, &pair.b] {
                let s = file.scale();
                if !(s.is_finite() && s > 0.0) {
                    return Err(DataError::invalid(
                        &path,
                        format!(
                            "take '{}': scale {s} of {} must be positive",
                            pair.take,
                            file.path()
                        ),
                    ));
                }
            }
        }
        Ok(manifest)
    }

    /// Loads the pair of take `index` from files relative to `dir`.
    pub fn load_take(&self, dir: &Path, index: usize) -> Result<Take, DataError> {
        let pair = self.pairs.get(index).ok_or_else(|| {
            DataError::Parameter(format!(
                "{}: no pair {index}",
                dir.join(MANIFEST_FILE).display()
            ))
        })?;
        let resolve = |f: &FileEntry| -> PathBuf { dir.join(f.path()) };
        let (pa, pb) = (resolve(&pair.a), resolve(&pair.b));
        if pa == pb || duet_motion::output::same_file(&pa, &pb) {
            return Err(DataError::invalid(
                dir.join(MANIFEST_FILE),
                format!(
                    "take '{}': a ({}) and b ({}) are one file; each character of a take \
                     needs its own",
                    pair.take,
                    pair.a.path(),
                    pair.b.path()
                ),
            ));
        }
        let a = read_clip(&pa, UnitScale::Factor(pair.a.scale()), pair.a.up())?;
        let b = read_clip(&pb, UnitScale::Factor(pair.b.scale()), pair.b.up())?;
        Take::new(pair.take.clone(), a, b, [&pa, &pb])
    }
}
