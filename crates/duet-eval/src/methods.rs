//! The methods under evaluation, each generating a condition's frames.

use std::ops::ControlFlow;

use candle_core::Tensor;
use duet_motion::baselines::interpolate_features;
use duet_motion::features::Frame;
use duet_nn::infer::{Inbetweener, ReachOptions};

use crate::EvalError;
use crate::conditions::Condition;
use crate::linear::LinearBaseline;
use crate::motion::{PairMotion, repose};

/// A way of filling in a condition.
#[derive(Clone, Copy, Debug)]
pub enum Method<'a> {
    /// A checkpoint, streamed from the ground-truth context as the editor streams a scene
    /// ([`Inbetweener::stream_with_latent`]): chunk by chunk, feeding back its own chunks, a
    /// chunk that reaches a keypose stopping on its frame.
    Model(&'a Inbetweener),
    /// A checkpoint streamed as [`Method::Model`] is, but with the overlap between the two
    /// bodies left in ([`ReachOptions::separate`] off): the network's own frames, what
    /// separation is measured against.
    Unseparated(&'a Inbetweener),
    /// Linear positions and slerped rotations from the last known pose to the next keypose.
    Interpolation,
    /// The last known pose held until the next keypose's frame.
    ZeroVelocity,
    /// A regression of the offsets from interpolation fitted on the training takes: ridge
    /// (the `linear` row) or an MLP (`mlp`).
    Linear(&'a LinearBaseline),
    /// The ground truth itself (the metrics' sanity row).
    GroundTruth,
}

impl<'a> Method<'a> {
    pub fn is_stochastic(&self) -> bool {
        self.inbetweener().is_some()
    }

    /// The checkpoint of a model row, separated or not.
    pub fn inbetweener(&self) -> Option<&'a Inbetweener> {
        match *self {
            Method::Model(model) | Method::Unseparated(model) => Some(model),
            _ => None,
        }
    }

    /// How a model row streams: the separation of the two bodies on for [`Method::Model`],
    /// off for [`Method::Unseparated`], on top of `base`.
    pub fn reach(&self, base: &ReachOptions) -> ReachOptions {
        ReachOptions {
            separate: base.separate && !matches!(self, Method::Unseparated(_)),
            ..base.clone()
        }
    }
}

/// The ground-truth frames of a condition's horizon.
pub fn truth(motion: &PairMotion, cond: &Condition) -> [Vec<Frame>; 2] {
    let range = cond.start..cond.start + cond.horizon;
    [0, 1].map(|c| motion.frames[c][range.clone()].to_vec())
}

/// Generates `cond.horizon` frames of both characters, re-posed through the take's skeleton
/// (as the editor draws them) when it has one and `reposed` is set. `noise` samples the model's
/// interaction latent (diversity); `None` uses its mean. Baselines ignore it.
pub fn generate_as(
    method: Method<'_>,
    motion: &PairMotion,
    cond: &Condition,
    context: usize,
    noise: Option<&Tensor>,
    reposed: bool,
) -> Result<[Vec<Frame>; 2], EvalError> {
    let frames = generate(method, motion, cond, context, noise)?;
    // Every method, the ground truth too: its row then checks the re-posing itself. A model is
    // drawn as its checkpoint chose on the validation takes; the baselines with reaching limbs,
    // which scores them better on both data sets: the floor a model is held to is their best.
    let limbs = match method.inbetweener() {
        Some(model) if !model.meta().config.reach_limbs => &[],
        _ => &motion.limbs[..],
    };
    Ok(match &motion.skeleton {
        Some(skeleton) if reposed => frames.map(|f| repose(skeleton, limbs, &f)),
        _ => frames,
    })
}

/// Generates `cond.horizon` frames of both characters as the method produces them (a network's
/// own joint positions). `noise` samples the model's interaction latent (diversity); `None` uses
/// its mean. Baselines ignore it.
pub fn generate(
    method: Method<'_>,
    motion: &PairMotion,
    cond: &Condition,
    context: usize,
    noise: Option<&Tensor>,
) -> Result<[Vec<Frame>; 2], EvalError> {
    if cond.start < context
        || cond.take_frame(cond.keys.last().copied().unwrap_or(0)) >= motion.len()
    {
        return Err(EvalError::Input(format!(
            "condition at frame {} of take {} does not fit the take",
            cond.start, motion.id
        )));
    }
    let key = |k: usize, c: usize| &motion.frames[c][cond.take_frame(k)];
    let last_context = |c: usize| &motion.frames[c][cond.start - 1];
    match method {
        Method::GroundTruth => Ok(truth(motion, cond)),
        Method::Interpolation => Ok([0, 1].map(|c| {
            let mut out: Vec<Frame> = Vec::with_capacity(cond.horizon + LONGEST_GAP);
            let mut anchor = last_context(c);
            for &k in &cond.keys {
                let between = k.saturating_sub(out.len());
                out.extend(interpolate_features(anchor, key(k, c), between));
                out.push(key(k, c).clone());
                anchor = key(k, c);
            }
            out.truncate(cond.horizon);
            out
        })),
        Method::Linear(linear) => {
            let character = |c: usize| -> Result<Vec<Frame>, EvalError> {
                let mut out: Vec<Frame> = Vec::with_capacity(cond.horizon + LONGEST_GAP);
                let (mut before, mut last) = (
                    motion.frames[c][cond.start - 2].clone(),
                    last_context(c).clone(),
                );
                for &k in &cond.keys {
                    let frames = (k + 1).saturating_sub(out.len());
                    out.extend(linear.segment(&before, &last, key(k, c), frames)?);
                    if let [.., b, l] = out.as_slice() {
                        (before, last) = (b.clone(), l.clone());
                    }
                }
                out.truncate(cond.horizon);
                Ok(out)
            };
            Ok([character(0)?, character(1)?])
        }
        Method::ZeroVelocity => Ok([0, 1].map(|c| {
            let mut out: Vec<Frame> = Vec::with_capacity(cond.horizon + LONGEST_GAP);
            let mut held = last_context(c);
            for &k in &cond.keys {
                while out.len() < k {
                    out.push(held.clone());
                }
                out.push(key(k, c).clone());
                held = key(k, c);
            }
            out.truncate(cond.horizon);
            out
        })),
        Method::Model(model) | Method::Unseparated(model) => {
            let history = [0, 1].map(|c| motion.frames[c][cond.history(context)].to_vec());
            // Streamed as the editor streams a scene: each keypose with its frames after the one
            // before, up to the first that ends the horizon; no chunks past a keypose's frame
            // (a model lands on its keypose there).
            let mut keyposes = Vec::with_capacity(cond.keys.len());
            let mut made = 0;
            for &k in &cond.keys {
                if k < made {
                    continue;
                }
                keyposes.push(([key(k, 0).clone(), key(k, 1).clone()], k + 1 - made));
                made = k + 1;
                if made >= cond.horizon {
                    break;
                }
            }
            let reach = method.reach(&ReachOptions {
                max_chunks: 0,
                ..ReachOptions::default()
            });
            let horizon = cond.horizon;
            let generated =
                model.stream_with_latent(history, &keyposes, &reach, noise, |chunk| {
                    if chunk.start + chunk.frames[0].len() >= horizon {
                        ControlFlow::Break(())
                    } else {
                        ControlFlow::Continue(())
                    }
                })?;
            if generated.frames.iter().any(|f| f.len() < horizon) {
                return Err(EvalError::Input(format!(
                    "condition at frame {} of take {}: its keyposes end before its horizon",
                    cond.start, motion.id
                )));
            }
            Ok(generated.frames.map(|mut frames| {
                frames.truncate(horizon);
                frames
            }))
        }
    }
}

/// Room for one keypose gap past the horizon while building baseline frames.
const LONGEST_GAP: usize = crate::conditions::LONG_GAP.1 + 1;

#[cfg(test)]
mod tests {
    use super::*;
    use duet_motion::features::JointFeature;
    use glam::Vec3;

    fn walking(frames: usize) -> PairMotion {
        let at = |t: usize, x: f32| {
            vec![JointFeature {
                position: Vec3::new(x, 1.0, t as f32 * 0.1),
                forward: Vec3::Z,
                up: Vec3::Y,
            }]
        };
        PairMotion {
            id: "walk".into(),
            frames: [
                (0..frames).map(|t| at(t, 0.0)).collect(),
                (0..frames).map(|t| at(t, 1.0)).collect(),
            ],
            skeleton: None,
            limbs: Vec::new(),
            bodies: None,
        }
    }

    #[test]
    fn interpolation_of_linear_motion_is_the_truth() {
        let m = walking(200);
        let cond = Condition {
            take: 0,
            start: 20,
            horizon: 120,
            keys: vec![55, 119],
        };
        let truth = truth(&m, &cond);
        let interp = generate(Method::Interpolation, &m, &cond, 20, None).unwrap_or_default();
        assert_eq!(interp[0].len(), 120);
        for c in 0..2 {
            for (a, b) in interp[c].iter().zip(&truth[c]) {
                assert!(a[0].position.distance(b[0].position) < 1e-4);
            }
        }
    }

    #[test]
    fn zero_velocity_holds_then_jumps_to_the_keypose() {
        let m = walking(100);
        let cond = Condition {
            take: 0,
            start: 20,
            horizon: 31,
            keys: vec![30],
        };
        let zero = generate(Method::ZeroVelocity, &m, &cond, 20, None).unwrap_or_default();
        assert_eq!(zero[1].len(), 31);
        // The last known frame (take frame 19) held for 30 frames, then the keypose (20 + 30).
        assert!(zero[1][..30].iter().all(|f| f == &m.frames[1][19]));
        assert_ne!(m.frames[1][50], m.frames[1][19]);
        assert_eq!(zero[1][30], m.frames[1][50]);
    }

    #[test]
    fn a_condition_past_the_take_is_an_error() {
        let m = walking(40);
        let cond = Condition {
            take: 0,
            start: 20,
            horizon: 30,
            keys: vec![30],
        };
        assert!(generate(Method::GroundTruth, &m, &cond, 20, None).is_err());
    }
}
