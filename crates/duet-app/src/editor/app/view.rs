//! The viewport's content and input: the scene at a timeline frame, the camera fit, and the
//! gizmo's hover and drags.

use duet_engine::scene::{SceneEdit, Who};
use duet_motion::features::JointFeature;
use glam::Vec3;

use duet_render::gpu::Quality;

use super::{EditorApp, QualityChoice};
use crate::editor::gizmo::{self, Drag, Handle};
use crate::editor::rig::{self, FrameContent};
use crate::editor::viewport;

/// How long a frame that sent a request waits for its first chunk before drawing the motion it
/// has. The engine's first chunk takes 7 to 12 ms on one core (`duet bench --editor`); a frame
/// that waits for it shows an edit and its in-between together, one frame sooner than drawing
/// first and showing the chunk in the next frame. Past the wait the frame draws what it has and
/// the chunk, when it comes, wakes the next one.
const FIRST_CHUNK_WAIT: std::time::Duration = std::time::Duration::from_millis(25);

impl EditorApp {
    /// What the viewport shows at timeline frame `t`: the in-between characters, the keyposes
    /// as ghosts (the selected one more solid), the trajectories. `None` before a model loads.
    pub(in crate::editor) fn viewport_scene(&self, t: usize) -> Option<duet_render::Scene> {
        let rig = self.rig.as_ref()?;
        // The light look draws the selected keypose's ghosts only.
        let light = self.quality() == Quality::Light;
        let current = match (self.frame_at(0, t), self.frame_at(1, t)) {
            (Some(a), Some(b)) => Some([a, b]),
            _ => None,
        };
        let content = FrameContent {
            current: current.as_ref().map(|[a, b]| [a.as_slice(), b.as_slice()]),
            keyposes: self
                .keypose_frames()
                .into_iter()
                .enumerate()
                .map(|(k, poses)| (poses, self.selection.key == Some(k)))
                .filter(|(_, selected)| *selected || !light)
                .collect(),
            trajectories: self.trajectories(),
            at_keypose: self.doc.scene().keyposes.iter().any(|k| k.frame == t),
            suggestion: self.partner_ghost(),
        };
        Some(rig::build_scene(rig, self.camera, &content))
    }

    /// Prints each request's time to the screen and the frame rate to stderr.
    pub fn set_frame_log(&mut self, log: bool) {
        self.view.clock.log = log;
    }

    /// The window's frames per second over the last second.
    pub fn frames_per_second(&self) -> Option<f64> {
        self.view.clock.frames_per_second()
    }

    /// The quality the 3D view draws at: the user's choice, else the adapter's own.
    pub fn quality(&self) -> Quality {
        match self.view.quality {
            QualityChoice::Full => Quality::Full,
            QualityChoice::Light => Quality::Light,
            QualityChoice::Auto => self.auto_quality(),
        }
    }

    /// The adapter's own quality (what Auto means here).
    pub(in crate::editor) fn auto_quality(&self) -> Quality {
        self.surface.map_or(Quality::Full, |s| s.quality)
    }

    /// Chooses the 3D view's quality (the panel's Quality does this).
    pub fn set_quality(&mut self, choice: QualityChoice) {
        self.view.quality = choice;
    }

    /// How many frames so far handed the viewport a scene other than the one before: the
    /// frames on which the 3D view was redrawn, not only copied.
    /// Whether the 3D view's last frame drew what the editor holds now: after a frame, false
    /// would mean an edit made in that frame (a gizmo drag) reaches the screen a frame late.
    pub fn viewport_is_current(&self) -> bool {
        self.view.last_scene == self.viewport_scene(self.playback.frame())
    }

    pub fn viewport_redraws(&self) -> u64 {
        self.view.redraws
    }

    /// `count` viewport scenes stepping through the timeline as playback does (benchmarks).
    pub fn playback_scenes(&self, count: usize) -> Vec<duet_render::Scene> {
        let end = self.timeline_end() + 1;
        (0..count)
            .filter_map(|k| self.viewport_scene(k % end))
            .collect()
    }

    /// The character meshes of the loaded model.
    pub fn meshes(&self) -> Option<std::sync::Arc<viewport::MeshSet>> {
        self.rig.as_ref().map(|r| r.meshes.clone())
    }

    /// The keyposes' edited poses.
    pub(in crate::editor) fn keypose_frames(&self) -> Vec<[Vec<JointFeature>; 2]> {
        let scene = self.doc.scene();
        (0..scene.keyposes.len())
            .map(|k| [scene.keypose_world(k, 0), scene.keypose_world(k, 1)])
            .collect()
    }

    /// Root paths on the ground over the history and the shown motion.
    pub(in crate::editor) fn trajectories(&self) -> [Vec<Vec3>; 2] {
        let scene = self.doc.scene();
        [0, 1].map(|c| {
            let history = scene.history[c]
                .iter()
                .filter_map(|f| f.first().map(|j| Vec3::new(j[0], 0.0, j[2])));
            let generated =
                (0..self.shown_len()).filter_map(|i| self.frame(c, i).and_then(rig::ground_root));
            history.chain(generated).collect()
        })
    }

    /// The gizmo's centre: the selected keypose's root of the character(s) it acts on.
    pub fn gizmo_centre(&self) -> Option<Vec3> {
        // Nothing is posed before a model (and its joints) is loaded.
        self.rig.as_ref()?;
        let keypose = self.doc.scene().keyposes.get(self.selection.key?)?;
        let root = |c| Some(keypose.shown_root(c)).filter(|p| p.is_finite());
        match self.selection.who {
            Who::A => root(0),
            Who::B => root(1),
            Who::Both => Some((root(0)? + root(1)?) * 0.5),
        }
    }

    /// Fits the camera around both characters' history and keyposes once a model is loaded.
    pub(super) fn fit_camera(&mut self, aspect: f32) {
        if self.rig.is_none() {
            return;
        }
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        let scene = self.doc.scene();
        let mut add = |frame: &[JointFeature]| {
            for j in frame {
                if j.position.is_finite() {
                    lo = lo.min(j.position);
                    hi = hi.max(j.position);
                }
            }
        };
        for c in 0..2 {
            if let Some(f) = scene.history[c].last() {
                add(&duet_engine::scene::to_frame(f));
            }
        }
        for poses in self.keypose_frames() {
            add(&poses[0]);
            add(&poses[1]);
        }
        if lo.is_finite() && hi.is_finite() {
            self.camera
                .fit(lo.min(Vec3::new(lo.x, 0.0, lo.z)), hi, aspect);
            self.camera_fitted = true;
        }
    }

    pub(super) fn viewport_ui(&mut self, ui: &mut egui::Ui) {
        let rect = ui.available_rect_before_wrap();
        if !self.camera_fitted {
            self.fit_camera(rect.width() / rect.height().max(1.0));
        }
        // Does the gizmo hold the mouse? Decide before the camera takes the drag.
        let centre = self.gizmo_centre();
        let (hover_pos, press_origin, primary_down) = ui.input(|i| {
            (
                i.pointer.hover_pos(),
                i.pointer.press_origin(),
                i.pointer.primary_down(),
            )
        });
        let size = viewport::size_of(rect);
        let rings = self.joint_rings();
        let pointer = press_origin
            .filter(|_| primary_down)
            .or(hover_pos)
            .filter(|p| rect.contains(*p))
            .map(|p| viewport::local_pixel(rect, p));
        let hovered = match (centre, self.gizmo.drag) {
            (_, Some(drag)) => Some(drag.handle()),
            (Some(c), None) => pointer.and_then(|p| {
                // IK handles first, then a selected joint's rings, then the root's disc and ring.
                gizmo::hover_effector(&self.camera, size, &self.effectors(), p)
                    .map(Handle::Effector)
                    // The ball's middle, where rings seen edge-on cross, then the rings.
                    .or_else(|| {
                        rings
                            .filter(|r| r.on_ball(&self.camera, size, p))
                            .map(|_| Handle::JointBall)
                    })
                    .or_else(|| {
                        rings
                            .and_then(|r| r.hover(&self.camera, size, p))
                            .map(Handle::JointRing)
                    })
                    .or_else(|| gizmo::hover(&self.camera, size, c, p))
            }),
            (None, None) => None,
        };
        self.gizmo.hovered = hovered;
        let gizmo_has_mouse = self.gizmo.drag.is_some() || (hovered.is_some() && primary_down);

        let response = viewport::allocate(ui, &mut self.camera, gizmo_has_mouse);
        self.viewport_rect = Some(response.rect);
        self.gizmo_input(&response, centre, hovered);
        // A click (not a drag) off the handles picks the joint under it on the keypose.
        if response.clicked()
            && hovered.is_none()
            && let Some(p) = response.interact_pointer_pos()
        {
            self.pick_joint(viewport::local_pixel(rect, p), size);
        }
        // What this frame changed goes out now, and the frame draws its first chunk if the
        // worker has it within a moment: an edit and its in-between reach the screen together.
        self.sync_request();
        self.await_first_chunk(FIRST_CHUNK_WAIT);
        let centre = self.gizmo_centre();

        let scene = self
            .viewport_scene(self.playback.frame())
            .unwrap_or_else(|| duet_render::Scene::new(self.camera));
        let meshes = self
            .rig
            .as_ref()
            .map(|r| r.meshes.clone())
            .unwrap_or_default();
        if self.view.last_scene.as_ref() != Some(&scene) {
            self.view.redraws += 1;
            self.view.last_scene = Some(scene.clone());
        }
        // The frame that draws a request's first chunk: the next one, started once this one is
        // presented, ends the status line's "on screen" measure.
        if self.first_chunk_latency.is_some()
            && let Some(sent) = self.request_sent_at
            && self.view.clock.drawing_first_chunk(sent)
        {
            ui.ctx().request_repaint();
        }
        viewport::paint(
            ui,
            response.rect,
            scene,
            &meshes,
            self.surface,
            self.quality(),
        );
        if let Some(c) = centre {
            let color = match self.selection.who {
                Who::A => rig::egui_color(duet_render::colors::KEY_A),
                Who::B => rig::egui_color(duet_render::colors::KEY_B),
                Who::Both => egui::Color32::from_rgb(120, 60, 160),
            };
            gizmo::paint(ui.painter(), response.rect, &self.camera, c, color, hovered);
        }
        if let Some(rings) = self.joint_rings() {
            gizmo::paint_joint_rings(ui.painter(), response.rect, &self.camera, &rings, hovered);
        }
        let effectors = self.effectors();
        gizmo::paint_effectors(
            ui.painter(),
            response.rect,
            &self.camera,
            &effectors,
            hovered,
        );
        self.paint_contacts(ui.painter(), response.rect);
    }

    pub(super) fn gizmo_input(
        &mut self,
        response: &egui::Response,
        centre: Option<Vec3>,
        hovered: Option<Handle>,
    ) {
        let rect = response.rect;
        let size = viewport::size_of(rect);
        let camera = self.camera;
        let ray_at =
            |p: egui::Pos2| gizmo::screen_ray(&camera, viewport::local_pixel(rect, p), size);
        if response.drag_started_by(egui::PointerButton::Primary)
            && let (Some(handle), Some(c), Some(key)) = (hovered, centre, self.selection.key)
            && let Some(origin) = response.ctx.input(|i| i.pointer.press_origin())
        {
            let (o, d) = ray_at(origin);
            let drag = match (handle, self.joint_rings()) {
                (Handle::JointRing(axis), Some(rings)) => Drag::start_ring(rings, axis, o, d),
                (Handle::JointBall, Some(rings)) => Drag::start_ball(rings.centre, &camera, o, d),
                (Handle::Effector(joint), _) => {
                    let at = self.effectors().into_iter().find(|e| e.0 == joint);
                    if at.is_some() {
                        self.start_ik();
                    }
                    at.map(|(j, p)| Drag::start_effector(j, p, &camera))
                }
                _ => Drag::start(handle, c, o, d),
            };
            if let Some(drag) = drag {
                self.doc.begin_gesture();
                self.gizmo.drag = Some(drag);
                let _ = key;
            }
        }
        if let Some(mut drag) = self.gizmo.drag {
            if let (Some(p), Some(key)) = (response.interact_pointer_pos(), self.selection.key) {
                let (o, d) = ray_at(p);
                let who = self.selection.who;
                match drag.update(o, d) {
                    Some(gizmo::Step::Translate(delta)) if delta != [0.0, 0.0] => {
                        self.edit(SceneEdit::Translate { key, who, delta });
                    }
                    Some(gizmo::Step::Degrees(degrees)) if degrees != 0.0 => {
                        self.edit(SceneEdit::Rotate { key, who, degrees });
                    }
                    Some(gizmo::Step::JointDegrees(axis, degrees)) if degrees != 0.0 => {
                        self.turn_joint(axis, degrees);
                    }
                    Some(gizmo::Step::Effector(joint, target)) => {
                        self.drag_ik(joint, target);
                    }
                    Some(gizmo::Step::Ball(rotation)) => {
                        self.turn_joint_freely(rotation);
                    }
                    _ => {}
                }
                self.gizmo.drag = Some(drag);
            }
            if response.drag_stopped() || !response.ctx.input(|i| i.pointer.primary_down()) {
                self.gizmo.drag = None;
                self.end_ik();
                self.doc.end_gesture();
            }
        }
    }
}
