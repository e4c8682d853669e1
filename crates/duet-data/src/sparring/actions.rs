//! The timed actions of a fighter: punches (anticipation, extension, contact, recovery),
//! defences (slip, duck, block, step back) and the reaction to a punch that lands. Each action
//! is a smooth envelope over frames, so the poses built from it never jump.

/// The punches of the generator. The lead hand is the left one (orthodox stance).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PunchKind {
    Jab,
    Cross,
    LeadHook,
    RearUppercut,
    /// A straight punch to the torso with either hand (0 left, 1 right).
    Body(usize),
}

impl PunchKind {
    /// Which hand throws it.
    pub fn hand(self) -> usize {
        match self {
            PunchKind::Jab | PunchKind::LeadHook => 0,
            PunchKind::Cross | PunchKind::RearUppercut => 1,
            PunchKind::Body(hand) => hand,
        }
    }

    /// Frames of anticipation, extension, contact and recovery at 30 fps.
    pub fn timing(self) -> [usize; 4] {
        match self {
            PunchKind::Jab => [3, 5, 2, 7],
            PunchKind::Cross => [4, 6, 2, 8],
            PunchKind::LeadHook => [5, 7, 2, 9],
            PunchKind::RearUppercut => [5, 6, 2, 9],
            PunchKind::Body(_) => [4, 6, 2, 8],
        }
    }

    pub fn aims_at_head(self) -> bool {
        !matches!(self, PunchKind::Body(_))
    }
}

/// Where a punch is in its motion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PunchPhase {
    Anticipation(f32),
    Extension(f32),
    Contact,
    Recovery(f32),
    Done,
}

#[derive(Clone, Copy, Debug)]
pub struct Punch {
    pub kind: PunchKind,
    pub start: usize,
    /// The fist's world target, fixed when the extension starts (a punch goes where the head
    /// was, which is what makes a slip work).
    pub target: Option<glam::Vec3>,
    /// The wrist where the extension started.
    pub launch: Option<glam::Vec3>,
}

impl Punch {
    pub fn new(kind: PunchKind, start: usize) -> Self {
        Self {
            kind,
            start,
            target: None,
            launch: None,
        }
    }

    pub fn duration(&self) -> usize {
        self.kind.timing().iter().sum()
    }

    /// Frame at which the fist arrives.
    pub fn impact_frame(&self) -> usize {
        let [a, e, _, _] = self.kind.timing();
        self.start + a + e
    }

    pub fn phase(&self, frame: usize) -> PunchPhase {
        let [a, e, c, r] = self.kind.timing();
        let Some(t) = frame.checked_sub(self.start) else {
            return PunchPhase::Done;
        };
        let frac = |t: usize, n: usize| (t as f32 + 1.0) / n as f32;
        if t < a {
            PunchPhase::Anticipation(frac(t, a))
        } else if t < a + e {
            PunchPhase::Extension(frac(t - a, e))
        } else if t < a + e + c {
            PunchPhase::Contact
        } else if t < a + e + c + r {
            PunchPhase::Recovery(frac(t - a - e - c, r))
        } else {
            PunchPhase::Done
        }
    }

    /// How far the body has stepped into the punch: the step starts with the wind-up, so the
    /// feet and hips arrive with the fist.
    pub fn step_in(&self, frame: usize) -> f32 {
        match self.phase(frame) {
            PunchPhase::Anticipation(s) => 0.6 * smoothstep(s),
            PunchPhase::Extension(s) => 0.6 + 0.4 * smoothstep(s),
            PunchPhase::Contact => 1.0,
            PunchPhase::Recovery(s) => 1.0 - smoothstep(s),
            PunchPhase::Done => 0.0,
        }
    }

    /// How committed the body is to the punch: rises through anticipation and extension,
    /// holds at contact, falls through recovery.
    pub fn commitment(&self, frame: usize) -> f32 {
        match self.phase(frame) {
            PunchPhase::Anticipation(s) => 0.3 * smoothstep(s),
            PunchPhase::Extension(s) => 0.3 + 0.7 * smoothstep(s),
            PunchPhase::Contact => 1.0,
            PunchPhase::Recovery(s) => 1.0 - smoothstep(s),
            PunchPhase::Done => 0.0,
        }
    }
}

/// The defences. Signs and hands refer to the defender's own body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DefenceKind {
    /// Lean the head and torso aside: +1 to the left, -1 to the right.
    Slip(f32),
    Duck,
    /// Cover with one glove; `low` guards the body instead of the head.
    Block {
        hand: usize,
        low: bool,
    },
    StepBack,
}

/// A rise-hold-fall envelope: a defence, a hit reaction.
#[derive(Clone, Copy, Debug)]
pub struct Envelope {
    pub start: usize,
    pub rise: usize,
    pub hold: usize,
    pub fall: usize,
}

impl Envelope {
    pub fn value(&self, frame: usize) -> f32 {
        let Some(t) = frame.checked_sub(self.start) else {
            return 0.0;
        };
        let t = t as f32 + 1.0;
        let (rise, hold, fall) = (self.rise as f32, self.hold as f32, self.fall as f32);
        if t <= rise {
            smoothstep(t / rise)
        } else if t <= rise + hold {
            1.0
        } else if t <= rise + hold + fall {
            1.0 - smoothstep((t - rise - hold) / fall)
        } else {
            0.0
        }
    }

    pub fn end(&self) -> usize {
        self.start + self.rise + self.hold + self.fall
    }
}

#[derive(Clone, Copy, Debug)]
pub struct Defence {
    pub kind: DefenceKind,
    pub envelope: Envelope,
}

/// The hit reaction: the head snaps away from the punch.
#[derive(Clone, Copy, Debug)]
pub struct Hit {
    /// -1 .. 1: which way the head turns (the side the punch came from).
    pub side: f32,
    pub to_body: bool,
    pub envelope: Envelope,
}

pub fn smoothstep(s: f32) -> f32 {
    let s = s.clamp(0.0, 1.0);
    s * s * (3.0 - 2.0 * s)
}

/// A punch's extension: quick out of the guard, soft on arrival. Half ease-out, half
/// smoothstep, so the fist's peak speed is 1.4 times its mean (a pure ease-out doubles it).
pub fn punch_ease(s: f32) -> f32 {
    let s = s.clamp(0.0, 1.0);
    0.5 * (1.0 - (1.0 - s) * (1.0 - s)) + 0.5 * smoothstep(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn punch_phases_cover_its_duration() {
        let p = Punch::new(PunchKind::Cross, 10);
        assert_eq!(p.phase(9), PunchPhase::Done);
        assert!(matches!(p.phase(10), PunchPhase::Anticipation(_)));
        assert!(matches!(p.phase(14), PunchPhase::Extension(_)));
        assert_eq!(p.phase(p.impact_frame()), PunchPhase::Contact);
        assert!(matches!(
            p.phase(p.impact_frame() + 2),
            PunchPhase::Recovery(_)
        ));
        assert_eq!(p.phase(10 + p.duration()), PunchPhase::Done);
        assert_eq!(p.commitment(10 + p.duration() - 1), 0.0);
        let e = Envelope {
            start: 5,
            rise: 4,
            hold: 2,
            fall: 4,
        };
        assert_eq!(e.value(4), 0.0);
        assert_eq!(e.value(9), 1.0);
        assert_eq!(e.value(e.end()), 0.0);
        // Smooth: no step bigger than the rise allows.
        for f in 0..20 {
            assert!((e.value(f + 1) - e.value(f)).abs() <= 0.5);
        }
    }
}
