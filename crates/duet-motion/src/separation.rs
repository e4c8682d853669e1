//! Taking overlap out of a generated frame of two characters, and holding the contacts a user
//! sets, by the posing chains of [`crate::chains`].
//!
//! Separation works on the deepest overlap between the two bodies' capsules ([`crate::body`])
//! until none is left deeper than [`SLACK_M`], a few passes at most. Each overlap is split
//! between the two pieces that meet: a limb piece (upper arm, forearm, hand, thigh, shin, foot)
//! takes it by its chain (the upper arm or thigh swings about its root, the rest by two-bone IK
//! of the chain's end), anything else (pelvis, spine, chest, neck, head, clavicle) by moving
//! the hips with the feet pinned. A limb facing a torso takes the whole overlap, so the least
//! body moves; two limbs or two torsos take half each. Only the horizontal part of a push moves
//! the hips: characters stay on the ground.
//!
//! A `weight` in 0..=1 scales every push: the caller ramps it to zero towards frames that must
//! not move (keyposes, the last history frame) so that what is moved joins what is not without
//! a pop.

use glam::{Quat, Vec3};

use crate::body::{BodyModel, BodyPart, Capsule, Overlap, overlaps};
use crate::chains::{Chain, aim, move_hips_with_feet_pinned, rotate_subtree, two_bone_ik};
use crate::features::{Frame, JointFeature};
use crate::skeleton::Skeleton;

/// Overlap left alone (m): touching bodies may share this much.
pub const SLACK_M: f32 = 0.003;
/// Passes of [`Bodies::separate`] per frame: each takes out the deepest overlap left.
pub const PASSES: usize = 32;
/// A pair still this deep (a share of the pass before) after its limbs were pushed is pushed
/// apart by the bodies.
const STUCK_SHARE: f32 = 0.8;
/// A point nearer its limb's root than this (m) is pushed by the body, not by a swing.
const MIN_LEVER_M: f32 = 0.1;
/// Pushes go this far beyond the overlap (m), so that a pass does not leave the pair just in
/// contact for rounding to bring back.
const MARGIN_M: f32 = 0.002;

/// One side's share of an overlap.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Mover {
    /// The limb's chain moves: `chain` of the character, swung about its root when the piece is
    /// on the root's bone.
    Limb { chain: Chain, swing: bool },
    /// The hips move, feet pinned.
    Body,
}

/// The joints of one character that separation and contacts pose by.
#[derive(Clone, Debug, PartialEq)]
struct Rig {
    parents: Vec<Option<usize>>,
    /// Arm chains (upper arm, forearm, hand) and leg chains (thigh, shin, foot).
    arms: Vec<Chain>,
    legs: Vec<Chain>,
    /// The neck and head joints, when the frame has them.
    neck_head: Option<(usize, usize)>,
    parts: Vec<BodyPart>,
}

impl Rig {
    fn new(model: &BodyModel) -> Self {
        let parents = model.parents().to_vec();
        let parts = model.parts().to_vec();
        let chain_of = |end: usize, hinge: BodyPart, root: BodyPart| {
            Chain::ending_at(&parents, end)
                .filter(|c| parts[c.hinge] == hinge && parts[c.root] == root)
        };
        let (mut arms, mut legs) = (Vec::new(), Vec::new());
        for (k, part) in parts.iter().enumerate() {
            match part {
                BodyPart::Hand => arms.extend(chain_of(k, BodyPart::Forearm, BodyPart::UpperArm)),
                BodyPart::Foot => legs.extend(chain_of(k, BodyPart::Shin, BodyPart::Thigh)),
                _ => {}
            }
        }
        let head = parts.iter().position(|p| *p == BodyPart::Head);
        let neck_head = head.and_then(|h| parents[h].map(|n| (n, h)));
        Self {
            parents,
            arms,
            legs,
            neck_head,
            parts,
        }
    }

    /// The chain a joint's piece moves by: the limb whose chain holds it or lies above it.
    fn mover(&self, joint: usize) -> Mover {
        let mut j = Some(joint);
        while let Some(k) = j {
            for &chain in self.arms.iter().chain(&self.legs) {
                // A thigh moves with the hips: swinging it about the hip would barely move
                // the top of it, where it meets a partner's pelvis or thigh.
                if k == chain.root && self.legs.contains(&chain) {
                    return Mover::Body;
                }
                if k == chain.root {
                    return Mover::Limb {
                        chain,
                        swing: joint == chain.root,
                    };
                }
                if k == chain.hinge || k == chain.end {
                    return Mover::Limb {
                        chain,
                        swing: false,
                    };
                }
            }
            j = self.parents.get(k).copied().flatten();
            // Torso joints are never inside a limb: stop climbing there.
            if j.is_some_and(|p| {
                matches!(
                    self.parts.get(p),
                    Some(BodyPart::Pelvis | BodyPart::Spine | BodyPart::Chest)
                )
            }) {
                break;
            }
        }
        Mover::Body
    }

    /// Whether a mover stays on the ground: the body, or a leg.
    fn is_grounded(&self, mover: Mover) -> bool {
        match mover {
            Mover::Body => true,
            Mover::Limb { chain, .. } => self.legs.contains(&chain),
        }
    }

    /// The pose with `point` (on a piece that `mover` moves) pushed by `push` (along the
    /// ground only, for a leg or the body).
    fn push(&self, frame: &[JointFeature], mover: Mover, point: Vec3, push: Vec3) -> Frame {
        let push = if self.is_grounded(mover) {
            on_the_ground(push)
        } else {
            push
        };
        match mover {
            Mover::Limb { chain, swing: true } => {
                let root = frame[chain.root].position;
                let (from, to) = (point - root, point + push - root);
                if from.length() < MIN_LEVER_M {
                    // Too near the shoulder for a swing to move it: the body gives way.
                    return self.push(frame, Mover::Body, point, push);
                }
                match (from.try_normalize(), to.try_normalize()) {
                    (Some(f), Some(t)) => rotate_subtree(
                        frame,
                        &self.parents,
                        chain.root,
                        Quat::from_rotation_arc(f, t),
                    ),
                    _ => frame.to_vec(),
                }
            }
            Mover::Limb {
                chain,
                swing: false,
            } => {
                // A push at `point` moves the chain's end as much as a turn about the root that
                // moves the point would (further when the point is nearer the root).
                let root = frame[chain.root].position;
                let end = frame[chain.end].position;
                let lever = (end.distance(root) / point.distance(root).max(1e-3)).clamp(1.0, 3.0);
                two_bone_ik(frame, &self.parents, chain, end + push * lever)
            }
            Mover::Body => move_hips_with_feet_pinned(frame, &self.parents, &self.legs, push),
        }
    }
}

/// Both characters' bodies, and how to pose them apart. Both characters of a model share its
/// skeleton.
#[derive(Clone, Debug, PartialEq)]
pub struct Bodies {
    model: BodyModel,
    rig: Rig,
}

/// A contact resolved to the frame's joints: `character`'s `joint` (a hand, foot or head) held
/// to the point `offset` (in the partner joint's own axes) from the other character's
/// `partner_joint`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeldContact {
    pub character: usize,
    pub joint: usize,
    pub partner_joint: usize,
    pub offset: Vec3,
}

/// A contact over a span of frames, counted as keyposes are (1 is the first frame after the
/// history), both ends included.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    pub held: HeldContact,
    pub first: usize,
    pub last: usize,
}

/// Frames over which a contact blends in before its first frame and out after its last.
pub const CONTACT_BLEND_FRAMES: usize = 5;

impl Contact {
    /// How much of the contact holds at `frame`: 1 over its range, easing to 0 over
    /// [`CONTACT_BLEND_FRAMES`] on either side.
    pub fn blend_at(&self, frame: usize) -> f32 {
        let outside = if frame < self.first {
            self.first - frame
        } else {
            frame.saturating_sub(self.last)
        };
        let t = 1.0 - outside as f32 / (CONTACT_BLEND_FRAMES + 1) as f32;
        smoothstep(t)
    }
}

/// 0 below 0, 1 above 1, and a smooth S between.
pub fn smoothstep(t: f32) -> f32 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Why a contact cannot be held by a body.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ContactError {
    #[error("joint {0} is not a hand, foot or head, so nothing can hold it")]
    NotAnEnd(usize),
    #[error("joint {joint} is outside the frame's {joints} joints")]
    OutOfRange { joint: usize, joints: usize },
}

impl Bodies {
    /// The bodies for frames of `joints` of `skeleton` (see [`BodyModel::new`]).
    pub fn new(skeleton: &Skeleton, joints: &[usize]) -> Self {
        let model = BodyModel::new(skeleton, joints);
        let rig = Rig::new(&model);
        Self { model, rig }
    }

    /// The body model both characters share.
    pub fn model(&self) -> &BodyModel {
        &self.model
    }

    /// The deepest overlap between two frames (m, 0 when apart).
    pub fn penetration(&self, frames: [&[JointFeature]; 2]) -> f32 {
        crate::body::deepest(
            &self.model.capsules(frames[0]),
            &self.model.capsules(frames[1]),
        )
    }

    /// Takes the overlap between two frames out, `weight` of it (0: nothing moves, 1: all of
    /// it down to [`SLACK_M`]; between, no overlap stays deeper than `1 - weight` of the
    /// deepest there was). Joints in `exempt[c]` (those a contact holds) never push nor are pushed: their
    /// pieces are left to the contact. Returns the deepest overlap left (m).
    pub fn separate(&self, frames: [&mut Frame; 2], weight: f32, exempt: [&[usize]; 2]) -> f32 {
        let weight = if weight.is_finite() {
            weight.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let pieces = self.model.pieces();
        let (mut first, mut second) = (Vec::new(), Vec::new());
        let skip = |c: usize, piece: usize| exempt[c].contains(&pieces[piece].owner);
        let deepest = |first: &[Capsule], second: &[Capsule]| {
            overlaps(first, second, SLACK_M)
                .into_iter()
                .find(|o| !skip(0, o.pieces.0) && !skip(1, o.pieces.1))
        };
        let [a, b] = frames;
        // What may stay: all of it at weight 0, down to the slack at weight 1.
        let mut allowed = None;
        // The pair the last pass pushed, and how deep it was: a pair a limb did not clear
        // (its chain at a limit) is cleared by the bodies instead.
        let mut last: Option<((usize, usize), f32)> = None;
        for _ in 0..PASSES {
            self.model.capsules_into(a, &mut first);
            self.model.capsules_into(b, &mut second);
            let Some(overlap) = deepest(&first, &second) else {
                return 0.0;
            };
            if !overlap.depth.is_finite() {
                return 0.0;
            }
            let allowed = *allowed.get_or_insert(SLACK_M.max(overlap.depth * (1.0 - weight)));
            if overlap.depth <= allowed {
                return overlap.depth;
            }
            let stuck = last.is_some_and(|(pair, depth)| {
                pair == overlap.pieces && overlap.depth > STUCK_SHARE * depth
            });
            last = Some((overlap.pieces, overlap.depth));
            self.push_apart(
                [a, b],
                [&first, &second],
                &overlap,
                overlap.depth - allowed + MARGIN_M,
                stuck,
            );
        }
        self.model.capsules_into(a, &mut first);
        self.model.capsules_into(b, &mut second);
        deepest(&first, &second).map_or(0.0, |o| {
            if o.depth.is_finite() {
                o.depth.max(0.0)
            } else {
                0.0
            }
        })
    }

    /// Moves both sides of one overlap apart by `distance` in all; by the bodies alone when
    /// `bodies_only`.
    fn push_apart(
        &self,
        [a, b]: [&mut Frame; 2],
        [first, second]: [&[Capsule]; 2],
        overlap: &Overlap,
        distance: f32,
        bodies_only: bool,
    ) {
        let pieces = self.model.pieces();
        let (pa, pb) = (pieces[overlap.pieces.0], pieces[overlap.pieces.1]);
        let movers = if bodies_only {
            [Mover::Body; 2]
        } else {
            [self.rig.mover(pa.owner), self.rig.mover(pb.owner)]
        };
        let shares = match movers {
            [Mover::Limb { .. }, Mover::Body] => [1.0, 0.0],
            [Mover::Body, Mover::Limb { .. }] => [0.0, 1.0],
            _ => [0.5, 0.5],
        };
        let points = [
            first[overlap.pieces.0].axis_at(overlap.at.0),
            second[overlap.pieces.1].axis_at(overlap.at.1),
        ];
        // The normal points from the second's axis to the first's: the first moves along it.
        // Legs and bodies move on the ground only: where the normal is near vertical (a shin
        // over a foot), they part along the ground from one piece's middle to the other's.
        let grounded = movers.iter().any(|m| self.rig.is_grounded(*m));
        let mut normal = overlap.normal;
        if grounded && Vec3::new(normal.x, 0.0, normal.z).length() < 0.5 {
            let middle = |c: &Capsule| (c.a + c.b) * 0.5;
            let apart = middle(&first[overlap.pieces.0]) - middle(&second[overlap.pieces.1]);
            let hips = a
                .first()
                .zip(b.first())
                .map(|(x, y)| x.position - y.position);
            normal = [Some(apart), hips]
                .into_iter()
                .flatten()
                .filter_map(|v| Vec3::new(v.x, 0.0, v.z).try_normalize())
                .next()
                .unwrap_or(Vec3::X);
        }
        let pushes = [
            normal * (distance * shares[0]),
            -normal * (distance * shares[1]),
        ];
        for (c, frame) in [a, b].into_iter().enumerate() {
            if shares[c] > 0.0 {
                let moved = self.rig.push(frame, movers[c], points[c], pushes[c]);
                if moved.iter().all(JointFeature::is_finite) {
                    *frame = moved;
                }
            }
        }
    }

    /// Moves the whole body by `delta` along the ground, the feet pinned where they stand: how
    /// the in-between carries one frame's separation on to the next.
    pub fn shift(&self, frame: &mut Frame, delta: Vec3) {
        let delta = Vec3::new(delta.x, 0.0, delta.z);
        if delta.length_squared() < 1e-10 || !delta.is_finite() {
            return;
        }
        let moved = move_hips_with_feet_pinned(frame, &self.rig.parents, &self.rig.legs, delta);
        if moved.iter().all(JointFeature::is_finite) {
            *frame = moved;
        }
    }

    /// Checks that a contact's joint is one that can be held (a hand, foot or head of the
    /// frame) and its partner joint is in the frame.
    pub fn check_contact(&self, contact: &HeldContact) -> Result<(), ContactError> {
        let joints = self.rig.parts.len();
        for joint in [contact.joint, contact.partner_joint] {
            if joint >= joints {
                return Err(ContactError::OutOfRange { joint, joints });
            }
        }
        match self.holder(contact.joint) {
            Some(_) => Ok(()),
            None => Err(ContactError::NotAnEnd(contact.joint)),
        }
    }

    /// How a joint is held: the limb chain ending there, or the neck turning the head.
    fn holder(&self, joint: usize) -> Option<Holder> {
        if let Some(&chain) = self
            .rig
            .arms
            .iter()
            .chain(&self.rig.legs)
            .find(|c| c.end == joint)
        {
            return Some(Holder::Chain(chain));
        }
        match self.rig.neck_head {
            Some((neck, head)) if head == joint => Some(Holder::Head { neck, head }),
            _ => None,
        }
    }

    /// Where a contact wants its joint: the partner joint's point.
    pub fn contact_target(&self, contact: &HeldContact, partner: &[JointFeature]) -> Option<Vec3> {
        let p = partner.get(contact.partner_joint)?;
        let target = p.position + p.rotation() * contact.offset;
        target.is_finite().then_some(target)
    }

    /// Moves `frame`'s contact joint `blend` (0..=1) of the way to `target`: by its chain (a
    /// hand or foot) or by turning the neck (the head), and, what the chain cannot reach, by
    /// moving the hips with the feet pinned (the feet themselves when a foot is held).
    pub fn hold(&self, frame: &mut Frame, contact: &HeldContact, target: Vec3, blend: f32) {
        let (Some(holder), Some(now)) = (
            self.holder(contact.joint),
            frame.get(contact.joint).map(|f| f.position),
        ) else {
            return;
        };
        let blend = if blend.is_finite() {
            blend.clamp(0.0, 1.0)
        } else {
            0.0
        };
        if blend <= 0.0 || !target.is_finite() {
            return;
        }
        let goal = now.lerp(target, blend);
        let parents = &self.rig.parents;
        let reach = |frame: &[JointFeature]| match holder {
            Holder::Chain(chain) => two_bone_ik(frame, parents, chain, goal),
            Holder::Head { neck, head } => aim(frame, parents, neck, head, goal),
        };
        let mut moved = reach(frame);
        let short = goal - moved[contact.joint].position;
        if short.length() > 0.002 {
            // Out of the chain's reach: the body comes along. A held foot is itself a leg the
            // hips must not pin.
            let legs: Vec<Chain> = self
                .rig
                .legs
                .iter()
                .copied()
                .filter(|l| l.end != contact.joint)
                .collect();
            moved = move_hips_with_feet_pinned(&moved, parents, &legs, short);
            moved = reach(&moved);
        }
        if moved.iter().all(JointFeature::is_finite) {
            *frame = moved;
        }
    }
}

/// The move along the ground that clears as much as `push` does along itself (at most three
/// times as long).
fn on_the_ground(push: Vec3) -> Vec3 {
    let flat = Vec3::new(push.x, 0.0, push.z);
    let along = flat.dot(push.normalize_or_zero());
    if along > 1e-6 {
        flat * (push.length() / along).min(3.0)
    } else {
        Vec3::ZERO
    }
}

#[derive(Clone, Copy, Debug)]
enum Holder {
    Chain(Chain),
    Head { neck: usize, head: usize },
}

#[cfg(test)]
mod tests;
