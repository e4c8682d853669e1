//! One fighter: where it stands, how its feet step, and the body goal of each frame given its
//! punches, defences and the opponent.

use glam::{Quat, Vec3};

use super::actions::{
    Defence, DefenceKind, Hit, Punch, PunchKind, PunchPhase, punch_ease, smoothstep,
};
use super::rig::{BodyGoal, FootGoal, HandGoal};

/// Standing hip height of the rig, and how much a boxer's stance sinks it.
const STAND_HIPS: f32 = 0.97;
const STANCE_SINK: f32 = 0.075;
/// Ankle height of a flat foot on the floor.
pub const ANKLE_HEIGHT: f32 = 0.07;
/// Head centre above the hips (spine, neck and half the head).
const HEAD_ABOVE_HIPS: f32 = 0.69;
/// From the wrist joint to the centre of the fist.
pub const FIST_REACH: f32 = 0.07;
/// Frames a step takes, and how far a foot may stray from its place before it steps.
const STEP_FRAMES: usize = 8;
const STEP_TRIGGER: f32 = 0.1;
const STEP_TRIGGER_YAW: f32 = 0.45;

#[derive(Clone, Copy, Debug)]
struct Step {
    from: Vec3,
    to: Vec3,
    from_yaw: f32,
    to_yaw: f32,
    start: usize,
}

#[derive(Clone, Copy, Debug)]
struct Foot {
    planted: Vec3,
    yaw: f32,
    step: Option<Step>,
}

/// What a fighter sees of the other one.
#[derive(Clone, Copy, Debug)]
pub struct Opponent {
    pub head: Vec3,
    pub torso: Vec3,
}

#[derive(Clone, Debug)]
pub struct Fighter {
    /// Hips projected on the ground.
    pub root: Vec3,
    velocity: Vec3,
    pub facing: f32,
    feet: [Foot; 2],
    bounce_phase: f32,
    bounce_rate: f32,
    pub punches: [Option<Punch>; 2],
    pub defence: Option<Defence>,
    pub hit: Option<Hit>,
}

/// Rotation of the frame facing `yaw` (its +Z is the facing direction).
fn facing_frame(yaw: f32) -> Quat {
    Quat::from_rotation_y(yaw)
}

/// Foot places in the facing frame (orthodox: left foot forward) and their yaw offsets.
const LEAD_FOOT: Vec3 = Vec3::new(0.12, 0.0, 0.17);
const REAR_FOOT: Vec3 = Vec3::new(-0.13, 0.0, -0.2);
const FOOT_YAW: [f32; 2] = [-0.3, -0.8];

fn wrap_angle(a: f32) -> f32 {
    let tau = std::f32::consts::TAU;
    (a + std::f32::consts::PI).rem_euclid(tau) - std::f32::consts::PI
}

impl Fighter {
    pub fn new(root: Vec3, facing: f32, bounce_rate: f32) -> Self {
        let frame = facing_frame(facing);
        let foot = |place: Vec3, yaw: f32| Foot {
            planted: root + frame * place,
            yaw: facing + yaw,
            step: None,
        };
        Self {
            root,
            velocity: Vec3::ZERO,
            facing,
            feet: [foot(LEAD_FOOT, FOOT_YAW[0]), foot(REAR_FOOT, FOOT_YAW[1])],
            bounce_phase: 0.0,
            bounce_rate,
            punches: [None, None],
            defence: None,
            hit: None,
        }
    }

    pub fn is_attacking(&self, frame: usize) -> bool {
        self.punches
            .iter()
            .flatten()
            .any(|p| p.phase(frame) != PunchPhase::Done)
    }

    pub fn is_busy(&self, frame: usize) -> bool {
        self.is_attacking(frame)
            || self.defence.is_some_and(|d| frame < d.envelope.end())
            || self.hit.is_some_and(|h| frame < h.envelope.end())
    }

    /// How far towards the opponent the fighter wants to be, beyond the bout's distance:
    /// attacks step in, step-backs and hits push away.
    pub fn approach(&self, frame: usize) -> f32 {
        let attack = self
            .punches
            .iter()
            .flatten()
            .map(|p| p.step_in(frame) * if p.kind.aims_at_head() { 0.3 } else { 0.34 })
            .fold(0.0, f32::max);
        let back = match self.defence {
            Some(d) if d.kind == DefenceKind::StepBack => 0.32 * d.envelope.value(frame),
            _ => 0.0,
        };
        let hit = self.hit.map_or(0.0, |h| 0.1 * h.envelope.value(frame));
        attack - back - hit
    }

    /// Moves the root towards `target` with a critically damped spring and turns to face the
    /// opponent; then lets the feet step where they have strayed from their places.
    pub fn advance(&mut self, frame: usize, target: Vec3, opponent_root: Vec3, dt: f32) {
        const STIFFNESS: f32 = 9.0;
        const MAX_SPEED: f32 = 1.6;
        let accel =
            (target - self.root) * (STIFFNESS * STIFFNESS) - self.velocity * (2.0 * STIFFNESS);
        self.velocity = (self.velocity + accel * dt).clamp_length_max(MAX_SPEED);
        self.velocity.y = 0.0;
        self.root += self.velocity * dt;

        let to_opponent = opponent_root - self.root;
        let wanted = to_opponent.x.atan2(to_opponent.z);
        let turn = wrap_angle(wanted - self.facing).clamp(-5.0 * dt, 5.0 * dt);
        self.facing = wrap_angle(self.facing + turn);
        self.bounce_phase += self.bounce_rate * std::f32::consts::TAU * dt;
        self.update_feet(frame);
    }

    fn update_feet(&mut self, frame: usize) {
        let frame_rot = facing_frame(self.facing);
        let homes = [
            (self.root + frame_rot * LEAD_FOOT, self.facing + FOOT_YAW[0]),
            (self.root + frame_rot * REAR_FOOT, self.facing + FOOT_YAW[1]),
        ];
        for foot in &mut self.feet {
            if let Some(step) = foot.step
                && frame >= step.start + STEP_FRAMES
            {
                foot.planted = step.to;
                foot.yaw = step.to_yaw;
                foot.step = None;
            }
        }
        let error = |k: usize| {
            let (home, yaw) = homes[k];
            let d = (home - self.feet[k].planted).with_y(0.0).length();
            let turn = wrap_angle(yaw - self.feet[k].yaw).abs();
            (d / STEP_TRIGGER).max(turn / STEP_TRIGGER_YAW)
        };
        // The foot that has strayed furthest steps first, one at a time like a boxer's shuffle;
        // a lunge that leaves a foot far behind brings it along while the other is still in the
        // air, rather than dragging it over the floor.
        let stepping = self.feet.iter().position(|f| f.step.is_some());
        let (k, worst) = match stepping {
            Some(busy) => (1 - busy, error(1 - busy) / 2.0),
            None if error(0) >= error(1) => (0, error(0)),
            None => (1, error(1)),
        };
        if self.feet[k].step.is_none() && worst >= 1.0 {
            let (home, yaw) = homes[k];
            // Aim ahead of the body's motion so the foot lands where it will be needed.
            let lead = (self.velocity * (STEP_FRAMES as f32 / 30.0) * 0.6).clamp_length_max(0.15);
            let foot = &mut self.feet[k];
            foot.step = Some(Step {
                from: foot.planted,
                to: (home + lead).with_y(0.0),
                from_yaw: foot.yaw,
                to_yaw: foot.yaw + wrap_angle(yaw - foot.yaw),
                start: frame,
            });
        }
    }

    fn foot_goal(&self, k: usize, frame: usize) -> FootGoal {
        let foot = &self.feet[k];
        match foot.step {
            None => FootGoal {
                ankle: foot.planted + Vec3::Y * ANKLE_HEIGHT,
                yaw: foot.yaw,
            },
            Some(step) => {
                let s = ((frame - step.start) as f32 + 1.0) / STEP_FRAMES as f32;
                // Lift, travel, set down: the foot only moves over the floor while it is clear
                // of it, so a step never reads as sliding.
                let e = smoothstep((s - 0.2) / 0.6);
                let lift = 0.06 * (std::f32::consts::PI * s.min(1.0)).sin();
                FootGoal {
                    ankle: step.from.lerp(step.to, e) + Vec3::Y * (ANKLE_HEIGHT + lift),
                    yaw: step.from_yaw + (step.to_yaw - step.from_yaw) * e,
                }
            }
        }
    }

    /// Hip height this frame: stance, ducks, punch dips, the bounce.
    fn hips_height(&self, frame: usize) -> f32 {
        let duck = match self.defence {
            Some(d) if d.kind == DefenceKind::Duck => 0.17 * d.envelope.value(frame),
            Some(d) if matches!(d.kind, DefenceKind::Slip(_)) => 0.04 * d.envelope.value(frame),
            _ => 0.0,
        };
        let dip = self
            .punches
            .iter()
            .flatten()
            .map(|p| match p.kind {
                PunchKind::RearUppercut => match p.phase(frame) {
                    PunchPhase::Anticipation(s) => 0.07 * smoothstep(s),
                    PunchPhase::Extension(s) => 0.07 * (1.0 - smoothstep(s)),
                    _ => 0.0,
                },
                PunchKind::Body(_) => 0.09 * p.commitment(frame),
                _ => 0.0,
            })
            .fold(0.0, f32::max);
        let bounce = 0.012 * self.bounce_phase.sin();
        STAND_HIPS - STANCE_SINK - duck - dip + bounce
    }

    /// The guard position of a wrist, in world space.
    fn guard(&self, hand: usize, hips_y: f32) -> Vec3 {
        let head = hips_y + HEAD_ABOVE_HIPS;
        let local = if hand == 0 {
            Vec3::new(0.09, head - 0.13, 0.27)
        } else {
            Vec3::new(-0.13, head - 0.12, 0.17)
        };
        let ground = facing_frame(self.facing) * local.with_y(0.0);
        self.root + ground + Vec3::Y * local.y
    }

    /// The body goal of this frame.
    pub fn goal(&mut self, frame: usize, opponent: &Opponent) -> BodyGoal {
        let frame_rot = facing_frame(self.facing);
        let hips_y = self.hips_height(frame);
        let hips = self.root + Vec3::Y * hips_y;

        // Torso: side-on stance, wound up and released by punches, bent by defences and hits.
        let mut hip_yaw = self.facing - 0.5;
        let mut twist = 0.15;
        let mut pitch = 0.12;
        let mut roll = 0.0;
        for punch in self.punches.iter().flatten() {
            let c = punch.commitment(frame);
            let coil = match punch.phase(frame) {
                PunchPhase::Anticipation(s) => smoothstep(s),
                PunchPhase::Extension(s) => 1.0 - smoothstep(s),
                _ => 0.0,
            };
            match punch.kind {
                PunchKind::Jab => {
                    twist -= 0.1 * c;
                    pitch += 0.08 * c;
                }
                PunchKind::Cross => {
                    hip_yaw += 0.25 * c;
                    twist += 0.45 * c - 0.1 * coil;
                    pitch += 0.1 * c;
                }
                PunchKind::LeadHook => {
                    twist += -0.2 * coil + 0.45 * c;
                    hip_yaw += 0.15 * c;
                    roll += 0.1 * c;
                }
                PunchKind::RearUppercut => {
                    twist += 0.35 * c - 0.1 * coil;
                    hip_yaw += 0.2 * c;
                    pitch -= 0.05 * c;
                }
                PunchKind::Body(hand) => {
                    twist += if hand == 0 { -0.1 } else { 0.35 } * c;
                    pitch += 0.25 * c;
                    roll += if hand == 0 { 0.08 } else { -0.08 } * c;
                }
            }
        }
        if let Some(d) = self.defence {
            let e = d.envelope.value(frame);
            match d.kind {
                DefenceKind::Slip(side) => {
                    roll += 0.32 * side * e;
                    pitch += 0.06 * e;
                }
                DefenceKind::Duck => pitch += 0.35 * e,
                DefenceKind::StepBack => pitch -= 0.1 * e,
                DefenceKind::Block { .. } => pitch += 0.06 * e,
            }
        }
        if let Some(h) = self.hit {
            let e = h.envelope.value(frame);
            if h.to_body {
                pitch += 0.25 * e;
            } else {
                pitch -= 0.28 * e;
                twist += 0.25 * h.side * e;
            }
        }

        let hands = [0, 1].map(|k| self.hand_goal(k, frame, hips_y, opponent, frame_rot));
        BodyGoal {
            hips,
            hip_yaw,
            spine_twist: twist,
            spine_pitch: pitch,
            spine_roll: roll,
            look_at: opponent.head,
            hands,
            feet: [self.foot_goal(0, frame), self.foot_goal(1, frame)],
        }
    }

    fn hand_goal(
        &mut self,
        k: usize,
        frame: usize,
        hips_y: f32,
        opponent: &Opponent,
        frame_rot: Quat,
    ) -> HandGoal {
        let sign = if k == 0 { 1.0 } else { -1.0 };
        let guard = self.guard(k, hips_y);
        let guard_pole = frame_rot * Vec3::new(sign * 0.45, -1.0, -0.25);
        let guard_palm = frame_rot * Vec3::new(-sign, 0.0, -0.6);
        let mut goal = HandGoal {
            wrist: guard,
            pole: guard_pole,
            palm: guard_palm,
            protraction: 0.0,
        };

        // Blocks move the glove over the face or the ribs.
        if let Some(Defence {
            kind: DefenceKind::Block { hand, low },
            envelope,
        }) = self.defence
            && hand == k
        {
            let e = envelope.value(frame);
            let head = hips_y + HEAD_ABOVE_HIPS;
            let cover = if low {
                Vec3::new(sign * 0.13, head - 0.45, 0.14)
            } else {
                Vec3::new(sign * 0.05, head - 0.02, 0.15)
            };
            let cover = self.root + frame_rot * cover.with_y(0.0) + Vec3::Y * cover.y;
            goal.wrist = guard.lerp(cover, e);
            goal.pole = guard_pole.lerp(frame_rot * Vec3::new(sign, -0.6, 0.0), e);
        }

        let Some(mut punch) = self.punches[k] else {
            return goal;
        };
        let phase = punch.phase(frame);
        let pull = frame_rot * Vec3::new(0.0, -0.02, -0.05);
        let (punch_pole, punch_palm, bend) = match punch.kind {
            PunchKind::LeadHook => (
                frame_rot * Vec3::new(sign, 0.7, -0.2),
                Vec3::NEG_Y,
                Vec3::new(sign * 0.38, 0.04, -0.05),
            ),
            PunchKind::RearUppercut => (
                Vec3::NEG_Y,
                frame_rot * Vec3::NEG_Z,
                Vec3::new(0.0, -0.28, 0.0),
            ),
            _ => (
                frame_rot * Vec3::new(sign * 0.3, -1.0, 0.0),
                Vec3::NEG_Y,
                Vec3::ZERO,
            ),
        };
        match phase {
            PunchPhase::Anticipation(s) => {
                goal.wrist += pull * smoothstep(s);
            }
            PunchPhase::Extension(s) => {
                let launch = *punch.launch.get_or_insert(goal.wrist + pull);
                let target = *punch.target.get_or_insert_with(|| {
                    let aim = if punch.kind.aims_at_head() {
                        opponent.head
                    } else {
                        opponent.torso
                    };
                    let standoff = if punch.kind.aims_at_head() {
                        0.16
                    } else {
                        0.19
                    };
                    let dir = (aim - launch)
                        .try_normalize()
                        .unwrap_or(frame_rot * Vec3::Z);
                    aim - dir * (standoff + FIST_REACH)
                });
                let e = punch_ease(s);
                // A quadratic curve: straight punches have no bend, hooks swing round, uppercuts
                // rise from below.
                let control = (launch + target) * 0.5 + frame_rot * bend;
                let a = launch.lerp(control, e);
                let b = control.lerp(target, e);
                goal.wrist = a.lerp(b, e);
                let w = smoothstep(s);
                goal.pole = guard_pole.lerp(punch_pole, w);
                goal.palm = guard_palm.lerp(punch_palm, w);
                goal.protraction = 0.22 * w;
            }
            PunchPhase::Contact => {
                goal.wrist = punch.target.unwrap_or(goal.wrist);
                goal.pole = punch_pole;
                goal.palm = punch_palm;
                goal.protraction = 0.22;
            }
            PunchPhase::Recovery(s) => {
                let from = punch.target.unwrap_or(goal.wrist);
                let w = smoothstep(s);
                goal.wrist = from.lerp(goal.wrist, w);
                goal.pole = punch_pole.lerp(guard_pole, w);
                goal.palm = punch_palm.lerp(guard_palm, w);
                goal.protraction = 0.22 * (1.0 - w);
            }
            PunchPhase::Done => {
                self.punches[k] = None;
                return goal;
            }
        }
        self.punches[k] = Some(punch);
        goal
    }
}
