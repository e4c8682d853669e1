//! The window's own pace, as the status line shows it: frames per second over the last second,
//! and for the latest request how long its first chunk took to reach the screen (from the
//! request to the start of the frame after the one that drew it, that is, once that frame was
//! rendered and presented).

use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// How far back the frame rate looks.
const WINDOW: Duration = Duration::from_secs(1);

#[derive(Debug, Default)]
pub struct FrameClock {
    /// Start times of the frames of the last [`WINDOW`].
    starts: VecDeque<Instant>,
    /// The request whose first chunk the frame being drawn shows (when it was sent).
    drawing_first_chunk: Option<Instant>,
    /// Whether the latest request's first chunk was drawn already.
    first_chunk_drawn: bool,
    on_screen: Option<Duration>,
    /// Print each figure to stderr as it is measured (`duet edit --frame-log`).
    pub log: bool,
    last_logged: Option<Instant>,
}

impl FrameClock {
    /// A frame starts at `now`: the frame before it has been presented.
    pub fn frame_started(&mut self, now: Instant) {
        self.starts.push_back(now);
        while self
            .starts
            .front()
            .is_some_and(|t| now.duration_since(*t) > WINDOW)
        {
            self.starts.pop_front();
        }
        if let Some(sent) = self.drawing_first_chunk.take() {
            let on_screen = now.duration_since(sent);
            self.on_screen = Some(on_screen);
            if self.log {
                eprintln!(
                    "frame-log: first chunk on screen {:.1} ms after its request",
                    on_screen.as_secs_f64() * 1e3
                );
            }
        }
        if self.log
            && self
                .last_logged
                .is_none_or(|t| now.duration_since(t) >= WINDOW)
            && let Some(fps) = self.frames_per_second()
        {
            eprintln!("frame-log: {fps:.1} frames/s");
            self.last_logged = Some(now);
        }
    }

    /// A new request went out: its first chunk is yet to be drawn.
    pub fn request_sent(&mut self) {
        self.drawing_first_chunk = None;
        self.first_chunk_drawn = false;
        self.on_screen = None;
    }

    /// The frame being drawn shows the first chunk of the request sent at `sent`; true the first
    /// time for that request (the caller asks for the next frame, which ends the measure).
    pub fn drawing_first_chunk(&mut self, sent: Instant) -> bool {
        if self.first_chunk_drawn {
            return false;
        }
        self.first_chunk_drawn = true;
        self.drawing_first_chunk = Some(sent);
        true
    }

    /// Frames per second over the last second; `None` before two frames.
    pub fn frames_per_second(&self) -> Option<f64> {
        let (first, last) = (self.starts.front()?, self.starts.back()?);
        let span = last.duration_since(*first).as_secs_f64();
        (self.starts.len() >= 2 && span > 0.0).then(|| (self.starts.len() - 1) as f64 / span)
    }

    /// How long the latest request's first chunk took to reach the screen, once it has.
    pub fn on_screen(&self) -> Option<Duration> {
        self.on_screen
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_per_second_counts_the_last_second_only() {
        let mut clock = FrameClock::default();
        let t0 = Instant::now();
        assert_eq!(clock.frames_per_second(), None);
        // 10 frames 100 ms apart, then 21 frames 20 ms apart: the last second holds 50 frames/s.
        for k in 0..10 {
            clock.frame_started(t0 + Duration::from_millis(100 * k));
        }
        let later = t0 + Duration::from_millis(1000);
        for k in 0..=50 {
            clock.frame_started(later + Duration::from_millis(20 * k));
        }
        let fps = clock.frames_per_second().unwrap();
        assert!((fps - 50.0).abs() < 1.0, "{fps} frames/s");
    }

    #[test]
    fn the_first_chunk_is_on_screen_when_the_frame_after_the_one_that_drew_it_starts() {
        let mut clock = FrameClock::default();
        let sent = Instant::now();
        clock.request_sent();
        clock.frame_started(sent + Duration::from_millis(5));
        assert_eq!(clock.on_screen(), None);
        assert!(clock.drawing_first_chunk(sent));
        // Later frames of the same request do not restart the measure.
        assert!(!clock.drawing_first_chunk(sent));
        clock.frame_started(sent + Duration::from_millis(40));
        assert_eq!(clock.on_screen(), Some(Duration::from_millis(40)));
        clock.frame_started(sent + Duration::from_millis(80));
        assert_eq!(clock.on_screen(), Some(Duration::from_millis(40)));
        clock.request_sent();
        assert_eq!(clock.on_screen(), None);
    }
}
