//! How a model's output is best drawn, chosen on the validation takes.
//!
//! A network predicts each joint's position and rotation; the editor and BVH export draw a
//! frame from the rotations through the skeleton, and may also turn the arms and legs to reach
//! the network's own hand and foot positions (`duet_motion::reach`). Which of the two is closer
//! to the data depends on the model: a model whose positions are better than its rotations
//! gains from reaching, one whose rotations are better loses. [`score_drawings`] in-betweens
//! the 30- and 50-frame conditions of the given takes (the split's validation takes, never the
//! test takes) once and scores L2P both ways; the checkpoint keeps the better one
//! (`ModelConfig::reach_limbs`).

use duet_motion::metrics::l2p;
use duet_nn::infer::Inbetweener;

use crate::EvalError;
use crate::conditions;
use crate::harness::SHORT;
use crate::methods::{Method, generate, truth};
use crate::motion::{PairMotion, position_stats, positions, repose};

/// L2P at 30 and 50 frames of one model drawn from rotations alone and with reaching limbs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DrawingScores {
    pub rotations: [f32; 2],
    pub reach: [f32; 2],
    /// Conditions scored at each horizon.
    pub conditions: [usize; 2],
}

impl DrawingScores {
    /// Whether reaching limbs is closer to the data, on the mean of the two horizons.
    pub fn prefers_reach(&self) -> bool {
        self.reach.iter().sum::<f32>() < self.rotations.iter().sum::<f32>()
    }
}

/// Scores `model` on `takes` (L2P normalised by `train`'s statistics, as `duet eval` does),
/// a condition every `stride` frames after `context` frames of ground truth.
pub fn score_drawings(
    model: &Inbetweener,
    train: &[PairMotion],
    takes: &[PairMotion],
    context: usize,
    stride: usize,
) -> Result<DrawingScores, EvalError> {
    let stats = position_stats(train)?;
    let mut scores = DrawingScores {
        rotations: [0.0; 2],
        reach: [0.0; 2],
        conditions: [0; 2],
    };
    for (h, &horizon) in SHORT.iter().enumerate() {
        let conds = conditions::short(takes, context, horizon, stride);
        if conds.is_empty() {
            return Err(EvalError::Input(format!(
                "the takes are too short for a {horizon}-frame condition after {context} frames"
            )));
        }
        let (mut rotations, mut reach, mut truths) = (Vec::new(), Vec::new(), Vec::new());
        for cond in &conds {
            let motion = &takes[cond.take];
            let Some(skeleton) = &motion.skeleton else {
                return Err(EvalError::Input(format!(
                    "take {} has no skeleton to draw through",
                    motion.id
                )));
            };
            let generated = generate(Method::Model(model), motion, cond, context, None)?;
            let t = truth(motion, cond);
            for c in 0..2 {
                rotations.push(positions(&repose(skeleton, &[], &generated[c])));
                reach.push(positions(&repose(skeleton, &motion.limbs, &generated[c])));
                truths.push(positions(&t[c]));
            }
        }
        scores.rotations[h] = l2p(&rotations, &truths, &stats)?;
        scores.reach[h] = l2p(&reach, &truths, &stats)?;
        scores.conditions[h] = conds.len();
    }
    Ok(scores)
}
