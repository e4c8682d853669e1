//! Record and export. Recording renders the generated motion frame by frame offscreen (a device
//! of its own, on a named thread, so it does not depend on the window) to a PNG folder, a GIF or
//! an MP4 (ffmpeg); export writes the pair as two BVH files on the full skeleton and as one GLB.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::thread::JoinHandle;

use anyhow::{Context, Result, bail};
use duet_engine::worker::ModelSource;
use duet_motion::output::{self, Kind};
use duet_motion::{Clip, Pose, bvh};
use duet_render::capture::FrameSink;
use duet_render::gltf_io::{self, ExportCharacter};
use duet_render::offscreen::{OffscreenOptions, OffscreenRenderer};
use duet_render::{Scene, SkinnedMesh, colors};

use super::app::{EditorApp, Status};
use super::rig::{self, FrameContent};

/// A recording running on its thread.
#[derive(Debug)]
struct Job {
    done: Arc<AtomicUsize>,
    cancel: Arc<AtomicBool>,
    total: usize,
    handle: Option<JoinHandle<Result<String>>>,
}

/// The record and export section's fields and the running recording.
#[derive(Debug)]
pub struct RecordPanel {
    pub path: String,
    pub export: String,
    pub width: u32,
    pub height: u32,
    job: Option<Job>,
}

impl Default for RecordPanel {
    fn default() -> Self {
        Self {
            path: "duet.gif".to_owned(),
            export: "duet-export".to_owned(),
            width: 640,
            height: 360,
            job: None,
        }
    }
}

impl RecordPanel {
    pub fn is_busy(&self) -> bool {
        self.job.is_some()
    }

    /// Collects a finished recording's result into the status line.
    pub fn poll(&mut self, status: &mut Status) {
        let finished = self
            .job
            .as_ref()
            .is_some_and(|j| j.handle.as_ref().is_none_or(JoinHandle::is_finished));
        if !finished {
            return;
        }
        let Some(mut job) = self.job.take() else {
            return;
        };
        let result = match job.handle.take().map(JoinHandle::join) {
            Some(Ok(result)) => result,
            Some(Err(_)) => Err(anyhow::anyhow!("the recording thread panicked")),
            None => Err(anyhow::anyhow!("the recording did not start")),
        };
        *status = match result {
            Ok(text) => Status { text, error: false },
            Err(e) => Status {
                text: format!("recording failed: {}", crate::error_report(&e)),
                error: true,
            },
        };
    }

    /// Frames done and in all, while recording.
    pub fn progress(&self) -> Option<(usize, usize)> {
        self.job
            .as_ref()
            .map(|j| (j.done.load(Ordering::Relaxed), j.total))
    }
}

/// Renders `scenes` into `out` (PNG folder, .gif or .mp4); counts frames into `done`.
pub fn render_to(
    out: &Path,
    meshes: &[SkinnedMesh],
    scenes: &[Scene],
    size: (u32, u32),
    fps: f32,
    done: &AtomicUsize,
    cancel: &AtomicBool,
) -> Result<String> {
    let mut renderer = OffscreenRenderer::new(OffscreenOptions::new(size.0, size.1))?;
    for mesh in meshes {
        renderer.add_character(mesh);
    }
    let mut sink = FrameSink::create(out, size.0, size.1, fps)?;
    for (f, scene) in scenes.iter().enumerate() {
        if cancel.load(Ordering::Relaxed) {
            bail!("cancelled after {f} frames");
        }
        let image = renderer.render(scene)?;
        sink.push(&image)
            .with_context(|| format!("cannot write frame {f} to {}", out.display()))?;
        done.store(f + 1, Ordering::Relaxed);
    }
    sink.finish()?;
    Ok(format!(
        "recorded {} frames at {}x{} to {}",
        scenes.len(),
        size.0,
        size.1,
        out.display()
    ))
}

impl EditorApp {
    /// One scene per generated frame (and the last history frame first), as the viewport's camera
    /// sees them, keyposes in the solid colours and in-betweens in the light ones.
    fn recording_scenes(&self, camera: duet_render::OrbitCamera) -> Vec<Scene> {
        let Some(rig) = &self.rig else {
            return Vec::new();
        };
        let trajectories = self.trajectories();
        let key_frames: Vec<usize> = self.doc.scene().keyposes.iter().map(|k| k.frame).collect();
        let len = self.shown_len();
        let history = self.doc.scene().history.clone();
        (0..=len)
            .map(|t| {
                let frames: [Vec<_>; 2] = if t == 0 {
                    [0, 1].map(|c| {
                        history[c]
                            .last()
                            .map(|f| duet_engine::scene::to_frame(f))
                            .unwrap_or_default()
                    })
                } else {
                    [0, 1].map(|c| self.frame(c, t - 1).map(<[_]>::to_vec).unwrap_or_default())
                };
                let content = FrameContent {
                    current: Some([frames[0].as_slice(), frames[1].as_slice()]),
                    keyposes: Vec::new(),
                    trajectories: trajectories.clone(),
                    at_keypose: key_frames.contains(&t),
                    suggestion: None,
                };
                rig::build_scene(rig, camera, &content)
            })
            .collect()
    }

    fn start_recording(&mut self, camera: duet_render::OrbitCamera) {
        if self.record.job.is_some() {
            return;
        }
        let Some(rig) = &self.rig else {
            self.set_error("no model yet: nothing to record");
            return;
        };
        let out = PathBuf::from(self.record.path.trim());
        if out.as_os_str().is_empty() {
            self.set_error("type where to record (out.gif, out.mp4 or a folder for PNGs)");
            return;
        }
        let meshes: Vec<SkinnedMesh> = rig.characters.iter().map(|c| c.mesh.clone()).collect();
        let scenes = self.recording_scenes(camera);
        if scenes.len() < 2 {
            self.set_error("nothing generated yet to record");
            return;
        }
        let read = self.files_read();
        let read: Vec<&Path> = read.iter().map(PathBuf::as_path).collect();
        if let Err(e) = crate::commands::render::check_recording(&out, &read) {
            self.set_error(format!("cannot record: {e}"));
            return;
        }
        let size = (self.record.width.max(16), self.record.height.max(16));
        let fps = self.doc.scene().fps;
        let done = Arc::new(AtomicUsize::new(0));
        let cancel = Arc::new(AtomicBool::new(false));
        let total = scenes.len();
        let (d, c) = (done.clone(), cancel.clone());
        let spawned = std::thread::Builder::new()
            .name("duet-record".into())
            .spawn(move || render_to(&out, &meshes, &scenes, size, fps, &d, &c));
        match spawned {
            Ok(handle) => {
                self.record.job = Some(Job {
                    done,
                    cancel,
                    total,
                    handle: Some(handle),
                });
                self.set_info(format!("recording {total} frames..."));
            }
            Err(e) => self.set_error(format!("cannot start the recording: {e}")),
        }
    }

    /// The files the editor has read (the scene, the model, a data set's takes), which a
    /// recording or an export must not replace.
    fn files_read(&self) -> Vec<PathBuf> {
        let mut read: Vec<PathBuf> = self.scene_path.iter().cloned().collect();
        if let ModelSource::File(path) = &self.model_source {
            read.push(path.clone());
        }
        if let Some(source) = &self.dataset {
            read.extend(source.dataset.takes.iter().flat_map(|t| t.sources.clone()));
        }
        read
    }

    /// The generated pair as clips on the full skeleton: the history, then the in-between.
    pub(super) fn generated_clips(&self) -> Option<[Clip; 2]> {
        let rig = self.rig.as_ref()?;
        let scene = self.doc.scene();
        let len = self.shown_len();
        Some([0, 1].map(|c| {
            let mut poses: Vec<Pose> = scene.history[c]
                .iter()
                .map(|f| rig.pose(&duet_engine::scene::to_frame(f)))
                .collect();
            poses.extend((0..len).filter_map(|i| self.frame(c, i).map(|f| rig.pose(f))));
            Clip::new(rig.skeleton.clone(), scene.fps, poses)
        }))
    }

    /// Writes `<stem>_a.bvh`, `<stem>_b.bvh` (the full skeleton) and `<stem>.glb` (the
    /// mannequins as the viewport draws them, skinned to the joints they are built on). All
    /// three are made and checked before any is written, and none may replace a file the
    /// editor read (the scene, the model, a data set's takes) or a file of another kind.
    pub(super) fn export(&self, stem: &Path) -> Result<String> {
        let (Some(clips), Some(rig)) = (self.generated_clips(), &self.rig) else {
            bail!("no model yet: nothing to export");
        };
        if stem.as_os_str().is_empty() {
            bail!("type a name to export to first");
        }
        let name = stem
            .file_name()
            .map_or("duet".into(), |n| n.to_string_lossy().into_owned());
        let with = |suffix: &str| stem.with_file_name(format!("{name}{suffix}"));
        let (a, b, glb) = (with("_a.bvh"), with("_b.bvh"), with(".glb"));
        // The mannequins are built on the skeleton's moving joints, so their animation is
        // that skeleton's.
        let bodies: Vec<Clip> = if rig.body.len() == rig.skeleton.len() {
            clips.to_vec()
        } else {
            clips
                .iter()
                .map(|clip| {
                    let poses = clip
                        .poses
                        .iter()
                        .map(|p| duet_data::cmu::subset_pose(&rig.skeleton, &rig.body, p))
                        .collect::<Result<Vec<_>, _>>()?;
                    Ok(Clip::new(rig.body.clone(), clip.fps, poses))
                })
                .collect::<Result<_>>()?
        };
        let names = ["a", "b"];
        let prefixes = ["a:", "b:"];
        let characters: Vec<ExportCharacter<'_>> = (0..2)
            .map(|i| ExportCharacter {
                name: names[i],
                prefix: prefixes[i],
                skeleton: &bodies[i].skeleton,
                mesh: &rig.characters[i].mesh,
                color: colors::character(i, true),
                poses: Some(&bodies[i].poses),
            })
            .collect();
        let bytes = gltf_io::to_glb(&characters, clips[0].fps)?;
        let read = self.files_read();
        let read: Vec<&Path> = read.iter().map(PathBuf::as_path).collect();
        for (path, kind) in [(&a, Kind::Bvh), (&b, Kind::Bvh), (&glb, Kind::Glb)] {
            output::check(path, kind, &read)?;
        }
        if let Some(dir) = stem.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
        }
        bvh::write_file(&a, &clips[0]).with_context(|| format!("cannot write {}", a.display()))?;
        bvh::write_file(&b, &clips[1]).with_context(|| format!("cannot write {}", b.display()))?;
        gltf_io::write_file(&glb, &bytes)?;
        Ok(format!(
            "exported {} frames to {}, {} and {}",
            clips[0].frame_count(),
            a.display(),
            b.display(),
            glb.display()
        ))
    }

    pub(super) fn record_section(&mut self, ui: &mut egui::Ui) {
        ui.strong("Record");
        ui.horizontal(|ui| {
            let label = ui.label("Record to");
            ui.add(egui::TextEdit::singleline(&mut self.record.path).desired_width(150.0))
                .labelled_by(label.id);
            if ui
                .button("...")
                .on_hover_text("choose where to record")
                .clicked()
                && let Some(path) = rfd::FileDialog::new()
                    .add_filter("GIF or MP4", &["gif", "mp4"])
                    .set_file_name("duet.gif")
                    .save_file()
            {
                self.record.path = path.display().to_string();
            }
        });
        ui.horizontal(|ui| {
            let label = ui
                .label("Width")
                .on_hover_text("the recording's size in pixels, seen from the viewport's camera");
            ui.add(size_field(&mut self.record.width))
                .labelled_by(label.id);
            let label = ui.label("height");
            ui.add(size_field(&mut self.record.height))
                .labelled_by(label.id);
        });
        match self.record.progress() {
            Some((done, total)) => {
                ui.horizontal(|ui| {
                    ui.add(
                        egui::ProgressBar::new(done as f32 / total.max(1) as f32)
                            .text(format!("{done} / {total} frames"))
                            .desired_width(180.0),
                    );
                    if ui.button("Cancel").clicked()
                        && let Some(job) = &self.record.job
                    {
                        job.cancel.store(true, Ordering::Relaxed);
                    }
                });
            }
            None => {
                if ui
                    .button("Record")
                    .on_hover_text(".gif, .mp4 (needs ffmpeg) or a folder for PNG frames")
                    .clicked()
                {
                    self.start_recording(self.camera());
                }
            }
        }
        ui.strong("Export");
        ui.horizontal(|ui| {
            let label = ui.label("Export to");
            ui.add(egui::TextEdit::singleline(&mut self.record.export).desired_width(150.0))
                .labelled_by(label.id);
            if ui
                .button("Browse export")
                .on_hover_text("choose the export's name")
                .clicked()
                && let Some(path) = rfd::FileDialog::new()
                    .set_file_name("duet-export")
                    .save_file()
            {
                self.record.export = path.display().to_string();
            }
        });
        if ui
            .button("Export BVH + GLB")
            .on_hover_text("NAME_a.bvh, NAME_b.bvh (full skeleton) and NAME.glb")
            .clicked()
        {
            let stem = PathBuf::from(self.record.export.trim());
            match self.export(&stem) {
                Ok(text) => self.set_info(text),
                Err(e) => self.set_error(format!("export failed: {}", crate::error_report(&e))),
            }
        }
    }
}

/// A pixel size field (16 to 4096).
fn size_field(value: &mut u32) -> egui::DragValue<'_> {
    egui::DragValue::new(value).range(16..=4096).speed(4.0)
}
