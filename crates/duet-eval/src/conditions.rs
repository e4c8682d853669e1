//! Evaluation conditions cut from the test takes.
//!
//! A condition is 20 frames of ground-truth context followed by a horizon of frames to generate,
//! with ground-truth keyposes at given frames of that horizon (index 0 is the first generated
//! frame). Two families, as in the paper's Table 1:
//!
//! - *short*: one keypose at index `horizon`, right after the generated frames (LaFAN1's
//!   transition protocol: for a 30-frame transition the keypose is frame 30);
//! - *long*: keyposes every 50 to 70 frames (drawn per condition from the seed, as training draws
//!   them), the last one at or past the horizon, so every generated frame has a keypose ahead.

use duet_data::rng::SplitMix64;

use crate::motion::PairMotion;

/// The keypose gap of long conditions, in frames (inclusive).
pub const LONG_GAP: (usize, usize) = (50, 70);

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Condition {
    /// Index of the take in the evaluated motions.
    pub take: usize,
    /// Take frame of the first generated frame; the context is the `context` frames before it.
    pub start: usize,
    /// Frames to generate.
    pub horizon: usize,
    /// Generated-frame indices of the keyposes, increasing; the last is `>= horizon - 1`.
    pub keys: Vec<usize>,
}

impl Condition {
    /// Take frame of a generated-frame index.
    pub fn take_frame(&self, index: usize) -> usize {
        self.start + index
    }

    /// The take frames of the `context` frames before the generated ones.
    pub fn history(&self, context: usize) -> std::ops::Range<usize> {
        self.start - context..self.start
    }

    /// The take frames of the whole window: `context` frames before the generated ones, the
    /// generated frames and the keypose after them.
    pub fn window(&self, context: usize) -> std::ops::RangeInclusive<usize> {
        self.start - context..=self.start + self.horizon
    }
}

/// One keypose right after `horizon` generated frames, a condition every `stride` frames.
pub fn short(
    motions: &[PairMotion],
    context: usize,
    horizon: usize,
    stride: usize,
) -> Vec<Condition> {
    let mut out = Vec::new();
    for (take, motion) in motions.iter().enumerate() {
        let mut start = context;
        while start + horizon < motion.len() {
            out.push(Condition {
                take,
                start,
                horizon,
                keys: vec![horizon],
            });
            start += stride.max(1);
        }
    }
    out
}

/// Keyposes every [`LONG_GAP`] frames out to `horizon`, a condition every `stride` frames. The
/// gaps of a condition depend only on the seed, the take's index and the start, so adding takes
/// or changing the stride elsewhere does not move them.
pub fn long(
    motions: &[PairMotion],
    context: usize,
    horizon: usize,
    stride: usize,
    seed: u64,
) -> Vec<Condition> {
    let mut out = Vec::new();
    for (take, motion) in motions.iter().enumerate() {
        let mut start = context;
        loop {
            let mut rng = SplitMix64::new(
                seed ^ (take as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ (start as u64) << 20,
            );
            let mut keys = Vec::new();
            let mut at = 0;
            while keys.last().is_none_or(|&k| k + 1 < horizon) {
                at += rng.int(LONG_GAP.0, LONG_GAP.1);
                keys.push(at);
            }
            if start + at >= motion.len() {
                break;
            }
            out.push(Condition {
                take,
                start,
                horizon,
                keys,
            });
            start += stride.max(1);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use duet_motion::features::JointFeature;

    fn motion(frames: usize) -> PairMotion {
        PairMotion {
            id: "t".into(),
            frames: [
                vec![vec![JointFeature::default()]; frames],
                vec![vec![JointFeature::default()]; frames],
            ],
            skeleton: None,
            limbs: Vec::new(),
            bodies: None,
        }
    }

    #[test]
    fn short_conditions_keep_the_keypose_inside_the_take() {
        let c = short(&[motion(100)], 20, 30, 10);
        assert!(!c.is_empty());
        for cond in &c {
            assert!(cond.start >= 20);
            assert_eq!(cond.keys, vec![30]);
            assert!(cond.take_frame(30) < 100);
        }
        assert_eq!(c.last().map(|c| c.start), Some(60));
    }

    #[test]
    fn long_conditions_space_keyposes_50_to_70_frames() {
        let c = long(&[motion(600)], 20, 200, 10, 3);
        assert!(!c.is_empty());
        for cond in &c {
            let mut previous = 0;
            for &k in &cond.keys {
                assert!((50..=70).contains(&(k - previous)), "{:?}", cond.keys);
                previous = k;
            }
            assert!(*cond.keys.last().unwrap_or(&0) >= 199);
            assert!(cond.take_frame(*cond.keys.last().unwrap_or(&0)) < 600);
        }
        // Deterministic per seed; another seed moves the keyposes.
        assert_eq!(c, long(&[motion(600)], 20, 200, 10, 3));
        assert_ne!(c, long(&[motion(600)], 20, 200, 10, 4));
    }
}
