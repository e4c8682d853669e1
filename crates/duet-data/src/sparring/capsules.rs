//! Body capsules of the Mixamo rig, for keeping two fighters from passing through each other
//! and for testing that they never do.

use duet_motion::Skeleton;
use glam::Vec3;

/// A capsule: the points within `radius` of the segment `a`-`b`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Capsule {
    pub a: Vec3,
    pub b: Vec3,
    pub radius: f32,
    /// Which limb: `Some(side)` for an arm (0 left, 1 right), `None` for the rest of the body.
    pub arm: Option<usize>,
}

/// Joint indices that define the capsules, found once per skeleton.
#[derive(Clone, Debug)]
pub struct CapsuleRig {
    segments: Vec<(usize, usize, f32, f32, Option<usize>)>,
    head: usize,
    neck: usize,
}

impl CapsuleRig {
    /// `None` when the skeleton lacks a joint of the Mixamo rig.
    pub fn mixamo(skeleton: &Skeleton) -> Option<Self> {
        let j = |n: &str| skeleton.find(n);
        let mut segments = vec![
            (j("Hips")?, j("Spine2")?, 0.0, 0.13, None),
            (j("Spine2")?, j("Neck")?, 0.0, 0.12, None),
        ];
        for (s, side) in [("Left", 0), ("Right", 1)] {
            segments.extend([
                (
                    j(&format!("{s}Arm"))?,
                    j(&format!("{s}ForeArm"))?,
                    0.0,
                    0.05,
                    Some(side),
                ),
                (
                    j(&format!("{s}ForeArm"))?,
                    j(&format!("{s}Hand"))?,
                    0.0,
                    0.045,
                    Some(side),
                ),
                // The fist: from the wrist to the knuckles, a glove's radius.
                (
                    j(&format!("{s}Hand"))?,
                    j(&format!("{s}HandMiddle1"))?,
                    0.0,
                    0.05,
                    Some(side),
                ),
                (
                    j(&format!("{s}UpLeg"))?,
                    j(&format!("{s}Leg"))?,
                    0.0,
                    0.075,
                    None,
                ),
                (
                    j(&format!("{s}Leg"))?,
                    j(&format!("{s}Foot"))?,
                    0.0,
                    0.055,
                    None,
                ),
                (
                    j(&format!("{s}Foot"))?,
                    j(&format!("{s}ToeBase"))?,
                    0.0,
                    0.045,
                    None,
                ),
            ]);
        }
        Some(Self {
            segments,
            head: j("Head")?,
            neck: j("Neck")?,
        })
    }

    /// Capsules of a posed body from its world joint positions.
    pub fn capsules(&self, world: &[Vec3]) -> Vec<Capsule> {
        let mut out: Vec<Capsule> = self
            .segments
            .iter()
            .map(|&(a, b, _, radius, arm)| Capsule {
                a: world[a],
                b: world[b],
                radius,
                arm,
            })
            .collect();
        // The head: a short capsule above the head joint, along the neck-to-head direction.
        let up = (world[self.head] - world[self.neck])
            .try_normalize()
            .unwrap_or(Vec3::Y);
        out.push(Capsule {
            a: world[self.head] + up * 0.06,
            b: world[self.head] + up * 0.13,
            radius: 0.095,
            arm: None,
        });
        out
    }
}

pub use duet_motion::body::segment_distance;

/// How deep two capsules overlap (negative when apart).
pub fn penetration(a: &Capsule, b: &Capsule) -> f32 {
    a.radius + b.radius - segment_distance(a.a, a.b, b.a, b.b)
}

/// The deepest overlap between any capsule of one body and any of the other, with the arm of
/// the first body involved, if any.
pub fn deepest(first: &[Capsule], second: &[Capsule]) -> (f32, Option<usize>) {
    let mut worst = (f32::NEG_INFINITY, None);
    for a in first {
        for b in second {
            let depth = penetration(a, b);
            if depth > worst.0 {
                worst = (depth, a.arm);
            }
        }
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_distance_cases() {
        // Parallel, 1 apart.
        assert!(
            (segment_distance(Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Y + Vec3::X) - 1.0).abs() < 1e-6
        );
        // Crossing at right angles, 2 apart in z.
        assert!(
            (segment_distance(
                -Vec3::X,
                Vec3::X,
                Vec3::new(0.0, -1.0, 2.0),
                Vec3::new(0.0, 1.0, 2.0)
            ) - 2.0)
                .abs()
                < 1e-6
        );
        // End to end along a line.
        assert!(
            (segment_distance(Vec3::ZERO, Vec3::X, Vec3::X * 3.0, Vec3::X * 4.0) - 2.0).abs()
                < 1e-6
        );
        // Degenerate points.
        assert!((segment_distance(Vec3::ZERO, Vec3::ZERO, Vec3::Y, Vec3::Y) - 1.0).abs() < 1e-6);
        let a = Capsule {
            a: Vec3::ZERO,
            b: Vec3::X,
            radius: 0.3,
            arm: None,
        };
        let b = Capsule {
            a: Vec3::Y * 0.5,
            b: Vec3::Y * 0.5 + Vec3::X,
            radius: 0.3,
            arm: Some(1),
        };
        assert!((penetration(&a, &b) - 0.1).abs() < 1e-6);
        assert_eq!(deepest(&[b], &[a]).1, Some(1));
    }
}
