//! The evaluation report: the paper's columns per method, as Markdown and JSON.

use std::fmt::Write;

use serde::Serialize;

use crate::harness::{INTERACTION, LONG, SHORT};
use crate::methods::Method;
use crate::nets::NetInfo;

/// One row of the table. `None` where a metric does not apply to the method.
#[derive(Clone, Debug, Serialize)]
pub struct MethodScores {
    pub label: String,
    /// "model", "baseline" or "ground truth".
    pub kind: &'static str,
    /// L2P at 30 and 50 frames.
    pub l2p: [Option<f32>; 2],
    /// L2Q at 30 and 50 frames.
    pub l2q: [Option<f32>; 2],
    /// Foot sliding over the first 50 generated frames (m/s).
    pub foot: Option<f32>,
    /// Mean real-probability of the interaction evaluator at 40, 60, 80 frames.
    pub interaction: [Option<f32>; 3],
    /// Mean pairwise joint distance between samples (m) at 30 and 50 frames.
    pub diversity: [Option<f32>; 2],
    /// FID of the motion autoencoder's codes at 100, 150, 200 frames.
    pub fid: [Option<f32>; 3],
    /// 100 x NPSS at 100, 150, 200 frames.
    pub npss: [Option<f32>; 3],
    /// Mean joint distance (m) to the keypose on the frame it is due (50-frame conditions).
    pub keypose_m: Option<f32>,
    /// The largest distance of either character to its keypose there, over every condition.
    pub keypose_worst_m: Option<f32>,
    /// Frames generated until the reach loop declared it reached or gave up (due at frame 51).
    pub keypose_frames: Option<f32>,
    /// Mean joint position error (m) at each generated frame of the long conditions.
    pub error_curve: Vec<f32>,
}

impl MethodScores {
    pub fn new(label: &str, method: Method<'_>) -> Self {
        Self {
            label: label.to_owned(),
            kind: match method {
                Method::Model(_) => "model",
                Method::Interpolation | Method::ZeroVelocity | Method::Linear(_) => "baseline",
                Method::GroundTruth => "ground truth",
            },
            l2p: [None; 2],
            l2q: [None; 2],
            foot: None,
            interaction: [None; 3],
            diversity: [None; 2],
            fid: [None; 3],
            npss: [None; 3],
            keypose_m: None,
            keypose_worst_m: None,
            keypose_frames: None,
            error_curve: Vec::new(),
        }
    }
}

/// A metric network and its check on held-out (test) data.
#[derive(Clone, Debug, Serialize)]
pub struct NetSummary {
    pub net: NetInfo,
    /// Evaluator: mean real-probability of [ground truth, interpolation] test windows.
    /// Autoencoder: [reconstruction MSE of normalised test windows, unused].
    pub held_out: [Option<f32>; 2],
}

#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub dataset: String,
    pub train_takes: Vec<String>,
    pub test_takes: Vec<String>,
    /// Conditions at 30 and 50 frames, and long (200-frame) conditions.
    pub conditions: [usize; 3],
    pub seed: u64,
    pub samples: usize,
    /// Whether generated frames were re-posed through the skeleton before scoring.
    pub reposed: bool,
    pub evaluator: NetSummary,
    pub autoencoder: NetSummary,
    pub methods: Vec<MethodScores>,
}

fn cell(v: Option<f32>, digits: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.digits$}"),
        Some(_) => "NaN".into(),
        None => "-".into(),
    }
}

impl Report {
    /// The row of a method by label.
    pub fn method(&self, label: &str) -> Option<&MethodScores> {
        self.methods.iter().find(|m| m.label == label)
    }

    /// The table and its notes as Markdown.
    pub fn to_markdown(&self) -> String {
        let mut md = String::new();
        let _ = writeln!(
            md,
            "Data set `{}`: test takes {}; {} conditions at {} frames, {} at {}, {} long ({} frames, keyposes every 50-70 frames); seed {}, {} samples per condition for diversity; generated frames scored {}.\n",
            self.dataset,
            self.test_takes.join(", "),
            self.conditions[0],
            SHORT[0],
            self.conditions[1],
            SHORT[1],
            self.conditions[2],
            LONG[2],
            self.seed,
            self.samples,
            if self.reposed {
                "as drawn (rotations through the skeleton; the baselines and the models that chose it on validation with arms and legs reaching their own hands and feet)"
            } else {
                "as the network's own joint positions"
            }
        );
        let _ = writeln!(
            md,
            "| | L2P {} | L2P {} | L2Q {} | L2Q {} | Foot {} | Inter. {} | Inter. {} | Inter. {} | Div. {} | Div. {} | FID {} | FID {} | FID {} | 100xNPSS {} | 100xNPSS {} | 100xNPSS {} | Key err. (m) | Key worst (m) | Key frames |",
            SHORT[0],
            SHORT[1],
            SHORT[0],
            SHORT[1],
            SHORT[1],
            INTERACTION[0],
            INTERACTION[1],
            INTERACTION[2],
            SHORT[0],
            SHORT[1],
            LONG[0],
            LONG[1],
            LONG[2],
            LONG[0],
            LONG[1],
            LONG[2]
        );
        let _ = writeln!(md, "|---{}|", "|---:".repeat(19));
        for m in &self.methods {
            let mut row = format!("| {} ", m.label);
            let cells = [
                cell(m.l2p[0], 3),
                cell(m.l2p[1], 3),
                cell(m.l2q[0], 3),
                cell(m.l2q[1], 3),
                cell(m.foot, 3),
                cell(m.interaction[0], 3),
                cell(m.interaction[1], 3),
                cell(m.interaction[2], 3),
                cell(m.diversity[0], 3),
                cell(m.diversity[1], 3),
                cell(m.fid[0], 3),
                cell(m.fid[1], 3),
                cell(m.fid[2], 3),
                cell(m.npss[0], 3),
                cell(m.npss[1], 3),
                cell(m.npss[2], 3),
                cell(m.keypose_m, 3),
                cell(m.keypose_worst_m, 3),
                cell(m.keypose_frames, 1),
            ];
            for c in cells {
                let _ = write!(row, "| {c} ");
            }
            let _ = writeln!(md, "{row}|");
        }
        md.push('\n');
        if let Some(interp) = self.method("interpolation").and_then(|m| m.l2p[0]) {
            for m in self.methods.iter().filter(|m| m.kind == "model") {
                if let Some(v) = m.l2p[0] {
                    let _ = writeln!(
                        md,
                        "- {}: L2P@30 {:+.1} % against interpolation (goal: -30 % or better).",
                        m.label,
                        100.0 * (v / interp - 1.0)
                    );
                }
            }
        }
        let _ = writeln!(
            md,
            "- Interaction evaluator ({}, {}): held-out mean real-probability {} for the ground truth, {} for interpolation.",
            self.evaluator.net.path.display(),
            if self.evaluator.net.cached {
                "cached"
            } else {
                "trained now"
            },
            cell(self.evaluator.held_out[0], 3),
            cell(self.evaluator.held_out[1], 3)
        );
        let _ = writeln!(
            md,
            "- Motion autoencoder ({}, {}): held-out reconstruction MSE {} (normalised units).",
            self.autoencoder.net.path.display(),
            if self.autoencoder.net.cached {
                "cached"
            } else {
                "trained now"
            },
            cell(self.autoencoder.held_out[0], 3)
        );
        md
    }
}
