//! Writing rendered frames: a folder of PNGs, an animated GIF (pure Rust), or an MP4 through an
//! `ffmpeg` executable when one is installed.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use duet_motion::output::AtomicFile;

use crate::RenderError;

/// Where frames go, chosen from the output path. A GIF or an MP4 is written to a temporary
/// file beside the target and takes its name only when [`FrameSink::finish`] succeeds: an
/// interrupted render leaves the previous file, not a broken one.
pub enum FrameSink {
    Png {
        dir: PathBuf,
        next: usize,
    },
    Gif {
        encoder: gif::Encoder<AtomicFile>,
        delay_cs: u16,
    },
    Mp4 {
        child: Child,
        /// Reserves the temporary name ffmpeg writes to.
        file: AtomicFile,
        path: PathBuf,
        width: u32,
        height: u32,
    },
}

impl std::fmt::Debug for FrameSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Png { dir, next } => {
                write!(f, "FrameSink::Png({}, {next} frames)", dir.display())
            }
            Self::Gif { delay_cs, .. } => write!(f, "FrameSink::Gif({delay_cs} cs per frame)"),
            Self::Mp4 { path, .. } => write!(f, "FrameSink::Mp4({})", path.display()),
        }
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> RenderError + '_ {
    move |source| RenderError::Io {
        path: path.to_owned(),
        source,
    }
}

/// The `ffmpeg` executable, if one is on `PATH` (or named by `DUET_FFMPEG`).
pub fn ffmpeg() -> Option<PathBuf> {
    let name = std::env::var_os("DUET_FFMPEG").unwrap_or_else(|| "ffmpeg".into());
    let works = Command::new(&name)
        .arg("-version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    works.then(|| PathBuf::from(name))
}

impl FrameSink {
    /// `out.gif`, `out.mp4`, or a folder (created if needed) for `frame_00000.png`...
    pub fn create(path: &Path, width: u32, height: u32, fps: f32) -> Result<Self, RenderError> {
        if !(fps.is_finite() && fps > 0.0 && fps <= 240.0) {
            return Err(RenderError::Video(format!(
                "frame rate {fps} is outside (0, 240]"
            )));
        }
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("gif") => {
                let (w, h) = (u16::try_from(width), u16::try_from(height));
                let (Ok(w), Ok(h)) = (w, h) else {
                    return Err(RenderError::Video(format!(
                        "a GIF cannot be {width}x{height} (at most 65535 a side)"
                    )));
                };
                let file = AtomicFile::create(path).map_err(io(path))?;
                let mut encoder = gif::Encoder::new(file, w, h, &[])
                    .map_err(|e| RenderError::Video(e.to_string()))?;
                encoder
                    .set_repeat(gif::Repeat::Infinite)
                    .map_err(|e| RenderError::Video(e.to_string()))?;
                // GIF delays are in hundredths of a second: 30 fps plays at 1/0.03 = 33 fps.
                let delay_cs = (100.0 / fps).round().clamp(2.0, 65535.0) as u16;
                Ok(Self::Gif { encoder, delay_cs })
            }
            Some("mp4") => {
                let Some(exe) = ffmpeg() else {
                    return Err(RenderError::Video(
                        "MP4 output needs an ffmpeg executable on PATH (e.g. apt-get install ffmpeg); \
                         write a .gif or a folder of PNGs instead"
                            .into(),
                    ));
                };
                let file = AtomicFile::create(path).map_err(io(path))?;
                let child = Command::new(exe)
                    .args([
                        "-hide_banner",
                        "-loglevel",
                        "error",
                        "-y",
                        "-f",
                        "rawvideo",
                        "-pix_fmt",
                        "rgba",
                    ])
                    .args([
                        "-s",
                        &format!("{width}x{height}"),
                        "-r",
                        &format!("{fps}"),
                        "-i",
                        "-",
                    ])
                    // yuv420p (what players expect) needs even sizes.
                    .args([
                        "-vf",
                        "pad=ceil(iw/2)*2:ceil(ih/2)*2",
                        "-pix_fmt",
                        "yuv420p",
                        "-c:v",
                        "libx264",
                        "-preset",
                        "veryfast",
                        "-crf",
                        "20",
                        "-f",
                        "mp4",
                    ])
                    .arg(file.temp_path())
                    .stdin(Stdio::piped())
                    .stdout(Stdio::null())
                    .stderr(Stdio::piped())
                    .spawn()
                    .map_err(|e| RenderError::Video(format!("cannot start ffmpeg: {e}")))?;
                Ok(Self::Mp4 {
                    child,
                    file,
                    path: path.to_owned(),
                    width,
                    height,
                })
            }
            None => {
                std::fs::create_dir_all(path).map_err(io(path))?;
                Ok(Self::Png {
                    dir: path.to_owned(),
                    next: 0,
                })
            }
            Some(other) => Err(RenderError::Video(format!(
                "cannot write '.{other}': use .gif, .mp4 or a folder for PNGs"
            ))),
        }
    }

    pub fn push(&mut self, frame: &image::RgbaImage) -> Result<(), RenderError> {
        // After Ctrl-C the render stops at the next frame, so the process can leave with its
        // graphics driver idle (leaving while it works can crash its exit handlers).
        if duet_motion::output::interrupted() {
            return Err(RenderError::Interrupted);
        }
        match self {
            Self::Png { dir, next } => {
                let path = dir.join(format!("frame_{next:05}.png"));
                frame
                    .save(&path)
                    .map_err(|e| RenderError::Image(format!("{}: {e}", path.display())))?;
                *next += 1;
                Ok(())
            }
            Self::Gif { encoder, delay_cs } => {
                let mut pixels = frame.as_raw().clone();
                // Speed 10 of 1..30: a good palette at ~20-30 ms per 640x360 frame.
                let mut gif_frame = gif::Frame::from_rgba_speed(
                    frame.width() as u16,
                    frame.height() as u16,
                    &mut pixels,
                    10,
                );
                gif_frame.delay = *delay_cs;
                encoder
                    .write_frame(&gif_frame)
                    .map_err(|e| RenderError::Video(e.to_string()))
            }
            Self::Mp4 {
                child,
                path,
                width,
                height,
                ..
            } => {
                if frame.width() != *width || frame.height() != *height {
                    return Err(RenderError::Video("frame size changed mid-video".into()));
                }
                let stdin = child
                    .stdin
                    .as_mut()
                    .ok_or_else(|| RenderError::Video("ffmpeg's input is closed".into()))?;
                stdin.write_all(frame.as_raw()).map_err(|e| {
                    RenderError::Video(format!("ffmpeg stopped writing {}: {e}", path.display()))
                })
            }
        }
    }

    /// Flushes and closes the output (waits for ffmpeg to finish encoding).
    pub fn finish(self) -> Result<(), RenderError> {
        match self {
            Self::Png { .. } => Ok(()),
            Self::Gif { encoder, .. } => {
                let file = encoder
                    .into_inner()
                    .map_err(|e| RenderError::Video(e.to_string()))?;
                let path = file.target().to_owned();
                file.commit().map_err(io(&path))
            }
            Self::Mp4 {
                mut child,
                file,
                path,
                ..
            } => {
                drop(child.stdin.take());
                let output = child
                    .wait_with_output()
                    .map_err(|e| RenderError::Video(e.to_string()))?;
                if output.status.success() {
                    file.commit().map_err(io(&path))
                } else {
                    Err(RenderError::Video(format!(
                        "ffmpeg failed on {}: {}",
                        path.display(),
                        String::from_utf8_lossy(&output.stderr).trim()
                    )))
                }
            }
        }
    }
}
