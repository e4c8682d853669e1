//! Scenes on disk: JSON, written atomically (a temporary file in the same folder, written,
//! flushed to the disk, then renamed over the target), so that a crash or a power cut during a
//! save leaves the previous file intact; read back with validation and errors that say what
//! is wrong; and an autosave beside the scene (or in a per-user folder while the scene has no
//! file yet) to recover from.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use duet_motion::output::AtomicFile;
use std::time::{Duration, Instant};

use serde::Deserialize;

use crate::document::Document;
use crate::scene::{FORMAT, SceneDoc, SceneError};

#[derive(Debug, thiserror::Error)]
pub enum StorageError {
    #[error(transparent)]
    Budget(#[from] duet_motion::budget::BudgetError),
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} is not a duet scene: {message}")]
    Malformed { path: PathBuf, message: String },
    #[error("{path} is not a usable scene: {source}")]
    Invalid { path: PathBuf, source: SceneError },
    #[error("the scene was not saved to {path}, it is not valid: {source}")]
    NotSaved { path: PathBuf, source: SceneError },
    #[error("the scene was not saved over {path}: {reason}; choose another name")]
    NotAScene { path: PathBuf, reason: String },
}

/// Whether a file name is one of [`save_atomic`]'s temporary files (left behind by a crash).
pub use duet_motion::output::is_temp_file;

/// Saves a valid scene so that `path` holds either the old file or the new one, whole, at any
/// moment: the JSON goes to a temporary file in the same folder
/// ([`duet_motion::output::AtomicFile`]), is flushed to the disk, and is renamed over `path`.
/// On any error the temporary file is removed and `path` is untouched. An invalid scene is
/// refused, so a saved scene always loads; so is a `path` that holds something other than a
/// scene ([`check_target`]).
pub fn save_atomic(path: &Path, scene: &SceneDoc) -> Result<(), StorageError> {
    scene.validate().map_err(|source| StorageError::NotSaved {
        path: path.to_owned(),
        source,
    })?;
    check_target(path)?;
    let mut json = serde_json::to_vec(scene).map_err(|e| StorageError::Write {
        path: path.to_owned(),
        source: std::io::Error::other(e),
    })?;
    json.push(b'\n');
    let mut file = AtomicFile::create(path).map_err(|source| StorageError::Write {
        path: path.to_owned(),
        source,
    })?;
    file.write_all(&json)
        .and_then(|()| file.commit())
        .map_err(|source| StorageError::Write {
            path: path.to_owned(),
            source,
        })
}

/// A scene file's `format` field, read before the rest.
#[derive(Deserialize)]
struct Peek {
    format: Option<serde_json::Value>,
}

/// Refuses a save over a file that is not a scene: a folder, another kind of file (a model,
/// a BVH), or JSON without a scene's `format` field (a split, a training configuration). A
/// missing or empty file, or a scene of any version, may be replaced.
pub fn check_target(path: &Path) -> Result<(), StorageError> {
    let refuse = |reason: String| StorageError::NotAScene {
        path: path.to_owned(),
        reason,
    };
    duet_motion::output::check(path, duet_motion::output::Kind::Json, &[])
        .map_err(|e| refuse(e.to_string()))?;
    if fs::metadata(path).map_or(true, |m| m.len() == 0) {
        return Ok(());
    }
    let text = duet_motion::budget::read_text(path, duet_motion::budget::MAX_JSON_BYTES)
        .map_err(|e| refuse(e.to_string()))?;
    match serde_json::from_str::<Peek>(&text) {
        Ok(Peek {
            format: Some(serde_json::Value::Number(_)),
        }) => Ok(()),
        _ => Err(refuse("it holds JSON that is not a duet scene".into())),
    }
}

/// The user's state folder for duet: `$XDG_STATE_HOME/duet`, else `~/.local/state/duet`, else
/// the temporary folder.
pub fn state_dir() -> PathBuf {
    std::env::var_os("XDG_STATE_HOME")
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .or_else(|| {
            std::env::var_os("HOME")
                .filter(|v| !v.is_empty())
                .map(|h| PathBuf::from(h).join(".local").join("state"))
        })
        .unwrap_or_else(std::env::temp_dir)
        .join("duet")
}

/// The files opened or saved last (checkpoints and scenes), newest first, kept in a small JSON
/// file (by default `recent.json` in [`state_dir`]).
#[derive(Clone, Debug, PartialEq)]
pub struct RecentFiles {
    path: PathBuf,
    entries: Vec<PathBuf>,
}

impl RecentFiles {
    /// At most this many are kept.
    pub const MAX: usize = 8;

    /// The list stored at `path`; a missing or unreadable list is an empty one.
    pub fn load(path: PathBuf) -> Self {
        let entries = duet_motion::budget::read_text(&path, duet_motion::budget::MAX_JSON_BYTES)
            .ok()
            .and_then(|t| serde_json::from_str::<Vec<PathBuf>>(&t).ok())
            .unwrap_or_default()
            .into_iter()
            .take(Self::MAX)
            .collect();
        Self { path, entries }
    }

    pub fn entries(&self) -> &[PathBuf] {
        &self.entries
    }

    /// Puts `file` first (once) and writes the list.
    pub fn push(&mut self, file: &Path) -> Result<(), StorageError> {
        let file = file.canonicalize().unwrap_or_else(|_| file.to_owned());
        self.entries.retain(|e| e != &file);
        self.entries.insert(0, file);
        self.entries.truncate(Self::MAX);
        if let Some(dir) = self.path.parent() {
            fs::create_dir_all(dir).map_err(|source| StorageError::Write {
                path: dir.to_owned(),
                source,
            })?;
        }
        let json = serde_json::to_vec_pretty(&self.entries).map_err(|e| StorageError::Write {
            path: self.path.clone(),
            source: std::io::Error::other(e),
        })?;
        duet_motion::output::write_atomic(&self.path, &json).map_err(|source| StorageError::Write {
            path: self.path.clone(),
            source,
        })
    }
}

/// Reads and validates a scene.
pub fn load(path: &Path) -> Result<SceneDoc, StorageError> {
    let text = duet_motion::budget::read_text(path, duet_motion::budget::MAX_JSON_BYTES)?;
    parse(&text, path)
}

/// Parses and validates a scene's JSON; `path` names it in errors.
pub fn parse(text: &str, path: &Path) -> Result<SceneDoc, StorageError> {
    let malformed = |message: String| StorageError::Malformed {
        path: path.to_owned(),
        message,
    };
    // The format first, so that a file from another version says so instead of failing on the
    // first field that changed.
    let peek: Peek = serde_json::from_str(text).map_err(|e| malformed(e.to_string()))?;
    match peek.format {
        None => return Err(malformed("it has no 'format' field".into())),
        Some(serde_json::Value::Number(n)) if n.as_u64() == Some(u64::from(FORMAT)) => {}
        Some(serde_json::Value::Number(n)) => {
            let found = n
                .as_u64()
                .map_or(u32::MAX, |v| v.min(u64::from(u32::MAX)) as u32);
            return Err(StorageError::Invalid {
                path: path.to_owned(),
                source: SceneError::Format { found },
            });
        }
        Some(other) => return Err(malformed(format!("its 'format' is {other}, not a number"))),
    }
    let scene: SceneDoc = serde_json::from_str(text).map_err(|e| {
        let message = e.to_string();
        // JSON has no NaN: a non-finite number was written as null.
        if message.contains("null") {
            malformed(format!("{message} (a missing or non-finite number)"))
        } else {
            malformed(message)
        }
    })?;
    scene.validate().map_err(|source| StorageError::Invalid {
        path: path.to_owned(),
        source,
    })?;
    Ok(scene)
}

/// Saves the open scene now and then while it has unsaved changes, to a file of its own:
/// `<scene's file name>.autosave.json` beside the scene (`fight.json.autosave.json`: the whole
/// name, so that `fight.json` and `fight.bak` never share one), or [`Autosave::unsaved_path`]
/// while the scene has no file.
#[derive(Debug)]
pub struct Autosave {
    path: PathBuf,
    interval: Duration,
    last_save: Option<Instant>,
    saved_revision: Option<u64>,
}

impl Autosave {
    /// The autosave of a scene file, or of an unsaved scene.
    pub fn path_for(scene: Option<&Path>) -> PathBuf {
        match scene {
            Some(scene) => {
                let mut name = scene.file_name().unwrap_or_default().to_owned();
                name.push(".autosave.json");
                scene.with_file_name(name)
            }
            None => Self::unsaved_path(),
        }
    }

    /// Where an unsaved scene's autosave goes: the user's state folder
    /// (`$XDG_STATE_HOME/duet`, else `~/.local/state/duet`), else the temporary folder.
    pub fn unsaved_path() -> PathBuf {
        state_dir().join("unsaved.autosave.json")
    }

    /// An autosave for the scene at `scene` (None: not saved yet), every `interval` at most.
    pub fn new(scene: Option<&Path>, interval: Duration) -> Self {
        Self::at(Self::path_for(scene), interval)
    }

    /// An autosave to exactly this file.
    pub fn at(path: PathBuf, interval: Duration) -> Self {
        Self {
            path,
            interval,
            last_save: None,
            saved_revision: None,
        }
    }

    /// The scene got a file (Save As): autosave beside it from now on.
    pub fn set_scene_path(&mut self, scene: Option<&Path>) {
        self.path = Self::path_for(scene);
        self.saved_revision = None;
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Saves the document to the autosave file when it has unsaved changes not autosaved yet
    /// and `interval` has passed since the last autosave. True when it saved.
    pub fn tick(&mut self, doc: &Document, now: Instant) -> Result<bool, StorageError> {
        if !doc.is_dirty() || self.saved_revision == Some(doc.revision()) {
            return Ok(false);
        }
        if let Some(last) = self.last_save
            && now.saturating_duration_since(last) < self.interval
        {
            return Ok(false);
        }
        if let Some(dir) = self.path.parent().filter(|d| !d.as_os_str().is_empty()) {
            fs::create_dir_all(dir).map_err(|source| StorageError::Write {
                path: self.path.clone(),
                source,
            })?;
        }
        self.last_save = Some(now);
        save_atomic(&self.path, doc.scene())?;
        self.saved_revision = Some(doc.revision());
        Ok(true)
    }

    /// Removes the autosave (after the scene itself was saved, or the user declined to
    /// recover). A missing file is not an error.
    pub fn clear(&mut self) -> Result<(), StorageError> {
        self.saved_revision = None;
        match fs::remove_file(&self.path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(StorageError::Write {
                path: self.path.clone(),
                source: e,
            }),
            _ => Ok(()),
        }
    }

    /// The autosaved scene for `scene` (None: the unsaved scene), when there is one that loads,
    /// is not older than the scene file and differs from it: what a crash would otherwise have
    /// lost.
    pub fn recover(scene: Option<&Path>) -> Recovery {
        Self::recover_from(&Self::path_for(scene), scene)
    }

    /// [`Self::recover`] from an explicit autosave file.
    pub fn recover_from(autosave: &Path, scene: Option<&Path>) -> Recovery {
        if !autosave.is_file() {
            return Recovery::Nothing;
        }
        let saved = match load(autosave) {
            Ok(saved) => saved,
            Err(e) => return set_aside(autosave, &e.to_string()),
        };
        if let Some(scene) = scene
            && let Ok(on_disk) = load(scene)
        {
            let modified = |p: &Path| fs::metadata(p).and_then(|m| m.modified()).ok();
            if on_disk == saved {
                return Recovery::Nothing;
            }
            if let (Some(a), Some(s)) = (modified(autosave), modified(scene))
                && a < s
            {
                return Recovery::Nothing;
            }
        }
        Recovery::Scene(saved)
    }
}

/// What an autosave gives back when a scene is opened.
#[derive(Clone, Debug, PartialEq)]
pub enum Recovery {
    /// No autosave, or none newer than the scene on disk.
    Nothing,
    /// Unsaved changes of the scene (or of the last unsaved session).
    Scene(SceneDoc),
    /// The autosave is there but does not load (a half-written file of another version, a
    /// disk error, an edit by hand). It is moved aside to `kept`, not deleted, so that the
    /// next autosave does not replace what may still be recovered by hand; `error` says why.
    Corrupt { kept: PathBuf, error: String },
}

impl Recovery {
    /// The recovered scene, if any.
    pub fn into_scene(self) -> Option<SceneDoc> {
        match self {
            Recovery::Scene(scene) => Some(scene),
            Recovery::Nothing | Recovery::Corrupt { .. } => None,
        }
    }
}

/// Renames a corrupt autosave to the first free `NAME.corrupt`, `NAME.corrupt-2`, ... beside
/// it; where that fails it stays where it is (and says so).
fn set_aside(autosave: &Path, error: &str) -> Recovery {
    let name = autosave
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let free = (1..=100)
        .map(|i| {
            let suffix = if i == 1 {
                ".corrupt".to_owned()
            } else {
                format!(".corrupt-{i}")
            };
            autosave.with_file_name(format!("{name}{suffix}"))
        })
        .find(|p| !p.exists());
    let kept = match free {
        Some(kept) if fs::rename(autosave, &kept).is_ok() => kept,
        _ => autosave.to_owned(),
    };
    Recovery::Corrupt {
        kept,
        error: error.to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::SceneEdit;
    use crate::scene::Who;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("duet-engine-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn save_and_load_round_trip() {
        let d = dir("roundtrip");
        let path = d.join("scene.json");
        let scene = crate::scene::tests::scene();
        save_atomic(&path, &scene).unwrap();
        assert_eq!(load(&path).unwrap(), scene);
        // No temporary file is left behind.
        let names: Vec<String> = fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["scene.json"]);
    }

    #[test]
    fn recent_files_keep_the_newest_first_once_and_survive_a_reload() {
        let d = dir("recent");
        let list = d.join("state").join("recent.json");
        let mut recent = RecentFiles::load(list.clone());
        assert!(recent.entries().is_empty());
        let files: Vec<PathBuf> = (0..10).map(|i| d.join(format!("s{i}.json"))).collect();
        for f in &files {
            fs::write(f, "{}").unwrap();
            recent.push(f).unwrap();
        }
        recent.push(&files[3]).unwrap();
        let again = RecentFiles::load(list.clone());
        assert_eq!(again, recent);
        assert_eq!(again.entries().len(), RecentFiles::MAX);
        assert_eq!(again.entries()[0], files[3].canonicalize().unwrap());
        assert_eq!(again.entries()[1], files[9].canonicalize().unwrap());
        assert_eq!(
            again
                .entries()
                .iter()
                .filter(|e| e.ends_with("s3.json"))
                .count(),
            1
        );
        // A broken list is an empty one, not an error.
        fs::write(&list, "not json").unwrap();
        assert!(RecentFiles::load(list).entries().is_empty());
    }

    #[test]
    fn bad_files_get_clear_errors() {
        let d = dir("bad");
        let scene = crate::scene::tests::scene();
        let write = |name: &str, text: &str| {
            let p = d.join(name);
            fs::write(&p, text).unwrap();
            p
        };
        let err = load(&write("junk.json", "{ \"format\": 1, ")).unwrap_err();
        assert!(matches!(err, StorageError::Malformed { .. }), "{err}");
        assert!(err.to_string().contains("line 1"), "{err}");

        let mut v = serde_json::to_value(&scene).unwrap();
        v["format"] = 7.into();
        let err = load(&write("v7.json", &v.to_string())).unwrap_err();
        assert!(
            err.to_string().contains("format 7 is not supported"),
            "{err}"
        );

        let mut v = serde_json::to_value(&scene).unwrap();
        v["keyposes"][0]["poses"][0][2][1] = serde_json::Value::Null;
        let err = load(&write("nan.json", &v.to_string())).unwrap_err();
        assert!(err.to_string().contains("non-finite"), "{err}");

        let mut v = serde_json::to_value(&scene).unwrap();
        v["history"][0][3] = serde_json::json!([[0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0]]);
        let err = load(&write("joints.json", &v.to_string())).unwrap_err();
        assert!(
            err.to_string()
                .contains("history frame 3 of character 0 has 1 joints, the scene has 5"),
            "{err}"
        );
        let err = load(&write("none.json", "{\"joints\": []}")).unwrap_err();
        assert!(err.to_string().contains("no 'format' field"), "{err}");
        let err = load(&d.join("missing.json")).unwrap_err();
        assert!(
            matches!(&err, StorageError::Budget(e) if e.is_io()),
            "{err}"
        );
        // A device is not read at all (it would never end).
        let err = load(Path::new("/dev/zero")).unwrap_err();
        assert!(err.to_string().contains("not a regular file"), "{err}");

        // An invalid scene is never written.
        let mut bad = scene.clone();
        bad.keyposes[0].poses[0][0][0] = f32::NAN;
        let path = d.join("kept.json");
        save_atomic(&path, &scene).unwrap();
        assert!(matches!(
            save_atomic(&path, &bad),
            Err(StorageError::NotSaved { .. })
        ));
        assert_eq!(load(&path).unwrap(), scene);
    }

    #[test]
    fn a_save_never_replaces_a_file_that_is_not_a_scene() {
        let d = dir("not-a-scene");
        let scene = crate::scene::tests::scene();
        let split = d.join("salsa.split.json");
        let model = d.join("model.safetensors");
        fs::write(&split, b"{\"seed\": 7, \"train\": [\"02\"]}\n").unwrap();
        fs::write(&model, b"\x08\0\0\0\0\0\0\0{}      ").unwrap();
        for path in [&split, &model] {
            let before = fs::read(path).unwrap();
            let err = save_atomic(path, &scene).unwrap_err();
            assert!(matches!(err, StorageError::NotAScene { .. }), "{err}");
            assert_eq!(fs::read(path).unwrap(), before);
        }
        // A scene, even an older one, and an empty file may be replaced.
        let old = d.join("old.json");
        fs::write(&old, b"{\"format\": 0}").unwrap();
        save_atomic(&old, &scene).unwrap();
        let empty = d.join("empty.json");
        fs::write(&empty, b"").unwrap();
        save_atomic(&empty, &scene).unwrap();
        assert_eq!(load(&empty).unwrap(), scene);
    }

    #[test]
    fn a_save_over_a_folder_is_refused_and_leaves_no_temporary_file() {
        let d = dir("failed");
        let scene = crate::scene::tests::scene();
        // (A rename that fails after the temporary file was written is `AtomicFile`'s test.)
        let target = d.join("taken");
        fs::create_dir_all(target.join("inside")).unwrap();
        assert!(matches!(
            save_atomic(&target, &scene),
            Err(StorageError::NotAScene { .. })
        ));
        let names: Vec<String> = fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["taken"]);
    }

    #[test]
    fn autosave_saves_when_dirty_and_recovers() {
        let d = dir("autosave");
        let scene_path = d.join("fight.json");
        let mut doc = Document::new(crate::scene::tests::scene());
        save_atomic(&scene_path, doc.scene()).unwrap();
        let mut auto = Autosave::new(Some(&scene_path), Duration::from_secs(5));
        assert_eq!(auto.path(), d.join("fight.json.autosave.json"));
        // Files that differ only in their extension have autosaves of their own.
        for other in ["fight", "fight.bak"] {
            assert_ne!(Autosave::path_for(Some(&d.join(other))), auto.path());
        }
        let t0 = Instant::now();
        assert!(!auto.tick(&doc, t0).unwrap(), "clean: nothing to save");
        assert_eq!(Autosave::recover(Some(&scene_path)), Recovery::Nothing);
        doc.apply(SceneEdit::Translate {
            key: 1,
            who: Who::Both,
            delta: [0.25, -0.5],
        })
        .unwrap();
        assert!(auto.tick(&doc, t0).unwrap());
        assert!(
            !auto.tick(&doc, t0 + Duration::from_secs(60)).unwrap(),
            "already saved"
        );
        doc.apply(SceneEdit::Remove { key: 0 }).unwrap();
        assert!(
            !auto.tick(&doc, t0 + Duration::from_secs(1)).unwrap(),
            "too soon"
        );
        assert!(auto.tick(&doc, t0 + Duration::from_secs(6)).unwrap());
        // The process dies here: the scene file is the old one, the autosave has the edits.
        let recovered = Autosave::recover(Some(&scene_path)).into_scene().unwrap();
        assert_eq!(&recovered, doc.scene());
        assert_eq!(load(&scene_path).unwrap().keyposes.len(), 2);
        // Saved properly and the autosave cleared: nothing to recover.
        save_atomic(&scene_path, doc.scene()).unwrap();
        auto.clear().unwrap();
        assert_eq!(Autosave::recover(Some(&scene_path)), Recovery::Nothing);
        auto.clear().unwrap();
        // A corrupt autosave is reported and kept aside, never deleted or silently ignored.
        fs::write(auto.path(), b"{\"format\": 1, \"joi").unwrap();
        match Autosave::recover(Some(&scene_path)) {
            Recovery::Corrupt { kept, error } => {
                assert_eq!(kept, d.join("fight.json.autosave.json.corrupt"));
                assert_eq!(fs::read(&kept).unwrap(), b"{\"format\": 1, \"joi");
                assert!(error.contains("fight.json.autosave.json"), "{error}");
            }
            other => panic!("a corrupt autosave gave {other:?}"),
        }
        assert!(!auto.path().exists());
        // A second one does not replace the first one kept.
        fs::write(auto.path(), b"not json").unwrap();
        assert!(matches!(
            Autosave::recover(Some(&scene_path)),
            Recovery::Corrupt { kept, .. } if kept == d.join("fight.json.autosave.json.corrupt-2")
        ));
    }

    #[test]
    fn an_unsaved_scene_autosaves_to_the_user_folder() {
        let p = Autosave::unsaved_path();
        assert!(p.ends_with("duet/unsaved.autosave.json"), "{}", p.display());
        assert_eq!(Autosave::path_for(None), p);
    }
}
