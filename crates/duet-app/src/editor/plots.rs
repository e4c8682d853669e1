//! The plots under the timeline: each character's distance to its next keypose over time, the
//! distances of key joint pairs between the characters (fists to heads, hand to hand), and how
//! deep the two bodies overlap.

use duet_data::BodyParts;
use duet_motion::Skeleton;
use duet_motion::features::JointFeature;
use duet_motion::separation::Bodies;
use egui_plot::{Legend, Line, Plot, PlotPoints, VLine};

use super::rig::egui_color;

type Frame = Vec<JointFeature>;

/// Mean distance (m) between corresponding joints of two frames; `None` when they do not match.
pub fn mean_joint_distance(a: &[JointFeature], b: &[JointFeature]) -> Option<f32> {
    if a.len() != b.len() || a.is_empty() {
        return None;
    }
    let sum: f32 = a
        .iter()
        .zip(b)
        .map(|(p, q)| p.position.distance(q.position))
        .sum();
    Some(sum / a.len() as f32)
}

/// For each generated frame (index i is frame i + 1 after the history), each character's mean
/// joint distance to the next keypose at or after it; `keys` are (frame, poses) in order.
pub fn key_distances(frames: &[Vec<Frame>; 2], keys: &[(usize, [Frame; 2])]) -> [Vec<[f64; 2]>; 2] {
    [0, 1].map(|c| {
        frames[c]
            .iter()
            .enumerate()
            .filter_map(|(i, frame)| {
                let t = i + 1;
                let (_, poses) = keys.iter().find(|(k, _)| *k >= t)?;
                mean_joint_distance(frame, &poses[c]).map(|d| [t as f64, f64::from(d)])
            })
            .collect()
    })
}

/// The smallest distance between any joint of `from` in frame `a` and any joint of `to` in `b`.
fn nearest(a: &[JointFeature], from: &[usize], b: &[JointFeature], to: &[usize]) -> Option<f32> {
    let mut best: Option<f32> = None;
    for &i in from {
        for &j in to {
            if let (Some(p), Some(q)) = (a.get(i), b.get(j)) {
                let d = p.position.distance(q.position);
                best = Some(best.map_or(d, |b: f32| b.min(d)));
            }
        }
    }
    best
}

/// The joint pairs plotted: A's fists to B's head, B's fists to A's head, hand to hand.
pub fn pair_distances(frames: &[Vec<Frame>; 2], parts: &BodyParts) -> Vec<(String, Vec<[f64; 2]>)> {
    let head = &parts.head[..parts.head.len().min(1)];
    let hands = &parts.hands;
    let series = |f: &dyn Fn(&Frame, &Frame) -> Option<f32>| -> Vec<[f64; 2]> {
        frames[0]
            .iter()
            .zip(&frames[1])
            .enumerate()
            .filter_map(|(i, (a, b))| f(a, b).map(|d| [(i + 1) as f64, f64::from(d)]))
            .collect()
    };
    vec![
        (
            "A fists to B head".to_owned(),
            series(&|a, b| nearest(a, hands, b, head)),
        ),
        (
            "B fists to A head".to_owned(),
            series(&|a, b| nearest(b, hands, a, head)),
        ),
        (
            "hand to hand".to_owned(),
            series(&|a, b| nearest(a, hands, b, hands)),
        ),
    ]
}

/// For each generated frame (index i is frame i + 1 after the history), the deepest overlap
/// between the two characters' bodies (cm, 0 where they are apart): the capsules of
/// `skeleton`, the model's full skeleton, for frames of its joints `joints` (the joint map's
/// indices), as separation sees them.
pub fn overlaps(frames: &[Vec<Frame>; 2], skeleton: &Skeleton, joints: &[usize]) -> Vec<[f64; 2]> {
    let bodies = Bodies::new(skeleton, joints);
    frames[0]
        .iter()
        .zip(&frames[1])
        .enumerate()
        .map(|(i, (a, b))| {
            [
                (i + 1) as f64,
                100.0 * f64::from(bodies.penetration([a, b])),
            ]
        })
        .collect()
}

/// The plotted series of one state of the motion, recomputed when the motion changes.
#[derive(Debug, Default)]
pub struct PlotData {
    /// (revision, generated frames) the data was computed for.
    pub computed_for: Option<(u64, usize)>,
    pub key_distance: [Vec<[f64; 2]>; 2],
    pub pairs: Vec<(String, Vec<[f64; 2]>)>,
    /// The deepest overlap between the two bodies per frame (cm), see [`overlaps`].
    pub overlap: Vec<[f64; 2]>,
}

/// Draws the three plots side by side, with the playhead as a vertical line.
pub fn show(ui: &mut egui::Ui, data: &PlotData, playhead: f32) {
    let height = ui.available_height().max(80.0);
    let width = (ui.available_width() - 2.0 * ui.spacing().item_spacing.x) / 3.0;
    ui.horizontal(|ui| {
        ui.vertical(|ui| {
            ui.label("distance to the next keypose (m)").on_hover_text(
                "for each character, the mean distance of its joints from the pose of its next \
                 keypose: it falls to 0 on each keypose's frame",
            );
            Plot::new("key distance")
                .width(width)
                .height(height - 24.0)
                .legend(Legend::default())
                .allow_scroll(false)
                .show(ui, |plot| {
                    for (c, name) in ["A", "B"].iter().enumerate() {
                        plot.line(
                            Line::new(*name, PlotPoints::from(data.key_distance[c].clone()))
                                .color(egui_color(duet_render::colors::character(c, true))),
                        );
                    }
                    plot.vline(VLine::new("playhead", f64::from(playhead)));
                });
        });
        ui.vertical(|ui| {
            ui.label("joint pair distances (m)").on_hover_text(
                "how close the characters come: A's nearer fist to B's head, B's nearer fist to \
                 A's head, and the nearest pair of hands",
            );
            Plot::new("pair distance")
                .width(width)
                .height(height - 24.0)
                .legend(Legend::default())
                .allow_scroll(false)
                .show(ui, |plot| {
                    for (name, points) in &data.pairs {
                        plot.line(Line::new(name.as_str(), PlotPoints::from(points.clone())));
                    }
                    plot.vline(VLine::new("playhead", f64::from(playhead)));
                });
        });
        ui.vertical(|ui| {
            ui.label("overlap between the bodies (cm)").on_hover_text(
                "how deep the two bodies pass into each other on each frame (0 when apart), \
                 measured on the capsules Separate bodies uses",
            );
            Plot::new("overlap")
                .width(width)
                .height(height - 24.0)
                .legend(Legend::default())
                .allow_scroll(false)
                .include_y(0.0)
                .show(ui, |plot| {
                    plot.line(Line::new(
                        "deepest overlap",
                        PlotPoints::from(data.overlap.clone()),
                    ));
                    plot.vline(VLine::new("playhead", f64::from(playhead)));
                });
        });
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    fn frame(points: &[[f32; 3]]) -> Frame {
        points
            .iter()
            .map(|p| JointFeature {
                position: Vec3::from(*p),
                forward: Vec3::Z,
                up: Vec3::Y,
            })
            .collect()
    }

    #[test]
    fn key_distance_measures_to_the_next_keypose_and_stops_after_the_last() {
        let key = frame(&[[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
        let frames = [
            vec![
                frame(&[[1.0, 0.0, 0.0], [1.0, 1.0, 0.0]]),
                key.clone(),
                key.clone(),
            ],
            vec![key.clone(), key.clone(), key.clone()],
        ];
        let keys = vec![(2, [key.clone(), key.clone()])];
        let [a, b] = key_distances(&frames, &keys);
        // Frames 1 and 2 have a next keypose (at 2); frame 3 is past the last.
        assert_eq!(a, vec![[1.0, 1.0], [2.0, 0.0]]);
        assert_eq!(b, vec![[1.0, 0.0], [2.0, 0.0]]);
        assert_eq!(mean_joint_distance(&key, &key[..1]), None);
    }

    #[test]
    fn overlap_is_plotted_per_frame_in_centimetres() {
        let skeleton = Skeleton::new(vec![
            duet_motion::Joint::new("Hips", None, Vec3::new(0.0, 1.0, 0.0)),
            duet_motion::Joint::new("Spine", Some(0), Vec3::new(0.0, 0.2, 0.0)),
            duet_motion::Joint::new("Neck", Some(1), Vec3::new(0.0, 0.4, 0.0)),
            duet_motion::Joint::new("Head", Some(2), Vec3::new(0.0, 0.1, 0.0)),
        ])
        .unwrap();
        let joints: Vec<usize> = (0..skeleton.len()).collect();
        let rest = skeleton.world_positions(&skeleton.rest_pose());
        let at = |x: f32| -> Frame {
            let points: Vec<[f32; 3]> = rest.iter().map(|p| [p.x + x, p.y, p.z]).collect();
            frame(&points)
        };
        let frames = [vec![at(0.0), at(0.0)], vec![at(2.0), at(0.05)]];
        let series = overlaps(&frames, &skeleton, &joints);
        let bodies = Bodies::new(&skeleton, &joints);
        let deep = f64::from(bodies.penetration([&frames[0][1], &frames[1][1]]));
        assert_eq!(series.len(), 2);
        assert_eq!(series[0], [1.0, 0.0]);
        assert!(deep > 0.05, "{deep}");
        assert!((series[1][1] - 100.0 * deep).abs() < 1e-6, "{series:?}");
        assert_eq!(series[1][0], 2.0);
    }

    #[test]
    fn pair_distances_take_the_nearest_fist() {
        // Joints: 0 head, 1 left hand, 2 right hand.
        let parts = BodyParts {
            hands: vec![1, 2],
            feet: vec![],
            head: vec![0],
            torso: vec![],
        };
        let a = frame(&[[0.0, 1.7, 0.0], [0.5, 1.5, 0.0], [2.0, 1.5, 0.0]]);
        let b = frame(&[[2.5, 1.7, 0.0], [3.0, 1.0, 0.0], [1.0, 1.5, 0.0]]);
        let series = pair_distances(&[vec![a], vec![b]], &parts);
        let value = |k: usize| series[k].1[0][1] as f32;
        assert!((value(0) - Vec3::new(0.5, 0.2, 0.0).length()).abs() < 1e-5);
        assert!((value(1) - Vec3::new(1.0, 0.2, 0.0).length()).abs() < 1e-5);
        assert!((value(2) - 0.5).abs() < 1e-5);
    }
}
