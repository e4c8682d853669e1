//! The 90/5/5 train/validation/test split, by take (paper Sec. 5.1). Splitting by take rather
//! than by window keeps overlapping windows of one performance out of both sides. The split is
//! fixed by a seed and written to `split.json`, so every evaluation uses the same test takes even
//! if the shuffle or the dataset's file order changes later.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::DataError;
use crate::rng::SplitMix64;

/// The file name a split is stored under by convention (next to the data, or wherever the
/// caller chooses when the data folder is read-only).
pub const SPLIT_FILE: &str = "split.json";

/// Which part of a split.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    Train,
    Validation,
    Test,
}

#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Split {
    pub seed: u64,
    pub train: Vec<String>,
    pub validation: Vec<String>,
    pub test: Vec<String>,
}

impl Split {
    /// Shuffles the take ids with the seed and cuts 5% for validation and 5% for test (rounded,
    /// and at least one each when there are three takes or more), the rest for training.
    pub fn by_take(ids: &[String], seed: u64) -> Self {
        let mut ids: Vec<String> = ids.to_vec();
        ids.sort();
        ids.dedup();
        let mut rng = SplitMix64::new(seed);
        for i in (1..ids.len()).rev() {
            let j = (rng.next_u64() % (i as u64 + 1)) as usize;
            ids.swap(i, j);
        }
        let n = ids.len();
        let held_out = if n >= 3 {
            ((n as f64 * 0.05).round() as usize).max(1)
        } else {
            0
        };
        let test = ids.split_off(n - held_out);
        let validation = ids.split_off(ids.len() - held_out);
        Self {
            seed,
            train: sorted(ids),
            validation: sorted(validation),
            test: sorted(test),
        }
    }

    pub fn part(&self, part: Part) -> &[String] {
        match part {
            Part::Train => &self.train,
            Part::Validation => &self.validation,
            Part::Test => &self.test,
        }
    }

    /// Reads a split and checks it is one of exactly these takes: a split written for another
    /// dataset (or a dataset that lost or gained a take) is refused, naming the take.
    pub fn read(path: &Path, ids: &[String]) -> Result<Self, DataError> {
        let text = duet_motion::budget::read_text(path, duet_motion::budget::MAX_JSON_BYTES)
            .map_err(|e| DataError::Io {
                path: path.to_owned(),
                source: e.into_io(),
            })?;
        let split: Split = serde_json::from_str(&text).map_err(|source| DataError::Json {
            path: path.to_owned(),
            what: "a train/validation/test split",
            source,
        })?;
        let all: Vec<&String> = split
            .train
            .iter()
            .chain(&split.validation)
            .chain(&split.test)
            .collect();
        for (i, id) in all.iter().enumerate() {
            if all[..i].contains(id) {
                return Err(DataError::invalid(
                    path,
                    format!("take '{id}' is in two parts"),
                ));
            }
            if !ids.contains(id) {
                return Err(DataError::invalid(
                    path,
                    format!("take '{id}' is not in the dataset"),
                ));
            }
        }
        if let Some(id) = ids.iter().find(|id| !all.contains(id)) {
            return Err(DataError::invalid(
                path,
                format!("take '{id}' is in no part"),
            ));
        }
        Ok(split)
    }

    pub fn write(&self, path: &Path) -> Result<(), DataError> {
        let text =
            serde_json::to_string_pretty(self).map_err(|e| DataError::Parameter(e.to_string()))?;
        duet_motion::output::write_atomic(path, (text + "\n").as_bytes()).map_err(|source| {
            DataError::Write {
                path: path.to_owned(),
                source,
            }
        })
    }

    /// The split stored at `path`, or a new one from `seed`, written there. Once written the
    /// file wins over the seed: that is what keeps the test takes fixed.
    pub fn load_or_create(path: &Path, ids: &[String], seed: u64) -> Result<Self, DataError> {
        if path.is_file() {
            return Self::read(path, ids);
        }
        let split = Self::by_take(ids, seed);
        split.write(path)?;
        Ok(split)
    }
}

fn sorted(mut v: Vec<String>) -> Vec<String> {
    v.sort();
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ids(n: usize) -> Vec<String> {
        (0..n).map(|i| format!("{i:03}")).collect()
    }

    #[test]
    fn ninety_five_five_by_take() {
        for n in [3, 12, 40, 100] {
            let s = Split::by_take(&ids(n), 7);
            assert!(!s.validation.is_empty() && !s.test.is_empty(), "{n}");
            assert_eq!(s.train.len() + s.validation.len() + s.test.len(), n);
            let expected = ((n as f64 * 0.05).round() as usize).max(1);
            assert_eq!(s.test.len(), expected);
            assert!(
                s.test
                    .iter()
                    .all(|t| !s.train.contains(t) && !s.validation.contains(t))
            );
        }
        assert_eq!(Split::by_take(&ids(12), 7), Split::by_take(&ids(12), 7));
        assert_ne!(
            Split::by_take(&ids(40), 7).test,
            Split::by_take(&ids(40), 8).test
        );
        let two = Split::by_take(&ids(2), 1);
        assert_eq!(two.train.len(), 2);
    }

    #[test]
    fn stored_split_wins_and_is_checked() {
        let dir = std::env::temp_dir().join(format!("duet-split-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(SPLIT_FILE);
        let _ = std::fs::remove_file(&path);
        let first = Split::load_or_create(&path, &ids(20), 1).unwrap();
        let again = Split::load_or_create(&path, &ids(20), 999).unwrap();
        assert_eq!(first, again);
        let err = Split::read(&path, &ids(19)).unwrap_err().to_string();
        assert!(err.contains("split.json") && err.contains("019"), "{err}");
        let err = Split::read(&path, &ids(21)).unwrap_err().to_string();
        assert!(err.contains("'020' is in no part"), "{err}");
        std::fs::write(&path, "{").unwrap();
        assert!(Split::read(&path, &ids(20)).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
