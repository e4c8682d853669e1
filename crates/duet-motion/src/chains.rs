//! Moving parts of a pose on joint features (world position, forward = local +Z, up = local +Y
//! per joint): turning a joint with everything below it, two-bone inverse kinematics for arms
//! and legs with the hinge kept within human limits, aiming a head, and moving the hips with
//! the feet pinned. The editor's posing tools and the in-between's contact and separation
//! passes both pose through these. Every result is finite: a degenerate input gives the input
//! back.
//!
//! A joint's local axes are its feature basis: +X = up x forward, +Y = up, +Z = forward.

use glam::{Mat3, Quat, Vec3};

use crate::features::{Frame, JointFeature};
use crate::normalize_or_identity;

/// A joint and every joint below it, parents listed before children (`parents[j] < j`).
pub fn subtree(parents: &[Option<usize>], joint: usize) -> Vec<usize> {
    let mut inside = vec![false; parents.len()];
    let mut out = Vec::new();
    for j in 0..parents.len() {
        let below = j == joint || parents[j].is_some_and(|p| p < j && inside[p]);
        if below {
            inside[j] = true;
            out.push(j);
        }
    }
    out
}

/// A joint's local axes in the world (columns: +X, +Y, +Z).
pub fn local_axes(feature: &JointFeature) -> Mat3 {
    let q = feature.rotation();
    Mat3::from_quat(q)
}

/// Turns `joint` and its subtree by the world rotation `rotation` about the joint's position.
pub fn rotate_subtree(
    frame: &[JointFeature],
    parents: &[Option<usize>],
    joint: usize,
    rotation: Quat,
) -> Frame {
    let mut out = frame.to_vec();
    let rotation = normalize_or_identity(rotation);
    let Some(pivot) = frame.get(joint).map(|f| f.position) else {
        return out;
    };
    for j in subtree(parents, joint) {
        let f = &mut out[j];
        f.position = pivot + rotation * (f.position - pivot);
        f.forward = rotation * f.forward;
        f.up = rotation * f.up;
    }
    if out.iter().all(JointFeature::is_finite) {
        out
    } else {
        frame.to_vec()
    }
}

/// A two-bone chain: the root joint (shoulder, hip), the hinge (elbow, knee) and the end
/// (wrist, ankle).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Chain {
    pub root: usize,
    pub hinge: usize,
    pub end: usize,
}

impl Chain {
    /// The chain ending at `end`: its parent and grandparent.
    pub fn ending_at(parents: &[Option<usize>], end: usize) -> Option<Self> {
        let hinge = (*parents.get(end)?)?;
        let root = (*parents.get(hinge)?)?;
        Some(Self { root, hinge, end })
    }
}

/// The interior angle a hinge (elbow, knee) may take, degrees: not folded flat onto itself,
/// not bent backwards past straight.
pub const HINGE_LIMITS_DEG: (f32, f32) = (25.0, 179.0);

/// The interior angle at a chain's hinge (between the bones to the root and to the end), degrees.
pub fn hinge_angle(frame: &[JointFeature], chain: Chain) -> f32 {
    let (s, e, w) = (
        frame[chain.root].position,
        frame[chain.hinge].position,
        frame[chain.end].position,
    );
    (s - e).angle_between(w - e).to_degrees()
}

/// Two-bone inverse kinematics: bends the hinge and swings the root so that the chain's end
/// reaches `target` (or the nearest point the bones and [`HINGE_LIMITS_DEG`] allow, on the line
/// from the root to the target). The root stays where it is, the hinge stays in the plane it
/// bends in, the end keeps its orientation relative to its bone. A degenerate chain or a
/// non-finite target gives the pose back unchanged.
pub fn two_bone_ik(
    frame: &[JointFeature],
    parents: &[Option<usize>],
    chain: Chain,
    target: Vec3,
) -> Frame {
    let unchanged = || frame.to_vec();
    if [chain.root, chain.hinge, chain.end]
        .iter()
        .any(|&j| j >= frame.len())
        || !target.is_finite()
    {
        return unchanged();
    }
    let (s, e, w) = (
        frame[chain.root].position,
        frame[chain.hinge].position,
        frame[chain.end].position,
    );
    let (a, b) = (s.distance(e), e.distance(w));
    if a < 1e-4 || b < 1e-4 {
        return unchanged();
    }
    // The bend axis: normal of the chain's plane, or the hinge's own X axis when straight.
    let mut axis = (s - e).cross(w - e);
    if axis.length_squared() < 1e-10 {
        axis = local_axes(&frame[chain.hinge]).x_axis;
    }
    let Some(axis) = axis.try_normalize() else {
        return unchanged();
    };
    // The distance the end can be from the root within the hinge's limits.
    let (lo, hi) = HINGE_LIMITS_DEG;
    let reach = |deg: f32| {
        (a * a + b * b - 2.0 * a * b * deg.to_radians().cos())
            .max(0.0)
            .sqrt()
    };
    let wanted = s.distance(target).clamp(reach(lo), reach(hi));
    let interior = ((a * a + b * b - wanted * wanted) / (2.0 * a * b))
        .clamp(-1.0, 1.0)
        .acos();
    let now = (s - e).angle_between(w - e);
    // Turning the end's bone about `axis` by +x opens the hinge by x.
    let bent = rotate_subtree(
        frame,
        parents,
        chain.hinge,
        Quat::from_axis_angle(axis, interior - now),
    );
    let end = bent[chain.end].position;
    let Some(to_target) = (target - s).try_normalize() else {
        return bent;
    };
    let Some(to_end) = (end - s).try_normalize() else {
        return bent;
    };
    let swung = rotate_subtree(
        &bent,
        parents,
        chain.root,
        Quat::from_rotation_arc(to_end, to_target),
    );
    if swung.iter().all(JointFeature::is_finite) {
        swung
    } else {
        unchanged()
    }
}

/// Turns `pivot`'s subtree (the neck, for the head) so that `end` (the head) points from the
/// pivot towards `target`: the head handle aims the head by the neck.
pub fn aim(
    frame: &[JointFeature],
    parents: &[Option<usize>],
    pivot: usize,
    end: usize,
    target: Vec3,
) -> Frame {
    let (Some(p), Some(e)) = (frame.get(pivot), frame.get(end)) else {
        return frame.to_vec();
    };
    let (Some(from), Some(to)) = (
        (e.position - p.position).try_normalize(),
        (target - p.position).try_normalize(),
    ) else {
        return frame.to_vec();
    };
    rotate_subtree(frame, parents, pivot, Quat::from_rotation_arc(from, to))
}

/// Moves the whole pose by `delta` and bends the legs (each `chain`, ending at an ankle) so that
/// each ankle stays where it stood, turned as it was: the hips handle.
pub fn move_hips_with_feet_pinned(
    frame: &[JointFeature],
    parents: &[Option<usize>],
    legs: &[Chain],
    delta: Vec3,
) -> Frame {
    if !delta.is_finite() {
        return frame.to_vec();
    }
    let mut moved: Frame = frame
        .iter()
        .map(|f| JointFeature {
            position: f.position + delta,
            ..*f
        })
        .collect();
    for &leg in legs {
        if leg.end >= frame.len() {
            continue;
        }
        moved = two_bone_ik(&moved, parents, leg, frame[leg.end].position);
        // The foot turned with the leg: give it back its orientation.
        let turn = frame[leg.end].rotation() * moved[leg.end].rotation().inverse();
        moved = rotate_subtree(&moved, parents, leg.end, turn);
    }
    moved
}
