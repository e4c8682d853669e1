//! ReMoCap (Ghosh et al. 2025, "ReMoS"): one folder per sequence, `<seq>/0/motion.bvh` and
//! `<seq>/1/motion.bvh` for its two dancers (character a and b), Y up. Units vary between
//! releases, so they are guessed from the skeleton's rest height (`UnitScale::Auto`:
//! millimetres, centimetres or metres), the same guess for both files of a sequence; clips are
//! resampled to 30 fps.

use std::path::{Path, PathBuf};

use duet_motion::UpAxis;
use duet_motion::bvh::{UnitScale, guess_unit_scale};

use crate::bvh_pairs::read_clip;
use crate::error::DataError;
use crate::take::Take;

fn motion_file(dir: &Path, seq: &str, who: u8) -> PathBuf {
    dir.join(seq).join(who.to_string()).join("motion.bvh")
}

/// The sequences of a ReMoCap folder: subfolders holding `0/motion.bvh` or `1/motion.bvh`,
/// sorted. One dancer without the other is an error naming the missing file.
pub fn sequence_ids(dir: &Path) -> Result<Vec<String>, DataError> {
    let entries = std::fs::read_dir(dir).map_err(|source| DataError::Io {
        path: dir.to_owned(),
        source,
    })?;
    let mut ids = Vec::new();
    for entry in entries.flatten() {
        if !entry.path().is_dir() {
            continue;
        }
        let seq = entry.file_name().to_string_lossy().into_owned();
        let (zero, one) = (motion_file(dir, &seq, 0), motion_file(dir, &seq, 1));
        match (zero.is_file(), one.is_file()) {
            (true, true) => ids.push(seq),
            (false, false) => {}
            (true, false) => return Err(missing(one)),
            (false, true) => return Err(missing(zero)),
        }
    }
    ids.sort();
    Ok(ids)
}

fn missing(path: PathBuf) -> DataError {
    DataError::invalid(
        path,
        "missing: each ReMoCap sequence needs 0/motion.bvh and 1/motion.bvh",
    )
}

/// Loads sequence `seq`.
pub fn load_take(dir: &Path, seq: &str) -> Result<Take, DataError> {
    let (pa, pb) = (motion_file(dir, seq, 0), motion_file(dir, seq, 1));
    // Read in file units first so that both dancers get one factor, from the taller of the two
    // (a child dancer must not be taken for a skeleton in metres while the adult is in cm).
    let mut a = read_clip(&pa, UnitScale::Factor(1.0), UpAxis::Y)?;
    let mut b = read_clip(&pb, UnitScale::Factor(1.0), UpAxis::Y)?;
    let height = a.skeleton.rest_height().max(b.skeleton.rest_height());
    let factor = guess_unit_scale(height);
    if factor != 1.0 {
        a.scale(factor);
        b.scale(factor);
    }
    Take::new(seq, a, b, [&pa, &pb])
}
