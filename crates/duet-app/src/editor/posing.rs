//! Posing the selected keypose joint by joint: a joint list, three rings about the selected
//! joint's local axes in the viewport (see [`super::gizmo::JointRings`]), numeric turns about
//! each axis, and pose tools (mirror, copy to the other character, swap, reset a joint, reset
//! the keypose, and Add contact, which holds the selected hand, foot or head to the partner:
//! see [`super::contacts`]). Every gesture works on the keypose as shown
//! ([`SceneDoc::keypose_world`]) and hands the result back through [`SceneEdit::SetPose`],
//! which stores it before the keypose's root edit: the editor never converts between the two
//! itself. Each gesture is one undo step and one new in-betweening request.
//!
//! [`SceneDoc::keypose_world`]: duet_engine::scene::SceneDoc::keypose_world

use duet_engine::partner::{PartnerIndex, Suggestion};
use duet_engine::posing;
use duet_engine::scene::{SceneEdit, Who};
use duet_motion::features::{Frame, JointFeature};
use egui::{DragValue, Ui};

use super::app::EditorApp;
use super::dataset::DatasetSource;
use super::gizmo::JointRings;

/// The transient values of the "Turn" fields while one is dragged, and the pose an IK drag
/// started from (every step solves from it, so steps do not pile up rounding).
#[derive(Clone, Debug, Default)]
pub struct PosingFields {
    turn: [f32; 3],
    ik: Option<IkStart>,
}

#[derive(Clone, Debug)]
struct IkStart {
    key: usize,
    character: usize,
    /// The pose as shown when the drag started.
    pose: Frame,
}

/// How close (in points) a click must come to a joint to pick it.
pub const PICK_POINTS: f32 = 12.0;

/// The ankles: the feet joints whose parent is not a foot joint (toes hang below them).
fn ankles(map: &duet_data::JointMap) -> impl Iterator<Item = usize> + '_ {
    map.parts
        .feet
        .iter()
        .copied()
        .filter(|&f| map.parents[f].is_none_or(|p| !map.parts.feet.contains(&p)))
}

impl EditorApp {
    /// The character posing acts on: A or B, not both.
    fn posed_character(&self) -> Option<usize> {
        match self.selection.who {
            Who::A => Some(0),
            Who::B => Some(1),
            Who::Both => None,
        }
    }

    /// What posing acts on: the loaded model's rig, the selected keypose and the character.
    fn posed(&self) -> Option<(&super::rig::ModelRig, usize, usize)> {
        Some((
            self.rig.as_ref()?,
            self.selection.key?,
            self.posed_character()?,
        ))
    }

    /// The selected joint's rings, in the world as the keypose is drawn.
    pub(super) fn joint_rings(&self) -> Option<JointRings> {
        self.rig.as_ref()?;
        let (key, joint, c) = (
            self.selection.key?,
            self.selection.joint?,
            self.posed_character()?,
        );
        let world = self.doc.scene().keypose_world(key, c);
        let feature = world.get(joint)?;
        let axes = posing::local_axes(feature);
        let rings = JointRings {
            centre: feature.position,
            axes: [axes.x_axis, axes.y_axis, axes.z_axis],
        };
        (rings.centre.is_finite() && rings.axes.iter().all(|a| a.is_finite())).then_some(rings)
    }

    /// The IK handles of the posed character: its hands, its ankles and its hips, with their
    /// world positions as drawn.
    pub(super) fn effectors(&self) -> Vec<(usize, glam::Vec3)> {
        let Some((rig, key, c)) = self.posed() else {
            return Vec::new();
        };
        let map = &rig.map;
        let world = self.doc.scene().keypose_world(key, c);
        map.parts
            .hands
            .iter()
            .copied()
            .chain(ankles(map))
            .chain(map.parts.head.first().copied())
            .chain([map.body.hips])
            .filter_map(|j| Some((j, world.get(j)?.position)))
            .collect()
    }

    /// Selects the posed character's joint nearest `pixel` on the selected keypose (within
    /// [`PICK_POINTS`]), or clears the joint when none is near.
    pub(super) fn pick_joint(&mut self, pixel: glam::Vec2, size: glam::Vec2) {
        let Some((_, key, c)) = self.posed() else {
            return;
        };
        let world = self.doc.scene().keypose_world(key, c);
        let nearest = world
            .iter()
            .enumerate()
            .filter_map(|(j, f)| {
                Some((j, self.camera().project(f.position, size)?.distance(pixel)))
            })
            .filter(|(_, d)| *d <= PICK_POINTS)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(j, _)| j);
        self.selection.joint = nearest;
    }

    /// Remembers the pose an IK drag starts from.
    pub(super) fn start_ik(&mut self) {
        let (Some(key), Some(c)) = (self.selection.key, self.posed_character()) else {
            return;
        };
        let pose = self.doc.scene().keypose_world(key, c);
        if pose.is_empty() {
            return;
        }
        self.posing.ik = Some(IkStart {
            key,
            character: c,
            pose,
        });
    }

    pub(super) fn end_ik(&mut self) {
        self.posing.ik = None;
    }

    /// One step of an IK drag: `joint` (a hand, an ankle, the hips) to `target` (world).
    pub(super) fn drag_ik(&mut self, joint: usize, target: glam::Vec3) {
        let (Some(rig), Some(start)) = (self.rig.as_ref(), self.posing.ik.clone()) else {
            return;
        };
        let map = &rig.map;
        let head = map.parts.head.first().copied();
        let posed = if Some(joint) == head {
            // The head is aimed by its neck: the neck turns so the head points at the mouse.
            let Some(neck) = map.parents[joint] else {
                return;
            };
            posing::aim(&start.pose, &map.parents, neck, joint, target)
        } else if joint == map.body.hips {
            let legs: Vec<posing::Chain> = ankles(map)
                .filter_map(|f| posing::Chain::ending_at(&map.parents, f))
                .collect();
            let delta = target - start.pose[joint].position;
            posing::move_hips_with_feet_pinned(&start.pose, &map.parents, &legs, delta)
        } else {
            let Some(chain) = posing::Chain::ending_at(&map.parents, joint) else {
                return;
            };
            posing::two_bone_ik(&start.pose, &map.parents, chain, target)
        };
        self.set_pose(start.key, start.character, &posed);
    }

    /// Keypose `key`'s pose of character `c` as shown; `None` when there is no such keypose.
    fn shown_pose(&self, key: usize, c: usize) -> Option<Frame> {
        let pose = self.doc.scene().keypose_world(key, c);
        (!pose.is_empty()).then_some(pose)
    }

    /// Gives character `c` of keypose `key` the pose `pose`, as shown: one edit.
    fn set_pose(&mut self, key: usize, c: usize, pose: &[JointFeature]) {
        self.edit(SceneEdit::SetPose {
            key,
            character: c,
            pose: pose.to_vec(),
        });
    }

    /// Changes the selected joint of the pose as shown with `change` (pose, parents, joint) and
    /// keeps the result when it differs: one edit.
    fn change_selected_joint(
        &mut self,
        change: impl FnOnce(&[JointFeature], &[Option<usize>], usize) -> Frame,
    ) {
        let (Some(key), Some(joint), Some(c)) = (
            self.selection.key,
            self.selection.joint,
            self.posed_character(),
        ) else {
            return;
        };
        let (Some(parents), Some(pose)) = (
            self.rig.as_ref().map(|r| r.map.parents.clone()),
            self.shown_pose(key, c),
        ) else {
            return;
        };
        let posed = change(&pose, &parents, joint);
        if posed != pose {
            self.set_pose(key, c, &posed);
        }
    }

    /// Turns the selected joint by `degrees` about its local axis (0 X, 1 Y, 2 Z).
    pub(super) fn turn_joint(&mut self, axis: usize, degrees: f32) {
        self.change_selected_joint(|pose, parents, joint| {
            posing::rotate_about_local_axis(pose, parents, joint, axis, degrees)
        });
    }

    /// Turns the selected joint freely by the world rotation `rotation` (the ball between the
    /// rings).
    pub(super) fn turn_joint_freely(&mut self, rotation: glam::Quat) {
        self.change_selected_joint(|pose, parents, joint| {
            posing::rotate_subtree(pose, parents, joint, rotation)
        });
    }

    /// Mirrors the selected character's pose left to right, in place.
    fn mirror_pose(&mut self) {
        let Some((rig, key, c)) = self.posed() else {
            return;
        };
        let (map, body) = (posing::mirror_map(&self.doc.scene().joints), rig.map.body);
        if let Some(pose) = self.shown_pose(key, c) {
            let mirrored = posing::mirror(&pose, &map, &body);
            self.set_pose(key, c, &mirrored);
        }
    }

    /// Gives the other character the selected one's pose, placed at the other's root. With
    /// `swap`, the two trade poses, each staying where it stands.
    fn copy_pose(&mut self, swap: bool) {
        let Some((rig, key, c)) = self.posed() else {
            return;
        };
        let body = rig.map.body;
        let scene = self.doc.scene();
        let shown = [0, 1].map(|i| scene.keypose_world(key, i));
        let other = 1 - c;
        let mut poses = vec![(other, posing::place_on(&shown[c], &shown[other], &body))];
        if swap {
            poses.push((c, posing::place_on(&shown[other], &shown[c], &body)));
        }
        self.doc.begin_gesture();
        for (i, pose) in poses {
            self.set_pose(key, i, &pose);
        }
        self.doc.end_gesture();
    }

    /// Gives the selected joint back its captured rotation relative to its parent.
    fn reset_joint(&mut self) {
        let (Some((rig, key, c)), Some(joint)) = (self.posed(), self.selection.joint) else {
            return;
        };
        let parents = rig.map.parents.clone();
        let reference = self.doc.scene().captured_world(key, c);
        if let Some(pose) = self.shown_pose(key, c) {
            let reset = posing::reset_joint(&pose, &reference, &parents, joint);
            if reset != pose {
                self.set_pose(key, c, &reset);
            }
        }
    }

    pub(super) fn posing_section(&mut self, ui: &mut Ui) {
        ui.strong("Pose");
        let Some(key) = self.selection.key else {
            return;
        };
        if self.posed_character().is_none() {
            ui.weak("choose A or B to pose a joint");
            return;
        }
        let names = self.doc.scene().joints.clone();
        ui.horizontal(|ui| {
            let label = ui
                .label("Joint")
                .on_hover_text("the joint to turn; or click it on the selected keypose");
            let shown = self
                .selection
                .joint
                .and_then(|j| names.get(j))
                .map_or("none", String::as_str);
            egui::ComboBox::from_id_salt("posed joint")
                .selected_text(shown)
                .show_ui(ui, |ui| {
                    ui.selectable_value(&mut self.selection.joint, None, "none");
                    for (j, name) in names.iter().enumerate() {
                        ui.selectable_value(&mut self.selection.joint, Some(j), name);
                    }
                })
                .response
                .labelled_by(label.id);
        });
        if self.selection.joint.is_some() {
            ui.horizontal(|ui| {
                for axis in 0..3 {
                    let label = ui.label(format!("Turn {}", ["X", "Y", "Z"][axis]));
                    let before = self.posing.turn[axis];
                    let response = ui
                        .add(
                            DragValue::new(&mut self.posing.turn[axis])
                                .speed(0.5)
                                .suffix("°")
                                .max_decimals(1),
                        )
                        .labelled_by(label.id)
                        .on_hover_text(
                            "drag or type to turn the joint about its own axis (X red, Y green, \
                             Z blue); its children turn with it",
                        );
                    if response.drag_started() {
                        self.doc.begin_gesture();
                    }
                    let delta = self.posing.turn[axis] - before;
                    if response.changed() && delta != 0.0 {
                        if !response.dragged() {
                            // A typed value is a gesture of its own.
                            self.doc.begin_gesture();
                            self.turn_joint(axis, delta);
                            self.doc.end_gesture();
                            self.posing.turn[axis] = 0.0;
                        } else {
                            self.turn_joint(axis, delta);
                        }
                    }
                    if response.drag_stopped() {
                        self.doc.end_gesture();
                        self.posing.turn[axis] = 0.0;
                    }
                }
            });
        }
        ui.horizontal_wrapped(|ui| {
            if ui
                .button("Mirror")
                .on_hover_text("reflect this character's pose left to right across its own body")
                .clicked()
            {
                self.mirror_pose();
            }
            let other = if self.selection.who == Who::A {
                "Copy to B"
            } else {
                "Copy to A"
            };
            if ui
                .button(other)
                .on_hover_text("give the other character this pose, where it stands")
                .clicked()
            {
                self.copy_pose(false);
            }
            if ui
                .button("Swap A and B")
                .on_hover_text("the two characters trade poses, each staying where it stands")
                .clicked()
            {
                self.copy_pose(true);
            }
            if ui
                .add_enabled(
                    self.selection.joint.is_some(),
                    egui::Button::new("Reset joint"),
                )
                .on_hover_text("give the joint back the rotation it had when the keypose was made")
                .clicked()
            {
                self.reset_joint();
            }
            let posed = self
                .doc
                .scene()
                .keyposes
                .get(key)
                .is_some_and(|k| k.captured.is_some());
            if ui
                .add_enabled(posed, egui::Button::new("Reset pose"))
                .on_hover_text("the whole keypose back as it was made, before any posing")
                .clicked()
            {
                self.edit(SceneEdit::ResetPoses { key });
            }
            self.add_contact_button(ui);
        });
    }
}

/// The partner-suggestion index (built on a thread of its own when the editor starts) and the
/// last query's answers.
#[derive(Debug, Default)]
pub struct Partners {
    index: Option<std::sync::Arc<PartnerIndex>>,
    building: Option<std::sync::mpsc::Receiver<Result<PartnerIndex, String>>>,
    /// What the index holds, for the panel ("the sparring generator's 21 bouts").
    source: String,
    suggestions: Vec<Suggestion>,
    /// The keypose and character the suggestions are for.
    asked_for: Option<(usize, usize)>,
}

/// How many partners a query lists.
pub const SUGGESTIONS: usize = 5;

impl Partners {
    /// Starts indexing `--data` (its takes' frames, computed here) or, without it, the sparring
    /// generator's default bouts, the data the embedded model was trained on (on a thread).
    pub fn start(dataset: Option<&DatasetSource>) -> Self {
        let (send, receive) = std::sync::mpsc::sync_channel(1);
        let (takes, map, source) = match dataset {
            Some(d) => {
                let map = d.dataset.joint_map.clone();
                let takes: Vec<_> = d
                    .dataset
                    .takes
                    .iter()
                    .map(|t| {
                        (
                            t.id.clone(),
                            [map.clip_features(&t.a), map.clip_features(&t.b)],
                        )
                    })
                    .collect();
                let source = format!("{} ({} takes)", d.dataset.name, takes.len());
                (Some(takes), Some(map), source)
            }
            None => (None, None, "the sparring generator's bouts".to_owned()),
        };
        let spawned = std::thread::Builder::new()
            .name("duet-partners".into())
            .spawn(move || {
                let built = match (takes, map) {
                    (Some(takes), Some(map)) => Ok(PartnerIndex::build(map.names, map.body, takes)),
                    _ => sparring_index(),
                };
                let _ = send.send(built);
            });
        Self {
            building: spawned.is_ok().then_some(receive),
            source,
            ..Self::default()
        }
    }

    /// Picks up the index once its thread is done.
    pub fn poll(&mut self) -> Option<String> {
        let result = self.building.as_ref()?.try_recv().ok()?;
        self.building = None;
        match result {
            Ok(index) => {
                let note = format!("partner index: {} frames of {}", index.len(), self.source);
                self.index = Some(std::sync::Arc::new(index));
                Some(note)
            }
            Err(e) => Some(format!("no partner suggestions: {e}")),
        }
    }

    pub fn is_ready(&self) -> bool {
        self.index.is_some()
    }
}

/// The sparring generator's default bouts, indexed on the Mixamo joints.
fn sparring_index() -> Result<PartnerIndex, String> {
    use duet_data::sparring::{SparringConfig, generate};
    let bouts = generate(&SparringConfig::default()).map_err(|e| e.to_string())?;
    let first = bouts.first().ok_or("the generator made no bouts")?;
    let map = duet_data::JointMap::detect(&first.a.skeleton).map_err(|e| e.to_string())?;
    let takes = bouts
        .iter()
        .map(|b| {
            (
                b.id.clone(),
                [map.clip_features(&b.a), map.clip_features(&b.b)],
            )
        })
        .collect();
    Ok(PartnerIndex::build(map.names.clone(), map.body, takes))
}

impl EditorApp {
    /// The suggestions listed for the selected keypose and character, nearest first.
    pub fn partner_suggestions(&self) -> &[Suggestion] {
        match (
            self.partners.asked_for,
            self.selection.key,
            self.posed_character(),
        ) {
            (Some(asked), Some(key), Some(c)) if asked == (key, c) => &self.partners.suggestions,
            _ => &[],
        }
    }

    /// Whether the partner index is built.
    pub fn partners_ready(&self) -> bool {
        self.partners.is_ready()
    }

    /// Asks the index for partners of the selected character on the selected keypose.
    pub fn suggest_partners(&mut self) {
        let (Some(index), Some((_, key, c))) = (self.partners.index.clone(), self.posed()) else {
            return;
        };
        if index.joints != self.doc.scene().joints {
            self.set_error("the partner index is on other joints than this scene's");
            return;
        }
        let scene = self.doc.scene();
        let posed = scene.keypose_world(key, c);
        let partner = scene.keypose_world(key, 1 - c);
        self.partners.suggestions = index.query(&posed, &partner, SUGGESTIONS);
        self.partners.asked_for = Some((key, c));
    }

    /// Gives the partner the pose of suggestion `i`, in place (as it stood in the data
    /// relative to the posed character). One undo step, one request.
    pub fn take_partner(&mut self, i: usize) {
        let (Some(suggestion), Some(key), Some(c)) = (
            self.partner_suggestions().get(i).cloned(),
            self.selection.key,
            self.posed_character(),
        ) else {
            return;
        };
        self.set_pose(key, 1 - c, &suggestion.partner);
    }

    /// The suggestion to draw as a ghost: the first one listed.
    pub(super) fn partner_ghost(&self) -> Option<(usize, Frame)> {
        let c = self.posed_character()?;
        let first = self.partner_suggestions().first()?;
        Some((1 - c, first.partner.clone()))
    }

    pub(super) fn partner_section(&mut self, ui: &mut Ui) {
        if let Some(note) = self.partners.poll() {
            self.set_note(note);
        }
        if self.posed_character().is_none() || self.selection.key.is_none() {
            return;
        }
        ui.horizontal(|ui| {
            let ready = self.partners.is_ready();
            if ui
                .add_enabled(ready, egui::Button::new("Suggest partner"))
                .on_hover_text(
                    "list five frames of the data where one character stands most like this one \
                     and the other where its partner stands now; the nearest is drawn as a grey \
                     ghost",
                )
                .on_disabled_hover_text("indexing the data...")
                .clicked()
            {
                self.suggest_partners();
            }
            if !ready {
                ui.weak("indexing...");
            }
        });
        let listed: Vec<String> = self
            .partner_suggestions()
            .iter()
            .map(|s| format!("{} frame {}  ({:.3})", s.take, s.frame, s.distance))
            .collect();
        for (i, text) in listed.iter().enumerate() {
            ui.horizontal(|ui| {
                ui.label(format!("{}. {text}", i + 1));
                if ui
                    .button(format!("Take {}", i + 1))
                    .on_hover_text("give the partner this frame's pose, in place")
                    .clicked()
                {
                    self.take_partner(i);
                }
            });
        }
    }
}
