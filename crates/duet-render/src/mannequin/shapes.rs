//! Closed, smooth surfaces of revolution (capsules and ellipsoids) around an axis, the pieces a
//! mannequin is made of. Each piece is watertight on its own; pieces overlap at the joints.

use glam::Vec3;

/// An orthonormal frame: `axis` is the lathe axis, `u` and `v` span the cross-section.
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    pub origin: Vec3,
    pub axis: Vec3,
    pub u: Vec3,
    pub v: Vec3,
}

impl Frame {
    /// A frame along `axis`, with `u` as close to `toward` as the axis allows.
    pub fn along(origin: Vec3, axis: Vec3, toward: Vec3) -> Self {
        let axis = axis.try_normalize().unwrap_or(Vec3::Y);
        let mut u = (toward - axis * toward.dot(axis)).normalize_or_zero();
        if u == Vec3::ZERO {
            // `toward` is parallel to the axis: any perpendicular does.
            u = axis.any_orthonormal_vector();
        }
        let v = axis.cross(u);
        Self { origin, axis, u, v }
    }
}

/// A triangle soup with shared vertices, before skinning: positions and normals.
#[derive(Clone, Debug, Default)]
pub struct Surface {
    pub positions: Vec<Vec3>,
    pub normals: Vec<Vec3>,
    pub indices: Vec<u32>,
}

/// A profile point: height along the axis and cross-section scale (0 at the poles).
type Profile = Vec<(f32, f32)>;

/// A tapered capsule from the frame origin along the axis: radius `r0` at the start, `r1` at
/// `length`, hemispherical caps, and `rings` extra rings along the shaft so that it can bend.
pub fn capsule(
    frame: &Frame,
    length: f32,
    r0: f32,
    r1: f32,
    ellipse: (f32, f32),
    segments: usize,
    rings: usize,
) -> Surface {
    const CAP: usize = 5;
    let mut profile: Profile = Vec::new();
    for i in 0..=CAP {
        let t = -std::f32::consts::FRAC_PI_2 * (1.0 - i as f32 / CAP as f32);
        profile.push((r0 * t.sin(), r0 * t.cos()));
    }
    for i in 1..rings {
        let f = i as f32 / rings as f32;
        profile.push((length * f, r0 + (r1 - r0) * f));
    }
    for i in 0..=CAP {
        let t = std::f32::consts::FRAC_PI_2 * (i as f32 / CAP as f32);
        profile.push((length + r1 * t.sin(), r1 * t.cos()));
    }
    lathe(frame, &profile, ellipse, segments)
}

/// An ellipsoid centred on the frame origin: `half_length` along the axis, `radii` along u, v.
pub fn ellipsoid(frame: &Frame, half_length: f32, radii: (f32, f32), segments: usize) -> Surface {
    let stacks = segments / 2 + 2;
    let profile: Profile = (0..=stacks)
        .map(|i| {
            let t = -std::f32::consts::FRAC_PI_2 + std::f32::consts::PI * i as f32 / stacks as f32;
            (half_length * t.sin(), t.cos())
        })
        .collect();
    lathe(frame, &profile, radii, segments)
}

/// Sweeps a profile (from pole to pole) around the frame's axis. The first and last profile
/// points are poles and become single vertices, so the surface is closed without slivers.
fn lathe(frame: &Frame, profile: &[(f32, f32)], (ex, ey): (f32, f32), segments: usize) -> Surface {
    let segments = segments.max(3);
    let mut s = Surface::default();
    let point = |z: f32, r: f32, k: usize| -> Vec3 {
        let phi = std::f32::consts::TAU * k as f32 / segments as f32;
        frame.origin
            + frame.axis * z
            + frame.u * (r * ex * phi.cos())
            + frame.v * (r * ey * phi.sin())
    };
    let n = profile.len();
    s.positions.push(frame.origin + frame.axis * profile[0].0);
    for &(z, r) in &profile[1..n - 1] {
        for k in 0..segments {
            s.positions.push(point(z, r, k));
        }
    }
    let last_pole = s.positions.len() as u32;
    s.positions
        .push(frame.origin + frame.axis * profile[n - 1].0);
    let ring = |i: usize, k: usize| -> u32 { (1 + i * segments + k % segments) as u32 };
    let inner_rings = n - 2;
    for k in 0..segments {
        s.indices.extend([0, ring(0, k + 1), ring(0, k)]);
        s.indices.extend([
            last_pole,
            ring(inner_rings - 1, k),
            ring(inner_rings - 1, k + 1),
        ]);
    }
    for i in 0..inner_rings - 1 {
        for k in 0..segments {
            let (a, b, c, d) = (
                ring(i, k),
                ring(i, k + 1),
                ring(i + 1, k),
                ring(i + 1, k + 1),
            );
            s.indices.extend([a, b, d, a, d, c]);
        }
    }
    orient_outward(&mut s);
    s.normals = vertex_normals(&s.positions, &s.indices);
    s
}

/// Flips the winding when the signed volume is negative, so that front faces point outwards
/// (counter-clockwise) whatever the handedness of the frame.
fn orient_outward(s: &mut Surface) {
    let volume: f32 = s
        .indices
        .chunks_exact(3)
        .map(|t| {
            let [a, b, c] = [t[0], t[1], t[2]].map(|i| s.positions[i as usize]);
            a.dot(b.cross(c))
        })
        .sum();
    if volume < 0.0 {
        for t in s.indices.chunks_exact_mut(3) {
            t.swap(1, 2);
        }
    }
}

/// Area-weighted vertex normals: smooth shading across the whole piece.
pub fn vertex_normals(positions: &[Vec3], indices: &[u32]) -> Vec<Vec3> {
    let mut normals = vec![Vec3::ZERO; positions.len()];
    for t in indices.chunks_exact(3) {
        let [a, b, c] = [t[0], t[1], t[2]].map(|i| i as usize);
        let n = (positions[b] - positions[a]).cross(positions[c] - positions[a]);
        normals[a] += n;
        normals[b] += n;
        normals[c] += n;
    }
    normals
        .into_iter()
        .map(|n| n.try_normalize().unwrap_or(Vec3::Y))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every edge of a closed surface is shared by exactly two triangles, once each way.
    fn is_closed(s: &Surface) -> bool {
        let mut edges = std::collections::HashMap::new();
        for t in s.indices.chunks_exact(3) {
            for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                *edges.entry((a, b)).or_insert(0) += 1;
            }
        }
        edges
            .iter()
            .all(|(&(a, b), &n)| n == 1 && edges.get(&(b, a)) == Some(&1))
    }

    #[test]
    fn capsules_and_ellipsoids_are_closed_and_face_outwards() {
        let frame = Frame::along(Vec3::new(0.1, 0.2, 0.3), Vec3::new(1.0, 1.0, 0.0), Vec3::Z);
        for s in [
            capsule(&frame, 0.4, 0.05, 0.03, (1.0, 1.0), 12, 6),
            ellipsoid(&frame, 0.1, (0.05, 0.07), 12),
        ] {
            assert!(is_closed(&s));
            let centre = s.positions.iter().copied().sum::<Vec3>() / s.positions.len() as f32;
            let outward = s
                .positions
                .iter()
                .zip(&s.normals)
                .filter(|(p, n)| (**p - centre).dot(**n) > 0.0)
                .count();
            assert!(
                outward as f32 > 0.95 * s.positions.len() as f32,
                "{outward}"
            );
        }
    }
}
