//! Keyposes from a data set: the user picks a take and a frame, and both characters' poses at
//! that frame become a new keypose.

use std::path::Path;

use anyhow::{Result, bail};
use duet_data::PairDataset;
use duet_engine::scene::{Keypose, SceneDoc, from_frame};

/// An open data set and the take and frame the pickers point at.
#[derive(Debug)]
pub struct DatasetSource {
    pub dataset: PairDataset,
    pub take: usize,
    pub frame: usize,
}

impl DatasetSource {
    pub fn open(dir: &Path) -> Result<Self> {
        let dataset = PairDataset::open(dir)?;
        if dataset.takes.is_empty() {
            bail!("{} holds no takes", dir.display());
        }
        Ok(Self {
            dataset,
            take: 0,
            frame: 0,
        })
    }

    /// Frames in the picked take.
    pub fn frames_in_take(&self) -> usize {
        self.dataset
            .takes
            .get(self.take)
            .map_or(0, duet_data::take::Take::frame_count)
    }

    /// Both characters' poses at the picked frame as a keypose at `at` (frames after the
    /// history), checked against the scene's joints.
    pub fn keypose(&self, scene: &SceneDoc, at: usize) -> Result<Keypose> {
        let map = &self.dataset.joint_map;
        if map.names != scene.joints {
            bail!(
                "the data set's joints ({}, ...) are not the scene's ({}, ...): its poses cannot \
                 be keyposes of this scene",
                map.names
                    .iter()
                    .take(3)
                    .cloned()
                    .collect::<Vec<_>>()
                    .join(", "),
                scene
                    .joints
                    .iter()
                    .take(3)
                    .cloned()
                    .collect::<Vec<_>>()
                    .join(", "),
            );
        }
        let Some(take) = self.dataset.takes.get(self.take) else {
            bail!("there is no take {}", self.take);
        };
        if self.frame >= take.frame_count() {
            bail!(
                "take {} has {} frames, frame {} is past its end",
                take.id,
                take.frame_count(),
                self.frame
            );
        }
        let poses = take
            .clips()
            .map(|clip| from_frame(&map.features(&clip.skeleton, &clip.poses[self.frame])));
        Ok(Keypose {
            frame: at,
            poses,
            edits: Default::default(),
            label: format!(
                "{} take {} frame {}",
                self.dataset.name, take.id, self.frame
            ),
            captured: None,
        })
    }
}
