//! How far the two characters pass into each other: the deepest overlap between their capsule
//! bodies ([`duet_motion::body`]) on each frame, on its own and beyond the ground truth's on
//! the same frame (two people who touch overlap a little even in the capture, as the capsules
//! see them; only what a method adds to that is its own).

use duet_motion::body::{BodyModel, penetration};
use duet_motion::features::Frame;
use serde::Serialize;

/// A frame counts as penetrating where its deepest overlap is more than this (m).
pub const OVER_M: f32 = 0.03;

/// The deepest overlap between the two characters on each frame (m, 0 where they are apart),
/// each character with its own body; frames past the shorter side are left out.
pub fn overlap_depths(bodies: &[BodyModel; 2], frames: &[Vec<Frame>; 2]) -> Vec<f32> {
    frames[0]
        .iter()
        .zip(&frames[1])
        .map(|(a, b)| penetration(bodies, [a, b]))
        .collect()
}

/// The penetration columns of one method.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Penetration {
    /// Mean deepest overlap per frame (cm).
    pub mean_cm: f32,
    /// Share of frames whose deepest overlap is more than [`OVER_M`] (%).
    pub over_pct: f32,
    /// Mean of max(0, depth - the truth's depth on the same frame) per frame (cm).
    pub beyond_truth_cm: f32,
    /// Share of frames whose depth exceeds the truth's on the same frame by more than
    /// [`OVER_M`] (%).
    pub beyond_truth_over_pct: f32,
    /// Frames measured.
    pub frames: usize,
}

/// Sums per-frame depths of a method and of the truth, condition by condition.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Tally {
    frames: usize,
    depth_m: f64,
    over: usize,
    beyond_m: f64,
    beyond_over: usize,
}

impl Tally {
    /// Adds the frames of one condition: `generated[i]` and `truth[i]` are the depths (m) of
    /// the same frame; frames past the shorter side are left out.
    pub fn add(&mut self, generated: &[f32], truth: &[f32]) {
        for (&g, &t) in generated.iter().zip(truth) {
            let (g, t) = (finite_or_zero(g), finite_or_zero(t));
            let beyond = (g - t).max(0.0);
            self.frames += 1;
            self.depth_m += f64::from(g);
            self.beyond_m += f64::from(beyond);
            self.over += usize::from(g > OVER_M);
            self.beyond_over += usize::from(beyond > OVER_M);
        }
    }

    /// The columns, `None` when no frame was added.
    pub fn scores(&self) -> Option<Penetration> {
        if self.frames == 0 {
            return None;
        }
        let n = self.frames as f64;
        let cm = |m: f64| (100.0 * m / n) as f32;
        let pct = |k: usize| (100.0 * k as f64 / n) as f32;
        Some(Penetration {
            mean_cm: cm(self.depth_m),
            over_pct: pct(self.over),
            beyond_truth_cm: cm(self.beyond_m),
            beyond_truth_over_pct: pct(self.beyond_over),
            frames: self.frames,
        })
    }
}

/// A depth that is not a number counts as no overlap (the body model's own convention).
fn finite_or_zero(v: f32) -> f32 {
    if v.is_finite() { v.max(0.0) } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use duet_motion::features::JointFeature;
    use duet_motion::{Joint, Skeleton};
    use glam::Vec3;

    /// A standing chain: hips, spine, neck, head (a torso and a head to overlap).
    fn skeleton() -> Skeleton {
        let joint = |name: &str, parent: Option<usize>, y: f32| {
            Joint::new(name, parent, Vec3::new(0.0, y, 0.0))
        };
        Skeleton::new(vec![
            joint("Hips", None, 1.0),
            joint("Spine", Some(0), 0.2),
            joint("Neck", Some(1), 0.4),
            joint("Head", Some(2), 0.1),
        ])
        .unwrap()
    }

    /// The rest pose standing at `x`.
    fn standing(skeleton: &Skeleton, x: f32) -> Frame {
        let rest = skeleton.world_positions(&skeleton.rest_pose());
        rest.iter()
            .map(|p| JointFeature {
                position: *p + Vec3::new(x, 0.0, 0.0),
                forward: Vec3::Z,
                up: Vec3::Y,
            })
            .collect()
    }

    fn bodies(skeleton: &Skeleton) -> [BodyModel; 2] {
        let joints: Vec<usize> = (0..skeleton.len()).collect();
        [0, 1].map(|_| BodyModel::new(skeleton, &joints))
    }

    #[test]
    fn two_frames_overlapping_by_a_known_depth_give_that_depth() {
        let skeleton = skeleton();
        let bodies = bodies(&skeleton);
        let apart = [
            vec![standing(&skeleton, 0.0)],
            vec![standing(&skeleton, 2.0)],
        ];
        assert_eq!(overlap_depths(&bodies, &apart), vec![0.0]);
        // Find where they just touch, then push one in by a known depth.
        let touching = (0..4000)
            .map(|i| i as f32 * 0.0005)
            .find(|&x| {
                let f = [vec![standing(&skeleton, 0.0)], vec![standing(&skeleton, x)]];
                overlap_depths(&bodies, &f)[0] <= 0.0
            })
            .unwrap();
        let depth = 0.05;
        let frames = [
            vec![standing(&skeleton, 0.0)],
            vec![standing(&skeleton, touching - depth)],
        ];
        let measured = overlap_depths(&bodies, &frames)[0];
        assert!(
            (measured - depth).abs() < 2e-3,
            "{measured} against {depth}"
        );

        // Scored against a truth apart, all of it is beyond the truth.
        let mut tally = Tally::default();
        tally.add(&[measured, 0.0], &[0.0, 0.0]);
        let s = tally.scores().unwrap();
        assert_eq!(s.frames, 2);
        assert!((s.mean_cm - 100.0 * measured / 2.0).abs() < 1e-4, "{s:?}");
        assert_eq!(s.over_pct, 50.0);
        assert!((s.beyond_truth_cm - s.mean_cm).abs() < 1e-5, "{s:?}");
        assert_eq!(s.beyond_truth_over_pct, 50.0);
    }

    #[test]
    fn a_truth_overlapping_as_much_leaves_nothing_beyond_it() {
        let skeleton = skeleton();
        let bodies = bodies(&skeleton);
        let frames = [
            vec![standing(&skeleton, 0.0)],
            vec![standing(&skeleton, 0.05)],
        ];
        let generated = overlap_depths(&bodies, &frames);
        assert!(generated[0] > OVER_M, "{generated:?}");
        let mut tally = Tally::default();
        tally.add(&generated, &generated);
        let s = tally.scores().unwrap();
        assert!((s.mean_cm - 100.0 * generated[0]).abs() < 1e-3, "{s:?}");
        assert_eq!(s.over_pct, 100.0);
        assert_eq!(s.beyond_truth_cm, 0.0);
        assert_eq!(s.beyond_truth_over_pct, 0.0);
        // Less than the truth is not negative.
        let mut less = Tally::default();
        less.add(&[0.0], &generated);
        let s = less.scores().unwrap();
        assert_eq!((s.beyond_truth_cm, s.beyond_truth_over_pct), (0.0, 0.0));
        assert_eq!(Tally::default().scores(), None);
    }
}
