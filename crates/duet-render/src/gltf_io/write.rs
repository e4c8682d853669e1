//! Writing skinned characters built on our skeletons (mannequins) to `.glb`, optionally with one
//! animation that drives all of them together.

use std::collections::BTreeMap;

use duet_motion::{Pose, Skeleton};
use gltf::json::{self, validation::Checked::Valid};

use super::builder::{Component, GlbBuilder};
use crate::RenderError;
use crate::mesh::SkinnedMesh;

/// One character of an exported file: a mesh skinned to `skeleton` (whose joints are the skin's,
/// in order), its colour, a name, and optionally its poses over time.
#[derive(Clone, Copy, Debug)]
pub struct ExportCharacter<'a> {
    pub name: &'a str,
    /// Joint nodes are named `prefix` + joint name; a `name:` prefix keeps two characters'
    /// joints apart and is ignored when names are matched.
    pub prefix: &'a str,
    pub skeleton: &'a Skeleton,
    pub mesh: &'a SkinnedMesh,
    pub color: [f32; 4],
    pub poses: Option<&'a [Pose]>,
}

/// Writes characters (and, when they carry poses, one animation at `fps`) as GLB bytes.
pub fn to_glb(characters: &[ExportCharacter<'_>], fps: f32) -> Result<Vec<u8>, RenderError> {
    let mut b = GlbBuilder::new(concat!("duet ", env!("CARGO_PKG_VERSION")));
    let mut scene_nodes = Vec::new();
    let mut channels = Vec::new();
    let mut samplers = Vec::new();
    let frames = characters
        .iter()
        .filter_map(|c| c.poses.map(<[Pose]>::len))
        .max();
    let times = match frames {
        Some(n) if n > 0 => {
            if !(fps.is_finite() && fps > 0.0) {
                return Err(RenderError::Gltf(format!(
                    "frame rate {fps} must be positive"
                )));
            }
            let t: Vec<f32> = (0..n).map(|k| k as f32 / fps).collect();
            Some(b.floats(&t, json::accessor::Type::Scalar, 1, None, true))
        }
        _ => None,
    };
    for c in characters {
        check(c)?;
        let joints = write_joint_nodes(&mut b, c);
        let mesh = write_mesh(&mut b, c)?;
        let ibm: Vec<f32> = c
            .mesh
            .skin
            .bind_world
            .iter()
            .flat_map(|m| m.inverse().to_cols_array())
            .collect();
        let ibm = b.floats(&ibm, json::accessor::Type::Mat4, 16, None, false);
        let skin = b.root.push(json::Skin {
            extensions: None,
            extras: Default::default(),
            inverse_bind_matrices: Some(ibm),
            joints: joints.clone(),
            name: Some(c.name.to_owned()),
            skeleton: Some(joints[0]),
        });
        let mesh_node = b.root.push(json::Node {
            mesh: Some(mesh),
            skin: Some(skin),
            name: Some(format!("{}_mesh", c.name)),
            ..Default::default()
        });
        let group = b.root.push(json::Node {
            children: Some(vec![joints[0], mesh_node]),
            name: Some(c.name.to_owned()),
            ..Default::default()
        });
        scene_nodes.push(group);
        if let (Some(poses), Some(times)) = (c.poses, times) {
            animate(
                &mut b,
                c,
                poses,
                times,
                &joints,
                &mut channels,
                &mut samplers,
            )?;
        }
    }
    if !channels.is_empty() {
        b.root.push(json::Animation {
            extensions: None,
            extras: Default::default(),
            channels,
            name: Some("duet".into()),
            samplers,
        });
    }
    let scene = b.root.push(json::Scene {
        extensions: None,
        extras: Default::default(),
        name: Some("duet".into()),
        nodes: scene_nodes,
    });
    b.root.scene = Some(scene);
    b.finish()
}

fn check(c: &ExportCharacter<'_>) -> Result<(), RenderError> {
    c.mesh.validate()?;
    if c.mesh.skin.names.len() != c.skeleton.len() {
        return Err(RenderError::Gltf(format!(
            "'{}': the mesh is skinned to {} joints, the skeleton has {}",
            c.name,
            c.mesh.skin.names.len(),
            c.skeleton.len()
        )));
    }
    if let Some((i, _)) = c
        .poses
        .unwrap_or(&[])
        .iter()
        .enumerate()
        .find(|(_, p)| p.joint_count() != c.skeleton.len() || !p.is_finite())
    {
        return Err(RenderError::Gltf(format!(
            "'{}': frame {i} is not a finite pose of its skeleton",
            c.name
        )));
    }
    Ok(())
}

/// One node per joint, at its rest offset, children linked; returns them in joint order.
fn write_joint_nodes(b: &mut GlbBuilder, c: &ExportCharacter<'_>) -> Vec<json::Index<json::Node>> {
    let first = b.root.nodes.len() as u32;
    let mut children: Vec<Vec<json::Index<json::Node>>> = vec![Vec::new(); c.skeleton.len()];
    for (j, joint) in c.skeleton.joints().iter().enumerate() {
        if let Some(p) = joint.parent {
            children[p].push(json::Index::new(first + j as u32));
        }
    }
    c.skeleton
        .joints()
        .iter()
        .zip(children)
        .map(|(joint, kids)| {
            b.root.push(json::Node {
                children: (!kids.is_empty()).then_some(kids),
                name: Some(format!("{}{}", c.prefix, joint.name)),
                translation: Some(joint.offset.to_array()),
                ..Default::default()
            })
        })
        .collect()
}

fn write_mesh(
    b: &mut GlbBuilder,
    c: &ExportCharacter<'_>,
) -> Result<json::Index<json::Mesh>, RenderError> {
    use json::accessor::Type;
    use json::buffer::Target::{ArrayBuffer, ElementArrayBuffer};
    let v = &c.mesh.vertices;
    let positions: Vec<f32> = v.iter().flat_map(|v| v.position).collect();
    let normals: Vec<f32> = v.iter().flat_map(|v| v.normal).collect();
    let weights: Vec<f32> = v.iter().flat_map(|v| v.weights).collect();
    let joints: Vec<u16> = v.iter().flat_map(|v| v.joints).collect();
    let mut attributes = BTreeMap::new();
    attributes.insert(
        Valid(json::mesh::Semantic::Positions),
        b.floats(&positions, Type::Vec3, 3, Some(ArrayBuffer), true),
    );
    attributes.insert(
        Valid(json::mesh::Semantic::Normals),
        b.floats(&normals, Type::Vec3, 3, Some(ArrayBuffer), false),
    );
    attributes.insert(
        Valid(json::mesh::Semantic::Joints(0)),
        b.accessor(
            bytemuck::cast_slice(&joints),
            v.len(),
            Component::U16,
            Type::Vec4,
            Some(ArrayBuffer),
            None,
        ),
    );
    attributes.insert(
        Valid(json::mesh::Semantic::Weights(0)),
        b.floats(&weights, Type::Vec4, 4, Some(ArrayBuffer), false),
    );
    let indices = b.accessor(
        bytemuck::cast_slice(&c.mesh.indices),
        c.mesh.indices.len(),
        Component::U32,
        Type::Scalar,
        Some(ElementArrayBuffer),
        None,
    );
    let material = b.root.push(json::Material {
        name: Some(format!("{}_material", c.name)),
        pbr_metallic_roughness: json::material::PbrMetallicRoughness {
            base_color_factor: json::material::PbrBaseColorFactor(c.color),
            metallic_factor: json::material::StrengthFactor(0.0),
            roughness_factor: json::material::StrengthFactor(0.7),
            ..Default::default()
        },
        ..Default::default()
    });
    Ok(b.root.push(json::Mesh {
        extensions: None,
        extras: Default::default(),
        name: Some(c.mesh.name.clone()),
        primitives: vec![json::mesh::Primitive {
            attributes,
            extensions: None,
            extras: Default::default(),
            indices: Some(indices),
            material: Some(material),
            mode: Valid(json::mesh::Mode::Triangles),
            targets: None,
        }],
        weights: None,
    }))
}

/// Rotation channels for every joint, translation channels for joints the file animates in
/// position (the root); frames past a shorter clip's end hold its last pose.
fn animate(
    b: &mut GlbBuilder,
    c: &ExportCharacter<'_>,
    poses: &[Pose],
    times: json::Index<json::Accessor>,
    joints: &[json::Index<json::Node>],
    channels: &mut Vec<json::animation::Channel>,
    samplers: &mut Vec<json::animation::Sampler>,
) -> Result<(), RenderError> {
    use json::accessor::Type;
    let frames = times_len(b, times);
    let at = |k: usize| &poses[k.min(poses.len().saturating_sub(1))];
    if poses.is_empty() {
        return Err(RenderError::Gltf(format!("'{}' has no frames", c.name)));
    }
    for (j, joint) in c.skeleton.joints().iter().enumerate() {
        let mut outputs = Vec::new();
        let rotations: Vec<f32> = (0..frames)
            .flat_map(|k| at(k).rotations[j].normalize_or_zero_xyzw())
            .collect();
        outputs.push((
            json::animation::Property::Rotation,
            b.floats(&rotations, Type::Vec4, 4, None, false),
        ));
        if joint.has_position_channels() || j == 0 {
            let translations: Vec<f32> = (0..frames)
                .flat_map(|k| at(k).translations[j].to_array())
                .collect();
            outputs.push((
                json::animation::Property::Translation,
                b.floats(&translations, Type::Vec3, 3, None, false),
            ));
        }
        for (path, output) in outputs {
            let sampler = json::Index::push(
                samplers,
                json::animation::Sampler {
                    extensions: None,
                    extras: Default::default(),
                    input: times,
                    interpolation: Valid(json::animation::Interpolation::Linear),
                    output,
                },
            );
            channels.push(json::animation::Channel {
                sampler,
                target: json::animation::Target {
                    extensions: None,
                    extras: Default::default(),
                    node: joints[j],
                    path: Valid(path),
                },
                extensions: None,
                extras: Default::default(),
            });
        }
    }
    Ok(())
}

fn times_len(b: &GlbBuilder, times: json::Index<json::Accessor>) -> usize {
    b.root
        .accessors
        .get(times.value())
        .map(|a| a.count.0 as usize)
        .unwrap_or(0)
}

/// glTF wants unit quaternions as `[x, y, z, w]`; a degenerate one becomes the identity.
trait QuatArray {
    fn normalize_or_zero_xyzw(self) -> [f32; 4];
}

impl QuatArray for glam::Quat {
    fn normalize_or_zero_xyzw(self) -> [f32; 4] {
        let len = self.length();
        if len.is_finite() && len > 1e-12 {
            (self / len).to_array()
        } else {
            [0.0, 0.0, 0.0, 1.0]
        }
    }
}
