//! Playback of the generated motion: a playhead in frames after the history (0 is the last
//! history frame, a keypose at frame k is reached at k), play, pause, loop and speed.

/// Speeds offered by the panel.
pub const SPEEDS: [f32; 5] = [0.25, 0.5, 1.0, 1.5, 2.0];

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Playback {
    /// Frames after the history, fractional while playing.
    pub playhead: f32,
    pub playing: bool,
    pub looping: bool,
    pub speed: f32,
}

impl Default for Playback {
    fn default() -> Self {
        Self {
            playhead: 0.0,
            playing: false,
            looping: true,
            speed: 1.0,
        }
    }
}

impl Playback {
    /// Advances by `dt` seconds at `fps` over a timeline ending at frame `end`; at the end it
    /// wraps (looping) or stops.
    pub fn advance(&mut self, dt: f32, fps: f32, end: usize) {
        let end = end as f32;
        self.playhead = self.playhead.clamp(0.0, end);
        if !(self.playing && dt.is_finite() && dt > 0.0 && fps > 0.0) || end <= 0.0 {
            return;
        }
        self.playhead += dt * fps * self.speed;
        if self.playhead > end {
            if self.looping {
                self.playhead = self.playhead.rem_euclid(end + 1.0).min(end);
            } else {
                self.playhead = end;
                self.playing = false;
            }
        }
    }

    /// The whole frame the playhead is on.
    pub fn frame(&self) -> usize {
        self.playhead.max(0.0).round() as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn playing_advances_at_speed_then_wraps_or_stops() {
        let mut p = Playback {
            playing: true,
            ..Default::default()
        };
        p.advance(0.5, 30.0, 60);
        assert_eq!(p.frame(), 15);
        p.speed = 2.0;
        p.advance(0.5, 30.0, 60);
        assert_eq!(p.frame(), 45);
        p.advance(1.0, 30.0, 60);
        assert!(p.playhead <= 60.0 && p.playing, "{p:?}");
        p.looping = false;
        p.playhead = 59.0;
        p.advance(1.0, 30.0, 60);
        assert_eq!((p.frame(), p.playing), (60, false));
        // Paused, nothing moves; a shorter timeline pulls the playhead in.
        p.advance(1.0, 30.0, 20);
        assert_eq!(p.frame(), 20);
    }
}
