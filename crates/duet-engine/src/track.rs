//! The generated motion of one scene revision, put together from the worker's events as they
//! arrive; events of other revisions (requests that were superseded) are ignored.

use duet_motion::features::Frame;

use crate::worker::Event;

/// Where a keypose's segment ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reach {
    pub keypose: usize,
    /// Generated frames up to there.
    pub frame: usize,
    /// Each character's mean joint distance to the keypose there (m).
    pub distances: [f32; 2],
}

/// The motion generated so far for one revision.
#[derive(Clone, Debug, Default)]
pub struct Track {
    revision: u64,
    frames: [Vec<Frame>; 2],
    chunk_starts: Vec<usize>,
    reached: Vec<Reach>,
    complete: bool,
    fallback: bool,
    error: Option<String>,
    overlapping: Vec<(usize, f32)>,
}

impl Track {
    /// An empty track waiting for the events of `revision`.
    pub fn new(revision: u64) -> Self {
        Self {
            revision,
            ..Self::default()
        }
    }

    pub fn revision(&self) -> u64 {
        self.revision
    }

    /// Takes in an event; events of other revisions, and events that are not about a request,
    /// are ignored. True when the track changed.
    pub fn apply(&mut self, event: &Event) -> bool {
        match event {
            Event::Chunk {
                revision,
                start,
                frames,
            } if *revision == self.revision => {
                let len = self.frames[0].len();
                if *start > len {
                    // A gap: a chunk before this one is missing. Keep what is contiguous.
                    return false;
                }
                // A chunk from the start again (the request was run anew) replaces the rest.
                for c in 0..2 {
                    self.frames[c].truncate(*start);
                    self.frames[c].extend(frames[c].iter().cloned());
                }
                self.chunk_starts.retain(|&s| s < *start);
                self.reached.retain(|r| r.frame <= *start);
                self.chunk_starts.push(*start);
                self.complete = false;
                self.fallback = false;
                self.error = None;
                true
            }
            Event::Reached {
                revision,
                keypose,
                frame,
                distances,
            } if *revision == self.revision => {
                self.reached.retain(|r| r.keypose != *keypose);
                self.reached.push(Reach {
                    keypose: *keypose,
                    frame: *frame,
                    distances: *distances,
                });
                true
            }
            Event::Overlapping { revision, keyposes } if *revision == self.revision => {
                self.overlapping = keyposes.clone();
                true
            }
            Event::Finished { revision } if *revision == self.revision => {
                let changed = !self.complete;
                self.complete = true;
                changed
            }
            Event::Failed {
                revision,
                message,
                fallback,
            } if *revision == self.revision => {
                self.frames = fallback.clone();
                self.chunk_starts = vec![0];
                self.reached.clear();
                self.complete = true;
                self.fallback = true;
                self.error = Some(message.clone());
                true
            }
            _ => false,
        }
    }

    /// Both characters' generated frames, after the history.
    pub fn frames(&self) -> &[Vec<Frame>; 2] {
        &self.frames
    }

    /// Generated frames so far.
    pub fn len(&self) -> usize {
        self.frames[0].len()
    }

    pub fn is_empty(&self) -> bool {
        self.frames[0].is_empty()
    }

    /// The first frame of each chunk, in order.
    pub fn chunk_starts(&self) -> &[usize] {
        &self.chunk_starts
    }

    /// The keyposes reached so far.
    pub fn reached(&self) -> &[Reach] {
        &self.reached
    }

    /// Keyposes whose characters overlap, as the worker reported them: (keypose, depth in m).
    pub fn overlapping(&self) -> &[(usize, f32)] {
        &self.overlapping
    }

    /// The request ran to its end (or failed and the fallback stands in).
    pub fn is_complete(&self) -> bool {
        self.complete
    }

    /// The frames are the interpolation baseline, the request having failed.
    pub fn is_fallback(&self) -> bool {
        self.fallback
    }

    /// Why the request failed.
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use duet_motion::features::JointFeature;

    fn frames(n: usize, x: f32) -> [Vec<Frame>; 2] {
        let f = vec![JointFeature {
            position: glam::Vec3::new(x, 1.0, 0.0),
            ..Default::default()
        }];
        [vec![f.clone(); n], vec![f; n]]
    }

    fn chunk(revision: u64, start: usize, x: f32) -> Event {
        Event::Chunk {
            revision,
            start,
            frames: frames(10, x),
        }
    }

    #[test]
    fn chunks_of_its_revision_build_the_track() {
        let mut t = Track::new(5);
        assert!(t.apply(&chunk(5, 0, 1.0)));
        assert!(!t.apply(&chunk(4, 10, 2.0)), "an older revision is ignored");
        assert!(!t.apply(&chunk(6, 10, 2.0)), "so is another one");
        assert!(t.apply(&chunk(5, 10, 3.0)));
        assert!(!t.apply(&chunk(5, 30, 3.0)), "a gap is refused");
        assert_eq!(t.len(), 20);
        assert_eq!(t.chunk_starts(), [0, 10]);
        assert_eq!(t.frames()[1][15][0].position.x, 3.0);
        assert!(t.apply(&Event::Reached {
            revision: 5,
            keypose: 0,
            frame: 20,
            distances: [0.01, 0.02],
        }));
        assert!(!t.is_complete());
        assert!(!t.apply(&Event::Finished { revision: 4 }));
        assert!(t.apply(&Event::Finished { revision: 5 }));
        assert!(t.is_complete() && !t.is_fallback() && t.error().is_none());
        assert_eq!(t.reached()[0].frame, 20);
    }

    #[test]
    fn a_failure_puts_the_fallback_in() {
        let mut t = Track::new(2);
        t.apply(&chunk(2, 0, 1.0));
        assert!(!t.apply(&Event::Failed {
            revision: 1,
            message: "old".into(),
            fallback: frames(3, 0.0),
        }));
        assert!(t.apply(&Event::Failed {
            revision: 2,
            message: "boom".into(),
            fallback: frames(40, 7.0),
        }));
        assert_eq!(t.len(), 40);
        assert!(t.is_fallback() && t.is_complete());
        assert_eq!(t.error(), Some("boom"));
        assert!(!t.apply(&Event::Restarted {
            message: "x".into()
        }));
    }
}
