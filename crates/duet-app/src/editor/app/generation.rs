//! The motion the worker streams: its events into the track, requests from the scene, and which
//! generated frame is shown where.

use std::time::{Duration, Instant};

use duet_engine::track::Track;
use duet_engine::worker::{Event, Request};
use duet_motion::features::JointFeature;

use super::EditorApp;
use crate::editor::rig::ModelRig;

impl EditorApp {
    // ----- the worker -----

    /// Drains the worker's events into the track and the status line.
    pub fn poll_worker(&mut self) {
        for event in self.worker.poll() {
            self.handle_event(event);
        }
    }

    /// When a request is out and has no chunk yet, waits up to `budget` (from when it was sent)
    /// for its first chunk, handling the worker's events as they come.
    pub(super) fn await_first_chunk(&mut self, budget: Duration) {
        let Some(sent) = self.request_sent_at else {
            return;
        };
        while self.first_chunk_latency.is_none() && self.is_generating() {
            let left = budget.saturating_sub(sent.elapsed());
            if left.is_zero() || !self.wait_for_event(left) {
                return;
            }
        }
    }

    /// Opens the shipped scene made for a model on `joints` in place of a scene the user has not
    /// touched and that is not on them (the default sparring scene when the salsa model is
    /// opened); the asset it opened, or `None` (nothing changed) when the scene has a file or
    /// edits, or no shipped scene fits.
    fn open_shipped_scene_for(&mut self, joints: &[String]) -> Option<&'static str> {
        if self.scene_path.is_some() || self.doc.is_dirty() {
            return None;
        }
        let (scene, asset) = duet_engine::defaults::shipped_scene_for(joints)?;
        self.doc.open(scene, true);
        self.selection.key = (!self.doc.scene().keyposes.is_empty()).then_some(0);
        self.selection.joint = None;
        self.camera_fitted = false;
        Some(asset)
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

    pub(super) fn handle_event(&mut self, event: Event) {
        match &event {
            Event::ModelReady {
                label,
                joint_map,
                skeleton,
                reach_limbs,
                prior_share,
            } => {
                let source = self.pending_source.take();
                // An untouched scene not on the model's joints gives way to the model's own.
                let shipped = if joint_map.names != self.doc.scene().joints {
                    self.open_shipped_scene_for(&joint_map.names)
                } else {
                    None
                };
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
                    (joint_map.clone(), skeleton.clone(), *reach_limbs),
                    self.mesh_generation,
                ) {
                    Ok(rig) => {
                        self.rig = Some(rig);
                        if let Some(source) = source {
                            self.model_source = source;
                        }
                        // Each model starts at its own share.
                        self.settings.prior_share = *prior_share;
                        self.set_note(match shipped {
                            Some(asset) => format!(
                                "model: {label}, which is for another skeleton than the scene \
                                 that was open: opened its shipped scene {asset}"
                            ),
                            None => format!("model: {label}"),
                        });
                        // The new model in-betweens the scene again.
                        self.requested = None;
                    }
                    Err(e) => self.set_error(format!(
                        "cannot build characters for {label}: {}",
                        crate::error_report(&e)
                    )),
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
            Event::Chunk { .. }
            | Event::Reached { .. }
            | Event::Overlapping { .. }
            | Event::Finished { .. } => {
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
        if self.rig.is_none() {
            return;
        }
        let wanted = (self.doc.revision(), self.settings);
        if self.requested == Some(wanted) {
            return;
        }
        let scene = self.doc.scene();
        self.request_serial += 1;
        let request = Request {
            prior_share: self.settings.prior_share,
            separate: self.settings.separate,
            ..Request::from_scene(
                scene,
                self.request_serial,
                self.settings.use_refiner,
                self.settings.sample_z.then_some(self.settings.seed),
            )
        };
        self.worker.submit(request);
        let old = std::mem::replace(&mut self.track, Track::new(self.request_serial));
        if !old.frames()[0].is_empty() {
            self.previous = Some(old);
        }
        self.requested = Some(wanted);
        self.request_sent_at = Some(Instant::now());
        self.first_chunk_latency = None;
        self.view.clock.request_sent();
        self.generation_note = None;
    }

    // ----- what is shown -----

    /// Generated frame `i` of character `c`: the latest request's, else the previous one's.
    pub(in crate::editor) fn frame(&self, c: usize, i: usize) -> Option<&[JointFeature]> {
        self.track.frames()[c]
            .get(i)
            .or_else(|| self.previous.as_ref()?.frames()[c].get(i))
            .map(Vec::as_slice)
    }

    /// Generated frames available to show (latest or previous request).
    pub(in crate::editor) fn shown_len(&self) -> usize {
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
    pub(in crate::editor) fn timeline_end(&self) -> usize {
        let last_key = self.doc.scene().keyposes.last().map_or(0, |k| k.frame);
        last_key.max(self.shown_len()).max(1)
    }

    /// The network frame of character `c` at timeline frame `t` (0 = the last history frame).
    pub(in crate::editor) fn frame_at(&self, c: usize, t: usize) -> Option<Vec<JointFeature>> {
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
    pub(in crate::editor) fn frames_at_playhead(&self) -> Option<[Vec<JointFeature>; 2]> {
        let t = self.playback.frame();
        Some([self.frame_at(0, t)?, self.frame_at(1, t)?])
    }
}
