//! Picking: which character and joint lie under a screen point. A CPU ray is tested against the
//! posed bone capsules of every character; the nearest hit along the ray wins.

use glam::{Mat4, Vec2, Vec3};

use crate::camera::OrbitCamera;
use crate::character::{BoneCapsule, Character};

/// What a pick found: the character's position in the list given, the skin joint and its name.
#[derive(Clone, Debug, PartialEq)]
pub struct Pick {
    pub character: usize,
    pub joint: usize,
    pub joint_name: String,
    /// Distance along the ray to the hit.
    pub distance: f32,
}

/// Finds the joint under `pixel` (origin top left) in a viewport of `size` pixels, among
/// characters drawn with the given palettes.
pub fn pick(
    camera: &OrbitCamera,
    pixel: Vec2,
    size: Vec2,
    characters: &[(&Character, &[Mat4])],
) -> Option<Pick> {
    let (origin, dir) = camera.ray(pixel, size);
    let mut best: Option<Pick> = None;
    for (index, (character, matrices)) in characters.iter().enumerate() {
        for capsule in character.bone_capsules(matrices) {
            if let Some(t) = ray_capsule(origin, dir, &capsule)
                && best.as_ref().is_none_or(|b| t < b.distance)
            {
                best = Some(Pick {
                    character: index,
                    joint: capsule.joint,
                    joint_name: character
                        .mesh
                        .skin
                        .names
                        .get(capsule.joint)
                        .cloned()
                        .unwrap_or_default(),
                    distance: t,
                });
            }
        }
    }
    best
}

/// Distance along a ray to where it enters a capsule (approximated at the point of closest
/// approach to the capsule's axis, which is exact for a hit through the axis), or `None`.
fn ray_capsule(origin: Vec3, dir: Vec3, c: &BoneCapsule) -> Option<f32> {
    let ab = c.to - c.from;
    let w = origin - c.from;
    let (a, b, cc) = (dir.dot(dir), dir.dot(ab), ab.dot(ab));
    let (d, e) = (dir.dot(w), ab.dot(w));
    let denominator = a * cc - b * b;
    // Closest points of the two lines, then clamped to the segment and to t >= 0.
    let mut s = if denominator > 1e-12 {
        ((a * e - b * d) / denominator).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mut t = ((b * s - d) / a.max(1e-12)).max(0.0);
    if cc > 1e-12 {
        s = ((t * b + e) / cc).clamp(0.0, 1.0);
        t = ((b * s - d) / a.max(1e-12)).max(0.0);
    }
    let gap = (origin + dir * t - (c.from + ab * s)).length();
    (gap <= c.radius).then(|| (t - (c.radius * c.radius - gap * gap).max(0.0).sqrt()).max(0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ray_through_the_axis_hits_and_one_beside_misses() {
        let c = BoneCapsule {
            joint: 3,
            from: Vec3::new(0.0, 0.0, -1.0),
            to: Vec3::new(0.0, 1.0, -1.0),
            radius: 0.1,
        };
        let hit = ray_capsule(Vec3::new(0.0, 0.5, 2.0), Vec3::NEG_Z, &c).unwrap();
        assert!((hit - 2.9).abs() < 1e-4, "{hit}");
        assert!(ray_capsule(Vec3::new(0.3, 0.5, 2.0), Vec3::NEG_Z, &c).is_none());
        assert!(
            ray_capsule(Vec3::new(0.0, 0.5, -3.0), Vec3::NEG_Z, &c).is_none(),
            "behind the ray"
        );
        // The rounded end counts too.
        assert!(ray_capsule(Vec3::new(0.0, 1.05, 2.0), Vec3::NEG_Z, &c).is_some());
    }
}
