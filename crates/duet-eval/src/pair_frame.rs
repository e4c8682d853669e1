//! L2P as the LaFAN1 benchmark normalises it, for a pair.
//!
//! The benchmark (Harvey et al. 2020, `lafan1/extract.py` then `benchmarks.py`) moves every
//! window before it takes statistics or scores: "Sequences around XZ = 0" (the root's mean
//! ground position over the window to the origin) and "Unify facing on last seed frame" (a turn
//! about the vertical so the root faces one way on the last context frame). For a pair, the
//! window is moved to the pair's frame: origin on the ground under the midpoint of the two
//! characters' roots, averaged over the window; turned so that the direction from A's root to
//! B's root on the last context frame is +x. The per-joint, per-axis mean and standard
//! deviation are taken over the training takes cut into windows exactly as the test takes are
//! for the condition's horizon, moved the same way, each character's joints on their own (in the
//! pair's frame A stands on -x and B on +x, so pooling them would measure the gap between them).

use duet_motion::features::Frame;
use duet_motion::metrics::{MetricError, PositionStats, l2p};
use glam::{Quat, Vec3};

use crate::conditions::{self, Condition};
use crate::motion::{PairMotion, positions};

/// The root joint: the joint map starts with the skeleton's root.
const ROOT: usize = 0;

/// The pair's frame of one window: a world position `p` is `rotation * (p - origin)` in it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairFrame {
    /// On the ground (y = 0), under the mean over the window of the roots' midpoint.
    pub origin: Vec3,
    /// About the vertical (Y), taking A's root towards B's root on the last context frame to +x.
    pub rotation: Quat,
}

impl PairFrame {
    /// The frame of a window from both characters' root positions over it, `last_context` the
    /// window index of its last context frame.
    pub fn from_roots(a: &[Vec3], b: &[Vec3], last_context: usize) -> Self {
        let n = a.len().min(b.len()).max(1) as f32;
        let mid = a.iter().zip(b).map(|(a, b)| (*a + *b) * 0.5).sum::<Vec3>() / n;
        let d = match (a.get(last_context), b.get(last_context)) {
            (Some(a), Some(b)) => *b - *a,
            _ => Vec3::X,
        };
        // `from_rotation_y(t)` takes (cos t', 0, -sin t') to (cos(t' + t), 0, -sin(t' + t)):
        // the direction at angle atan2(-d.z, d.x) is turned by atan2(d.z, d.x) to angle 0.
        // Roots on top of each other (d = 0) leave the window unturned.
        Self {
            origin: Vec3::new(mid.x, 0.0, mid.z),
            rotation: Quat::from_rotation_y(d.z.atan2(d.x)),
        }
    }

    /// The frame of the window of `cond`: its `context` frames, the generated frames and the
    /// keypose after them, from the ground truth (what the benchmark moves before a method sees
    /// it).
    pub fn of_condition(motion: &PairMotion, cond: &Condition, context: usize) -> Self {
        let window = cond.window(context);
        let roots = |c: usize| -> Vec<Vec3> {
            motion.frames[c][window.clone()]
                .iter()
                .map(|f| f[ROOT].position)
                .collect()
        };
        Self::from_roots(&roots(0), &roots(1), context - 1)
    }

    pub fn apply(&self, p: Vec3) -> Vec3 {
        self.rotation * (p - self.origin)
    }

    /// Joint positions of `frames` in this frame.
    pub fn positions(&self, frames: &[Frame]) -> Vec<Vec<Vec3>> {
        self.moved(&positions(frames))
    }

    /// `sequence` (frames x joints of world positions) in this frame.
    pub fn moved(&self, sequence: &[Vec<Vec3>]) -> Vec<Vec<Vec3>> {
        sequence
            .iter()
            .map(|f| f.iter().map(|&p| self.apply(p)).collect())
            .collect()
    }
}

/// Each character's per-joint statistics in the pair's frame over the training windows of a
/// `horizon`-frame condition (`context` frames, `horizon` frames, the keypose; a window every
/// `stride` frames, as [`conditions::short`] cuts the test takes): every frame of every window.
/// `None` when no training take is long enough for one window.
pub fn pair_stats(
    train: &[PairMotion],
    context: usize,
    horizon: usize,
    stride: usize,
) -> Result<Option<[PositionStats; 2]>, MetricError> {
    let windows = conditions::short(train, context, horizon, stride);
    if windows.is_empty() {
        return Ok(None);
    }
    let mut sequences: [Vec<Vec<Vec<Vec3>>>; 2] = Default::default();
    for cond in &windows {
        let motion = &train[cond.take];
        let frame = PairFrame::of_condition(motion, cond, context);
        let window = cond.window(context);
        for (c, seqs) in sequences.iter_mut().enumerate() {
            seqs.push(frame.positions(&motion.frames[c][window.clone()]));
        }
    }
    let [a, b] = &sequences;
    Ok(Some([
        PositionStats::from_sequences(a)?,
        PositionStats::from_sequences(b)?,
    ]))
}

/// The generated and true positions of one horizon's conditions, each in its window's frame.
#[derive(Clone, Debug, Default)]
pub struct PairL2p {
    pred: [Vec<Vec<Vec<Vec3>>>; 2],
    truth: [Vec<Vec<Vec<Vec3>>>; 2],
}

impl PairL2p {
    /// One condition: both characters' generated and true world positions (frames x joints),
    /// moved into `frame`.
    pub fn add(&mut self, frame: &PairFrame, pred: [&[Vec<Vec3>]; 2], truth: [&[Vec<Vec3>]; 2]) {
        for c in 0..2 {
            self.pred[c].push(frame.moved(pred[c]));
            self.truth[c].push(frame.moved(truth[c]));
        }
    }

    /// [`l2p`] of each character against its own statistics, averaged over the two: the mean
    /// over frames, conditions and characters of the L2 norm over joints and axes of the
    /// normalised difference, as the world L2P is.
    pub fn score(&self, stats: &[PositionStats; 2]) -> Result<f32, MetricError> {
        let a = l2p(&self.pred[0], &self.truth[0], &stats[0])?;
        let b = l2p(&self.pred[1], &self.truth[1], &stats[1])?;
        Ok((a + b) / 2.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::position_stats;
    use duet_motion::features::JointFeature;

    const JOINTS: usize = 3;
    const CONTEXT: usize = 5;
    const HORIZON: usize = 8;

    /// A pair dancing across a room that is long in x and narrow in z: root at `centre`, a
    /// joint above it and one at the hand, B facing A about a metre away.
    fn take(frames: usize, phase: f32) -> [Vec<Vec<Vec3>>; 2] {
        [0.0f32, 1.0].map(|side| {
            (0..frames)
                .map(|t| {
                    let s = t as f32 * 0.07 + phase;
                    let centre = Vec3::new(4.0 * s.sin(), 0.0, 0.3 * (1.3 * s).cos());
                    let turn = Quat::from_rotation_y(0.8 * s + side * 0.3);
                    let root =
                        centre + turn * Vec3::new(side - 0.5, 0.9 + 0.03 * (2.0 * s).sin(), 0.0);
                    vec![
                        root,
                        root + Vec3::new(0.0, 0.5 + 0.05 * s.cos(), 0.0),
                        root + turn * Vec3::new(0.4, 0.3, 0.2 * (2.0 * s).sin()),
                    ]
                })
                .collect()
        })
    }

    fn motion(id: &str, positions: &[Vec<Vec<Vec3>>; 2]) -> PairMotion {
        let frames = positions.each_ref().map(|seq| {
            seq.iter()
                .map(|f| {
                    f.iter()
                        .map(|&position| JointFeature {
                            position,
                            ..JointFeature::default()
                        })
                        .collect()
                })
                .collect()
        });
        PairMotion {
            id: id.into(),
            frames,
            skeleton: None,
            limbs: Vec::new(),
            bodies: None,
        }
    }

    /// Every position of a pair moved by a turn about the vertical and a shift.
    fn moved(pair: &[Vec<Vec<Vec3>>; 2], turn: Quat, shift: Vec3) -> [Vec<Vec<Vec3>>; 2] {
        pair.each_ref()
            .map(|seq| {
                PairFrame {
                    origin: Vec3::ZERO,
                    rotation: turn,
                }
                .moved(seq)
            })
            .map(|seq| {
                seq.into_iter()
                    .map(|f| f.into_iter().map(|p| p + shift).collect())
                    .collect()
            })
    }

    /// World L2P and pair-frame L2P of a prediction that lags the truth by a fixed world offset,
    /// on every condition of `test`.
    fn both_l2p(
        train: &[PairMotion],
        test: &PairMotion,
        error: [Vec3; 2],
        stats: &[PositionStats; 2],
    ) -> (f32, f32) {
        let world_stats = position_stats(train).unwrap();
        let (mut pred_w, mut true_w, mut pair) = (Vec::new(), Vec::new(), PairL2p::default());
        for cond in conditions::short(std::slice::from_ref(test), CONTEXT, HORIZON, 3) {
            let range = cond.start..cond.start + cond.horizon;
            let t = test.frames.each_ref().map(|f| positions(&f[range.clone()]));
            let p = [0, 1].map(|c| {
                t[c].iter()
                    .map(|f| f.iter().map(|&q| q + error[c]).collect())
                    .collect::<Vec<Vec<Vec3>>>()
            });
            let frame = PairFrame::of_condition(test, &cond, CONTEXT);
            pair.add(&frame, [&p[0], &p[1]], [&t[0], &t[1]]);
            for c in 0..2 {
                pred_w.push(p[c].clone());
                true_w.push(t[c].clone());
            }
        }
        (
            l2p(&pred_w, &true_w, &world_stats).unwrap(),
            pair.score(stats).unwrap(),
        )
    }

    #[test]
    fn the_pair_frame_puts_the_midpoint_at_the_origin_and_a_towards_b_on_x() {
        let a = [Vec3::new(2.0, 0.9, 3.0), Vec3::new(2.0, 0.9, 5.0)];
        let b = [Vec3::new(2.0, 1.0, 5.0), Vec3::new(2.0, 1.0, 7.0)];
        let frame = PairFrame::from_roots(&a, &b, 1);
        assert!((frame.origin - Vec3::new(2.0, 0.0, 5.0)).length() < 1e-6);
        // B lies along +z of A on the last context frame: that is +x in the pair's frame.
        let d = frame.apply(b[1]) - frame.apply(a[1]);
        assert!((d - Vec3::new(2.0, 0.1, 0.0)).length() < 1e-5, "{d}");
        // Heights are kept: the origin is on the ground.
        assert!((frame.apply(a[0]).y - 0.9).abs() < 1e-6);
    }

    #[test]
    fn a_pair_moved_in_the_world_scores_the_same_in_its_own_frame() {
        let train_pos = [take(120, 0.0), take(90, 1.7)];
        let train: Vec<PairMotion> = train_pos.iter().map(|p| motion("train", p)).collect();
        let test_pos = take(60, 0.4);
        let test = motion("test", &test_pos);
        let stats = pair_stats(&train, CONTEXT, HORIZON, 3).unwrap().unwrap();
        // A world error along x for A and along z for B.
        let error = [Vec3::new(0.05, 0.0, 0.0), Vec3::new(0.0, 0.02, 0.04)];
        let (world, bench) = both_l2p(&train, &test, error, &stats);
        assert!(bench > 0.0 && world > 0.0);

        // The same pair and the same error turned a quarter and a bit about the vertical and
        // carried across the room: the world L2P, whose spread is the room's, changes; the
        // pair's frame does not see it.
        let (turn, shift) = (Quat::from_rotation_y(1.9), Vec3::new(7.0, 0.0, -3.0));
        let far = motion("far", &moved(&test_pos, turn, shift));
        let (world_far, bench_far) = both_l2p(&train, &far, error.map(|e| turn * e), &stats);
        assert!(
            (bench_far - bench).abs() < 1e-4 * bench,
            "pair frame {bench} vs {bench_far} moved"
        );
        assert!(
            (world_far - world).abs() > 0.1 * world,
            "world {world} vs {world_far} moved"
        );

        // Training takes moved anywhere give the same statistics in the pair's frame.
        let train_far: Vec<PairMotion> = train_pos
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let turn = Quat::from_rotation_y(0.7 + i as f32);
                motion("far", &moved(p, turn, Vec3::new(-5.0 * i as f32, 0.0, 9.0)))
            })
            .collect();
        let stats_far = pair_stats(&train_far, CONTEXT, HORIZON, 3)
            .unwrap()
            .unwrap();
        for c in 0..2 {
            for (s, f) in stats[c].std.iter().zip(&stats_far[c].std) {
                assert!((*s - *f).length() < 1e-4, "{s} vs {f}");
            }
            for (s, f) in stats[c].mean.iter().zip(&stats_far[c].mean) {
                assert!((*s - *f).length() < 1e-4, "{s} vs {f}");
            }
        }
        // In its own frame A stands on -x and B on +x.
        assert!(
            stats[0].mean[0].x < -0.2 && stats[1].mean[0].x > 0.2,
            "{stats:?}"
        );
        assert_eq!(stats[0].mean.len(), JOINTS);
    }

    #[test]
    fn training_takes_shorter_than_a_window_leave_no_statistics() {
        let short = motion("s", &take(CONTEXT + HORIZON, 0.0));
        assert_eq!(pair_stats(&[short], CONTEXT, HORIZON, 3), Ok(None));
    }
}
