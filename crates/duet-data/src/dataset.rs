//! A two-person dataset opened from a folder, whatever its layout. The layout is detected from
//! what the folder holds, in this order:
//!
//! 1. `manifest.json`: generic BVH pairs ([`crate::manifest`]);
//! 2. `motions_processed/person1/` (or `person1/` and `person2/` directly): InterHuman
//!    ([`crate::interhuman`]);
//! 3. `60_NN_scaled.bvh` files: CMU salsa ([`crate::bvh_pairs`]);
//! 4. subfolders with `0/motion.bvh` and `1/motion.bvh`: ReMoCap ([`crate::remocap`]).

use std::path::{Path, PathBuf};

use duet_motion::Skeleton;
use serde::{Deserialize, Serialize};

use crate::error::DataError;
use crate::joint_map::JointMap;
use crate::take::Take;
use crate::{bvh_pairs, interhuman, manifest, remocap};

/// Which layout a dataset was read from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DatasetKind {
    CmuSalsa,
    Manifest,
    InterHuman,
    ReMoCap,
}

impl DatasetKind {
    pub fn name(self) -> &'static str {
        match self {
            Self::CmuSalsa => "cmu-salsa",
            Self::Manifest => "manifest",
            Self::InterHuman => "interhuman",
            Self::ReMoCap => "remocap",
        }
    }
}

/// Takes of two characters plus the joints the network sees. Every clip's skeleton has the map's
/// joints at the map's indices; the clips keep their full skeletons for export.
#[derive(Clone, Debug)]
pub struct PairDataset {
    pub name: String,
    pub kind: DatasetKind,
    /// The folder it was opened from.
    pub dir: PathBuf,
    pub takes: Vec<Take>,
    pub joint_map: JointMap,
}

/// The name the command line and the docs use for [`PairDataset`].
pub type Dataset = PairDataset;

impl PairDataset {
    /// Opens the dataset in `dir`, detecting its layout (see the module doc).
    pub fn open(dir: impl AsRef<Path>) -> Result<Self, DataError> {
        let dir = dir.as_ref();
        if !dir.is_dir() {
            return Err(DataError::invalid(dir, "not a folder"));
        }
        let folder_name = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "dataset".into());
        if dir.join(manifest::MANIFEST_FILE).is_file() {
            let m = manifest::Manifest::read(dir)?;
            let takes = (0..m.pairs.len())
                .map(|i| m.load_take(dir, i))
                .collect::<Result<Vec<_>, _>>()?;
            let names: Option<Vec<&str>> = m
                .joints
                .as_ref()
                .map(|j| j.iter().map(String::as_str).collect());
            return Self::assemble(m.name.clone(), DatasetKind::Manifest, dir, takes, names);
        }
        if let Some(base) = interhuman_base(dir) {
            let takes = interhuman::take_ids(&base)?
                .iter()
                .map(|id| interhuman::load_take(&base, id))
                .collect::<Result<Vec<_>, _>>()?;
            return Self::assemble(folder_name, DatasetKind::InterHuman, dir, takes, None);
        }
        let salsa = bvh_pairs::cmu_salsa_ids(dir)?;
        if !salsa.is_empty() {
            let takes = salsa
                .iter()
                .map(|id| bvh_pairs::load_cmu_salsa_take(dir, id))
                .collect::<Result<Vec<_>, _>>()?;
            return Self::assemble(folder_name, DatasetKind::CmuSalsa, dir, takes, None);
        }
        let sequences = remocap::sequence_ids(dir)?;
        if !sequences.is_empty() {
            let takes = sequences
                .iter()
                .map(|seq| remocap::load_take(dir, seq))
                .collect::<Result<Vec<_>, _>>()?;
            return Self::assemble(folder_name, DatasetKind::ReMoCap, dir, takes, None);
        }
        Err(DataError::UnknownLayout {
            dir: dir.to_owned(),
            looked_for: "manifest.json, motions_processed/person1/*.npy, 60_NN_scaled.bvh, \
                         <seq>/0/motion.bvh"
                .into(),
        })
    }

    /// One pair of BVH files (first character, second) as a one-take data set, read at 30 fps
    /// in metres with Y up (a `manifest.json` folder names other units).
    pub fn from_pair(a: &Path, b: &Path) -> Result<Self, DataError> {
        use duet_motion::UpAxis;
        use duet_motion::bvh::UnitScale;
        let clips = [a, b].map(|p| bvh_pairs::read_clip(p, UnitScale::Factor(1.0), UpAxis::Y));
        let [clip_a, clip_b] = clips;
        let (clip_a, clip_b) = (clip_a?, clip_b?);
        let id = a
            .file_stem()
            .map_or_else(|| "pair".into(), |s| s.to_string_lossy().into_owned());
        let take = Take::new(id.clone(), clip_a, clip_b, [a, b])?;
        let dir = a.parent().unwrap_or(Path::new("."));
        Self::assemble(id, DatasetKind::Manifest, dir, vec![take], None)
    }

    /// Builds the joint map on the first clip's skeleton and checks every clip against it.
    fn assemble(
        name: String,
        kind: DatasetKind,
        dir: &Path,
        takes: Vec<Take>,
        joints: Option<Vec<&str>>,
    ) -> Result<Self, DataError> {
        let Some(first) = takes.first() else {
            return Err(DataError::invalid(dir, "the dataset holds no takes"));
        };
        let skeleton: &Skeleton = &first.a.skeleton;
        let map = match &joints {
            Some(names) => JointMap::from_names(skeleton, names),
            None => JointMap::detect(skeleton),
        }
        .map_err(|e| DataError::invalid(&first.sources[0], e.to_string()))?;
        for take in &takes {
            for (clip, path) in take.clips().into_iter().zip(&take.sources) {
                if !map.fits(&clip.skeleton) {
                    return Err(DataError::invalid(
                        path,
                        format!(
                            "its skeleton differs from that of {}: the joints {:?} must sit at \
                             the same indices in every file",
                            first.sources[0].display(),
                            map.names
                        ),
                    ));
                }
            }
        }
        Ok(Self {
            name,
            kind,
            dir: dir.to_owned(),
            takes,
            joint_map: map,
        })
    }

    pub fn take_ids(&self) -> Vec<String> {
        self.takes.iter().map(|t| t.id.clone()).collect()
    }

    pub fn take(&self, id: &str) -> Option<&Take> {
        self.takes.iter().find(|t| t.id == id)
    }

    /// Frames per character over all takes.
    pub fn frame_count(&self) -> usize {
        self.takes.iter().map(Take::frame_count).sum()
    }
}

/// The InterHuman `motions_processed` folder, if `dir` is it or holds it.
fn interhuman_base(dir: &Path) -> Option<PathBuf> {
    [dir.join("motions_processed"), dir.to_owned()]
        .into_iter()
        .find(|base| base.join("person1").is_dir() && base.join("person2").is_dir())
}
