//! The editor's state and its frame loop: `logic` drains the worker's events into the track,
//! `ui` lays out the panels, the viewport, the timeline and the plots. Every edit goes through
//! [`EditorApp::edit`] (one undo step, a new revision) and a changed revision becomes a new
//! request to the worker at the end of the frame.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use duet_engine::document::Document;
use duet_engine::scene::{SceneEdit, Who};
use duet_engine::storage::Autosave;
use duet_engine::track::Track;
use duet_engine::worker::{ModelSource, Waker, Worker, WorkerConfig};
use duet_motion::features::JointFeature;
use duet_render::OrbitCamera;

use super::Startup;

mod files;
mod generation;
mod view;
use super::dataset::DatasetSource;
use super::frame_clock::FrameClock;
use super::gizmo::{Drag, Handle};
use super::playback::Playback;
use super::plots::{self, PlotData};
use super::record::RecordPanel;
use super::rig::ModelRig;
use super::timeline::{self, TimelineState, TimelineView};
use super::viewport::SurfaceInfo;
pub use files::{Answer, Pending};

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
    /// A blended model's share of its linear prior (0 the network alone, 1 the prior alone),
    /// the model's own when it loads; `None` for a model that is not a blend.
    pub prior_share: Option<f32>,
    /// Take the overlap between the two bodies out of the in-between (keyposes stay as posed).
    pub separate: bool,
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
    /// The joint being posed (a network joint of the character `who` names, A or B).
    pub joint: Option<usize>,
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
    pub(super) model_source: ModelSource,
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
    pub(super) posing: super::posing::PosingFields,
    pub(super) partners: super::posing::Partners,
    pub(super) recent: Option<duet_engine::storage::RecentFiles>,
    viewport_rect: Option<egui::Rect>,
    surface: Option<SurfaceInfo>,
    pub(super) status: Status,
    /// The worker's state of the latest request, for the status bar ("interpolation fallback").
    pub(super) generation_note: Option<String>,
    pub(super) settings: ModelSettings,
    pub(super) fields: Fields,
    pub(super) scene_path: Option<PathBuf>,
    autosave: Option<Autosave>,
    /// An action held back until the user says what becomes of the unsaved changes.
    pending: Option<Pending>,
    /// The user chose to close the editor.
    quitting: bool,
    pub(super) dataset: Option<DatasetSource>,
    timeline: TimelineState,
    plots: PlotData,
    pub(super) record: RecordPanel,
    last_time: Option<f64>,
    pub(super) view: ViewState,
}

/// The 3D view's quality, as the user chose it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum QualityChoice {
    /// The adapter's own: light on a software rasteriser, full on a GPU.
    #[default]
    Auto,
    Full,
    Light,
}

/// What the 3D view drew and how: the quality chosen, the scene handed to the viewport last
/// frame, and how often that scene changed (the viewport redraws only then).
#[derive(Debug, Default)]
pub struct ViewState {
    pub(super) quality: QualityChoice,
    pub(super) last_scene: Option<duet_render::Scene>,
    pub(super) redraws: u64,
    /// The worker wakes the window when it has news, so generating needs no steady repaint.
    pub(super) worker_wakes: bool,
    /// The window's frame rate and the latest request's time to the screen.
    pub(super) clock: FrameClock,
}

/// Threads for the network's maths in the editor: all cores but one, and one on two cores or
/// fewer, so that the window and its rasteriser (a software one uses every core it is given)
/// always have a core while the in-between streams.
pub fn inference_threads() -> usize {
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
    cores.saturating_sub(1).max(1)
}

impl EditorApp {
    /// The editor on `startup`, drawing with the wgpu render state eframe (or a test harness)
    /// created.
    pub fn new(cc: &eframe::CreationContext<'_>, startup: Startup) -> Self {
        let surface = cc
            .wgpu_render_state
            .as_ref()
            .map(SurfaceInfo::from_render_state);
        let ctx = cc.egui_ctx.clone();
        let waker = Waker::new(move || ctx.request_repaint());
        Self::build(surface, startup, Some(waker))
    }

    /// The editor without a window (`surface` None draws no 3D view).
    pub fn with_surface(surface: Option<SurfaceInfo>, startup: Startup) -> Self {
        Self::build(surface, startup, None)
    }

    /// `waker`: called by the inference thread after each event it sends (the window's
    /// repaint), so a chunk is on screen the frame after it is made.
    fn build(surface: Option<SurfaceInfo>, startup: Startup, waker: Option<Waker>) -> Self {
        let model_source = match &startup.checkpoint {
            Some(path) => ModelSource::File(path.clone()),
            None => ModelSource::Embedded,
        };
        let worker = Worker::spawn_with(
            model_source.clone(),
            WorkerConfig {
                threads: Some(inference_threads()),
                waker: waker.clone(),
                ..WorkerConfig::default()
            },
        );
        let autosave = startup
            .autosave
            .then(|| Autosave::new(startup.scene_path.as_deref(), AUTOSAVE_INTERVAL));
        // The user's recent files, with the autosave: an editor under test keeps no state.
        let recent = startup.autosave.then(|| {
            duet_engine::storage::RecentFiles::load(
                duet_engine::storage::state_dir().join("recent.json"),
            )
        });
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
            joint: None,
        };
        Self {
            doc: if startup.recovered {
                Document::unsaved(startup.scene)
            } else {
                Document::new(startup.scene)
            },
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
            posing: Default::default(),
            partners: super::posing::Partners::start(startup.dataset.as_ref()),
            recent,
            viewport_rect: None,
            surface,
            status,
            generation_note: None,
            settings: ModelSettings {
                use_refiner: true,
                sample_z: false,
                seed: 1,
                prior_share: None,
                separate: true,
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
            pending: None,
            quitting: false,
            dataset: startup.dataset,
            timeline: TimelineState::default(),
            plots: PlotData::default(),
            record: RecordPanel::default(),
            last_time: None,
            view: ViewState {
                worker_wakes: waker.is_some(),
                ..ViewState::default()
            },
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

    /// The model settings the panel holds (sent with every request).
    pub fn model_settings(&self) -> ModelSettings {
        self.settings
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

    /// A line about something that finished in the background (a model loaded, the partner
    /// index built). It replaces an information line but not an error: an error stays until the
    /// user's next action replaces it, so a refusal is not gone before it is read.
    pub(super) fn set_note(&mut self, text: impl Into<String>) {
        if !self.status.error {
            self.set_info(text);
        }
    }

    /// Applies one edit as the panel would (benchmarks and tests); false when refused.
    pub fn apply_edit(&mut self, edit: SceneEdit) -> bool {
        self.edit(edit)
    }

    /// Sets the playhead (frames after the history) and whether it plays.
    pub fn set_playback(&mut self, playhead: f32, playing: bool) {
        self.playback.playhead = playhead;
        self.playback.playing = playing;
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

    /// Asks the worker to open a checkpoint; the current model stays until it answers.
    /// Puts a file first in the recent files (when the editor keeps them).
    pub(super) fn remember(&mut self, path: &std::path::Path) {
        if let Some(recent) = &mut self.recent
            && let Err(e) = recent.push(path)
        {
            self.set_error(format!("cannot keep the recent files: {e}"));
        }
    }

    pub(super) fn open_checkpoint(&mut self, path: PathBuf) {
        self.remember(&path);
        self.set_info(format!("opening {}...", path.display()));
        let source = ModelSource::File(path);
        self.pending_source = Some(source.clone());
        self.worker
            .open_checkpoint_for(source, self.doc.scene().joints.clone());
    }

    /// The viewport's camera.
    pub fn camera(&self) -> OrbitCamera {
        self.camera
    }

    /// The selected keypose, character and joint.
    pub fn selection(&self) -> Selection {
        self.selection
    }

    /// Turns the selected joint about its local axis, as a ring drag does.
    pub fn turn_selected_joint(&mut self, axis: usize, degrees: f32) {
        self.turn_joint(axis, degrees);
    }

    /// Selects a joint to pose (the joint list does this in the panel).
    pub fn select_joint(&mut self, joint: Option<usize>) {
        self.selection.joint = joint;
    }

    /// Chooses which character the gizmo and posing act on (the panel's Who does this).
    pub fn select_who(&mut self, who: Who) {
        self.selection.who = who;
    }

    /// The selected joint's rings (world centre and local axes), when a joint is selected.
    pub fn joint_gizmo(&self) -> Option<super::gizmo::JointRings> {
        self.joint_rings()
    }

    /// Where the viewport was last laid out (points).
    pub fn viewport_rect(&self) -> Option<egui::Rect> {
        self.viewport_rect
    }

    /// Where the timeline's bar was last drawn (points).
    pub fn timeline_bar(&self) -> Option<egui::Rect> {
        self.timeline.bar()
    }

    /// Where contact `index`'s bar was last drawn on the timeline (points).
    pub fn timeline_contact_bar(&self, index: usize) -> Option<egui::Rect> {
        self.timeline.contact_bar(index)
    }

    pub(super) fn autosave_path(&self) -> Option<PathBuf> {
        self.autosave.as_ref().map(|a| a.path().to_owned())
    }

    // ----- layout -----

    fn handle_shortcuts(&mut self, ctx: &egui::Context) {
        if ctx.text_edit_focused() {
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
            contacts: self.contact_bars(),
            last_key: self.doc.scene().keyposes.last().map_or(0, |k| k.frame),
        };
        let action = timeline::show(ui, &view, &mut self.timeline, &mut self.playback.playhead);
        if let Some(key) = action.select {
            self.selection.key = Some(key);
        }
        if let Some((key, frame)) = action.retime {
            self.edit(SceneEdit::SetFrame { key, frame });
        }
        if let Some((index, first, last)) = action.retime_contact {
            self.retime_contact(index, first, last);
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
                .zip(self.keypose_frames())
                .collect();
            self.plots = PlotData {
                computed_for: Some(computed_for),
                key_distance: plots::key_distances(&frames, &keys),
                pairs: plots::pair_distances(&frames, &rig.map.parts),
                overlap: plots::overlaps(&frames, &rig.skeleton, &rig.map.indices),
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
            if let Some(note) = self.overlap_note() {
                ui.colored_label(ui.visuals().warn_fg_color, note);
            }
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
                    let mut text = format!("first chunk {:.1} ms", latency.as_secs_f64() * 1e3);
                    if let Some(shown) = self.view.clock.on_screen() {
                        text += &format!(", on screen {:.0} ms", shown.as_secs_f64() * 1e3);
                    }
                    ui.label(text);
                }
                if let Some(fps) = self.view.clock.frames_per_second() {
                    ui.label(format!("{fps:.0} frames/s"));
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
        self.frame_logic(ctx);
    }

    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.frame_ui(ui);
    }
}

impl EditorApp {
    /// Once per frame before the UI: the worker's events, playback, autosave, repaints.
    pub fn frame_logic(&mut self, ctx: &egui::Context) {
        self.view.clock.frame_started(Instant::now());
        let dropped: Vec<PathBuf> = ctx.input(|i| {
            i.raw
                .dropped_files
                .iter()
                .map(|f| f.path().to_owned())
                .collect()
        });
        self.open_dropped_files(dropped);
        // Feathered edges double the triangles of every line and shape, and a software
        // rasteriser's time goes with the triangles: the light look draws them hard-edged.
        let feathering = self.quality() != duet_render::gpu::Quality::Light;
        if ctx.tessellation_options(|o| o.feathering) != feathering {
            ctx.tessellation_options_mut(|o| o.feathering = feathering);
        }
        // Closing with unsaved changes asks first; the answer closes it (`frame_ui`).
        if ctx.input(|i| i.viewport().close_requested()) && !self.close_requested() {
            ctx.send_viewport_cmd(egui::ViewportCommand::CancelClose);
        }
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
        let waiting_unwoken = self.is_generating() && !self.view.worker_wakes;
        if self.playback.playing || waiting_unwoken || self.record.is_busy() {
            ctx.request_repaint();
        } else if self.rig.is_none() || self.pending_source.is_some() {
            ctx.request_repaint_after(Duration::from_millis(30));
        }
    }

    /// The whole window: panels, viewport, timeline, plots; then the frame's edits become one
    /// request.
    pub fn frame_ui(&mut self, ui: &mut egui::Ui) {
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
        self.pending_ui(&ctx);
        if self.quitting {
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        }
        // Edits made anywhere this frame become one request.
        self.sync_request();
    }
}
