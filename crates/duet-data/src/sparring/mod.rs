//! The embedded default data set: a procedural, kinematic generator of two-person sparring on
//! the paper's 52-joint Mixamo skeleton.
//!
//! The paper's Boxing set came from a simulation; ours is kinematic. Each bout is directed as a
//! sequence of exchanges: one fighter throws a combination (jab, cross, lead hook, rear
//! uppercut, body shots), each punch with anticipation, extension, contact and recovery, aimed
//! by two-bone IK at where the partner's head or torso is when the fist launches. The partner
//! reacts after a human delay with a slip, duck, block or step back (or is hit and snaps back),
//! and often counters, so that attack and defence alternate and the pairwise joint distances
//! rise and fall periodically. Between exchanges both circle and keep their distance, with
//! feet planted until they have strayed from their stance, then stepping. Bodies never pass
//! through each other: after each frame is posed, any arm that would enter the partner's
//! capsules is pulled back along its line.

mod actions;
mod capsules;
mod fighter;
mod ik;
mod rig;

use std::path::{Path, PathBuf};

use duet_motion::{Clip, Pose, SourceInfo, UpAxis};
use glam::Vec3;

pub use capsules::{Capsule, CapsuleRig, deepest, segment_distance};

use crate::rng::SplitMix64;
use actions::{Defence, DefenceKind, Envelope, Hit, Punch, PunchKind};
use fighter::{FIST_REACH, Fighter, Opponent};
use rig::Rig;

/// Frames per second of the generated motion.
pub const FPS: f32 = 30.0;

/// The shortest bout, and set, in seconds: shorter is a pose or two, not a bout (a take of one
/// frame has no motion to learn or measure). A last bout shorter than this joins the one before.
pub const MIN_BOUT_SECONDS: f32 = 1.0;

/// What to generate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SparringConfig {
    /// Total length over all bouts, in seconds.
    pub seconds: f32,
    pub seed: u64,
    /// Length of one bout (one take of the data set), in seconds.
    pub bout_seconds: f32,
}

impl Default for SparringConfig {
    /// 840 s in 21 bouts of 40 s: 25,200 frames at 30 fps, and enough takes for a 90/5/5 split.
    fn default() -> Self {
        Self {
            seconds: 840.0,
            seed: 1,
            bout_seconds: 40.0,
        }
    }
}

/// One bout: two fighters recorded together, same frame count, one world frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Bout {
    pub id: String,
    pub a: Clip,
    pub b: Clip,
}

#[derive(Debug, thiserror::Error)]
pub enum SparringError {
    #[error(
        "{what} is {value} s; it must be from {MIN_BOUT_SECONDS} to {max} s (a bout is at least \
         {MIN_BOUT_SECONDS} s; the budget allows {frames} frames at 30 fps)",
        max = max_seconds(),
        frames = duet_motion::budget::MAX_FRAMES
    )]
    BadLength { what: &'static str, value: f32 },
    #[error("cannot write {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Bvh(#[from] duet_motion::bvh::BvhError),
    #[error("cannot write the bouts to {path}: {message}")]
    Folder { path: PathBuf, message: String },
    #[error(transparent)]
    Budget(#[from] duet_motion::budget::BudgetError),
}

/// Generates the bouts for a configuration. The same configuration always gives the same
/// motion, bit for bit.
/// The longest generated set (and bout): as many frames as one clip may hold.
pub fn max_seconds() -> f32 {
    (duet_motion::budget::MAX_FRAMES as f32 / FPS).floor()
}

pub fn generate(config: &SparringConfig) -> Result<Vec<Bout>, SparringError> {
    for (what, value) in [
        ("seconds", config.seconds),
        ("bout length", config.bout_seconds),
    ] {
        if !(value.is_finite() && (MIN_BOUT_SECONDS..=max_seconds()).contains(&value)) {
            return Err(SparringError::BadLength { what, value });
        }
    }
    let total = (config.seconds * FPS).round().max(1.0) as usize;
    duet_motion::budget::check_count(
        "the frames to generate",
        total,
        duet_motion::budget::MAX_FRAMES,
    )?;
    duet_motion::budget::check_count(
        "the frames times joints to generate",
        total.saturating_mul(crate::mixamo::JOINT_COUNT),
        duet_motion::budget::MAX_JOINT_FRAMES,
    )?;
    let per_bout = ((config.bout_seconds * FPS).round() as usize).clamp(1, total);
    let mut count = total.div_ceil(per_bout);
    let shortest = (MIN_BOUT_SECONDS * FPS).round() as usize;
    if count > 1 && total - (count - 1) * per_bout < shortest {
        count -= 1;
    }
    let mut rng = SplitMix64::new(config.seed);
    Ok((0..count)
        .map(|i| {
            let frames = if i + 1 == count {
                total - i * per_bout
            } else {
                per_bout
            };
            let (a, b) = bout(frames, rng.fork());
            Bout {
                id: format!("{i:03}"),
                a,
                b,
            }
        })
        .collect())
}

/// Writes bouts as BVH pairs (`NNN_a.bvh`, `NNN_b.bvh`) with a `manifest.json` listing them,
/// the generic pair layout the data sets read.
pub fn write_bouts(dir: &Path, bouts: &[Bout]) -> Result<(), SparringError> {
    let io = |path: &Path| {
        let path = path.to_owned();
        move |source| SparringError::Io { path, source }
    };
    check_folder(dir)?;
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let mut pairs = Vec::new();
    for bout in bouts {
        let mut entry = serde_json::Map::new();
        entry.insert("take".into(), bout.id.clone().into());
        for (side, clip) in [("a", &bout.a), ("b", &bout.b)] {
            let name = format!("{}_{side}.bvh", bout.id);
            let path = dir.join(&name);
            duet_motion::bvh::write_file(&path, clip)?;
            entry.insert(side.into(), name.into());
        }
        pairs.push(serde_json::Value::Object(entry));
    }
    let manifest = serde_json::json!({ "name": "sparring", "pairs": pairs });
    let path = dir.join("manifest.json");
    let text = serde_json::to_string_pretty(&manifest).unwrap_or_default();
    duet_motion::output::write_atomic(&path, (text + "\n").as_bytes()).map_err(io(&path))
}

/// A folder the bouts may be written to: missing, empty, or an earlier sparring set (its
/// manifest says so). Anything else is refused: a manifest written into another data set's
/// folder would change what that folder holds.
fn check_folder(dir: &Path) -> Result<(), SparringError> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return if dir.exists() {
            Err(SparringError::Folder {
                path: dir.to_owned(),
                message: "it is not a folder".into(),
            })
        } else {
            Ok(())
        };
    };
    if entries.filter_map(Result::ok).next().is_none() {
        return Ok(());
    }
    let manifest = dir.join("manifest.json");
    let ours = duet_motion::budget::read_text(&manifest, duet_motion::budget::MAX_JSON_BYTES)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .is_some_and(|m| m["name"] == "sparring");
    if ours {
        Ok(())
    } else {
        Err(SparringError::Folder {
            path: dir.to_owned(),
            message: "it holds files and is not an earlier sparring set; pick an empty folder"
                .into(),
        })
    }
}

/// The bout's choreography: who attacks when, with what, and how the other answers.
struct Director {
    rng: SplitMix64,
    next_exchange: usize,
    attacker: usize,
    /// Pending actions: (frame, fighter, action).
    plan: Vec<(usize, usize, Planned)>,
    /// Circling: the angle of the line between the fighters and its rate of turn.
    angle: f32,
    spin: f32,
    spin_target: f32,
    centre: Vec3,
    drift: Vec3,
    distance: f32,
    distance_target: f32,
}

#[derive(Clone, Copy, Debug)]
enum Planned {
    Punch(PunchKind),
    Defence(Defence),
    Hit { side: f32, to_body: bool },
    Counter,
}

impl Director {
    fn new(mut rng: SplitMix64) -> Self {
        let attacker = rng.int(0, 1);
        let next = rng.int(20, 45);
        Self {
            angle: rng.range(0.0, std::f32::consts::TAU),
            rng,
            next_exchange: next,
            attacker,
            plan: Vec::new(),
            spin: 0.0,
            spin_target: 0.3,
            centre: Vec3::ZERO,
            drift: Vec3::ZERO,
            distance: 1.15,
            distance_target: 1.15,
        }
    }

    fn pick_punch(&mut self, first: bool) -> PunchKind {
        let r = self.rng.unit();
        if first && r < 0.45 {
            return PunchKind::Jab;
        }
        match (r * 6.0) as usize {
            0 => PunchKind::Jab,
            1 => PunchKind::Cross,
            2 => PunchKind::LeadHook,
            3 => PunchKind::RearUppercut,
            4 => PunchKind::Body(0),
            _ => PunchKind::Body(1),
        }
    }

    fn pick_defence(&mut self, punch: PunchKind) -> DefenceKind {
        let r = self.rng.unit();
        // The attacker's left hand comes in on the defender's right, and the other way round.
        let from_right = punch.hand() == 0;
        let slip = if from_right { 1.0 } else { -1.0 };
        let cover = if from_right { 1 } else { 0 };
        match punch {
            PunchKind::Jab | PunchKind::Cross if r < 0.4 => DefenceKind::Slip(slip),
            PunchKind::Jab | PunchKind::Cross if r < 0.8 => DefenceKind::Block {
                hand: cover,
                low: false,
            },
            PunchKind::LeadHook if r < 0.6 => DefenceKind::Duck,
            PunchKind::LeadHook => DefenceKind::Block {
                hand: cover,
                low: false,
            },
            PunchKind::RearUppercut if r < 0.5 => DefenceKind::StepBack,
            PunchKind::RearUppercut => DefenceKind::Block {
                hand: cover,
                low: false,
            },
            PunchKind::Body(_) if r < 0.6 => DefenceKind::Block {
                hand: cover,
                low: true,
            },
            _ => DefenceKind::StepBack,
        }
    }

    /// Plans a combination by `attacker` starting at `frame`.
    fn plan_exchange(&mut self, frame: usize, attacker: usize, max_punches: usize) {
        let defender = 1 - attacker;
        let punches = self.rng.int(1, max_punches);
        let mut start = frame;
        let mut last_hand = None;
        let mut end = frame;
        for i in 0..punches {
            let mut kind = self.pick_punch(i == 0);
            if Some(kind.hand()) == last_hand {
                // Alternate hands in a combination, as boxers do.
                kind = if kind.hand() == 0 {
                    PunchKind::Cross
                } else {
                    PunchKind::Jab
                };
            }
            let punch = Punch::new(kind, start);
            self.plan.push((start, attacker, Planned::Punch(kind)));
            let [anticipation, extension, contact, recovery] = kind.timing();
            if self.rng.chance(0.8) {
                let kind = self.pick_defence(kind);
                // Humans answer a visible wind-up after ~130-230 ms.
                let react = start + self.rng.int(3, 5);
                let rise = (punch.impact_frame() + 1).saturating_sub(react).clamp(3, 6);
                let hold = contact + self.rng.int(1, 4);
                let fall = self.rng.int(6, 10);
                let envelope = Envelope {
                    start: react,
                    rise,
                    hold,
                    fall,
                };
                self.plan.push((
                    react,
                    defender,
                    Planned::Defence(Defence { kind, envelope }),
                ));
            } else {
                let side = if kind.hand() == 0 { -1.0 } else { 1.0 };
                let to_body = !kind.aims_at_head();
                self.plan.push((
                    punch.impact_frame(),
                    defender,
                    Planned::Hit { side, to_body },
                ));
            }
            end = start + punch.duration();
            last_hand = Some(kind.hand());
            // The next punch leaves as this one lands, with the other hand.
            start += anticipation + extension + contact + self.rng.int(0, 2);
            let _ = recovery;
        }
        if self.rng.chance(0.45) {
            let counter = end.saturating_sub(self.rng.int(4, 8));
            self.plan.push((counter, defender, Planned::Counter));
            self.next_exchange = usize::MAX;
        } else {
            self.next_exchange = end + self.rng.int(12, 40);
            self.attacker = if self.rng.chance(0.65) {
                defender
            } else {
                attacker
            };
        }
    }

    /// Starts what is due this frame on the fighters.
    fn direct(&mut self, frame: usize, fighters: &mut [Fighter; 2]) {
        if frame >= self.next_exchange && !fighters.iter().any(|f| f.is_busy(frame)) {
            self.plan_exchange(frame, self.attacker, 3);
        }
        let due: Vec<(usize, usize, Planned)> = self
            .plan
            .iter()
            .copied()
            .filter(|(at, _, _)| *at == frame)
            .collect();
        self.plan.retain(|(at, _, _)| *at > frame);
        for (_, who, action) in due {
            let fighter = &mut fighters[who];
            match action {
                Planned::Punch(kind) => {
                    fighter.punches[kind.hand()] = Some(Punch::new(kind, frame))
                }
                Planned::Defence(d) => fighter.defence = Some(d),
                Planned::Hit { side, to_body } => {
                    fighter.hit = Some(Hit {
                        side,
                        to_body,
                        envelope: Envelope {
                            start: frame,
                            rise: 3,
                            hold: 2,
                            fall: 10,
                        },
                    })
                }
                Planned::Counter => {
                    self.attacker = who;
                    self.plan_exchange(frame, who, 2);
                }
            }
        }
    }

    /// Where each fighter's root should be this frame: around the bout's centre, at the bout's
    /// distance, the line between them turning slowly as they circle.
    fn stations(&mut self, frame: usize, fighters: &[Fighter; 2], dt: f32) -> [Vec3; 2] {
        if frame.is_multiple_of(75) {
            self.spin_target = self.rng.range(-0.55, 0.55);
            self.distance_target = self.rng.range(1.0, 1.15);
            self.drift = Vec3::new(
                self.rng.range(-0.25, 0.25),
                0.0,
                self.rng.range(-0.25, 0.25),
            );
        }
        self.spin += (self.spin_target - self.spin) * (1.5 * dt);
        self.angle += self.spin * dt;
        self.distance += (self.distance_target - self.distance) * (1.0 * dt);
        // Drift around the ring, pulled back towards its middle.
        self.centre += (self.drift - self.centre * 0.15) * dt;
        let axis = Vec3::new(self.angle.sin(), 0.0, self.angle.cos());
        let half = self.distance * 0.5;
        [
            self.centre - axis * (half - fighters[0].approach(frame)),
            self.centre + axis * (half - fighters[1].approach(frame)),
        ]
    }
}

/// Closest two roots may come: their guards then just clear each other.
const MIN_ROOT_DISTANCE: f32 = 0.8;

fn opponent_view(world: &[Vec3], rig: &Rig, root: Vec3) -> Opponent {
    let skeleton = rig.skeleton();
    let head = skeleton
        .find("Head")
        .map_or(root + Vec3::Y * 1.6, |h| world[h]);
    let neck = skeleton
        .find("Neck")
        .map_or(head - Vec3::Y * 0.1, |n| world[n]);
    let up = (head - neck).try_normalize().unwrap_or(Vec3::Y);
    let torso = skeleton
        .find("Spine1")
        .map_or(root + Vec3::Y * 1.15, |s| world[s]);
    Opponent {
        head: head + up * 0.095,
        torso,
    }
}

/// Generates one bout of `frames` frames.
fn bout(frames: usize, mut rng: SplitMix64) -> (Clip, Clip) {
    let dt = 1.0 / FPS;
    #[allow(clippy::expect_used)] // the skeleton is built from constants and unit-tested
    let rig = Rig::new(crate::mixamo::skeleton()).expect("the Mixamo rig has every joint");
    #[allow(clippy::expect_used)]
    let capsule_rig = CapsuleRig::mixamo(rig.skeleton()).expect("the Mixamo rig has every joint");
    let mut director = Director::new(rng.fork());
    let axis = Vec3::new(director.angle.sin(), 0.0, director.angle.cos());
    let facing = axis.x.atan2(axis.z);
    let mut fighters = [
        Fighter::new(-axis * 0.575, facing, rng.range(1.6, 2.2)),
        Fighter::new(
            axis * 0.575,
            facing + std::f32::consts::PI,
            rng.range(1.6, 2.2),
        ),
    ];
    let mut poses: [Vec<Pose>; 2] = [Vec::with_capacity(frames), Vec::with_capacity(frames)];
    let rest = rig.skeleton().world_positions(&rig.skeleton().rest_pose());
    let mut world = [rest.clone(), rest];
    let mut rolls = [[0.0f32; 2]; 2];

    for frame in 0..frames {
        director.direct(frame, &mut fighters);
        let stations = director.stations(frame, &fighters, dt);
        for k in 0..2 {
            let other = fighters[1 - k].root;
            fighters[k].advance(frame, stations[k], other, dt);
        }
        // Keep the bodies apart: push both roots out along the line between them.
        let between = fighters[1].root - fighters[0].root;
        let gap = between.length();
        if gap < MIN_ROOT_DISTANCE {
            let push =
                between.try_normalize().unwrap_or(Vec3::Z) * ((MIN_ROOT_DISTANCE - gap) * 0.5);
            fighters[0].root -= push;
            fighters[1].root += push;
        }
        let views = [
            opponent_view(&world[1], &rig, fighters[1].root),
            opponent_view(&world[0], &rig, fighters[0].root),
        ];
        let mut goals = [
            fighters[0].goal(frame, &views[0]),
            fighters[1].goal(frame, &views[1]),
        ];
        let previous = rolls;
        let mut frame_poses = [0, 1].map(|k| {
            let (pose, roll) = rig.pose(&goals[k], previous[k]);
            rolls[k] = roll;
            pose
        });
        for k in 0..2 {
            world[k] = rig.skeleton().world_positions(&frame_poses[k]);
        }
        resolve_contacts(
            &rig,
            &capsule_rig,
            &mut goals,
            &mut frame_poses,
            &mut world,
            previous,
        );
        let [p0, p1] = frame_poses;
        poses[0].push(p0);
        poses[1].push(p1);
    }
    let clip = |poses: Vec<Pose>| Clip {
        skeleton: rig.skeleton().clone(),
        fps: FPS,
        poses,
        source: SourceInfo {
            fps: FPS,
            up: UpAxis::Y,
            unit_scale: 1.0,
        },
    };
    let [a, b] = poses;
    (clip(a), clip(b))
}

/// Pulls back any arm that enters the partner's body, re-posing until nothing overlaps.
fn resolve_contacts(
    rig: &Rig,
    capsules: &CapsuleRig,
    goals: &mut [rig::BodyGoal; 2],
    poses: &mut [Pose; 2],
    world: &mut [Vec<Vec3>; 2],
    previous_rolls: [[f32; 2]; 2],
) {
    let skeleton = rig.skeleton();
    let shoulders = [skeleton.find("LeftArm"), skeleton.find("RightArm")];
    let wrists = [skeleton.find("LeftHand"), skeleton.find("RightHand")];
    for _ in 0..8 {
        let mut moved = false;
        for k in 0..2 {
            let mine = capsules.capsules(&world[k]);
            let theirs = capsules.capsules(&world[1 - k]);
            let (depth, arm) = deepest(&mine, &theirs);
            // A millimetre of clearance keeps contact without overlap.
            if depth <= -0.001 {
                continue;
            }
            let Some(side) = arm else { continue };
            let (Some(shoulder), Some(wrist)) = (shoulders[side], wrists[side]) else {
                continue;
            };
            let from = world[k][shoulder];
            let hand = &mut goals[k].hands[side];
            // Shorten from where the wrist is, not from its goal: a goal out of reach would
            // absorb the correction without moving the arm.
            let line = world[k][wrist] - from;
            let length = line.length();
            if length < 0.1 {
                continue;
            }
            let shorter = (length - depth - 0.004).max(0.1 + FIST_REACH);
            hand.wrist = from + line * (shorter / length);
            poses[k] = rig.pose(&goals[k], previous_rolls[k]).0;
            world[k] = skeleton.world_positions(&poses[k]);
            moved = true;
        }
        if !moved {
            break;
        }
    }
}
