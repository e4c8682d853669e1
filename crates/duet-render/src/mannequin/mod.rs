//! A mannequin generated from any skeleton: a capsule around each bone, an ellipsoid head with a
//! nose (so the facing reads), fists, feet, and linear-blend weights that split each joint half
//! and half between the two bones that meet there, so elbows and knees bend without a gap.

pub mod shapes;

use duet_motion::Skeleton;
use duet_motion::body::{BodyPart, Ellipsoid, FIST, HEAD, REFERENCE_HEIGHT, classify};
use glam::{Mat4, Vec3};

use crate::RenderError;
use crate::mesh::{Skin, SkinnedMesh, SkinnedVertex, normalise_weights};
use shapes::{Frame, Surface, capsule, ellipsoid};

/// How finely the mannequin is tessellated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Detail {
    /// 16 vertices around each limb, 8 rings along its shaft: 13 104 triangles for the Mixamo
    /// skeleton.
    #[default]
    Full,
    /// 8 around, 3 along: 4 672 triangles for the Mixamo skeleton, for software rasterisers,
    /// whose time goes with the triangles they set up.
    Light,
}

impl Detail {
    /// Vertices around each limb.
    fn segments(self) -> usize {
        match self {
            Self::Full => 16,
            Self::Light => 8,
        }
    }

    /// Rings along each limb's shaft: enough for the blend zones to bend smoothly.
    fn shaft_rings(self) -> usize {
        match self {
            Self::Full => 8,
            Self::Light => 3,
        }
    }
}
/// Fraction of a bone, at each end, over which its weight blends into the neighbour's.
const BLEND: f32 = 0.35;

/// How each vertex of a piece is weighted.
#[derive(Clone, Copy, Debug)]
enum Binding {
    /// Rigid to one joint.
    Rigid(usize),
    /// A bone from `start` (the joint that moves it) to `end`: blends into `parent` of the start
    /// and into `end` over the last `BLEND` of its length.
    Bone {
        parent: Option<usize>,
        start: usize,
        end: usize,
        from: Vec3,
        to: Vec3,
    },
}

impl Binding {
    fn influences(&self, p: Vec3) -> ([u16; 4], [f32; 4]) {
        match *self {
            Binding::Rigid(j) => ([j as u16, 0, 0, 0], [1.0, 0.0, 0.0, 0.0]),
            Binding::Bone {
                parent,
                start,
                end,
                from,
                to,
            } => {
                let axis = to - from;
                let t = (p - from).dot(axis) / axis.length_squared().max(1e-12);
                let w_parent = if parent.is_some() {
                    0.5 * (1.0 - t / BLEND).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let w_end = 0.5 * (1.0 - (1.0 - t) / BLEND).clamp(0.0, 1.0);
                // A leaf bone ends in its own joint: merge, so that no joint appears twice.
                let mut joints = [start as u16, 0, 0, 0];
                let mut weights = [1.0 - w_parent - w_end, 0.0, 0.0, 0.0];
                let mut used = 1;
                for (j, w) in [(end, w_end), (parent.unwrap_or(start), w_parent)] {
                    match joints[..used].iter().position(|&k| k as usize == j) {
                        Some(k) => weights[k] += w,
                        None => {
                            joints[used] = j as u16;
                            weights[used] = w;
                            used += 1;
                        }
                    }
                }
                normalise_weights(&mut joints, &mut weights);
                (joints, weights)
            }
        }
    }
}

/// Builds the mannequin of a skeleton in its rest pose, skinned to all of its joints.
pub fn generate(skeleton: &Skeleton, name: &str) -> Result<SkinnedMesh, RenderError> {
    generate_at(skeleton, name, Detail::Full)
}

/// [`generate`] at a chosen tessellation; every detail has the same skin (joints, bind pose).
pub fn generate_at(
    skeleton: &Skeleton,
    name: &str,
    detail: Detail,
) -> Result<SkinnedMesh, RenderError> {
    let segments = detail.segments();
    let rest = skeleton.world_transforms(&skeleton.rest_pose());
    let positions: Vec<Vec3> = rest.iter().map(|t| t.translation).collect();
    let height = skeleton.rest_height();
    if !(height.is_finite() && height > 1e-6) {
        return Err(RenderError::BadSkeleton(format!(
            "'{name}' has no height in its rest pose"
        )));
    }
    let s = height / REFERENCE_HEIGHT;
    let parts: Vec<BodyPart> = skeleton
        .joints()
        .iter()
        .map(|j| classify(&j.name))
        .collect();
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); skeleton.len()];
    for j in 1..skeleton.len() {
        if let Some(p) = skeleton.parent(j) {
            children[p].push(j);
        }
    }

    let mut pieces: Vec<(Surface, Binding)> = Vec::new();
    for (j, joint) in skeleton.joints().iter().enumerate() {
        let part = parts[j];
        if part.is_skipped() {
            continue;
        }
        let here = positions[j];
        let from_parent = joint.parent.map(|p| here - positions[p]).unwrap_or(Vec3::Y);
        match part {
            BodyPart::Head => {
                let up = joint
                    .end_site
                    .map(|e| rest[j].transform_vector(e))
                    .and_then(Vec3::try_normalize)
                    .or_else(|| from_parent.try_normalize())
                    .unwrap_or(Vec3::Y);
                let centre = here + up * (HEAD.offset * s);
                let frame = Frame::along(centre, up, Vec3::X);
                pieces.push((
                    scaled_ellipsoid(&frame, &HEAD, s, segments),
                    Binding::Rigid(j),
                ));
                // The nose points where the rest pose faces (+Z), so a viewer sees which way
                // the character looks.
                let forward = (Vec3::Z - up * up.dot(Vec3::Z))
                    .try_normalize()
                    .unwrap_or(Vec3::Z);
                let nose =
                    Frame::along(centre + forward * (0.09 * s) - up * (0.01 * s), forward, up);
                pieces.push((
                    ellipsoid(&nose, 0.025 * s, (0.018 * s, 0.015 * s), 8),
                    Binding::Rigid(j),
                ));
            }
            BodyPart::Hand => {
                let dir = from_parent.try_normalize().unwrap_or(Vec3::X);
                let frame = Frame::along(here + dir * (FIST.offset * s), dir, Vec3::Z);
                // A fist: a rounded block longer than wide, thinner than wide.
                pieces.push((
                    scaled_ellipsoid(&frame, &FIST, s, segments),
                    Binding::Rigid(j),
                ));
                let thumb = Frame::along(
                    here + dir * (0.04 * s) + frame.u * (0.035 * s) - frame.v * (0.012 * s),
                    dir,
                    Vec3::Z,
                );
                pieces.push((
                    ellipsoid(&thumb, 0.03 * s, (0.015 * s, 0.015 * s), 8),
                    Binding::Rigid(j),
                ));
            }
            _ => {}
        }
        let radius = part.radius() * s;
        let ellipse = part.cross_section();
        let mut bones: Vec<(Vec3, Option<usize>, f32)> = children[j]
            .iter()
            .filter(|&&c| !parts[c].is_skipped() && !part.skips_child(parts[c]))
            .map(|&c| (positions[c], Some(c), parts[c].radius() * s))
            .collect();
        if bones.is_empty() && !matches!(part, BodyPart::Head | BodyPart::Hand) {
            // A leaf: a bone to its end site, or a small sphere.
            match joint.end_site {
                Some(e) => bones.push((rest[j].transform_point(e), None, radius * 0.8)),
                None => {
                    let frame = Frame::along(here, from_parent, Vec3::X);
                    pieces.push((
                        ellipsoid(&frame, radius, (radius, radius), segments),
                        Binding::Rigid(j),
                    ));
                }
            }
        }
        for (to, end, r1) in bones {
            let length = (to - here).length();
            if length < 1e-4 * s.max(1e-6) {
                continue;
            }
            let frame = Frame::along(here, to - here, Vec3::X);
            let surface = capsule(
                &frame,
                length,
                radius,
                r1,
                ellipse,
                segments,
                detail.shaft_rings(),
            );
            let binding = match end {
                Some(end) => Binding::Bone {
                    parent: joint.parent,
                    start: j,
                    end,
                    from: here,
                    to,
                },
                None => Binding::Bone {
                    parent: joint.parent,
                    start: j,
                    end: j,
                    from: here,
                    to,
                },
            };
            pieces.push((surface, binding));
        }
    }
    if pieces.is_empty() {
        return Err(RenderError::BadSkeleton(format!(
            "'{name}' has no bones to build a body on"
        )));
    }

    let mut vertices = Vec::new();
    let mut indices = Vec::new();
    for (surface, binding) in pieces {
        let base = vertices.len() as u32;
        for (p, n) in surface.positions.iter().zip(&surface.normals) {
            let (joints, weights) = binding.influences(*p);
            vertices.push(SkinnedVertex {
                position: p.to_array(),
                normal: n.to_array(),
                joints,
                weights,
            });
        }
        indices.extend(surface.indices.iter().map(|i| base + i));
    }
    let skin = Skin {
        names: skeleton.joints().iter().map(|j| j.name.clone()).collect(),
        parents: skeleton.joints().iter().map(|j| j.parent).collect(),
        bind_world: rest
            .iter()
            .map(|t| Mat4::from_rotation_translation(t.rotation, t.translation))
            .collect(),
    };
    let mesh = SkinnedMesh {
        name: name.to_owned(),
        vertices,
        indices,
        skin,
    };
    mesh.validate()?;
    Ok(mesh)
}

#[cfg(test)]
mod tests;

/// One of the body model's ellipsoid shapes, scaled by `s`, as a surface in `frame`.
fn scaled_ellipsoid(frame: &Frame, shape: &Ellipsoid, s: f32, segments: usize) -> Surface {
    ellipsoid(
        frame,
        shape.half_length * s,
        (shape.radii.0 * s, shape.radii.1 * s),
        segments,
    )
}
