//! The open scene with its undo history, a revision that changes on every change (requests to
//! the inference worker carry it), and whether it differs from what was last saved.

use crate::scene::{SceneDoc, SceneEdit, SceneError};

/// Undo steps kept; older ones are dropped.
pub const UNDO_LIMIT: usize = 500;

/// A scene state and the identity of its content (for the dirty flag).
#[derive(Clone, Debug)]
struct State {
    scene: SceneDoc,
    id: u64,
}

/// The scene being edited.
#[derive(Debug)]
pub struct Document {
    current: State,
    undo: Vec<State>,
    redo: Vec<State>,
    revision: u64,
    next_id: u64,
    saved_id: Option<u64>,
    /// The state before the running gesture, and whether the gesture changed anything yet.
    gesture: Option<bool>,
}

impl Document {
    /// A document holding `scene`, clean (as if just loaded or saved).
    pub fn new(scene: SceneDoc) -> Self {
        Self {
            current: State { scene, id: 0 },
            undo: Vec::new(),
            redo: Vec::new(),
            revision: 1,
            next_id: 1,
            saved_id: Some(0),
            gesture: None,
        }
    }

    pub fn scene(&self) -> &SceneDoc {
        &self.current.scene
    }

    /// Changes on every change of the scene, undo and redo included; never goes back.
    pub fn revision(&self) -> u64 {
        self.revision
    }

    fn fresh_id(&mut self) -> u64 {
        let id = self.next_id;
        self.next_id += 1;
        id
    }

    /// Replaces the scene by `scene` as one undo step (unless a gesture is running, which is
    /// one step as a whole).
    fn commit(&mut self, scene: SceneDoc) {
        let id = self.fresh_id();
        let before = std::mem::replace(&mut self.current, State { scene, id });
        match self.gesture {
            Some(true) => {}
            Some(false) => {
                self.push_undo(before);
                self.gesture = Some(true);
            }
            None => self.push_undo(before),
        }
        self.redo.clear();
        self.revision += 1;
    }

    fn push_undo(&mut self, state: State) {
        self.undo.push(state);
        if self.undo.len() > UNDO_LIMIT {
            self.undo.remove(0);
        }
    }

    /// Applies an edit as one undo step. An edit that fails or would leave an invalid scene is
    /// refused and leaves the scene untouched.
    pub fn apply(&mut self, edit: SceneEdit) -> Result<(), SceneError> {
        let mut scene = self.current.scene.clone();
        scene.apply_edit(edit)?;
        scene.validate()?;
        if scene != self.current.scene {
            self.commit(scene);
        }
        Ok(())
    }

    /// Starts a gesture (a drag): the edits until [`Self::end_gesture`] are one undo step.
    pub fn begin_gesture(&mut self) {
        if self.gesture.is_none() {
            self.gesture = Some(false);
        }
    }

    pub fn end_gesture(&mut self) {
        self.gesture = None;
    }

    /// Whether a gesture is running.
    pub fn in_gesture(&self) -> bool {
        self.gesture.is_some()
    }

    /// Goes back one step; false when there is none.
    pub fn undo(&mut self) -> bool {
        self.gesture = None;
        let Some(previous) = self.undo.pop() else {
            return false;
        };
        let now = std::mem::replace(&mut self.current, previous);
        self.redo.push(now);
        self.revision += 1;
        true
    }

    /// Goes forward one undone step; false when there is none.
    pub fn redo(&mut self) -> bool {
        self.gesture = None;
        let Some(next) = self.redo.pop() else {
            return false;
        };
        let now = std::mem::replace(&mut self.current, next);
        self.push_undo(now);
        self.revision += 1;
        true
    }

    pub fn can_undo(&self) -> bool {
        !self.undo.is_empty()
    }

    pub fn can_redo(&self) -> bool {
        !self.redo.is_empty()
    }

    /// Opens another scene in this document: the undo history starts afresh (an undo must not
    /// bring back a scene that belongs to another file, which a save would then write there),
    /// the revision moves on, and the scene is clean when it is what its file holds (`saved`),
    /// unsaved otherwise (an autosave recovered in its place).
    pub fn open(&mut self, scene: SceneDoc, saved: bool) {
        let id = self.fresh_id();
        self.current = State { scene, id };
        self.undo.clear();
        self.redo.clear();
        self.gesture = None;
        self.revision += 1;
        self.saved_id = saved.then_some(id);
    }

    /// A document holding `scene` that differs from what is on disk (a recovered autosave).
    pub fn unsaved(scene: SceneDoc) -> Self {
        let mut doc = Self::new(scene);
        doc.saved_id = None;
        doc
    }

    /// Whether the scene differs from the one last saved (or loaded with [`Self::new`]).
    pub fn is_dirty(&self) -> bool {
        self.saved_id != Some(self.current.id)
    }

    /// The current scene is what is on disk now.
    pub fn mark_saved(&mut self) {
        self.saved_id = Some(self.current.id);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{RootEdit, Who};

    fn doc() -> Document {
        Document::new(crate::scene::tests::scene())
    }

    fn translate(dx: f32) -> SceneEdit {
        SceneEdit::Translate {
            key: 0,
            who: Who::A,
            delta: [dx, 0.0],
        }
    }

    #[test]
    fn undo_and_redo_step_through_edits() {
        let mut d = doc();
        let original = d.scene().clone();
        let r0 = d.revision();
        assert!(!d.is_dirty());
        d.apply(translate(0.5)).unwrap();
        let after = d.scene().clone();
        assert!(d.is_dirty());
        assert!(d.revision() > r0);
        assert_eq!(d.scene().keyposes[0].edits[0].translation, [0.5, 0.0]);
        assert!(d.undo());
        assert_eq!(d.scene(), &original);
        assert!(!d.is_dirty(), "back at the saved state");
        assert!(d.redo());
        assert_eq!(d.scene(), &after);
        assert!(!d.redo());
        let r = d.revision();
        assert!(d.undo());
        assert!(!d.undo());
        assert!(d.revision() > r);
    }

    #[test]
    fn a_rejected_edit_leaves_the_scene_untouched() {
        let mut d = doc();
        let before = d.scene().clone();
        let r = d.revision();
        let err = d.apply(translate(30.0)).unwrap_err();
        assert!(matches!(err, SceneError::TooFar { .. }));
        assert!(d.apply(SceneEdit::Remove { key: 7 }).is_err());
        assert_eq!(d.scene(), &before);
        assert_eq!(d.revision(), r);
        assert!(!d.can_undo());
    }

    #[test]
    fn a_gesture_is_one_undo_step() {
        let mut d = doc();
        d.begin_gesture();
        for _ in 0..10 {
            d.apply(translate(0.1)).unwrap();
        }
        d.end_gesture();
        d.apply(SceneEdit::SetEdit {
            key: 1,
            character: 1,
            edit: RootEdit {
                translation: [0.0, 0.2],
                yaw_degrees: 15.0,
            },
        })
        .unwrap();
        assert!(d.undo());
        assert!((d.scene().keyposes[0].edits[0].translation[0] - 1.0).abs() < 1e-5);
        assert!(d.undo());
        assert_eq!(d.scene().keyposes[0].edits[0].translation, [0.0, 0.0]);
        assert!(!d.undo());
        // A gesture that changes nothing adds no step.
        d.begin_gesture();
        d.end_gesture();
        assert!(!d.can_undo());
    }

    #[test]
    fn opening_a_scene_starts_a_fresh_history_and_says_whether_it_is_saved() {
        let mut d = doc();
        d.apply(translate(0.5)).unwrap();
        let r = d.revision();
        let mut other = d.scene().clone();
        other.keyposes.pop();
        d.open(other.clone(), true);
        assert_eq!(d.scene(), &other);
        assert!(d.revision() > r);
        assert!(!d.is_dirty());
        assert!(!d.can_undo(), "the scene before belongs to another file");
        assert!(!d.can_redo());
        d.apply(translate(0.25)).unwrap();
        assert!(d.undo());
        assert!(!d.is_dirty(), "back at the opened file");
        d.open(other.clone(), false);
        assert!(
            d.is_dirty(),
            "a recovered autosave is not what the file holds"
        );
        d.mark_saved();
        assert!(!d.is_dirty());
        assert!(Document::unsaved(other).is_dirty());
    }
}
