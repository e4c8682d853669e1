//! Two-person BVH data: one file per character, paired by name. Shared by the CMU salsa layout
//! (here), the `manifest.json` layout ([`crate::manifest`]) and ReMoCap ([`crate::remocap`]).
//!
//! CMU salsa (subjects 60 and 61): `60_NN_scaled.bvh` is the lead (character a) and
//! `61_NN_scaled.bvh` the follow (b) of take `NN`. The files were rescaled after conversion to
//! about 0.66 x metres, so lengths are normalised by skeleton height: one factor per pair,
//! `1.75 / mean(rest heights of the two skeletons)`. A single factor keeps the pair's relative
//! sizes and its shared world frame (two factors would move the dancers apart or together).

use std::path::{Path, PathBuf};

use duet_motion::bvh::{self, LoadOptions, UnitScale};
use duet_motion::{Clip, UpAxis};

use crate::error::DataError;
use crate::take::{TAKE_FPS, Take};

/// The height a CMU salsa pair is normalised to (mean of the two rest heights), in metres.
pub const NORMALISED_HEIGHT: f32 = 1.75;

/// Reads one BVH file at 30 fps with the given units and up axis.
pub fn read_clip(path: &Path, scale: UnitScale, up: UpAxis) -> Result<Clip, DataError> {
    let options = LoadOptions {
        scale,
        up,
        fps: Some(TAKE_FPS),
    };
    bvh::read_file(path, &options).map_err(|source| DataError::Bvh {
        path: path.to_owned(),
        source,
    })
}

/// The CMU salsa take ids in a folder: every `NN` with a `60_NN_scaled.bvh`, sorted. A lead
/// without its follow (or the reverse) is an error naming the missing file.
pub fn cmu_salsa_ids(dir: &Path) -> Result<Vec<String>, DataError> {
    let entries = std::fs::read_dir(dir).map_err(|source| DataError::Io {
        path: dir.to_owned(),
        source,
    })?;
    let mut lead = Vec::new();
    let mut follow = Vec::new();
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(rest) = name.strip_suffix("_scaled.bvh") else {
            continue;
        };
        match rest.split_once('_') {
            Some(("60", id)) => lead.push(id.to_owned()),
            Some(("61", id)) => follow.push(id.to_owned()),
            _ => {}
        }
    }
    lead.sort();
    follow.sort();
    for (have, other, subject) in [(&lead, &follow, "61"), (&follow, &lead, "60")] {
        if let Some(id) = have.iter().find(|id| !other.contains(id)) {
            return Err(DataError::invalid(
                cmu_salsa_path(dir, subject, id),
                "missing: each CMU salsa take needs both 60_NN and 61_NN",
            ));
        }
    }
    Ok(lead)
}

fn cmu_salsa_path(dir: &Path, subject: &str, id: &str) -> PathBuf {
    dir.join(format!("{subject}_{id}_scaled.bvh"))
}

/// Loads CMU salsa take `id` from `dir`, normalised to a mean rest height of 1.75 m.
pub fn load_cmu_salsa_take(dir: &Path, id: &str) -> Result<Take, DataError> {
    let (pa, pb) = (cmu_salsa_path(dir, "60", id), cmu_salsa_path(dir, "61", id));
    let mut a = read_clip(&pa, UnitScale::Factor(1.0), UpAxis::Y)?;
    let mut b = read_clip(&pb, UnitScale::Factor(1.0), UpAxis::Y)?;
    let mean = 0.5 * (a.skeleton.rest_height() + b.skeleton.rest_height());
    if !(mean.is_finite() && mean > 1e-6) {
        return Err(DataError::invalid(
            &pa,
            format!("cannot normalise by height: the pair's mean rest height is {mean}"),
        ));
    }
    let factor = NORMALISED_HEIGHT / mean;
    a.scale(factor);
    b.scale(factor);
    Take::new(id, a, b, [&pa, &pb])
}
