//! Reading a skinned character from glTF/GLB: the first skin that a mesh uses, every primitive
//! skinned by it merged into one mesh, joints reordered parents-first. Our own mannequins come
//! back through this same path.

use std::path::Path;

use glam::{Mat4, Vec3};

use crate::RenderError;
use crate::mannequin::shapes::vertex_normals;
use crate::mesh::{MAX_JOINTS, Skin, SkinnedMesh, SkinnedVertex, normalise_weights};

fn err(why: impl Into<String>) -> RenderError {
    RenderError::Gltf(why.into())
}

/// What a character file must be, said with every refusal of one.
pub const CHARACTER_ACCEPTED: &str = "a character is a glTF 2.0 file (.glb, or .gltf with its \
     buffers beside it) holding a mesh skinned to named joints, as `duet mannequin` writes";

/// Loads a character from a `.glb` or `.gltf` file (external buffers are looked up beside it).
/// Every refusal names the file, says what is wrong with it and what would be accepted.
pub fn load_character(path: &Path) -> Result<SkinnedMesh, RenderError> {
    use duet_motion::budget::{self, BudgetError};
    let bad = |why: String| RenderError::BadCharacter {
        path: path.to_owned(),
        why,
    };
    let bytes = budget::read_file(path, budget::MAX_BINARY_BYTES).map_err(|e| {
        bad(match e {
            BudgetError::Exceeded { value, limit, .. } => {
                format!("it is {value} bytes; a character file may be at most {limit} bytes")
            }
            BudgetError::NotAFile { .. } => {
                format!("it is not a regular file; {CHARACTER_ACCEPTED}")
            }
            BudgetError::Io { source, .. } => format!("cannot read it: {source}"),
        })
    })?;
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    from_slice(&bytes, &name, path.parent()).map_err(|e| match e {
        RenderError::Gltf(why) | RenderError::BadMesh { why, .. } => {
            bad(format!("{why}; {CHARACTER_ACCEPTED}"))
        }
        other => bad(other.to_string()),
    })
}

/// Why bytes are not glTF at all, or a binary glTF whose header does not fit the bytes, before
/// the `gltf` crate sees them (it subtracts from the declared length unchecked).
fn check_container(bytes: &[u8]) -> Result<(), RenderError> {
    const HEADER: usize = 12;
    if bytes.is_empty() {
        return Err(err("the file is empty"));
    }
    if !bytes.starts_with(b"glTF") {
        let text = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
        let first = text.iter().find(|b| !b.is_ascii_whitespace());
        if first != Some(&b'{') {
            return Err(err(
                "it is neither binary glTF (which starts with the bytes 'glTF') nor glTF JSON \
                 (which starts with '{')",
            ));
        }
        return Ok(());
    }
    let word = |at: usize| {
        bytes
            .get(at..at + 4)
            .and_then(|b| <[u8; 4]>::try_from(b).ok())
            .map(u32::from_le_bytes)
    };
    let (Some(version), Some(declared)) = (word(4), word(8)) else {
        return Err(err(format!(
            "it is cut short: {} bytes, inside the {HEADER}-byte header of a binary glTF",
            bytes.len()
        )));
    };
    if version != 2 {
        return Err(err(format!(
            "it is binary glTF version {version}; only version 2 is read"
        )));
    }
    let declared = declared as usize;
    if declared < HEADER + 8 {
        return Err(err(format!(
            "its binary glTF header declares {declared} bytes, too few for the header and a \
             JSON chunk: the file is corrupt"
        )));
    }
    if declared > bytes.len() {
        return Err(err(format!(
            "its binary glTF header declares {declared} bytes but the file has {}: it is cut \
             short (an interrupted download or copy?)",
            bytes.len()
        )));
    }
    Ok(())
}

/// Loads a character from GLB or glTF bytes.
pub fn from_slice(
    bytes: &[u8],
    name: &str,
    base: Option<&Path>,
) -> Result<SkinnedMesh, RenderError> {
    check_container(bytes)?;
    let gltf = gltf::Gltf::from_slice(bytes).map_err(|e| {
        err(match e {
            gltf::Error::Binary(e) => format!("its binary glTF is corrupt: {e}"),
            gltf::Error::Deserialize(e) => format!("its glTF JSON does not parse: {e}"),
            e => format!("it is not valid glTF: {e}"),
        })
    })?;
    let buffers = gltf::import_buffers(&gltf.document, base, gltf.blob.clone())
        .map_err(|e| err(format!("cannot load its buffers: {e}")))?;
    let doc = &gltf.document;
    let data = |b: gltf::Buffer<'_>| buffers.get(b.index()).map(|d| d.0.as_slice());
    let skinned: Vec<gltf::Node<'_>> = doc
        .nodes()
        .filter(|n| n.mesh().is_some() && n.skin().is_some())
        .collect();
    let skin = skinned.first().and_then(gltf::Node::skin).ok_or_else(|| {
        err(format!(
            "it has no skinned mesh ({} meshes, {} skins, and no node that has both a mesh \
                 and a skin)",
            doc.meshes().len(),
            doc.skins().len()
        ))
    })?;

    let order = parents_first(doc, &skin)?;
    let joints: Vec<gltf::Node<'_>> = skin.joints().collect();
    // Where each of the file's skin joints lands in our parents-first order.
    let mut new_index = vec![0u16; joints.len()];
    for (new, &old) in order.iter().enumerate() {
        new_index[old] = new as u16;
    }
    let ibms: Vec<Mat4> = match skin.inverse_bind_matrices() {
        Some(a) => {
            check_accessor(&a, &buffers)?;
            let reader = skin.reader(data);
            reader
                .read_inverse_bind_matrices()
                .map(|it| it.map(|m| Mat4::from_cols_array_2d(&m)).collect())
                .unwrap_or_default()
        }
        None => vec![Mat4::IDENTITY; joints.len()],
    };
    if ibms.len() != joints.len() {
        return Err(err(format!(
            "{} inverse bind matrices for {} joints",
            ibms.len(),
            joints.len()
        )));
    }
    let parent_of = node_parents(doc);
    let skin_out = Skin {
        names: order
            .iter()
            .map(|&j| {
                joints[j]
                    .name()
                    .map(str::to_owned)
                    .unwrap_or_else(|| format!("joint{j}"))
            })
            .collect(),
        parents: order
            .iter()
            .map(|&j| {
                let mut p = parent_of[joints[j].index()];
                while let Some(node) = p {
                    if let Some(k) = joints.iter().position(|n| n.index() == node) {
                        return Some(new_index[k] as usize);
                    }
                    p = parent_of[node];
                }
                None
            })
            .collect(),
        bind_world: order.iter().map(|&j| ibms[j].inverse()).collect(),
    };

    let mut vertices = Vec::new();
    let mut indices = Vec::new();
    for node in skinned
        .iter()
        .filter(|n| n.skin().is_some_and(|s| s.index() == skin.index()))
    {
        let Some(mesh) = node.mesh() else { continue };
        for primitive in mesh.primitives() {
            if primitive.mode() != gltf::mesh::Mode::Triangles {
                continue;
            }
            for (_, accessor) in primitive.attributes() {
                check_accessor(&accessor, &buffers)?;
            }
            if let Some(a) = primitive.indices() {
                check_accessor(&a, &buffers)?;
            }
            let reader = primitive.reader(data);
            let positions: Vec<Vec3> = reader
                .read_positions()
                .ok_or_else(|| err("a primitive has no positions"))?
                .map(Vec3::from)
                .collect();
            let n = positions.len();
            let local: Vec<u32> = match reader.read_indices() {
                Some(i) => i.into_u32().collect(),
                None => (0..n as u32).collect(),
            };
            if local.iter().any(|&i| i as usize >= n) {
                return Err(err("an index points past the vertices"));
            }
            let local: Vec<u32> = local[..local.len() - local.len() % 3].to_vec();
            let normals: Vec<Vec3> = match reader.read_normals() {
                Some(it) => it.map(Vec3::from).collect(),
                None => vertex_normals(&positions, &local),
            };
            let skin_joints: Vec<[u16; 4]> = reader
                .read_joints(0)
                .ok_or_else(|| err("a skinned primitive has no JOINTS_0"))?
                .into_u16()
                .collect();
            let weights: Vec<[f32; 4]> = reader
                .read_weights(0)
                .ok_or_else(|| err("a skinned primitive has no WEIGHTS_0"))?
                .into_f32()
                .collect();
            if normals.len() != n || skin_joints.len() != n || weights.len() != n {
                return Err(err("vertex attributes differ in length"));
            }
            let base = vertices.len() as u32;
            for i in 0..n {
                let mut w = weights[i];
                let mut j = [0u16; 4];
                for k in 0..4 {
                    match new_index.get(skin_joints[i][k] as usize) {
                        Some(&m) => j[k] = m,
                        // An influence on a joint the skin does not have: drop it.
                        None => w[k] = 0.0,
                    }
                }
                normalise_weights(&mut j, &mut w);
                vertices.push(SkinnedVertex {
                    position: positions[i].to_array(),
                    normal: normals[i].to_array(),
                    joints: j,
                    weights: w,
                });
            }
            indices.extend(local.iter().map(|i| base + i));
        }
    }
    let mesh = SkinnedMesh {
        name: name.to_owned(),
        vertices,
        indices,
        skin: skin_out,
    };
    mesh.validate()?;
    Ok(mesh)
}

/// The skin's joints ordered so that every joint follows its ancestors.
fn parents_first(doc: &gltf::Document, skin: &gltf::Skin<'_>) -> Result<Vec<usize>, RenderError> {
    let joints: Vec<usize> = skin.joints().map(|n| n.index()).collect();
    if joints.is_empty() || joints.len() > MAX_JOINTS {
        return Err(err(format!(
            "the skin has {} joints; 1 to {MAX_JOINTS} are supported",
            joints.len()
        )));
    }
    let mut seen = std::collections::HashSet::new();
    if !joints.iter().all(|j| seen.insert(*j)) {
        return Err(err("the skin lists a joint twice"));
    }
    let parent_of = node_parents(doc);
    // The nearest ancestor of each skin joint that is itself in the skin.
    let mut skin_parent = vec![None; joints.len()];
    for (k, &node) in joints.iter().enumerate() {
        let mut p = parent_of[node];
        let mut steps = 0;
        while let Some(n) = p {
            if let Some(i) = joints.iter().position(|&j| j == n) {
                skin_parent[k] = Some(i);
                break;
            }
            p = parent_of[n];
            steps += 1;
            if steps > parent_of.len() {
                return Err(err("the node hierarchy has a cycle"));
            }
        }
    }
    // File order, except that a joint listed before its parent waits for it: a file that is
    // already parents-first keeps its order.
    let mut order = Vec::with_capacity(joints.len());
    let mut placed = vec![false; joints.len()];
    for k in 0..joints.len() {
        let mut chain = vec![k];
        while let Some(p) = skin_parent[*chain.last().unwrap_or(&k)] {
            if placed[p] || chain.contains(&p) {
                break;
            }
            chain.push(p);
        }
        for &j in chain.iter().rev() {
            if !placed[j] {
                placed[j] = true;
                order.push(j);
            }
        }
    }
    Ok(order)
}

fn node_parents(doc: &gltf::Document) -> Vec<Option<usize>> {
    let mut parent = vec![None; doc.nodes().len()];
    for node in doc.nodes() {
        for child in node.children() {
            if let Some(slot) = parent.get_mut(child.index()) {
                *slot = Some(node.index());
            }
        }
    }
    parent
}

/// The gltf crate's readers index buffers without checking bounds; a malformed file must be an
/// error, not a panic, so the extent of every accessor read is checked first.
fn check_accessor(
    a: &gltf::Accessor<'_>,
    buffers: &[gltf::buffer::Data],
) -> Result<(), RenderError> {
    if a.sparse().is_some() {
        return Err(err("sparse accessors are not supported"));
    }
    let Some(view) = a.view() else {
        return Err(err(format!("accessor {} has no buffer view", a.index())));
    };
    let buffer_len = buffers.get(view.buffer().index()).map_or(0, |d| d.0.len());
    let view_end = view.offset().checked_add(view.length());
    if view_end.is_none_or(|end| end > buffer_len) {
        return Err(err(format!(
            "buffer view {} runs past its buffer",
            view.index()
        )));
    }
    let element = a.size();
    let stride = view.stride().unwrap_or(element);
    let needed = match a.count() {
        0 => Some(0),
        n => (n - 1)
            .checked_mul(stride)
            .and_then(|x| x.checked_add(element))
            .and_then(|x| x.checked_add(a.offset())),
    };
    match needed {
        Some(end) if end <= view.length() => Ok(()),
        _ => Err(err(format!(
            "accessor {} runs past its buffer view",
            a.index()
        ))),
    }
}
