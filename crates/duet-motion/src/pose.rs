//! Poses (local joint transforms) and clips (a skeleton animated over time).

use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};

use crate::skeleton::Skeleton;

/// One frame of a character: each joint's translation and rotation relative to its parent.
/// Joints without position channels carry their rest offset as translation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub translations: Vec<Vec3>,
    pub rotations: Vec<Quat>,
}

impl Pose {
    pub fn joint_count(&self) -> usize {
        self.rotations.len()
    }

    pub fn is_finite(&self) -> bool {
        self.translations.iter().all(|t| t.is_finite())
            && self.rotations.iter().all(|q| q.is_finite())
    }

    /// Blends towards `other`: translations linearly, rotations along the shortest arc (slerp).
    pub fn interpolate(&self, other: &Pose, t: f32) -> Pose {
        Pose {
            translations: self
                .translations
                .iter()
                .zip(&other.translations)
                .map(|(a, b)| a.lerp(*b, t))
                .collect(),
            rotations: self
                .rotations
                .iter()
                .zip(&other.rotations)
                .map(|(a, b)| a.slerp(*b, t))
                .collect(),
        }
    }
}

/// Which axis of a source file points up.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum UpAxis {
    #[default]
    Y,
    Z,
}

impl UpAxis {
    /// The rotation that takes this axis convention to ours (Y up, right-handed).
    pub fn to_y_up(self) -> Quat {
        match self {
            UpAxis::Y => Quat::IDENTITY,
            UpAxis::Z => Quat::from_rotation_x(-std::f32::consts::FRAC_PI_2),
        }
    }
}

/// Where a clip came from, so that nothing is lost when converting at file boundaries.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SourceInfo {
    /// Frames per second of the file as read.
    pub fps: f32,
    /// The file's up axis.
    pub up: UpAxis,
    /// The factor that took the file's units to ours (1 when the file is in metres).
    pub unit_scale: f32,
}

/// A skeleton animated over time at a fixed frame rate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Clip {
    pub skeleton: Skeleton,
    pub fps: f32,
    pub poses: Vec<Pose>,
    pub source: SourceInfo,
}

impl Clip {
    /// A clip in duet's conventions (Y up, metres) at `fps`, its source saying the same: one
    /// duet made, or a file already converted.
    pub fn new(skeleton: Skeleton, fps: f32, poses: Vec<Pose>) -> Self {
        Self {
            skeleton,
            fps,
            poses,
            source: SourceInfo {
                fps,
                up: UpAxis::Y,
                unit_scale: 1.0,
            },
        }
    }

    pub fn frame_count(&self) -> usize {
        self.poses.len()
    }

    /// Duration in seconds, counting each frame as one frame time long (as BVH tools report it).
    pub fn duration(&self) -> f32 {
        self.poses.len() as f32 / self.fps
    }

    /// World positions of every joint at a frame.
    pub fn world_positions(&self, frame: usize) -> Vec<Vec3> {
        self.skeleton.world_positions(&self.poses[frame])
    }

    /// Changes units: every offset and translation is multiplied by `factor`.
    pub fn scale(&mut self, factor: f32) {
        self.skeleton.scale(factor);
        for pose in &mut self.poses {
            for t in &mut pose.translations {
                *t *= factor;
            }
        }
        self.source.unit_scale *= factor;
    }

    /// Re-expresses the clip in a rotated basis (`world' = basis * world`), e.g. Z up to Y up.
    pub fn rotate_basis(&mut self, basis: Quat) {
        self.skeleton.rotate_basis(basis);
        let inverse = basis.conjugate();
        for pose in &mut self.poses {
            for t in &mut pose.translations {
                *t = basis * *t;
            }
            for q in &mut pose.rotations {
                *q = basis * *q * inverse;
            }
        }
    }

    /// Resamples to `fps`: translations are interpolated linearly and rotations by slerp between
    /// the two nearest source frames. The first frame is kept; the last new frame is the last one
    /// that lies within the source clip.
    pub fn resampled(&self, fps: f32) -> Clip {
        let n = self.poses.len();
        if n == 0 || !(fps.is_finite() && fps > 0.0) || (fps - self.fps).abs() < 1e-6 {
            return self.clone();
        }
        let ratio = self.fps as f64 / fps as f64;
        let count = self.resampled_len(fps);
        let poses = (0..count)
            .map(|k| {
                let s = k as f64 * ratio;
                let i0 = (s.floor() as usize).min(n - 1);
                let i1 = (i0 + 1).min(n - 1);
                let t = (s - i0 as f64) as f32;
                if t < 1e-6 || i0 == i1 {
                    self.poses[i0].clone()
                } else {
                    self.poses[i0].interpolate(&self.poses[i1], t)
                }
            })
            .collect();
        Clip {
            skeleton: self.skeleton.clone(),
            fps,
            poses,
            source: self.source,
        }
    }

    /// How many frames [`Clip::resampled`] gives at `fps` (saturating, never allocating).
    pub fn resampled_len(&self, fps: f32) -> usize {
        let n = self.poses.len();
        if n == 0 || !(fps.is_finite() && fps > 0.0) || (fps - self.fps).abs() < 1e-6 {
            return n;
        }
        let ratio = self.fps as f64 / fps as f64;
        // Tolerance so that 2241 source intervals at 120 fps give exactly 561 frames at 30 fps.
        let count = (((n - 1) as f64 / ratio) + 1e-6).floor();
        if count.is_finite() && count < (usize::MAX / 2) as f64 {
            count as usize + 1
        } else {
            usize::MAX
        }
    }

    /// [`Clip::resampled`], refused before anything is allocated when the result would pass the
    /// budget's frames or frames-times-joints limits, or make more than
    /// [`MAX_RESAMPLE_GROWTH`](crate::budget::MAX_RESAMPLE_GROWTH) frames of each source frame.
    pub fn try_resampled(&self, fps: f32) -> Result<Clip, crate::budget::BudgetError> {
        use crate::budget::{MAX_FRAMES, MAX_JOINT_FRAMES, MAX_RESAMPLE_GROWTH, check_count};
        let count = self.resampled_len(fps);
        let source = self.poses.len().max(1);
        check_count(
            format!(
                "resampling {} fps to {fps} fps: the frames made of each source frame",
                self.fps
            ),
            count.div_ceil(source),
            MAX_RESAMPLE_GROWTH,
        )?;
        let what = |s: &str| format!("{s} at {fps} fps");
        check_count(what("the resampled frame count"), count, MAX_FRAMES)?;
        check_count(
            what("frames times joints"),
            count.saturating_mul(self.skeleton.len()),
            MAX_JOINT_FRAMES,
        )?;
        Ok(self.resampled(fps))
    }

    /// Horizontal distance the root travels (path length) and its net displacement, in metres.
    pub fn root_travel(&self) -> (f32, f32) {
        let root: Vec<Vec3> = self
            .poses
            .iter()
            .map(|p| {
                let t = p.translations[0];
                Vec3::new(t.x, 0.0, t.z)
            })
            .collect();
        let path = root.windows(2).map(|w| w[0].distance(w[1])).sum();
        let net = match (root.first(), root.last()) {
            (Some(a), Some(b)) => a.distance(*b),
            _ => 0.0,
        };
        (path, net)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::{Channel, Joint};

    fn two_joint_clip(frames: usize, fps: f32) -> Clip {
        let skeleton = Skeleton::new(vec![
            Joint {
                name: "root".into(),
                parent: None,
                offset: Vec3::ZERO,
                channels: vec![
                    Channel::Xposition,
                    Channel::Yposition,
                    Channel::Zposition,
                    Channel::Yrotation,
                ],
                end_site: None,
            },
            Joint {
                name: "tip".into(),
                parent: Some(0),
                offset: Vec3::Z,
                channels: vec![],
                end_site: None,
            },
        ])
        .unwrap();
        let poses = (0..frames)
            .map(|f| Pose {
                translations: vec![Vec3::new(f as f32, 0.0, 0.0), Vec3::Z],
                rotations: vec![Quat::from_rotation_y(0.1 * f as f32), Quat::IDENTITY],
            })
            .collect();
        Clip::new(skeleton, fps, poses)
    }

    #[test]
    fn resampling_keeps_timing() {
        let clip = two_joint_clip(2242, 120.0);
        let r = clip.resampled(30.0);
        assert_eq!(r.frame_count(), 561);
        // Frame k at 30 fps is frame 4k at 120 fps.
        assert_eq!(r.poses[10], clip.poses[40]);
        // Halfway between source frames: translation and angle both halfway.
        let half = clip.resampled(240.0);
        assert!((half.poses[1].translations[0].x - 0.5).abs() < 1e-6);
        assert!(
            crate::quat_distance(half.poses[1].rotations[0], Quat::from_rotation_y(0.05)) < 1e-5
        );
    }

    #[test]
    fn axis_conversion_rotates_world() {
        let mut clip = two_joint_clip(3, 30.0);
        let before = clip.world_positions(2);
        clip.rotate_basis(UpAxis::Z.to_y_up());
        let after = clip.world_positions(2);
        for (a, b) in before.iter().zip(&after) {
            assert!((UpAxis::Z.to_y_up() * *a - *b).length() < 1e-5);
        }
        // Z up becomes Y up.
        assert!((UpAxis::Z.to_y_up() * Vec3::Z - Vec3::Y).length() < 1e-6);
    }

    #[test]
    fn root_travel_measures_ground_path() {
        let clip = two_joint_clip(11, 30.0);
        let (path, net) = clip.root_travel();
        assert!((path - 10.0).abs() < 1e-5 && (net - 10.0).abs() < 1e-5);
    }
}
