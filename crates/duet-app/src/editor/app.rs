//! The editor's state and its frame loop: `logic` drains the worker's events into the track,
//! `ui` lays out the panels, the viewport, the timeline and the plots. Every edit goes through
//! [`EditorApp::edit`] (one undo step, a new revision) and a changed revision becomes a new
//! request to the worker at the end of the frame.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use duet_engine::document::Document;
use duet_engine::scene::{SceneDoc, SceneEdit, Who};
use duet_engine::storage::Autosave;
use duet_engine::track::Track;
use duet_engine::worker::{Event, ModelSource, Request, Worker};
use duet_motion::features::JointFeature;
use duet_render::OrbitCamera;
use glam::Vec3;

use super::Startup;
use super::dataset::DatasetSource;
use super::gizmo::{self, Drag, Handle};
use super::playback::Playback;
use super::plots::{self, PlotData};
use super::record::RecordPanel;
use super::rig::{self, FrameContent, ModelRig};
use super::timeline::{self, TimelineState, TimelineView};
use super::viewport::{self, SurfaceInfo};

/// How often an unsaved scene is autosaved.
const AUTOSAVE_INTERVAL: Duration = Duration::from_secs(5);

/// A line for the status bar.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Status {
    pub text: String,
    pub error: bool,
}

/// The user's model settings, sent with every request.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelSettings {
    pub use_refiner: bool,
    /// Sample the latent z (a different motion per seed) instead of its mean.
    pub sample_z: bool,
    pub seed: u64,
}

/// The text fields of the panel.
#[derive(Clone, Debug, Default)]
pub struct Fields {
    pub checkpoint: String,
    pub scene: String,
}

/// The selected keypose and which character the gizmo and fields act on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Selection {
    pub key: Option<usize>,
    pub who: Who,
}

/// The gizmo's hover and drag.
#[derive(Clone, Copy, Debug, Default)]
struct GizmoState {
    hovered: Option<Handle>,
    drag: Option<Drag>,
}

#[derive(Debug)]
pub struct EditorApp {
    pub(super) doc: Document,
    worker: Worker,
    /// The model in use, and one asked for that has not answered yet.
    model_source: ModelSource,
    pending_source: Option<ModelSource>,
    pub(super) rig: Option<ModelRig>,
    mesh_generation: u64,
    /// The motion of the latest request, and the last one that had frames, drawn where the
    /// latest has none yet (so a drag does not blank the viewport).
    pub(super) track: Track,
    previous: Option<Track>,
    request_serial: u64,
    /// The document revision and settings the latest request was built from.
    requested: Option<(u64, ModelSettings)>,
    request_sent_at: Option<Instant>,
    pub(super) first_chunk_latency: Option<Duration>,
    pub(super) selection: Selection,
    pub(super) playback: Playback,
    camera: OrbitCamera,
    camera_fitted: bool,
    gizmo: GizmoState,
    viewport_rect: Option<egui::Rect>,
    surface: Option<SurfaceInfo>,
    pub(super) status: Status,
    /// The worker's state of the latest request, for the status bar ("interpolation fallback").
    pub(super) generation_note: Option<String>,
    pub(super) settings: ModelSettings,
    pub(super) fields: Fields,
    pub(super) scene_path: Option<PathBuf>,
    autosave: Option<Autosave>,
    pub(super) dataset: Option<DatasetSource>,
    timeline: TimelineState,
    plots: PlotData,
    pub(super) record: RecordPanel,
    last_time: Option<f64>,
}

impl EditorApp {
    /// The editor on `startup`, drawing with the wgpu render state eframe (or a test harness)
    /// created.
    pub fn new(cc: &eframe::CreationContext<'_>, startup: Startup) -> Self {
        let surface = cc
            .wgpu_render_state
            .as_ref()
            .map(SurfaceInfo::from_render_state);
        Self::with_surface(surface, startup)
    }

    /// The editor without a window (`surface` None draws no 3D view).
    pub fn with_surface(surface: Option<SurfaceInfo>, startup: Startup) -> Self {
        let model_source = match &startup.checkpoint {
            Some(path) => ModelSource::File(path.clone()),
            None => ModelSource::Embedded,
        };
        let worker = Worker::spawn(model_source.clone());
        let autosave = startup
            .autosave
            .then(|| Autosave::new(startup.scene_path.as_deref(), AUTOSAVE_INTERVAL));
        let status = match &startup.notice {
            Some(text) => Status {
                text: text.clone(),
                error: false,
            },
            None => Status {
                text: "loading the model...".to_owned(),
                error: false,
            },
        };
        let selection = Selection {
            key: (!startup.scene.keyposes.is_empty()).then_some(0),
            who: Who::A,
        };
        Self {
            doc: Document::new(startup.scene),
            worker,
            pending_source: Some(model_source.clone()),
            model_source,
            rig: None,
            mesh_generation: 0,
            track: Track::new(0),
            previous: None,
            request_serial: 0,
            requested: None,
            request_sent_at: None,
            first_chunk_latency: None,
            selection,
            playback: Playback::default(),
            camera: OrbitCamera {
                yaw: 0.6,
                pitch: 0.35,
                ..Default::default()
            },
            camera_fitted: false,
            gizmo: GizmoState::default(),
            viewport_rect: None,
            surface,
            status,
            generation_note: None,
            settings: ModelSettings {
                use_refiner: true,
                sample_z: false,
                seed: 1,
            },
            fields: Fields {
                checkpoint: startup
                    .checkpoint
                    .as_ref()
                    .map(|p| p.display().to_string())
                    .unwrap_or_default(),
                scene: startup
                    .scene_path
                    .as_ref()
                    .map(|p| p.display().to_string())
                    .unwrap_or_default(),
            },
            scene_path: startup.scene_path,
            autosave,
            dataset: startup.dataset,
            timeline: TimelineState::default(),
            plots: PlotData::default(),
            record: RecordPanel::default(),
            last_time: None,
        }
    }

    // ----- read access, for the panels and the tests -----

    pub fn document(&self) -> &Document {
        &self.doc
    }

    pub fn track(&self) -> &Track {
        &self.track
    }

    pub fn status(&self) -> &Status {
        &self.status
    }

    /// The model in use, once the worker has loaded one.
    pub fn model_label(&self) -> Option<&str> {
        self.rig.as_ref().map(|r| r.label.as_str())
    }

    /// The revision of the document the latest request was built from.
    pub fn requested_revision(&self) -> Option<u64> {
        self.requested.map(|(r, _)| r)
    }

    /// Time from the latest request to its first chunk, once it arrived.
    pub fn first_chunk_latency(&self) -> Option<Duration> {
        self.first_chunk_latency
    }

    /// Whether the latest request is still streaming.
    pub fn is_generating(&self) -> bool {
        self.requested.is_some() && !self.track.is_complete()
    }

    // ----- edits -----

    pub(super) fn set_error(&mut self, text: impl Into<String>) {
        self.status = Status {
            text: text.into(),
            error: true,
        };
    }

    pub(super) fn set_info(&mut self, text: impl Into<String>) {
        self.status = Status {
            text: text.into(),
            error: false,
        };
    }

    /// Applies one edit; a refused edit leaves the scene as it was and says why.
    pub(super) fn edit(&mut self, edit: SceneEdit) -> bool {
        match self.doc.apply(edit) {
            Ok(()) => true,
            Err(e) => {
                self.set_error(format!("edit refused: {e}"));
                false
            }
        }
    }

    pub(super) fn undo(&mut self) {
        if !self.doc.undo() {
            self.set_info("nothing to undo");
        }
        self.clamp_selection();
    }

    pub(super) fn redo(&mut self) {
        if !self.doc.redo() {
            self.set_info("nothing to redo");
        }
        self.clamp_selection();
    }

    pub(super) fn clamp_selection(&mut self) {
        let count = self.doc.scene().keyposes.len();
        self.selection.key = match self.selection.key {
            _ if count == 0 => None,
            Some(k) => Some(k.min(count - 1)),
            None => None,
        };
    }

    /// Replaces the scene (open), keeping the undo history so the old scene is one undo away.
    pub(super) fn replace_scene(&mut self, scene: SceneDoc) {
        self.doc.replace(scene);
        self.selection.key = (!self.doc.scene().keyposes.is_empty()).then_some(0);
        self.camera_fitted = false;
    }

    /// Asks the worker to open a checkpoint; the current model stays until it answers.
    pub(super) fn open_checkpoint(&mut self, path: PathBuf) {
        self.set_info(format!("opening {}...", path.display()));
        let source = ModelSource::File(path);
        self.pending_source = Some(source.clone());
        self.worker
            .open_checkpoint_for(source, self.doc.scene().joints.clone());
    }

    pub(super) fn camera(&self) -> OrbitCamera {
        self.camera
    }

    pub(super) fn autosave_path(&self) -> Option<PathBuf> {
        self.autosave.as_ref().map(|a| a.path().to_owned())
    }

    pub(super) fn scene_saved_to(&mut self, path: PathBuf) {
        self.doc.mark_saved();
        if let Some(autosave) = &mut self.autosave {
            autosave.set_scene_path(Some(&path));
        }
        self.fields.scene = path.display().to_string();
        self.scene_path = Some(path);
    }

    // ----- the worker -----

    /// Drains the worker's events into the track and the status line.
    pub fn poll_worker(&mut self) {
        for event in self.worker.poll() {
            self.handle_event(event);
        }
    }

    /// Waits up to `timeout` for one event and handles it (benchmarks and tests).
    pub fn wait_for_event(&mut self, timeout: Duration) -> bool {
        match self.worker.wait_event(timeout) {
            Some(event) => {
                self.handle_event(event);
                true
            }
            None => false,
        }
    }

    fn handle_event(&mut self, event: Event) {
        match &event {
            Event::ModelReady {
                label,
                joint_map,
                skeleton,
            } => {
                let source = self.pending_source.take();
                if joint_map.names != self.doc.scene().joints {
                    let still = self.rig.as_ref().map_or("no model".to_owned(), |r| {
                        format!("still using {}", r.label)
                    });
                    self.set_error(format!(
                        "the checkpoint {label} is for another skeleton ({} joints: {}, ...), not \
                         this scene's {} joints; {still}",
                        joint_map.names.len(),
                        joint_map
                            .names
                            .iter()
                            .take(3)
                            .cloned()
                            .collect::<Vec<_>>()
                            .join(", "),
                        self.doc.scene().joints.len(),
                    ));
                    // Go back to the model the scene was made for.
                    if self.rig.is_some() {
                        self.worker.open_checkpoint(self.model_source.clone());
                        self.pending_source = Some(self.model_source.clone());
                    }
                    return;
                }
                self.mesh_generation += 1;
                match ModelRig::new(
                    label.clone(),
                    joint_map.clone(),
                    skeleton.clone(),
                    self.mesh_generation,
                ) {
                    Ok(rig) => {
                        self.rig = Some(rig);
                        if let Some(source) = source {
                            self.model_source = source;
                        }
                        self.set_info(format!("model: {label}"));
                        // The new model in-betweens the scene again.
                        self.requested = None;
                    }
                    Err(e) => self.set_error(format!("cannot build characters for {label}: {e:#}")),
                }
            }
            Event::ModelFailed { source, message } => {
                self.pending_source = None;
                let still = self
                    .rig
                    .as_ref()
                    .map_or("no model is loaded".to_owned(), |r| {
                        format!("still using {}", r.label)
                    });
                self.set_error(format!(
                    "cannot open the checkpoint {source}: {message}; {still}"
                ));
            }
            Event::Restarted { message } => {
                self.set_error(format!("the inference worker restarted: {message}"));
                self.requested = None;
            }
            Event::Failed { message, .. } => {
                if self.track.apply(&event) {
                    self.generation_note = Some(format!(
                        "generation failed ({message}): showing the interpolation fallback"
                    ));
                    self.set_error(format!(
                        "the network failed: {message}; showing the interpolation fallback"
                    ));
                }
            }
            Event::Chunk { .. } | Event::Reached { .. } | Event::Finished { .. } => {
                let had_frames = !self.track.frames()[0].is_empty();
                if self.track.apply(&event)
                    && !had_frames
                    && !self.track.frames()[0].is_empty()
                    && let Some(sent) = self.request_sent_at
                {
                    self.first_chunk_latency = Some(sent.elapsed());
                }
            }
        }
    }

    /// Sends a request when the scene or the settings changed since the last one.
    pub fn sync_request(&mut self) {
        let Some(rig) = &self.rig else {
            return;
        };
        let wanted = (self.doc.revision(), self.settings);
        if self.requested == Some(wanted) {
            return;
        }
        let scene = self.doc.scene();
        self.request_serial += 1;
        let request = Request {
            revision: self.request_serial,
            history: scene.history_frames(),
            keys: scene.keys(&rig.map.body),
            use_refiner: self.settings.use_refiner,
            noise_seed: self.settings.sample_z.then_some(self.settings.seed),
        };
        self.worker.submit(request);
        let old = std::mem::replace(&mut self.track, Track::new(self.request_serial));
        if !old.frames()[0].is_empty() {
            self.previous = Some(old);
        }
        self.requested = Some(wanted);
        self.request_sent_at = Some(Instant::now());
        self.first_chunk_latency = None;
        self.generation_note = None;
    }

    // ----- what is shown -----

    /// Generated frame `i` of character `c`: the latest request's, else the previous one's.
    pub(super) fn frame(&self, c: usize, i: usize) -> Option<&[JointFeature]> {
        self.track.frames()[c]
            .get(i)
            .or_else(|| self.previous.as_ref()?.frames()[c].get(i))
            .map(Vec::as_slice)
    }

    /// Generated frames available to show (latest or previous request).
    pub(super) fn shown_len(&self) -> usize {
        let now = self.track.frames()[0]
            .len()
            .min(self.track.frames()[1].len());
        let before = self
            .previous
            .as_ref()
            .map_or(0, |t| t.frames()[0].len().min(t.frames()[1].len()));
        now.max(before)
    }

    /// The last frame of the timeline: the last keypose, or as far as motion was generated.
    pub(super) fn timeline_end(&self) -> usize {
        let last_key = self.doc.scene().keyposes.last().map_or(0, |k| k.frame);
        last_key.max(self.shown_len()).max(1)
    }

    /// The network frame of character `c` at timeline frame `t` (0 = the last history frame).
    fn frame_at(&self, c: usize, t: usize) -> Option<Vec<JointFeature>> {
        let history = self.doc.scene().history[c].last();
        if t > 0 {
            let shown = self.shown_len();
            if shown > 0 {
                return self
                    .frame(c, (t - 1).min(shown - 1))
                    .map(<[JointFeature]>::to_vec);
            }
        }
        history.map(|f| duet_engine::scene::to_frame(f))
    }

    /// Both characters at the playhead, in network frames.
    pub(super) fn frames_at_playhead(&self) -> Option<[Vec<JointFeature>; 2]> {
        let t = self.playback.frame();
        Some([self.frame_at(0, t)?, self.frame_at(1, t)?])
    }

    /// The keyposes' edited poses.
    pub(super) fn keypose_frames(&self, rig: &ModelRig) -> Vec<[Vec<JointFeature>; 2]> {
        let scene = self.doc.scene();
        (0..scene.keyposes.len())
            .map(|k| {
                [
                    scene.keypose_world(k, 0, &rig.map.body),
                    scene.keypose_world(k, 1, &rig.map.body),
                ]
            })
            .collect()
    }

    /// Root paths on the ground over the history and the shown motion.
    pub(super) fn trajectories(&self) -> [Vec<Vec3>; 2] {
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
    fn gizmo_centre(&self) -> Option<Vec3> {
        let rig = self.rig.as_ref()?;
        let key = self.selection.key?;
        let scene = self.doc.scene();
        let root = |c| rig::ground_root(&scene.keypose_world(key, c, &rig.map.body));
        match self.selection.who {
            Who::A => root(0),
            Who::B => root(1),
            Who::Both => Some((root(0)? + root(1)?) * 0.5),
        }
    }

    /// Fits the camera around both characters' history and keyposes once a model is loaded.
    fn fit_camera(&mut self, aspect: f32) {
        let Some(rig) = &self.rig else {
            return;
        };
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
        for poses in self.keypose_frames(rig) {
            add(&poses[0]);
            add(&poses[1]);
        }
        if lo.is_finite() && hi.is_finite() {
            self.camera
                .fit(lo.min(Vec3::new(lo.x, 0.0, lo.z)), hi, aspect);
            self.camera_fitted = true;
        }
    }

    // ----- layout -----

    fn handle_shortcuts(&mut self, ctx: &egui::Context) {
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        let redo = ctx.input_mut(|i| {
            i.consume_key(
                egui::Modifiers::COMMAND | egui::Modifiers::SHIFT,
                egui::Key::Z,
            )
        });
        let undo =
            !redo && ctx.input_mut(|i| i.consume_key(egui::Modifiers::COMMAND, egui::Key::Z));
        if redo {
            self.redo();
        } else if undo {
            self.undo();
        }
        if ctx.input_mut(|i| i.consume_key(egui::Modifiers::NONE, egui::Key::Space)) {
            self.playback.playing = !self.playback.playing;
        }
    }

    fn viewport_ui(&mut self, ui: &mut egui::Ui) {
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
        let hovered = match (centre, self.gizmo.drag) {
            (_, Some(drag)) => Some(drag.handle()),
            (Some(c), None) => press_origin
                .filter(|_| primary_down)
                .or(hover_pos)
                .filter(|p| rect.contains(*p))
                .and_then(|p| gizmo::hover(&self.camera, size, c, viewport::local_pixel(rect, p))),
            (None, None) => None,
        };
        self.gizmo.hovered = hovered;
        let gizmo_has_mouse = self.gizmo.drag.is_some() || (hovered.is_some() && primary_down);

        let scene = match &self.rig {
            Some(rig) => {
                let current = self.frames_at_playhead();
                let keys = self.keypose_frames(rig);
                let t = self.playback.frame();
                let content = FrameContent {
                    current: current.as_ref().map(|[a, b]| [a.as_slice(), b.as_slice()]),
                    keyposes: keys
                        .into_iter()
                        .enumerate()
                        .map(|(k, poses)| (poses, self.selection.key == Some(k)))
                        .collect(),
                    trajectories: self.trajectories(),
                    at_keypose: self.doc.scene().keyposes.iter().any(|k| k.frame == t),
                };
                rig::build_scene(rig, self.camera, &content)
            }
            None => duet_render::Scene::new(self.camera),
        };
        let meshes = self
            .rig
            .as_ref()
            .map(|r| r.meshes.clone())
            .unwrap_or_else(|| {
                std::sync::Arc::new(viewport::MeshSet {
                    generation: 0,
                    meshes: Vec::new(),
                })
            });
        let response = viewport::show(
            ui,
            &mut self.camera,
            scene,
            &meshes,
            self.surface,
            gizmo_has_mouse,
        );
        self.viewport_rect = Some(response.rect);
        self.gizmo_input(&response, centre, hovered);
        if let Some(c) = centre {
            let color = match self.selection.who {
                Who::A => rig::egui_color(duet_render::colors::KEY_A),
                Who::B => rig::egui_color(duet_render::colors::KEY_B),
                Who::Both => egui::Color32::from_rgb(120, 60, 160),
            };
            gizmo::paint(ui.painter(), response.rect, &self.camera, c, color, hovered);
        }
    }

    fn gizmo_input(
        &mut self,
        response: &egui::Response,
        centre: Option<Vec3>,
        hovered: Option<Handle>,
    ) {
        let rect = response.rect;
        let size = viewport::size_of(rect);
        let ray_at =
            |p: egui::Pos2| gizmo::screen_ray(&self.camera, viewport::local_pixel(rect, p), size);
        if response.drag_started_by(egui::PointerButton::Primary)
            && let (Some(handle), Some(c), Some(key)) = (hovered, centre, self.selection.key)
            && let Some(origin) = response.ctx.input(|i| i.pointer.press_origin())
        {
            let (o, d) = ray_at(origin);
            if let Some(drag) = Drag::start(handle, c, o, d) {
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
                    _ => {}
                }
                self.gizmo.drag = Some(drag);
            }
            if response.drag_stopped() || !response.ctx.input(|i| i.pointer.primary_down()) {
                self.gizmo.drag = None;
                self.doc.end_gesture();
            }
        }
    }

    fn timeline_ui(&mut self, ui: &mut egui::Ui) {
        let keys: Vec<usize> = self.doc.scene().keyposes.iter().map(|k| k.frame).collect();
        let view = TimelineView {
            end: self.timeline_end(),
            keys,
            selected: self.selection.key,
            chunk_starts: self.track.chunk_starts(),
            generated: self.track.frames()[0].len(),
            complete: self.track.is_complete(),
            fallback: self.track.is_fallback(),
        };
        let action = timeline::show(ui, &view, &mut self.timeline, &mut self.playback.playhead);
        if let Some(key) = action.select {
            self.selection.key = Some(key);
        }
        if let Some((key, frame)) = action.retime {
            self.edit(SceneEdit::SetFrame { key, frame });
        }
    }

    fn plots_ui(&mut self, ui: &mut egui::Ui) {
        let computed_for = (self.request_serial, self.shown_len());
        if self.plots.computed_for != Some(computed_for)
            && let Some(rig) = &self.rig
        {
            let len = self.shown_len();
            let frames: [Vec<Vec<JointFeature>>; 2] = [0, 1].map(|c| {
                (0..len)
                    .filter_map(|i| self.frame(c, i).map(<[JointFeature]>::to_vec))
                    .collect()
            });
            let keys: Vec<(usize, [Vec<JointFeature>; 2])> = self
                .doc
                .scene()
                .keyposes
                .iter()
                .map(|k| k.frame)
                .zip(self.keypose_frames(rig))
                .collect();
            self.plots = PlotData {
                computed_for: Some(computed_for),
                key_distance: plots::key_distances(&frames, &keys),
                pairs: plots::pair_distances(&frames, &rig.map.parts),
            };
        }
        plots::show(ui, &self.plots, self.playback.playhead);
    }

    fn status_ui(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            let color = if self.status.error {
                ui.visuals().error_fg_color
            } else {
                ui.visuals().text_color()
            };
            ui.colored_label(color, &self.status.text);
            ui.with_layout(egui::Layout::right_to_left(egui::Align::Center), |ui| {
                let generation = if let Some(note) = &self.generation_note {
                    note.clone()
                } else if self.track.is_fallback() {
                    "interpolation fallback".to_owned()
                } else if self.requested.is_none() {
                    "waiting for the model".to_owned()
                } else if self.track.is_complete() {
                    format!("generated {} frames", self.track.frames()[0].len())
                } else {
                    format!("generating... {} frames", self.track.frames()[0].len())
                };
                ui.label(generation);
                if let Some(latency) = self.first_chunk_latency {
                    ui.label(format!("first chunk {:.1} ms", latency.as_secs_f64() * 1e3));
                }
                if self.doc.is_dirty() {
                    ui.label("unsaved");
                }
            });
        });
    }
}

impl eframe::App for EditorApp {
    fn logic(&mut self, ctx: &egui::Context, _frame: &mut eframe::Frame) {
        self.poll_worker();
        self.record.poll(&mut self.status);
        let now = ctx.input(|i| i.time);
        let dt = self.last_time.map_or(0.0, |t| (now - t) as f32);
        self.last_time = Some(now);
        let end = self.timeline_end();
        let fps = self.doc.scene().fps;
        self.playback.advance(dt, fps, end);
        if let Some(autosave) = &mut self.autosave
            && let Err(e) = autosave.tick(&self.doc, Instant::now())
        {
            self.status = Status {
                text: format!("autosave failed: {e}"),
                error: true,
            };
        }
        if self.playback.playing || self.is_generating() || self.record.is_busy() {
            ctx.request_repaint();
        } else if self.rig.is_none() || self.pending_source.is_some() {
            ctx.request_repaint_after(Duration::from_millis(30));
        }
    }

    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        let ctx = ui.ctx().clone();
        self.handle_shortcuts(&ctx);
        egui::Panel::bottom("status").show(ui, |ui| self.status_ui(ui));
        egui::Panel::left("side")
            .resizable(true)
            .default_size(300.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| self.side_panel(ui));
            });
        egui::Panel::bottom("plots")
            .resizable(true)
            .default_size(170.0)
            .show(ui, |ui| self.plots_ui(ui));
        egui::Panel::bottom("timeline")
            .resizable(false)
            .show(ui, |ui| self.timeline_ui(ui));
        egui::CentralPanel::default()
            .frame(egui::Frame::NONE)
            .show(ui, |ui| self.viewport_ui(ui));
        // Edits made anywhere this frame become one request.
        self.sync_request();
    }
}
