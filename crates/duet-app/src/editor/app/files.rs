//! The scene's file: save, open, the autosave beside it, and the question asked before an
//! action would drop unsaved changes (opening another scene, closing the window).

use std::path::PathBuf;

use duet_engine::storage::{self, Autosave, Recovery};

use super::EditorApp;

/// An action held back because the scene has unsaved changes, until the user answers.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Pending {
    /// Open this scene file in place of the current one.
    Open(PathBuf),
    /// Close the editor.
    Quit,
}

/// The user's answer to the unsaved-changes question.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Answer {
    /// Save the scene first (to its file, or to the path typed in the panel), then go on.
    Save,
    /// Go on and drop the changes (and their autosave).
    Discard,
    /// Keep the scene as it is and do nothing.
    Cancel,
}

impl EditorApp {
    /// The action waiting for an answer about unsaved changes, if any.
    pub fn pending(&self) -> Option<&Pending> {
        self.pending.as_ref()
    }

    /// Writes the scene to `path`; true when it is on disk. The autosave it had until now is
    /// removed (its work is saved), and from now on it autosaves beside `path`.
    pub(in crate::editor) fn save_to(&mut self, path: PathBuf) -> bool {
        match storage::save_atomic(&path, self.doc.scene()) {
            Ok(()) => {
                self.doc.mark_saved();
                // The autosave of the file (or unsaved scene) it was, then any left beside the
                // file it is now: both hold nothing the saved file does not.
                self.clear_autosave();
                self.remember(&path);
                self.set_info(format!("saved {}", path.display()));
                self.adopt_path(path);
                self.clear_autosave();
                true
            }
            Err(e) => {
                self.set_error(format!("cannot save: {e}"));
                false
            }
        }
    }

    /// Saves to the scene's own file, or to the path typed in the panel when it has none.
    pub(in crate::editor) fn save(&mut self) -> bool {
        match self.scene_path.clone() {
            Some(path) => self.save_to(path),
            None => self.field_path().is_some_and(|path| self.save_to(path)),
        }
    }

    /// The path typed in the panel's scene field.
    pub(in crate::editor) fn field_path(&mut self) -> Option<PathBuf> {
        let text = self.fields.scene.trim();
        if text.is_empty() {
            self.set_error("type a scene path (.json) first");
            None
        } else {
            Some(PathBuf::from(text))
        }
    }

    /// Opens the scene at `path`, after asking when the current scene has unsaved changes.
    pub fn open_scene(&mut self, path: PathBuf) {
        if self.doc.is_dirty() {
            self.pending = Some(Pending::Open(path));
        } else {
            self.open_scene_now(path);
        }
    }

    /// Opens the scene at `path` with a fresh undo history (an undo must not bring back a
    /// scene of another file for Save to write into this one); a newer autosave of it is
    /// offered back as unsaved changes, as at start-up.
    fn open_scene_now(&mut self, path: PathBuf) {
        let saved = match storage::load(&path) {
            Ok(scene) => scene,
            Err(e) => return self.set_error(format!("cannot open the scene: {e}")),
        };
        if saved.joints != self.doc.scene().joints {
            return self.set_error(format!(
                "{} is a scene for other joints ({}), not this model's",
                path.display(),
                saved.joints.len()
            ));
        }
        let (recovered, corrupt) = match Autosave::recover(Some(&path)) {
            Recovery::Scene(r) if r.joints == saved.joints => (Some(r), None),
            Recovery::Corrupt { kept, error } => (
                None,
                Some(format!(
                    "; its autosave does not load ({error}) and was kept as {}",
                    kept.display()
                )),
            ),
            Recovery::Scene(_) | Recovery::Nothing => (None, None),
        };
        // The scene being left is either saved or its changes were discarded: its autosave
        // has nothing left to offer.
        self.clear_autosave();
        self.remember(&path);
        match recovered {
            Some(scene) => {
                self.doc.open(scene, false);
                self.set_info(format!(
                    "opened {} with unsaved changes recovered from its autosave",
                    path.display()
                ));
            }
            None => {
                self.doc.open(saved, true);
                match corrupt {
                    Some(note) => self.set_error(format!("opened {}{note}", path.display())),
                    None => self.set_info(format!("opened {}", path.display())),
                }
            }
        }
        self.selection.key = (!self.doc.scene().keyposes.is_empty()).then_some(0);
        self.selection.joint = None;
        self.camera_fitted = false;
        self.adopt_path(path);
    }

    /// The scene's file is `path` from now on: Save writes there, the autosave goes beside it.
    fn adopt_path(&mut self, path: PathBuf) {
        if let Some(autosave) = &mut self.autosave {
            autosave.set_scene_path(Some(&path));
        }
        self.fields.scene = path.display().to_string();
        self.scene_path = Some(path);
    }

    fn clear_autosave(&mut self) {
        if let Some(autosave) = &mut self.autosave
            && let Err(e) = autosave.clear()
        {
            self.status = super::Status {
                text: format!("cannot remove the autosave: {e}"),
                error: true,
            };
        }
    }

    /// The window was asked to close: with unsaved changes the close is cancelled and the
    /// question asked; true when the editor may close now.
    pub fn close_requested(&mut self) -> bool {
        if self.quitting || !self.doc.is_dirty() {
            return true;
        }
        self.pending = Some(Pending::Quit);
        false
    }

    /// Whether the user chose to close (the editor closes at the end of this frame).
    pub fn is_quitting(&self) -> bool {
        self.quitting
    }

    /// Answers the unsaved-changes question (the dialog's buttons do this).
    pub fn answer(&mut self, answer: Answer) {
        let Some(pending) = self.pending.take() else {
            return;
        };
        match answer {
            Answer::Cancel => return,
            // A failed save keeps the changes and drops the action; the status line says why
            // (a scene without a file needs a path typed in the panel first).
            Answer::Save if !self.save() => return,
            Answer::Save => {}
            Answer::Discard => self.clear_autosave(),
        }
        match pending {
            Pending::Open(path) => self.open_scene_now(path),
            Pending::Quit => self.quitting = true,
        }
    }

    /// The unsaved-changes dialog, while an action waits for an answer.
    pub(super) fn pending_ui(&mut self, ctx: &egui::Context) {
        let Some(pending) = &self.pending else {
            return;
        };
        let action = match pending {
            Pending::Open(path) => format!("Open {}", path.display()),
            Pending::Quit => "Close the editor".to_owned(),
        };
        let mut answer = None;
        let modal = egui::Modal::new(egui::Id::unique("unsaved changes")).show(ctx, |ui| {
            ui.strong("Unsaved changes");
            ui.label(format!(
                "{action}: the scene has changes that are not saved."
            ));
            ui.horizontal(|ui| {
                if ui.button("Save first").clicked() {
                    answer = Some(Answer::Save);
                }
                if ui.button("Discard changes").clicked() {
                    answer = Some(Answer::Discard);
                }
                if ui.button("Cancel").clicked() {
                    answer = Some(Answer::Cancel);
                }
            });
        });
        if modal.should_close() && answer.is_none() {
            answer = Some(Answer::Cancel);
        }
        if let Some(answer) = answer {
            self.answer(answer);
        }
    }
}
