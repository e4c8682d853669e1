//! Writing outputs without losing what the user owns. Every output goes to a temporary file
//! beside its target and is renamed over it only once it is whole, so an interrupted run or a
//! full disk leaves the old file (or none), never half of one, and no temporary file behind.
//! Before anything is written, an output that is one of the command's inputs, or an existing
//! file of another kind (a checkpoint where a CSV was asked for), is refused.
//!
//! A process stopped by a signal runs no destructors: its handler calls [`abandon_all`], which
//! removes every temporary file still being written and refuses any later one.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard};

/// What a command writes, recognised by the first bytes of an existing file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Bvh,
    Glb,
    Gif,
    Mp4,
    Png,
    Checkpoint,
    /// duet's own CSV (a header line of comma-separated names).
    Csv,
    Json,
    /// Plain text such as a Markdown table.
    Text,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::Bvh => "a BVH file",
            Kind::Glb => "a glTF binary",
            Kind::Gif => "a GIF",
            Kind::Mp4 => "an MP4 video",
            Kind::Png => "a PNG image",
            Kind::Checkpoint => "a safetensors checkpoint",
            Kind::Csv => "a CSV file",
            Kind::Json => "a JSON file",
            Kind::Text => "a text file",
        }
    }

    /// The kind of a file from its extension, where duet writes that extension.
    pub fn from_extension(path: &Path) -> Option<Kind> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        Some(match ext.as_str() {
            "bvh" => Kind::Bvh,
            "glb" => Kind::Glb,
            "gif" => Kind::Gif,
            "mp4" => Kind::Mp4,
            "png" => Kind::Png,
            "safetensors" => Kind::Checkpoint,
            "csv" => Kind::Csv,
            "json" => Kind::Json,
            "md" | "txt" => Kind::Text,
            _ => return None,
        })
    }

    /// Whether `head` (the first bytes of a file) looks like this kind.
    pub fn matches(self, head: &[u8]) -> bool {
        let text = || {
            !head.contains(&0)
                && std::str::from_utf8(head)
                    .or_else(|e| std::str::from_utf8(&head[..e.valid_up_to()]))
                    .is_ok()
        };
        let trimmed = || {
            let start = head.strip_prefix(b"\xef\xbb\xbf").unwrap_or(head);
            let skip = start
                .iter()
                .position(|b| !b.is_ascii_whitespace())
                .unwrap_or(start.len());
            &start[skip..]
        };
        match self {
            Kind::Bvh => trimmed()
                .get(..9)
                .is_some_and(|w| w.eq_ignore_ascii_case(b"HIERARCHY")),
            Kind::Glb => head.starts_with(b"glTF"),
            Kind::Gif => head.starts_with(b"GIF8"),
            Kind::Mp4 => head.get(4..8) == Some(b"ftyp"),
            Kind::Png => head.starts_with(b"\x89PNG"),
            Kind::Checkpoint => head.len() > 8 && head[8] == b'{',
            Kind::Csv => {
                let first = head.split(|&b| b == b'\n').next().unwrap_or_default();
                text() && first.contains(&b',') && !trimmed().starts_with(b"HIERARCHY")
            }
            Kind::Json => matches!(trimmed().first(), Some(b'{' | b'[')),
            Kind::Text => text(),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("{out} is also an input ({input}); write the output somewhere else")]
    ReplacesInput { out: PathBuf, input: PathBuf },
    #[error("{out} exists and is not {wanted}; it is left alone (remove it or pick another name)")]
    OtherKind { out: PathBuf, wanted: &'static str },
    #[error("{out} exists and is not a regular file")]
    NotAFile { out: PathBuf },
    #[error("cannot write {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// Whether two paths name one file (both must exist).
pub fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return x.dev() == y.dev() && x.ino() == y.ino();
        }
        false
    }
    #[cfg(not(unix))]
    {
        match (a.canonicalize(), b.canonicalize()) {
            (Ok(x), Ok(y)) => x == y,
            _ => false,
        }
    }
}

/// Refuses to write `kind` to `out` when `out` is one of `inputs`, or exists as something
/// else than a regular file of that kind. An empty file may be replaced.
pub fn check(out: &Path, kind: Kind, inputs: &[&Path]) -> Result<(), OutputError> {
    if let Some(input) = inputs.iter().find(|i| same_file(out, i)) {
        return Err(OutputError::ReplacesInput {
            out: out.to_owned(),
            input: input.to_path_buf(),
        });
    }
    let Ok(meta) = std::fs::metadata(out) else {
        return Ok(());
    };
    if !meta.is_file() {
        return Err(OutputError::NotAFile {
            out: out.to_owned(),
        });
    }
    if meta.len() == 0 {
        return Ok(());
    }
    let mut head = [0u8; 512];
    let n = File::open(out)
        .and_then(|mut f| std::io::Read::read(&mut f, &mut head))
        .map_err(|source| OutputError::Io {
            path: out.to_owned(),
            source,
        })?;
    if kind.matches(&head[..n]) {
        Ok(())
    } else {
        Err(OutputError::OtherKind {
            out: out.to_owned(),
            wanted: kind.name(),
        })
    }
}

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// The temporary files being written now, and whether [`abandon_all`] has run.
static PENDING: Mutex<Pending> = Mutex::new(Pending {
    files: Vec::new(),
    abandoned: false,
});

#[derive(Debug)]
struct Pending {
    /// Each file's temporary path and target.
    files: Vec<(PathBuf, PathBuf)>,
    abandoned: bool,
}

fn pending() -> MutexGuard<'static, Pending> {
    // A panic while the list was held leaves it whole: every change is one push or retain.
    PENDING
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn abandoned() -> std::io::Error {
    std::io::Error::new(
        std::io::ErrorKind::Interrupted,
        "the command was interrupted",
    )
}

/// Removes every temporary file an [`AtomicFile`] is writing now and refuses to create or
/// commit any from here on: what a process about to exit on a signal (Ctrl-C) calls, so that no
/// hidden temporary file is left beside the outputs. Targets stay as they were. Returns the
/// targets whose temporary files were removed.
pub fn abandon_all() -> Vec<PathBuf> {
    let mut pending = pending();
    pending.abandoned = true;
    let files = std::mem::take(&mut pending.files);
    files
        .into_iter()
        .filter(|(tmp, _)| std::fs::remove_file(tmp).is_ok())
        .map(|(_, target)| target)
        .collect()
}

/// Whether [`abandon_all`] has run: the command is being interrupted, and long loops (a
/// render's frames) stop at their next step.
pub fn interrupted() -> bool {
    pending().abandoned
}

/// Whether a file name is one of this module's temporary files.
pub fn is_temp_file(name: &str) -> bool {
    name.starts_with('.') && name.ends_with(".tmp")
}

/// A file being written: bytes go to a fresh temporary file beside the target, which
/// [`AtomicFile::commit`] flushes to the disk and renames over the target. Dropped without a
/// commit (an error, a panic), it removes the temporary file and leaves the target as it was.
#[derive(Debug)]
pub struct AtomicFile {
    target: PathBuf,
    tmp: PathBuf,
    file: Option<BufWriter<File>>,
    committed: bool,
}

impl AtomicFile {
    pub fn create(target: &Path) -> std::io::Result<Self> {
        let name = target
            .file_name()
            .map_or_else(|| "output".into(), |n| n.to_string_lossy().into_owned());
        let mut pending = pending();
        if pending.abandoned {
            return Err(abandoned());
        }
        // A name left by a crash of an earlier process with this id is skipped, not reused.
        for _ in 0..1000 {
            let n = COUNTER.fetch_add(1, Ordering::Relaxed);
            let tmp = target.with_file_name(format!(".{name}.{}-{n}.tmp", std::process::id()));
            match OpenOptions::new().write(true).create_new(true).open(&tmp) {
                Ok(file) => {
                    pending.files.push((tmp.clone(), target.to_owned()));
                    return Ok(Self {
                        target: target.to_owned(),
                        tmp,
                        file: Some(BufWriter::new(file)),
                        committed: false,
                    });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
                Err(e) => return Err(e),
            }
        }
        Err(std::io::Error::new(
            std::io::ErrorKind::AlreadyExists,
            "every temporary name beside it is taken",
        ))
    }

    /// The file this becomes on commit.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// The temporary file's path (for a program that writes the file itself, like ffmpeg).
    pub fn temp_path(&self) -> &Path {
        &self.tmp
    }

    /// Flushes the file to the disk and renames it over the target.
    pub fn commit(mut self) -> std::io::Result<()> {
        if let Some(file) = self.file.take() {
            let file = file.into_inner().map_err(|e| e.into_error())?;
            file.sync_all()?;
        }
        {
            // Under the lock: an abandoning handler sees the file either pending or renamed.
            let mut pending = pending();
            if pending.abandoned {
                return Err(abandoned());
            }
            std::fs::rename(&self.tmp, &self.target)?;
            pending.files.retain(|(tmp, _)| *tmp != self.tmp);
        }
        self.committed = true;
        // Durable once the folder is flushed too, where the platform lets a folder be opened.
        if let Some(dir) = self.target.parent().filter(|d| !d.as_os_str().is_empty())
            && let Ok(dir) = File::open(dir)
        {
            let _ = dir.sync_all();
        }
        Ok(())
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match &mut self.file {
            Some(f) => f.write(buf),
            None => Err(std::io::Error::other("the file is already committed")),
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        match &mut self.file {
            Some(f) => f.flush(),
            None => Ok(()),
        }
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if !self.committed {
            drop(self.file.take());
            let mut pending = pending();
            pending.files.retain(|(tmp, _)| *tmp != self.tmp);
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Writes `bytes` to `target` through an [`AtomicFile`]. The error is the I/O error alone;
/// the caller names the file.
pub fn write_atomic(target: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut file = AtomicFile::create(target)?;
    file.write_all(bytes)?;
    file.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("duet-output-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn names(d: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn an_uncommitted_file_leaves_the_target_and_no_temporary_file() {
        let d = dir("drop");
        let target = d.join("out.gif");
        std::fs::write(&target, b"GIF89a old").unwrap();
        {
            let mut f = AtomicFile::create(&target).unwrap();
            f.write_all(b"GIF89a half").unwrap();
        }
        assert_eq!(std::fs::read(&target).unwrap(), b"GIF89a old");
        assert_eq!(names(&d), ["out.gif"]);
        let mut f = AtomicFile::create(&target).unwrap();
        f.write_all(b"GIF89a new").unwrap();
        f.commit().unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"GIF89a new");
        assert_eq!(names(&d), ["out.gif"]);
        // A rename that fails (the target is a folder) after the data was written.
        let folder = d.join("taken");
        std::fs::create_dir_all(folder.join("inside")).unwrap();
        let mut f = AtomicFile::create(&folder).unwrap();
        f.write_all(b"GIF89a lost").unwrap();
        assert!(f.commit().is_err());
        assert_eq!(names(&d), ["out.gif", "taken"]);
    }

    #[test]
    fn an_input_or_a_file_of_another_kind_is_refused() {
        let d = dir("check");
        let bvh = d.join("walk.bvh");
        std::fs::write(&bvh, "HIERARCHY\nROOT Hips\n").unwrap();
        let err = check(&bvh, Kind::Bvh, &[&bvh]).unwrap_err();
        assert!(matches!(err, OutputError::ReplacesInput { .. }), "{err}");
        // The same file under another name is still the input.
        let other_name = d.join(".").join("walk.bvh");
        assert!(check(&other_name, Kind::Bvh, &[&bvh]).is_err());
        // A BVH where a CSV is asked for is left alone; an old CSV may be replaced.
        let err = check(&bvh, Kind::Csv, &[]).unwrap_err();
        assert!(err.to_string().contains("is not a CSV file"), "{err}");
        let csv = d.join("losses.csv");
        std::fs::write(&csv, "step,loss\n1,0.5\n").unwrap();
        assert!(check(&csv, Kind::Csv, &[&bvh]).is_ok());
        assert!(check(&d, Kind::Csv, &[]).is_err());
        assert!(check(&d.join("new.csv"), Kind::Csv, &[]).is_ok());
        let tensors = d.join("m.safetensors");
        std::fs::write(&tensors, b"\x10\0\0\0\0\0\0\0{\"a\":1}      ").unwrap();
        assert!(check(&tensors, Kind::Checkpoint, &[]).is_ok());
        assert!(check(&tensors, Kind::Csv, &[]).is_err());
        assert!(check(&tensors, Kind::Gif, &[]).is_err());
    }
}
