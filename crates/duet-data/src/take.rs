//! A take: two characters recorded together. Everything downstream (windows, counterpart space,
//! interaction statistics) pairs frame `t` of one with frame `t` of the other, so a take holds only
//! clips that agree: both at 30 fps, in metres, in one world frame, with the same frame count.

use std::path::{Path, PathBuf};

use duet_motion::Clip;

use crate::error::DataError;

/// The frame rate every take is stored at (the paper's and the network's rate).
pub const TAKE_FPS: f32 = 30.0;

/// Two characters recorded together. `a` leads (or is person 1), `b` follows.
#[derive(Clone, Debug)]
pub struct Take {
    /// The take's name within its dataset, e.g. `"07"` for CMU salsa take 07.
    pub id: String,
    pub a: Clip,
    pub b: Clip,
    /// The files the two clips came from, for messages.
    pub sources: [PathBuf; 2],
}

impl Take {
    /// Checks that the two clips can be paired frame by frame.
    pub fn new(
        id: impl Into<String>,
        a: Clip,
        b: Clip,
        sources: [&Path; 2],
    ) -> Result<Self, DataError> {
        let id = id.into();
        let [pa, pb] = sources;
        if (a.fps - TAKE_FPS).abs() > 1e-3 || (b.fps - TAKE_FPS).abs() > 1e-3 {
            return Err(DataError::FrameRate {
                take: id,
                a: pa.to_owned(),
                a_fps: a.fps,
                b: pb.to_owned(),
                b_fps: b.fps,
            });
        }
        if a.frame_count() != b.frame_count() {
            return Err(DataError::FrameCountMismatch {
                take: id,
                a: pa.to_owned(),
                a_frames: a.frame_count(),
                b: pb.to_owned(),
                b_frames: b.frame_count(),
            });
        }
        for (clip, path) in [(&a, pa), (&b, pb)] {
            check_clip(clip, path)?;
        }
        Ok(Self {
            id,
            a,
            b,
            sources: [pa.to_owned(), pb.to_owned()],
        })
    }

    pub fn frame_count(&self) -> usize {
        self.a.frame_count()
    }

    /// The two clips, `[a, b]`.
    pub fn clips(&self) -> [&Clip; 2] {
        [&self.a, &self.b]
    }
}

/// A clip a take can hold: at least one frame, every pose sized to the skeleton and finite.
fn check_clip(clip: &Clip, path: &Path) -> Result<(), DataError> {
    if clip.poses.is_empty() {
        return Err(DataError::invalid(path, "the clip has no frames"));
    }
    let joints = clip.skeleton.len();
    for (frame, pose) in clip.poses.iter().enumerate() {
        if pose.translations.len() != joints || pose.rotations.len() != joints {
            return Err(DataError::invalid(
                path,
                format!(
                    "frame {frame} has {} joints, the skeleton {joints}",
                    pose.joint_count()
                ),
            ));
        }
        if !pose.is_finite() {
            return Err(DataError::NonFinite {
                path: path.to_owned(),
                frame,
            });
        }
    }
    Ok(())
}
