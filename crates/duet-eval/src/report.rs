//! The evaluation report: the paper's columns per method, as Markdown and JSON.

use std::fmt::Write;

use serde::Serialize;

use crate::harness::{INTERACTION, LONG, SHORT};
use crate::methods::Method;
use crate::nets::NetInfo;
use crate::penetration::{OVER_M, Penetration};

/// What a model's row without separation adds to its label.
pub const UNSEPARATED_SUFFIX: &str = ", no separation";

/// The label of a model's row streamed without separation ([`Method::Unseparated`]).
pub fn unseparated_label(label: &str) -> String {
    format!("{label}{UNSEPARATED_SUFFIX}")
}

/// One row of the table. `None` where a metric does not apply to the method.
#[derive(Clone, Debug, Serialize)]
pub struct MethodScores {
    pub label: String,
    /// "model", "baseline" or "ground truth".
    pub kind: &'static str,
    /// L2P at 30 and 50 frames as the LaFAN1 benchmark normalises it: each window in the pair's
    /// frame, statistics over the training windows in theirs ([`crate::pair_frame`]). `None`
    /// where no training take holds a window.
    pub l2p_pair: [Option<f32>; 2],
    /// L2P at 30 and 50 frames normalised by world statistics of whole training takes, what the
    /// tables before the pair-frame L2P call "L2P"; `l2p` in the JSON, as it always was.
    #[serde(rename = "l2p")]
    pub l2p_world: [Option<f32>; 2],
    /// Mean joint position error (cm) over the generated frames at 30 and 50 frames.
    pub mpjpe_cm: [Option<f32>; 2],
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
    /// How far the two characters pass into each other over the generated frames of the
    /// 50-frame conditions, the frames L2P 50 and Foot 50 score, as scored (re-posed when the
    /// report is); `None` where the test takes have no body model.
    pub penetration: Option<Penetration>,
}

impl MethodScores {
    pub fn new(label: &str, method: Method<'_>) -> Self {
        Self {
            label: label.to_owned(),
            kind: match method {
                Method::Model(_) | Method::Unseparated(_) => "model",
                Method::Interpolation | Method::ZeroVelocity | Method::Linear(_) => "baseline",
                Method::GroundTruth => "ground truth",
            },
            l2p_pair: [None; 2],
            l2p_world: [None; 2],
            mpjpe_cm: [None; 2],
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
            penetration: None,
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

/// The world-normalised L2P's header (before the pair-frame L2P, the tables' "L2P").
const L2P_WORLD: &str = "L2P world";
/// The joint error's header.
const MPJPE: &str = "MPJPE";
/// The penetration columns' headers.
const PEN_MEAN: &str = "Pen. (cm)";
const PEN_OVER: &str = "Pen. >3cm (%)";
const PEN_BEYOND: &str = "Pen. beyond GT (cm)";
const PEN_BEYOND_OVER: &str = ">3cm beyond GT (%)";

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
            "| | L2P {} | L2P {} | {L2P_WORLD} {} | {L2P_WORLD} {} | {MPJPE} {} (cm) | {MPJPE} {} (cm) | L2Q {} | L2Q {} | Foot {} | Inter. {} | Inter. {} | Inter. {} | Div. {} | Div. {} | FID {} | FID {} | FID {} | 100xNPSS {} | 100xNPSS {} | 100xNPSS {} | Key err. (m) | Key worst (m) | Key frames | {PEN_MEAN} | {PEN_OVER} | {PEN_BEYOND} | {PEN_BEYOND_OVER} |",
            SHORT[0],
            SHORT[1],
            SHORT[0],
            SHORT[1],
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
        let _ = writeln!(md, "|---{}|", "|---:".repeat(27));
        for m in &self.methods {
            let mut row = format!("| {} ", m.label);
            let cells = [
                cell(m.l2p_pair[0], 3),
                cell(m.l2p_pair[1], 3),
                cell(m.l2p_world[0], 3),
                cell(m.l2p_world[1], 3),
                cell(m.mpjpe_cm[0], 2),
                cell(m.mpjpe_cm[1], 2),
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
                cell(m.penetration.map(|p| p.mean_cm), 2),
                cell(m.penetration.map(|p| p.over_pct), 2),
                cell(m.penetration.map(|p| p.beyond_truth_cm), 2),
                cell(m.penetration.map(|p| p.beyond_truth_over_pct), 2),
            ];
            for c in cells {
                let _ = write!(row, "| {c} ");
            }
            let _ = writeln!(md, "{row}|");
        }
        md.push('\n');
        if let Some(interp) = self.method("interpolation") {
            for m in self.methods.iter().filter(|m| m.kind == "model") {
                let against = |v: Option<f32>, i: Option<f32>| {
                    v.zip(i)
                        .map(|(v, i)| format!("{:+.1} %", 100.0 * (v / i - 1.0)))
                };
                let pair = against(m.l2p_pair[0], interp.l2p_pair[0]);
                if let Some(world) = against(m.l2p_world[0], interp.l2p_world[0]) {
                    let _ = writeln!(
                        md,
                        "- {}: {L2P_WORLD}@30 {world} against interpolation (goal: -30 % or better){}.",
                        m.label,
                        pair.map(|p| format!("; L2P@30 {p}")).unwrap_or_default()
                    );
                }
            }
        }
        if let Some(frames) = self
            .methods
            .iter()
            .find_map(|m| m.penetration.map(|p| p.frames))
        {
            let _ = writeln!(
                md,
                "- Penetration: the deepest overlap between the two characters' capsule bodies (each on its own skeleton) on each of the {frames} generated frames of the {}-frame conditions, the frames L2P {} and Foot {} score, as scored; {PEN_MEAN} is its mean, {PEN_OVER} the share of frames over {:.0} cm; the last two count only what a frame overlaps beyond the ground truth on the same frame, max(0, depth - truth's depth).",
                SHORT[1],
                SHORT[1],
                SHORT[1],
                100.0 * OVER_M
            );
        }
        for m in self.methods.iter().filter(|m| m.kind == "model") {
            let Some(raw) = self.method(&unseparated_label(&m.label)) else {
                continue;
            };
            let change = |a: Option<f32>, b: Option<f32>| match (a, b) {
                (Some(a), Some(b)) if b != 0.0 => format!("{:+.2} %", 100.0 * (a / b - 1.0)),
                _ => "-".to_owned(),
            };
            let beyond = |m: &MethodScores| cell(m.penetration.map(|p| p.beyond_truth_over_pct), 2);
            let _ = writeln!(
                md,
                "- {} against {}: {L2P_WORLD}@{} {}, Foot@{} {} against {}, frames over {:.0} cm beyond the ground truth {} % against {} %.",
                m.label,
                raw.label,
                SHORT[0],
                change(m.l2p_world[0], raw.l2p_world[0]),
                SHORT[1],
                cell(m.foot, 3),
                cell(raw.foot, 3),
                100.0 * OVER_M,
                beyond(m),
                beyond(raw)
            );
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

#[cfg(test)]
mod tests {
    use super::*;

    fn net() -> NetSummary {
        NetSummary {
            net: NetInfo {
                path: "net.safetensors".into(),
                cached: true,
                key: "key".into(),
                final_loss: None,
            },
            held_out: [Some(0.5), None],
        }
    }

    fn report(methods: Vec<MethodScores>) -> Report {
        Report {
            dataset: "test".into(),
            train_takes: vec!["01".into()],
            test_takes: vec!["02".into()],
            conditions: [1, 1, 1],
            seed: 0,
            samples: 2,
            reposed: true,
            evaluator: net(),
            autoencoder: net(),
            methods,
        }
    }

    /// The cells of the table row whose label is `label`, and the header's, by column name.
    fn column(md: &str, label: &str, name: &str) -> Option<String> {
        let split = |line: &str| -> Vec<String> {
            line.trim()
                .trim_matches('|')
                .split('|')
                .map(|c| c.trim().to_owned())
                .collect()
        };
        let header = split(md.lines().find(|l| l.starts_with("| | L2P"))?);
        let row = split(md.lines().find(|l| l.starts_with(&format!("| {label} ")))?);
        assert_eq!(header.len(), row.len(), "{md}");
        let at = header.iter().position(|h| h == name)?;
        row.get(at).cloned()
    }

    #[test]
    fn every_row_shows_its_penetration_columns() {
        let mut model = MethodScores::new("model", Method::GroundTruth);
        model.kind = "model";
        model.l2p_world = [Some(2.0), Some(3.0)];
        model.penetration = Some(Penetration {
            mean_cm: 1.25,
            over_pct: 4.5,
            beyond_truth_cm: 0.75,
            beyond_truth_over_pct: 0.5,
            frames: 100,
        });
        let mut raw = MethodScores::new(&unseparated_label("model"), Method::GroundTruth);
        raw.kind = "model";
        raw.l2p_world = [Some(2.02), Some(3.0)];
        raw.penetration = Some(Penetration {
            mean_cm: 3.0,
            over_pct: 20.0,
            beyond_truth_cm: 2.5,
            beyond_truth_over_pct: 12.0,
            frames: 100,
        });
        let mut truth = MethodScores::new("ground truth", Method::GroundTruth);
        truth.penetration = Some(Penetration {
            mean_cm: 0.5,
            over_pct: 1.0,
            beyond_truth_cm: 0.0,
            beyond_truth_over_pct: 0.0,
            frames: 100,
        });
        let md = report(vec![model, raw, truth]).to_markdown();
        let get = |label: &str, name: &str| column(&md, label, name).unwrap_or_default();
        assert_eq!(get("model", PEN_MEAN), "1.25", "{md}");
        assert_eq!(get("model", PEN_OVER), "4.50", "{md}");
        assert_eq!(get("model", PEN_BEYOND), "0.75", "{md}");
        assert_eq!(get("model", PEN_BEYOND_OVER), "0.50", "{md}");
        assert_eq!(
            get("model, no separation", PEN_BEYOND_OVER),
            "12.00",
            "{md}"
        );
        assert_eq!(get("ground truth", PEN_MEAN), "0.50", "{md}");
        assert_eq!(get("ground truth", PEN_BEYOND), "0.00", "{md}");
        // The separated row is set against its row without separation in the notes.
        assert!(
            md.contains("- model against model, no separation: L2P world@30 -0.99 %"),
            "{md}"
        );
        assert!(md.contains("0.50 % against 12.00 %"), "{md}");
        // And in the JSON.
        let json = serde_json::to_value(report(vec![MethodScores {
            penetration: Some(Penetration {
                mean_cm: 1.0,
                over_pct: 2.0,
                beyond_truth_cm: 3.0,
                beyond_truth_over_pct: 4.0,
                frames: 5,
            }),
            ..MethodScores::new("x", Method::GroundTruth)
        }]))
        .unwrap();
        assert_eq!(
            json["methods"][0]["penetration"]["beyond_truth_over_pct"],
            4.0
        );
    }

    #[test]
    fn every_row_shows_both_l2ps_and_the_joint_error() {
        let mut model = MethodScores::new("model", Method::GroundTruth);
        model.kind = "model";
        model.l2p_pair = [Some(0.5), Some(0.75)];
        model.l2p_world = [Some(2.0), Some(3.0)];
        model.mpjpe_cm = [Some(4.125), Some(6.5)];
        let mut interp = MethodScores::new("interpolation", Method::Interpolation);
        interp.l2p_pair = [Some(1.0), Some(1.5)];
        interp.l2p_world = [Some(4.0), Some(6.0)];
        interp.mpjpe_cm = [Some(8.0), Some(12.0)];
        let mut truth = MethodScores::new("ground truth", Method::GroundTruth);
        truth.l2p_pair = [Some(0.0); 2];
        truth.l2p_world = [Some(0.0); 2];
        truth.mpjpe_cm = [Some(0.0); 2];
        let md = report(vec![model, interp, truth]).to_markdown();
        let get = |label: &str, name: &str| column(&md, label, name).unwrap_or_default();
        assert_eq!(get("model", "L2P 30"), "0.500", "{md}");
        assert_eq!(get("model", "L2P 50"), "0.750", "{md}");
        assert_eq!(get("model", "L2P world 30"), "2.000", "{md}");
        assert_eq!(get("model", "L2P world 50"), "3.000", "{md}");
        assert_eq!(get("model", "MPJPE 30 (cm)"), "4.12", "{md}");
        assert_eq!(get("interpolation", "MPJPE 50 (cm)"), "12.00", "{md}");
        assert_eq!(get("ground truth", "MPJPE 30 (cm)"), "0.00", "{md}");
        assert_eq!(get("ground truth", "L2P 30"), "0.000", "{md}");
        assert!(
            md.contains("- model: L2P world@30 -50.0 % against interpolation (goal: -30 % or better); L2P@30 -50.0 %."),
            "{md}"
        );
        // The JSON keeps `l2p` for the world figure, as earlier reports wrote it.
        let json = serde_json::to_value(report(vec![MethodScores {
            l2p_pair: [Some(1.0), Some(2.0)],
            l2p_world: [Some(3.0), Some(4.0)],
            mpjpe_cm: [Some(5.0), Some(6.0)],
            ..MethodScores::new("x", Method::GroundTruth)
        }]))
        .unwrap();
        let row = &json["methods"][0];
        assert_eq!(row["l2p"][0], 3.0);
        assert_eq!(row["l2p_pair"][1], 2.0);
        assert_eq!(row["mpjpe_cm"][1], 6.0);
    }

    #[test]
    fn a_row_without_bodies_shows_dashes() {
        let md = report(vec![MethodScores::new(
            "interpolation",
            Method::Interpolation,
        )])
        .to_markdown();
        assert_eq!(
            column(&md, "interpolation", PEN_MEAN).as_deref(),
            Some("-"),
            "{md}"
        );
        assert!(!md.contains("- Penetration:"), "{md}");
    }
}
