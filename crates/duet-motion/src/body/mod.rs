//! A character's volume, as simple primitives: the capsules of [`BodyModel`] follow the
//! mannequin duet draws (`duet-render`'s `mannequin`), which is built from the same part table
//! ([`BodyPart::radius`], [`BodyPart::cross_section`]) and the same head and fist shapes
//! ([`HEAD`], [`FIST`]), so that what is measured between two characters is what a viewer sees.
//!
//! - Every bone between two joints of the frame is a tapered capsule, radius that of its start
//!   joint's part at its start and of its end joint's part at its end. Torso bones, drawn as
//!   an ellipse wider than deep, are two capsules side by side whose union spans the ellipse.
//! - The head and the fist are capsules inside the drawn ellipsoids, as deep as the ellipsoids'
//!   smaller radius and as long as their length.
//! - A joint with no bone in the frame (the feet, when the toes are not in it) gets a bone to its
//!   skeleton's next joint below, or its end site, turned with the joint.
//!
//! Shapes are placed from joint features (position and rotation), so a capsule turns with its
//! joint. Offsets are taken in the rest pose, where every joint's world rotation is the identity.

mod part;

use glam::Vec3;

use crate::Skeleton;
use crate::features::JointFeature;
pub use part::{BodyPart, classify};

/// Height of the adult the part radii were chosen for; other skeletons scale them.
pub const REFERENCE_HEIGHT: f32 = 1.75;

/// An ellipsoid shape placed on a joint, for a 1.75 m adult: its centre `offset` from the
/// joint along the shape's axis, half its length along it, and its two cross radii.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ellipsoid {
    pub offset: f32,
    pub half_length: f32,
    pub radii: (f32, f32),
}

/// The head: above the head joint along the neck-to-head direction (or its end site).
pub const HEAD: Ellipsoid = Ellipsoid {
    offset: 0.095,
    half_length: 0.115,
    radii: (0.085, 0.097),
};

/// The fist: beyond the wrist along the forearm.
pub const FIST: Ellipsoid = Ellipsoid {
    offset: 0.05,
    half_length: 0.06,
    radii: (0.045, 0.033),
};

/// A capsule in the world: the points within the radius (`ra` at `a`, `rb` at `b`, linear
/// between) of the segment from `a` to `b`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Capsule {
    pub a: Vec3,
    pub b: Vec3,
    pub ra: f32,
    pub rb: f32,
}

impl Capsule {
    /// The radius at parameter `t` (0 at `a`, 1 at `b`).
    pub fn radius_at(&self, t: f32) -> f32 {
        self.ra + (self.rb - self.ra) * t.clamp(0.0, 1.0)
    }

    /// The point on the axis at parameter `t`.
    pub fn axis_at(&self, t: f32) -> Vec3 {
        self.a + (self.b - self.a) * t
    }

    /// How far `p` is outside the capsule (negative inside).
    pub fn signed_distance(&self, p: Vec3) -> f32 {
        let d = self.b - self.a;
        let t = ((p - self.a).dot(d) / d.length_squared().max(1e-12)).clamp(0.0, 1.0);
        p.distance(self.axis_at(t)) - self.radius_at(t)
    }
}

/// One shape of the body, placed by its `owner` joint: `a` is `owner`'s position plus
/// `owner`'s rotation times `offset_a`, `b` is `end`'s position plus the same rotation times
/// `offset_b` (`end` is `owner` itself for the head, the fist and leaf bones).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Piece {
    pub owner: usize,
    pub end: usize,
    pub offset_a: Vec3,
    pub offset_b: Vec3,
    pub ra: f32,
    pub rb: f32,
    pub part: BodyPart,
}

/// The capsules of one character, for the joints of a frame.
#[derive(Clone, Debug, PartialEq)]
pub struct BodyModel {
    pieces: Vec<Piece>,
    parts: Vec<BodyPart>,
    parents: Vec<Option<usize>>,
}

impl BodyModel {
    /// The body of `skeleton` for frames of the joints `joints` (indices into the skeleton,
    /// parents first, as a network's joint map lists them). A joint's parent in the frame is
    /// its nearest ancestor in `joints`. Radii scale with the skeleton's rest height.
    pub fn new(skeleton: &Skeleton, joints: &[usize]) -> Self {
        let rest: Vec<Vec3> = skeleton.world_positions(&skeleton.rest_pose());
        let height = skeleton.rest_height();
        let s = if height.is_finite() && height > 1e-6 {
            height / REFERENCE_HEIGHT
        } else {
            1.0
        };
        let parts: Vec<BodyPart> = joints
            .iter()
            .map(|&j| {
                skeleton
                    .joints()
                    .get(j)
                    .map_or(BodyPart::Other, |joint| classify(&joint.name))
            })
            .collect();
        let slot = |full: usize| joints.iter().position(|&j| j == full);
        // Parents within the frame: the nearest ancestor that is in it.
        let parents: Vec<Option<usize>> = joints
            .iter()
            .map(|&j| {
                let mut p = skeleton.parent(j);
                while let Some(q) = p {
                    if let Some(k) = slot(q) {
                        return Some(k);
                    }
                    p = skeleton.parent(q);
                }
                None
            })
            .collect();
        let position = |k: usize| rest.get(joints[k]).copied().unwrap_or(Vec3::ZERO);
        let mut pieces = Vec::new();
        for (k, &full) in joints.iter().enumerate() {
            let part = parts[k];
            if part.is_skipped() || full >= skeleton.len() {
                continue;
            }
            let here = position(k);
            let from_parent = parents[k]
                .map(|p| here - position(p))
                .and_then(Vec3::try_normalize);
            let radius = part.radius() * s;
            match part {
                BodyPart::Head => {
                    let up = skeleton
                        .joint(full)
                        .end_site
                        .and_then(Vec3::try_normalize)
                        .or(from_parent)
                        .unwrap_or(Vec3::Y);
                    pieces.push(ellipsoid_piece(k, up, &HEAD, s, part));
                }
                BodyPart::Hand => {
                    let dir = from_parent.unwrap_or(Vec3::X);
                    pieces.push(ellipsoid_piece(k, dir, &FIST, s, part));
                }
                _ => {}
            }
            let children: Vec<usize> = (0..joints.len())
                .filter(|&c| parents[c] == Some(k))
                .filter(|&c| !parts[c].is_skipped() && !part.skips_child(parts[c]))
                .collect();
            for &c in &children {
                let axis = position(c) - here;
                push_bone(
                    &mut pieces,
                    (k, c),
                    (Vec3::ZERO, Vec3::ZERO),
                    axis,
                    (radius, parts[c].radius() * s),
                    part,
                );
            }
            if children.is_empty() && !matches!(part, BodyPart::Head | BodyPart::Hand) {
                // A leaf of the frame: a bone to the skeleton's next joint below it, or to its
                // end site, else a ball.
                let below = (0..skeleton.len())
                    .find(|&c| skeleton.parent(c) == Some(full))
                    .filter(|&c| !classify(&skeleton.joint(c).name).is_skipped());
                let tip = match below {
                    Some(c) => Some((rest[c] - here, classify(&skeleton.joint(c).name).radius())),
                    None => skeleton
                        .joint(full)
                        .end_site
                        .map(|e| (e, part.radius() * 0.8)),
                };
                match tip {
                    Some((offset, r)) if offset.length() > 1e-4 * s => push_bone(
                        &mut pieces,
                        (k, k),
                        (Vec3::ZERO, offset),
                        offset,
                        (radius, r * s),
                        part,
                    ),
                    _ => pieces.push(Piece {
                        owner: k,
                        end: k,
                        offset_a: Vec3::ZERO,
                        offset_b: Vec3::ZERO,
                        ra: radius,
                        rb: radius,
                        part,
                    }),
                }
            }
        }
        Self {
            pieces,
            parts,
            parents,
        }
    }

    /// The pieces, each placed by its owner joint.
    pub fn pieces(&self) -> &[Piece] {
        &self.pieces
    }

    /// Each frame joint's parent in the frame: its nearest ancestor among the frame's joints.
    pub fn parents(&self) -> &[Option<usize>] {
        &self.parents
    }

    /// Each frame joint's part.
    pub fn parts(&self) -> &[BodyPart] {
        &self.parts
    }

    /// The capsules of a frame (features of the model's joints, world space), written into
    /// `out` (cleared first), one per piece in [`Self::pieces`]' order. A frame with fewer
    /// joints gives fewer capsules.
    pub fn capsules_into(&self, frame: &[JointFeature], out: &mut Vec<Capsule>) {
        out.clear();
        for piece in &self.pieces {
            let (Some(owner), Some(end)) = (frame.get(piece.owner), frame.get(piece.end)) else {
                continue;
            };
            let turned = |offset: Vec3| {
                if offset == Vec3::ZERO {
                    Vec3::ZERO
                } else {
                    owner.rotation() * offset
                }
            };
            out.push(Capsule {
                a: owner.position + turned(piece.offset_a),
                b: end.position + turned(piece.offset_b),
                ra: piece.ra,
                rb: piece.rb,
            });
        }
    }

    /// [`Self::capsules_into`] into a new vector.
    pub fn capsules(&self, frame: &[JointFeature]) -> Vec<Capsule> {
        let mut out = Vec::with_capacity(self.pieces.len());
        self.capsules_into(frame, &mut out);
        out
    }
}

/// A capsule inside an ellipsoid shape on joint `k`, along `axis`.
fn ellipsoid_piece(k: usize, axis: Vec3, shape: &Ellipsoid, s: f32, part: BodyPart) -> Piece {
    let r = shape.radii.0.min(shape.radii.1) * s;
    let half = (shape.half_length * s - r).max(0.0);
    let centre = axis * (shape.offset * s);
    Piece {
        owner: k,
        end: k,
        offset_a: centre - axis * half,
        offset_b: centre + axis * half,
        ra: r,
        rb: r,
        part,
    }
}

/// A bone's capsule, or for a torso part the two capsules whose union spans its ellipse (as
/// wide as `cross_section().0` times the radius across, as deep as `.1` front to back).
fn push_bone(
    pieces: &mut Vec<Piece>,
    (owner, end): (usize, usize),
    (offset_a, offset_b): (Vec3, Vec3),
    axis: Vec3,
    (ra, rb): (f32, f32),
    part: BodyPart,
) {
    let (across, deep) = part.cross_section();
    if (across - deep).abs() < 1e-6 {
        pieces.push(Piece {
            owner,
            end,
            offset_a,
            offset_b,
            ra,
            rb,
            part,
        });
        return;
    }
    // Across is the rest pose's X made perpendicular to the bone, as the mannequin's lathe
    // frame takes it.
    let axis = axis.try_normalize().unwrap_or(Vec3::Y);
    let u = (Vec3::X - axis * axis.x)
        .try_normalize()
        .unwrap_or_else(|| axis.any_orthonormal_vector());
    let side = across - deep;
    for sign in [-1.0, 1.0] {
        pieces.push(Piece {
            owner,
            end,
            offset_a: offset_a + u * (sign * side * ra),
            offset_b: offset_b + u * (sign * side * rb),
            ra: ra * deep,
            rb: rb * deep,
            part,
        });
    }
}

/// Closest points between segments `p0-p1` and `q0-q1`, as parameters `(s, t)` along each
/// (Ericson, Real-Time Collision Detection, 5.1.9).
pub fn closest_parameters(p0: Vec3, p1: Vec3, q0: Vec3, q1: Vec3) -> (f32, f32) {
    let d1 = p1 - p0;
    let d2 = q1 - q0;
    let r = p0 - q0;
    let a = d1.length_squared();
    let e = d2.length_squared();
    let f = d2.dot(r);
    if a <= 1e-12 && e <= 1e-12 {
        return (0.0, 0.0);
    }
    if a <= 1e-12 {
        return (0.0, (f / e).clamp(0.0, 1.0));
    }
    let c = d1.dot(r);
    if e <= 1e-12 {
        return ((-c / a).clamp(0.0, 1.0), 0.0);
    }
    let b = d1.dot(d2);
    let denom = a * e - b * b;
    let mut s = if denom > 1e-12 {
        ((b * f - c * e) / denom).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mut t = (b * s + f) / e;
    if t < 0.0 {
        t = 0.0;
        s = (-c / a).clamp(0.0, 1.0);
    } else if t > 1.0 {
        t = 1.0;
        s = ((b - c) / a).clamp(0.0, 1.0);
    }
    (s, t)
}

/// Closest distance between segments `p0-p1` and `q0-q1`.
pub fn segment_distance(p0: Vec3, p1: Vec3, q0: Vec3, q1: Vec3) -> f32 {
    let (s, t) = closest_parameters(p0, p1, q0, q1);
    (p0 + (p1 - p0) * s).distance(q0 + (q1 - q0) * t)
}

/// Where two capsules of two characters overlap.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Overlap {
    /// How deep (m, positive: they overlap).
    pub depth: f32,
    /// The capsules' indices, in the first character's list and the second's.
    pub pieces: (usize, usize),
    /// Parameters along each capsule's axis of the closest points.
    pub at: (f32, f32),
    /// From the second capsule's axis to the first's: the way that takes the first out.
    pub normal: Vec3,
}

/// How two capsules overlap (a depth of zero or below: they do not).
pub fn overlap(a: &Capsule, b: &Capsule) -> (f32, f32, f32, Vec3) {
    let (s, t) = closest_parameters(a.a, a.b, b.a, b.b);
    let pa = a.axis_at(s);
    let pb = b.axis_at(t);
    let gap = pa - pb;
    let distance = gap.length();
    let normal = if distance > 1e-6 {
        gap / distance
    } else {
        // Axes that cross: any way out of the second's axis.
        (b.b - b.a).any_orthonormal_vector()
    };
    (a.radius_at(s) + b.radius_at(t) - distance, s, t, normal)
}

/// Every overlap deeper than `min_depth` between the first character's capsules and the
/// second's, deepest first. Pairs whose bounding spheres are apart are skipped.
pub fn overlaps(first: &[Capsule], second: &[Capsule], min_depth: f32) -> Vec<Overlap> {
    let mut out = Vec::new();
    for (i, a) in first.iter().enumerate() {
        let (ca, ea) = ((a.a + a.b) * 0.5, 0.5 * a.a.distance(a.b) + a.ra.max(a.rb));
        for (j, b) in second.iter().enumerate() {
            let (cb, eb) = ((b.a + b.b) * 0.5, 0.5 * b.a.distance(b.b) + b.ra.max(b.rb));
            if ca.distance_squared(cb) > (ea + eb + min_depth.min(0.0).abs()).powi(2) {
                continue;
            }
            let (depth, s, t, normal) = overlap(a, b);
            if depth > min_depth {
                out.push(Overlap {
                    depth,
                    pieces: (i, j),
                    at: (s, t),
                    normal,
                });
            }
        }
    }
    out.sort_by(|x, y| y.depth.total_cmp(&x.depth));
    out
}

/// The deepest overlap between two characters' capsules, 0 when they do not touch (m). NaN
/// capsules count as no overlap.
pub fn deepest(first: &[Capsule], second: &[Capsule]) -> f32 {
    overlaps(first, second, 0.0)
        .first()
        .map_or(0.0, |o| if o.depth.is_finite() { o.depth } else { 0.0 })
}

/// The deepest overlap of two characters' frames, 0 when they do not touch (m).
pub fn penetration(model: &[BodyModel; 2], frames: [&[JointFeature]; 2]) -> f32 {
    deepest(&model[0].capsules(frames[0]), &model[1].capsules(frames[1]))
}

#[cfg(test)]
pub(crate) mod tests;
