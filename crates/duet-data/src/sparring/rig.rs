//! Poses the Mixamo rig from body goals (where the hips, hands, feet and gaze should be) by
//! forward kinematics down the spine and two-bone IK for the limbs.

use duet_motion::{Pose, Skeleton, Transform};
use glam::{Quat, Vec3};

use super::ik::{chain_rotations, solve};

/// Where one hand should be. `wrist` is the IK target; `pole` the side the elbow points to;
/// `palm` the direction the palm should face; `protraction` (radians) swings the clavicle forward.
#[derive(Clone, Copy, Debug)]
pub struct HandGoal {
    pub wrist: Vec3,
    pub pole: Vec3,
    pub palm: Vec3,
    pub protraction: f32,
}

/// Where one foot should be: the ankle in world space and the yaw of the foot on the ground.
#[derive(Clone, Copy, Debug)]
pub struct FootGoal {
    pub ankle: Vec3,
    pub yaw: f32,
}

/// Everything that decides a fighter's pose in one frame. Index 0 is the left side.
#[derive(Clone, Copy, Debug)]
pub struct BodyGoal {
    pub hips: Vec3,
    pub hip_yaw: f32,
    /// Spread over the three spine joints: twist about Y, pitch forward about X, roll about Z.
    pub spine_twist: f32,
    pub spine_pitch: f32,
    pub spine_roll: f32,
    pub look_at: Vec3,
    pub hands: [HandGoal; 2],
    pub feet: [FootGoal; 2],
}

struct Side {
    shoulder: usize,
    arm: usize,
    forearm: usize,
    hand: usize,
    fingers: Vec<[usize; 3]>,
    up_leg: usize,
    leg: usize,
    foot: usize,
}

/// The Mixamo rig's joints and limb lengths.
pub struct Rig {
    skeleton: Skeleton,
    hips: usize,
    spine: [usize; 3],
    neck: usize,
    head: usize,
    sides: [Side; 2],
}

/// Fist curl of the finger segments (proximal, middle, distal), radians.
const CURL: [f32; 3] = [1.35, 1.55, 1.05];

impl Rig {
    /// `None` if the skeleton is not the Mixamo one.
    pub fn new(skeleton: Skeleton) -> Option<Self> {
        let j = |n: &str| skeleton.find(n);
        let side = |s: &str| -> Option<Side> {
            let fingers = ["Thumb", "Index", "Middle", "Ring", "Pinky"]
                .iter()
                .map(|f| {
                    Some([
                        j(&format!("{s}Hand{f}1"))?,
                        j(&format!("{s}Hand{f}2"))?,
                        j(&format!("{s}Hand{f}3"))?,
                    ])
                })
                .collect::<Option<Vec<_>>>()?;
            Some(Side {
                shoulder: j(&format!("{s}Shoulder"))?,
                arm: j(&format!("{s}Arm"))?,
                forearm: j(&format!("{s}ForeArm"))?,
                hand: j(&format!("{s}Hand"))?,
                fingers,
                up_leg: j(&format!("{s}UpLeg"))?,
                leg: j(&format!("{s}Leg"))?,
                foot: j(&format!("{s}Foot"))?,
            })
        };
        Some(Self {
            hips: j("Hips")?,
            spine: [j("Spine")?, j("Spine1")?, j("Spine2")?],
            neck: j("Neck")?,
            head: j("Head")?,
            sides: [side("Left")?, side("Right")?],
            skeleton,
        })
    }

    pub fn skeleton(&self) -> &Skeleton {
        &self.skeleton
    }

    fn offset(&self, joint: usize) -> Vec3 {
        self.skeleton.joint(joint).offset
    }

    /// Poses the rig. `previous_rolls` are the hands' rolls of the frame before (radians about
    /// the forearm): a wrist turns at most [`MAX_ROLL_RATE`] a frame towards its palm goal. The
    /// rolls of this pose come back with it.
    pub fn pose(&self, goal: &BodyGoal, previous_rolls: [f32; 2]) -> (Pose, [f32; 2]) {
        let mut rolls = previous_rolls;
        let mut pose = self.skeleton.rest_pose();
        let mut global = vec![Transform::IDENTITY; self.skeleton.len()];
        let place = |pose: &mut Pose, global: &mut Vec<Transform>, joint: usize, local: Quat| {
            pose.rotations[joint] = local;
            let parent = self
                .skeleton
                .parent(joint)
                .map_or(Transform::IDENTITY, |p| global[p]);
            global[joint] = parent * Transform::new(local, pose.translations[joint]);
        };

        pose.translations[self.hips] = goal.hips;
        place(
            &mut pose,
            &mut global,
            self.hips,
            Quat::from_rotation_y(goal.hip_yaw),
        );
        let spine_local = Quat::from_rotation_y(goal.spine_twist / 3.0)
            * Quat::from_rotation_x(goal.spine_pitch / 3.0)
            * Quat::from_rotation_z(goal.spine_roll / 3.0);
        for &s in &self.spine {
            place(&mut pose, &mut global, s, spine_local);
        }
        let chest = global[self.spine[2]];

        // Gaze: turn the head towards the target, chin slightly down; the neck takes 40 %.
        let head_pos =
            chest.transform_point(self.offset(self.neck)) + chest.rotation * self.offset(self.head);
        let look = goal.look_at - head_pos;
        let yaw = look.x.atan2(look.z);
        let elevation = look
            .y
            .atan2(Vec3::new(look.x, 0.0, look.z).length().max(1e-3));
        let head_world =
            Quat::from_rotation_y(yaw) * Quat::from_rotation_x((0.15 - elevation).clamp(-0.5, 0.6));
        let relative = limit_angle(chest.rotation.conjugate() * head_world, 1.2);
        let neck_local = Quat::IDENTITY.slerp(relative, 0.4);
        place(&mut pose, &mut global, self.neck, neck_local);
        place(
            &mut pose,
            &mut global,
            self.head,
            neck_local.conjugate() * relative,
        );

        for (k, side) in self.sides.iter().enumerate() {
            let sign = if k == 0 { 1.0 } else { -1.0 };
            let hand = &goal.hands[k];
            place(
                &mut pose,
                &mut global,
                side.shoulder,
                Quat::from_rotation_y(-sign * hand.protraction),
            );
            let shoulder = global[side.shoulder];
            let root = shoulder.transform_point(self.offset(side.arm));
            let chain = solve(
                root,
                hand.wrist,
                self.offset(side.forearm).length(),
                self.offset(side.hand).length(),
                hand.pole,
            );
            let rest_dir = Vec3::X * sign;
            let (upper, lower) = chain_rotations(&chain, rest_dir, Vec3::Z);
            rolls[k] = palm_roll(lower, rest_dir, hand.palm, previous_rolls[k]);
            let hand_world = Quat::from_axis_angle(lower * rest_dir, rolls[k]) * lower;
            place(
                &mut pose,
                &mut global,
                side.arm,
                shoulder.rotation.conjugate() * upper,
            );
            place(
                &mut pose,
                &mut global,
                side.forearm,
                upper.conjugate() * lower,
            );
            place(
                &mut pose,
                &mut global,
                side.hand,
                lower.conjugate() * hand_world,
            );
            for (f, finger) in side.fingers.iter().enumerate() {
                for (s, &joint) in finger.iter().enumerate() {
                    let curl = if f == 0 {
                        // The thumb folds across the front of the fist.
                        Quat::from_rotation_y(sign * 0.5)
                            * Quat::from_rotation_z(-sign * 0.4 * CURL[s])
                    } else {
                        Quat::from_rotation_z(-sign * CURL[s])
                    };
                    place(&mut pose, &mut global, joint, curl);
                }
            }

            let foot = &goal.feet[k];
            let hip = global[self.hips].transform_point(self.offset(side.up_leg));
            let foot_rotation = Quat::from_rotation_y(foot.yaw);
            // Knees point over the toes, a little outwards.
            let pole = foot_rotation * Vec3::new(sign * 0.15, 0.0, 1.0);
            let chain = solve(
                hip,
                foot.ankle,
                self.offset(side.leg).length(),
                self.offset(side.foot).length(),
                pole,
            );
            let (thigh, shin) = chain_rotations(&chain, Vec3::NEG_Y, Vec3::NEG_Z);
            let hips_rotation = global[self.hips].rotation;
            place(
                &mut pose,
                &mut global,
                side.up_leg,
                hips_rotation.conjugate() * thigh,
            );
            place(&mut pose, &mut global, side.leg, thigh.conjugate() * shin);
            place(
                &mut pose,
                &mut global,
                side.foot,
                shin.conjugate() * foot_rotation,
            );
        }
        (pose, rolls)
    }
}

/// Fastest a wrist turns about the forearm, radians per frame (about 380 degrees a second).
pub const MAX_ROLL_RATE: f32 = 0.22;

/// The roll about the forearm that turns the palm (rest -Y) towards `palm` as far as a
/// forearm's range allows, approached from `previous` at a bounded rate.
fn palm_roll(lower: Quat, rest_dir: Vec3, palm: Vec3, previous: f32) -> f32 {
    let axis = lower * rest_dir;
    let current = lower * Vec3::NEG_Y;
    let project = |v: Vec3| (v - axis * v.dot(axis)).try_normalize();
    let wanted = match (project(current), project(palm)) {
        (Some(c), Some(d)) => c.cross(d).dot(axis).atan2(c.dot(d)).clamp(-1.7, 1.7),
        // The palm goal lies along the forearm: any roll would do, keep the last one.
        _ => previous,
    };
    previous + (wanted - previous).clamp(-MAX_ROLL_RATE, MAX_ROLL_RATE)
}

/// Limits a rotation to at most `max` radians, keeping its axis (a joint's range of motion).
fn limit_angle(q: Quat, max: f32) -> Quat {
    let (axis, angle) = q.to_axis_angle();
    if angle.abs() <= max || !axis.is_finite() {
        q
    } else {
        Quat::from_axis_angle(axis, max * angle.signum())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn goal(rig: &Rig) -> BodyGoal {
        let _ = rig;
        let hand = |x: f32| HandGoal {
            wrist: Vec3::new(x, 1.35, 0.3),
            pole: Vec3::new(x.signum() * 0.3, -1.0, 0.0),
            palm: Vec3::new(-x.signum(), 0.0, 0.0),
            protraction: 0.05,
        };
        BodyGoal {
            hips: Vec3::new(0.0, 0.9, 0.0),
            hip_yaw: -0.3,
            spine_twist: 0.1,
            spine_pitch: 0.15,
            spine_roll: 0.0,
            look_at: Vec3::new(0.0, 1.6, 2.0),
            hands: [hand(0.12), hand(-0.12)],
            feet: [
                FootGoal {
                    ankle: Vec3::new(0.15, 0.07, 0.2),
                    yaw: -0.2,
                },
                FootGoal {
                    ankle: Vec3::new(-0.12, 0.07, -0.2),
                    yaw: -0.5,
                },
            ],
        }
    }

    #[test]
    fn limbs_reach_their_goals() {
        let rig = Rig::new(crate::mixamo::skeleton()).unwrap();
        let g = goal(&rig);
        let (pose, _) = rig.pose(&g, [0.0; 2]);
        assert!(pose.is_finite());
        let world = rig.skeleton().world_transforms(&pose);
        let s = &rig.sides;
        for k in 0..2 {
            assert!(
                (world[s[k].hand].translation - g.hands[k].wrist).length() < 1e-3,
                "hand {k}"
            );
            assert!(
                (world[s[k].foot].translation - g.feet[k].ankle).length() < 1e-3,
                "foot {k}"
            );
        }
        // Flat feet: the toes touch the floor.
        let toe = rig.skeleton().find("LeftToeBase").unwrap();
        assert!(world[toe].translation.y.abs() < 1e-3);
        // Elbows point down (the pole), knees forward.
        assert!(
            world[s[0].forearm].translation.y
                < (world[s[0].arm].translation.y + world[s[0].hand].translation.y) * 0.5
        );
        assert!(
            world[s[0].leg].translation.z
                > world[s[0].up_leg]
                    .translation
                    .z
                    .min(world[s[0].foot].translation.z)
        );
    }
}
