//! The side panel: keyposes, the selected keypose's numeric fields, contacts, the model,
//! playback, files, record and export. Every widget that edits has a label the accessibility tree names it by.

use std::path::PathBuf;

use duet_engine::scene::{Keypose, RootEdit, SceneEdit, Who, from_frame};
use egui::{DragValue, Ui};

use super::app::{EditorApp, QualityChoice};
use super::playback::SPEEDS;

/// Frames a new keypose is placed after the playhead when the playhead's frame is taken.
const DEFAULT_GAP: usize = 30;

impl EditorApp {
    pub(super) fn side_panel(&mut self, ui: &mut Ui) {
        ui.heading("duet");
        self.keypose_section(ui);
        ui.separator();
        self.fields_section(ui);
        self.posing_section(ui);
        self.partner_section(ui);
        self.contacts_section(ui);
        ui.separator();
        self.model_section(ui);
        ui.separator();
        self.playback_section(ui);
        ui.separator();
        self.file_section(ui);
        ui.separator();
        self.record_section(ui);
        ui.separator();
        help_section(ui);
    }

    fn keypose_section(&mut self, ui: &mut Ui) {
        ui.strong("Keyposes");
        let keys: Vec<(usize, String)> = self
            .doc
            .scene()
            .keyposes
            .iter()
            .map(|k| (k.frame, k.label.clone()))
            .collect();
        for (i, (frame, label)) in keys.iter().enumerate() {
            let selected = self.selection.key == Some(i);
            let text = format!("{}: frame {frame}  {label}", i + 1);
            if ui.selectable_label(selected, text).clicked() {
                self.selection.key = Some(i);
                self.playback.playhead = *frame as f32;
            }
        }
        if keys.is_empty() {
            ui.weak("no keyposes: add one from the in-between");
        }
        ui.horizontal(|ui| {
            if ui
                .button("Add from in-between")
                .on_hover_text("a keypose of both characters as they are at the playhead")
                .clicked()
            {
                self.add_from_inbetween();
            }
            let remove = ui
                .add_enabled(self.selection.key.is_some(), egui::Button::new("Remove"))
                .on_hover_text("remove the selected keypose (one undo step)");
            if remove.clicked()
                && let Some(key) = self.selection.key
                && self.edit(SceneEdit::Remove { key })
            {
                self.clamp_selection();
            }
        });
        if let Some(key) = self.selection.key
            && let Some(current) = self.doc.scene().keyposes.get(key).map(|k| k.frame)
        {
            ui.horizontal(|ui| {
                let label = ui.label("Keypose frame");
                let mut frame = current;
                let response = ui
                    .add(DragValue::new(&mut frame).range(1..=100_000).speed(0.2))
                    .labelled_by(label.id)
                    .on_hover_text(
                        "the frame the selected keypose is reached on (30 frames a second); \
                         drag or type to retime it",
                    );
                self.gesture_for(&response);
                if frame != current {
                    self.edit(SceneEdit::SetFrame { key, frame });
                }
            });
        }
        if self.dataset.is_some() {
            self.dataset_picker(ui);
        }
    }

    fn dataset_picker(&mut self, ui: &mut Ui) {
        let Some(source) = &mut self.dataset else {
            return;
        };
        ui.label(format!("from the data set {}", source.dataset.name));
        let takes: Vec<String> = source.dataset.take_ids();
        let current = takes.get(source.take).cloned().unwrap_or_default();
        egui::ComboBox::from_label("Take")
            .selected_text(current)
            .show_ui(ui, |ui| {
                for (i, id) in takes.iter().enumerate() {
                    ui.selectable_value(&mut source.take, i, id);
                }
            });
        let last = source.frames_in_take().saturating_sub(1);
        source.frame = source.frame.min(last);
        ui.horizontal(|ui| {
            let label = ui.label(format!("Data frame {}", source.frame));
            ui.add(egui::Slider::new(&mut source.frame, 0..=last).show_value(false))
                .labelled_by(label.id);
        });
        if ui
            .button("Add from data set")
            .on_hover_text("a keypose of both characters as they stand in this take and frame")
            .clicked()
        {
            let at = self.free_frame_near(self.playback.frame().max(1));
            let made = match &self.dataset {
                Some(source) => source.keypose(self.doc.scene(), at),
                None => return,
            };
            match made {
                Ok(keypose) => self.insert_keypose(keypose),
                Err(e) => self.set_error(format!(
                    "cannot add the data set frame: {}",
                    crate::error_report(&e)
                )),
            }
        }
    }

    /// A frame for a new keypose: the playhead's, or the next free one after it.
    fn free_frame_near(&self, wanted: usize) -> usize {
        let taken = |f: usize| self.doc.scene().keyposes.iter().any(|k| k.frame == f);
        let mut f = wanted.max(1);
        if taken(f) {
            f += DEFAULT_GAP;
            while taken(f) {
                f += 1;
            }
        }
        f
    }

    fn insert_keypose(&mut self, keypose: Keypose) {
        let frame = keypose.frame;
        let index = self.doc.scene().insertion_index(frame);
        if self.edit(SceneEdit::Insert(keypose)) {
            self.selection.key = Some(index);
            self.set_info(format!("added a keypose at frame {frame}"));
        }
    }

    fn add_from_inbetween(&mut self) {
        let Some([a, b]) = self.frames_at_playhead() else {
            self.set_error("nothing to capture at the playhead yet");
            return;
        };
        let t = self.playback.frame();
        let at = self.free_frame_near(t.max(1));
        self.insert_keypose(Keypose {
            frame: at,
            poses: [from_frame(&a), from_frame(&b)],
            edits: Default::default(),
            label: format!("in-between frame {t}"),
            captured: None,
        });
    }

    /// A drag on a numeric field is one undo step.
    fn gesture_for(&mut self, response: &egui::Response) {
        if response.drag_started() {
            self.doc.begin_gesture();
        }
        if response.drag_stopped() {
            self.doc.end_gesture();
        }
    }

    fn fields_section(&mut self, ui: &mut Ui) {
        ui.strong("Selected keypose");
        ui.horizontal(|ui| {
            ui.label("Who").on_hover_text(
                "which character the fields and the viewport's gizmo move; choose A or B to pose \
                 a joint",
            );
            ui.selectable_value(&mut self.selection.who, Who::A, "A");
            ui.selectable_value(&mut self.selection.who, Who::B, "B");
            ui.selectable_value(&mut self.selection.who, Who::Both, "both");
        });
        let Some(key) = self.selection.key else {
            ui.weak("select a keypose to edit it");
            return;
        };
        let Some(edits) = self.doc.scene().keyposes.get(key).map(|k| k.edits) else {
            return;
        };
        let characters: &[usize] = match self.selection.who {
            Who::A => &[0],
            Who::B => &[1],
            Who::Both => &[0, 1],
        };
        egui::Grid::new("root edits").num_columns(2).show(ui, |ui| {
            for &c in characters {
                let name = ["A", "B"][c];
                let mut edit: RootEdit = edits[c];
                let mut changed = false;
                for axis in 0..2 {
                    let label = ui.label(format!("{name} {}", ["x", "z"][axis]));
                    let response = ui
                        .add(
                            DragValue::new(&mut edit.translation[axis])
                                .speed(0.01)
                                .suffix(" m")
                                .max_decimals(3),
                        )
                        .labelled_by(label.id);
                    changed |= response.changed();
                    self.gesture_for(&response);
                    ui.end_row();
                }
                let label = ui.label(format!("{name} yaw"));
                let response = ui
                    .add(
                        DragValue::new(&mut edit.yaw_degrees)
                            .speed(0.5)
                            .suffix("°")
                            .max_decimals(1),
                    )
                    .labelled_by(label.id);
                changed |= response.changed();
                self.gesture_for(&response);
                ui.end_row();
                if changed && edit != edits[c] {
                    self.edit(SceneEdit::SetEdit {
                        key,
                        character: c,
                        edit,
                    });
                }
            }
        });
    }

    fn model_section(&mut self, ui: &mut Ui) {
        ui.strong("Model");
        let label = self
            .model_label()
            .map_or("loading...".to_owned(), str::to_owned);
        ui.label(format!("current: {label}"));
        ui.horizontal(|ui| {
            let label = ui.label("Checkpoint");
            ui.add(egui::TextEdit::singleline(&mut self.fields.checkpoint).desired_width(150.0))
                .labelled_by(label.id);
        });
        ui.horizontal(|ui| {
            if ui
                .button("Browse checkpoint")
                .on_hover_text("choose a .safetensors checkpoint in a file dialog")
                .clicked()
                && let Some(path) = rfd::FileDialog::new()
                    .add_filter("duet checkpoint", &["safetensors"])
                    .pick_file()
            {
                self.fields.checkpoint = path.display().to_string();
                self.open_checkpoint(path);
            }
            if ui
                .button("Open checkpoint")
                .on_hover_text("open the checkpoint whose path is typed above")
                .clicked()
            {
                let path = self.fields.checkpoint.trim().to_owned();
                if path.is_empty() {
                    self.set_error("type the path of a .safetensors checkpoint first");
                } else {
                    self.open_checkpoint(PathBuf::from(path));
                }
            }
        });
        let mut settings = self.settings;
        ui.horizontal(|ui| {
            ui.checkbox(&mut settings.use_refiner, "Refiner")
                .on_hover_text(
                    "run the motion refiner, a second small network that cleans up each \
                     10-frame chunk the main network makes; untick it to see the main \
                     network's motion alone",
                );
            ui.checkbox(&mut settings.separate, "Separate bodies")
                .on_hover_text(
                    "push the two bodies apart where the in-between makes them pass through \
                     each other; keyposes are kept as posed, and the status line names any \
                     whose characters overlap",
                );
        });
        if let Some(mut share) = settings.prior_share {
            ui.add(egui::Slider::new(&mut share, 0.0..=1.0).text("Prior share"))
                .on_hover_text(
                    "This model mixes two in-betweens: the network's and a simple linear one \
                     fitted on the same data. The share is how much of every frame the linear \
                     one gives: 0 the network alone, 1 the linear one alone. It starts at the \
                     model's own share.",
                );
            settings.prior_share = Some(share);
        }
        ui.horizontal(|ui| {
            ui.checkbox(&mut settings.sample_z, "Sample z")
                .on_hover_text(
                    "Off: the network's single best guess of the motion between the keyposes. On: \
                 one of many plausible motions, drawn at random (the network's latent z) from \
                 the seed shown; the keyposes are reached either way.",
                );
            if ui
                .add_enabled(settings.sample_z, egui::Button::new("Reseed"))
                .on_hover_text(
                    "draw another random motion between the same keyposes (the next seed); \
                     tick Sample z first",
                )
                .on_disabled_hover_text("tick Sample z to draw random variations")
                .clicked()
            {
                settings.seed = settings.seed.wrapping_add(1);
            }
            if settings.sample_z {
                ui.label(format!("seed {}", settings.seed));
            }
        });
        self.settings = settings;
    }

    fn playback_section(&mut self, ui: &mut Ui) {
        ui.strong("Playback");
        ui.horizontal(|ui| {
            let text = if self.playback.playing {
                "Pause"
            } else {
                "Play"
            };
            if ui.button(text).on_hover_text("Space").clicked() {
                self.playback.playing = !self.playback.playing;
            }
            ui.checkbox(&mut self.playback.looping, "Loop")
                .on_hover_text("start again from the beginning at the end of the motion");
            egui::ComboBox::from_label("Speed")
                .selected_text(format!("{}x", self.playback.speed))
                .width(60.0)
                .show_ui(ui, |ui| {
                    for s in SPEEDS {
                        ui.selectable_value(&mut self.playback.speed, s, format!("{s}x"));
                    }
                });
        });
        ui.horizontal(|ui| {
            let auto = format!("Auto ({})", quality_name(self.auto_quality()));
            let shown = match self.view.quality {
                QualityChoice::Auto => auto.clone(),
                QualityChoice::Full => "Full".to_owned(),
                QualityChoice::Light => "Light".to_owned(),
            };
            egui::ComboBox::from_label("Quality")
                .selected_text(shown)
                .width(90.0)
                .show_ui(ui, |ui| {
                    ui.selectable_value(&mut self.view.quality, QualityChoice::Auto, auto);
                    ui.selectable_value(&mut self.view.quality, QualityChoice::Full, "Full");
                    ui.selectable_value(&mut self.view.quality, QualityChoice::Light, "Light");
                })
                .response
                .on_hover_text(
                    "How much the 3D view draws. Full: 4x antialiasing, a fine shadow and \
                     every keypose's ghost. Light: fewer mannequin triangles, no \
                     antialiasing, a coarser shadow and the selected keypose's ghost only, for \
                     software rendering. Auto picks Light on a software rasteriser such as \
                     llvmpipe. The motion is the same either way.",
                );
        });
        let end = self.timeline_end() as f32;
        ui.horizontal(|ui| {
            let label = ui.label(format!("Playhead {}", self.playback.frame()));
            ui.add(
                egui::Slider::new(&mut self.playback.playhead, 0.0..=end)
                    .integer()
                    .show_value(false),
            )
            .labelled_by(label.id);
        });
        ui.horizontal(|ui| {
            if ui
                .add_enabled(self.doc.can_undo(), egui::Button::new("Undo"))
                .on_hover_text("Ctrl+Z")
                .clicked()
            {
                self.undo();
            }
            if ui
                .add_enabled(self.doc.can_redo(), egui::Button::new("Redo"))
                .on_hover_text("Ctrl+Shift+Z")
                .clicked()
            {
                self.redo();
            }
        });
    }

    fn file_section(&mut self, ui: &mut Ui) {
        ui.strong("Scene file");
        ui.horizontal(|ui| {
            let label = ui.label("Scene path");
            ui.add(egui::TextEdit::singleline(&mut self.fields.scene).desired_width(150.0))
                .labelled_by(label.id);
        });
        ui.horizontal(|ui| {
            if ui
                .button("Save")
                .on_hover_text("save the scene to its file (or to the path above if it has none)")
                .clicked()
            {
                self.save();
            }
            if ui
                .button("Save as")
                .on_hover_text("save the scene to the path typed above")
                .clicked()
            {
                self.save_to_field();
            }
            if ui
                .button("Open")
                .on_hover_text("open the scene whose path is typed above")
                .clicked()
            {
                self.open_from_field();
            }
        });
        ui.horizontal(|ui| {
            let dialog = || rfd::FileDialog::new().add_filter("duet scene", &["json"]);
            if ui.button("Open...").clicked()
                && let Some(path) = dialog().pick_file()
            {
                self.fields.scene = path.display().to_string();
                self.open_scene(path);
            }
            if ui.button("Save as...").clicked()
                && let Some(path) = dialog().set_file_name("scene.json").save_file()
            {
                self.fields.scene = path.display().to_string();
                self.save_to(path);
            }
        });
        let recent: Vec<PathBuf> = self
            .recent
            .as_ref()
            .map(|r| r.entries().to_vec())
            .unwrap_or_default();
        if !recent.is_empty() {
            ui.label("Recent");
            for path in recent {
                let name = path.file_name().map_or_else(
                    || path.display().to_string(),
                    |n| n.to_string_lossy().into_owned(),
                );
                if ui
                    .button(name)
                    .on_hover_text(path.display().to_string())
                    .clicked()
                {
                    self.open_dropped(path);
                }
            }
        }
        if let Some(path) = self.autosave_path() {
            ui.weak(format!("autosave: {}", path.display()));
        }
    }

    fn save_to_field(&mut self) {
        if let Some(path) = self.field_path() {
            self.save_to(path);
        }
    }

    fn open_from_field(&mut self) {
        let Some(path) = self.field_path() else {
            return;
        };
        self.open_scene(path);
    }

    /// Files dropped onto the window together: two BVH files are a pair, opened as the data
    /// set keyposes are picked from; every other file is opened on its own.
    pub(super) fn open_dropped_files(&mut self, paths: Vec<PathBuf>) {
        use duet_motion::output::Kind;
        let (bvh, others): (Vec<PathBuf>, Vec<PathBuf>) = paths
            .into_iter()
            .partition(|p| Kind::from_extension(p) == Some(Kind::Bvh));
        match bvh.as_slice() {
            [] => {}
            [a, b] => self.open_bvh_pair(a, b),
            _ => self.set_error(format!(
                "dropped {}: drop the two BVH files of a pair together",
                bvh.iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            )),
        }
        for path in others {
            self.open_dropped(path);
        }
    }

    /// A BVH pair as a one-take data set for "Add from data set", refused when its joints are
    /// not the scene's.
    fn open_bvh_pair(&mut self, a: &std::path::Path, b: &std::path::Path) {
        let mut sorted = [a.to_owned(), b.to_owned()];
        sorted.sort();
        match duet_data::PairDataset::from_pair(&sorted[0], &sorted[1]) {
            Ok(dataset) if dataset.joint_map.names != self.doc.scene().joints => {
                self.set_error(format!(
                    "the pair {} and {} has other joints ({}) than this scene ({})",
                    sorted[0].display(),
                    sorted[1].display(),
                    dataset.joint_map.len(),
                    self.doc.scene().joints.len()
                ));
            }
            Ok(dataset) => {
                let frames = dataset.frame_count();
                self.dataset = Some(super::dataset::DatasetSource {
                    dataset,
                    take: 0,
                    frame: 0,
                });
                self.set_info(format!(
                    "opened the pair {} and {} ({frames} frames): add keyposes from it below the list",
                    sorted[0].display(),
                    sorted[1].display()
                ));
            }
            Err(e) => self.set_error(format!("cannot open the dropped pair: {e}")),
        }
    }

    /// A file dropped onto the window: a checkpoint is opened as the model, a scene as the
    /// scene; anything else is refused in the status line.
    pub(super) fn open_dropped(&mut self, path: PathBuf) {
        use duet_motion::output::Kind;
        match Kind::from_extension(&path) {
            Some(Kind::Checkpoint) => {
                self.fields.checkpoint = path.display().to_string();
                self.open_checkpoint(path);
            }
            Some(Kind::Json) => {
                self.fields.scene = path.display().to_string();
                self.open_scene(path);
            }
            _ => self.set_error(format!(
                "cannot open the dropped {}: drop a .safetensors checkpoint, a scene .json or \
                 the two BVH files of a pair",
                path.display()
            )),
        }
    }
}

/// The Help entry at the bottom of the side panel: the keyboard shortcuts and what the mouse
/// does in the viewport, closed until opened.
fn help_section(ui: &mut Ui) {
    egui::CollapsingHeader::new("Help: keys and mouse")
        .default_open(false)
        .show(ui, |ui| {
            egui::Grid::new("help keys").num_columns(2).show(ui, |ui| {
                for (key, what) in [
                    ("Space", "play or pause"),
                    ("Ctrl+Z", "undo"),
                    ("Ctrl+Shift+Z", "redo"),
                    ("drag", "orbit the view"),
                    ("right, middle or shift-drag", "pan"),
                    ("scroll", "zoom"),
                    (
                        "drag the floor disc",
                        "move the selected keypose's character",
                    ),
                    ("drag the floor ring", "turn it about the vertical"),
                    ("click a joint", "pick it to pose (with A or B chosen)"),
                    ("drag a joint's ring or ball", "turn the joint"),
                    ("drag a hand, ankle, head or hip square", "reach it there"),
                    (
                        "drop a file on the window",
                        "open a checkpoint, scene or BVH pair",
                    ),
                ] {
                    ui.label(key);
                    ui.label(what);
                    ui.end_row();
                }
            });
            ui.weak("Keys do nothing while a text field has focus. Every edit is one undo step.");
        });
}

fn quality_name(quality: duet_render::gpu::Quality) -> &'static str {
    match quality {
        duet_render::gpu::Quality::Full => "full",
        duet_render::gpu::Quality::Light => "light",
    }
}
