//! A take: two characters recorded together. Everything downstream (windows, counterpart space,
//! interaction statistics) pairs frame `t` of one with frame `t` of the other, so a take holds only
//! clips that agree: both at 30 fps, in metres, in one world frame, with the same frame count.

use std::path::{Path, PathBuf};

use duet_motion::Clip;

use crate::error::DataError;

/// The frame rate every take is stored at (the paper's and the network's rate).
pub const TAKE_FPS: f32 = 30.0;

/// The fewest frames a take holds: one frame is a pose, with no motion (no velocity, no foot
/// sliding, no window) to learn or measure.
pub const MIN_TAKE_FRAMES: usize = 2;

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
        if a.frame_count() != b.frame_count() && (a.source.fps - b.source.fps).abs() > 1e-3 {
            // Resampled from two rates: the frame counts differ because a Frame Time does.
            let seconds = |clip: &Clip| clip.frame_count() as f32 / TAKE_FPS;
            let rate = |clip: &Clip| (clip.source.fps * 1000.0).round() / 1000.0;
            return Err(DataError::SourceRates {
                take: id,
                a: pa.to_owned(),
                a_fps: rate(&a),
                a_seconds: seconds(&a),
                b: pb.to_owned(),
                b_fps: rate(&b),
                b_seconds: seconds(&b),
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

/// A clip a take can hold: at least [`MIN_TAKE_FRAMES`], every pose sized to the skeleton and
/// finite.
fn check_clip(clip: &Clip, path: &Path) -> Result<(), DataError> {
    let frames = clip.poses.len();
    if frames < MIN_TAKE_FRAMES {
        return Err(DataError::invalid(
            path,
            format!(
                "the clip has {frames} frame{} at 30 fps; a take needs at least \
                 {MIN_TAKE_FRAMES} (motion, not a single pose)",
                if frames == 1 { "" } else { "s" }
            ),
        ));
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
