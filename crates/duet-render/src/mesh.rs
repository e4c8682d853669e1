//! A skinned triangle mesh as the renderer and the glTF files see it: vertices in bind space,
//! up to four joint influences per vertex, and the skin (joint names, parents, bind transforms).

use glam::{Mat4, Vec3};

use crate::RenderError;

/// The most joints one skin may have: the joint palette lives in a uniform buffer (WebGL2-class
/// adapters allow 16 KiB per binding; 128 matrices are 8 KiB).
pub const MAX_JOINTS: usize = 128;

/// One vertex of a skinned mesh.
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct SkinnedVertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
    /// Indices into the skin's joints; unused slots carry index 0 and weight 0.
    pub joints: [u16; 4],
    /// Linear-blend weights, summing to 1.
    pub weights: [f32; 4],
}

/// The joints a mesh is bound to, in skin order (parents before children).
#[derive(Clone, Debug, PartialEq)]
pub struct Skin {
    pub names: Vec<String>,
    /// Parent of each joint within the skin, if it has one there.
    pub parents: Vec<Option<usize>>,
    /// Each joint's world transform in the bind pose (the inverse of its inverse bind matrix).
    pub bind_world: Vec<Mat4>,
}

/// A skinned mesh: triangles in bind space plus the skin that deforms them.
#[derive(Clone, Debug, PartialEq)]
pub struct SkinnedMesh {
    pub name: String,
    pub vertices: Vec<SkinnedVertex>,
    pub indices: Vec<u32>,
    pub skin: Skin,
}

impl SkinnedMesh {
    /// Checks what the GPU path relies on: indices in range, joints in range, finite data,
    /// weights that sum to one, a skin the uniform palette can hold.
    pub fn validate(&self) -> Result<(), RenderError> {
        let bad = |why: String| RenderError::BadMesh {
            name: self.name.clone(),
            why,
        };
        let joints = self.skin.names.len();
        if joints == 0 || joints > MAX_JOINTS {
            return Err(bad(format!(
                "{joints} skin joints; 1 to {MAX_JOINTS} are supported"
            )));
        }
        if self.skin.parents.len() != joints || self.skin.bind_world.len() != joints {
            return Err(bad("skin arrays differ in length".into()));
        }
        for (j, p) in self.skin.parents.iter().enumerate() {
            if p.is_some_and(|p| p >= j) {
                return Err(bad(format!("skin joint {j} comes before its parent")));
            }
        }
        if self.indices.is_empty() || !self.indices.len().is_multiple_of(3) {
            return Err(bad(format!(
                "{} indices is not a whole number of triangles",
                self.indices.len()
            )));
        }
        let n = self.vertices.len();
        if let Some(i) = self.indices.iter().find(|&&i| i as usize >= n) {
            return Err(bad(format!("index {i} past the {n} vertices")));
        }
        for (i, v) in self.vertices.iter().enumerate() {
            let finite = v
                .position
                .iter()
                .chain(&v.normal)
                .chain(&v.weights)
                .all(|x| x.is_finite());
            if !finite {
                return Err(bad(format!("vertex {i} is not finite")));
            }
            if v.joints.iter().any(|&j| j as usize >= joints) {
                return Err(bad(format!(
                    "vertex {i} names a joint past the {joints} of the skin"
                )));
            }
            let sum: f32 = v.weights.iter().sum();
            if (sum - 1.0).abs() > 1e-3 || v.weights.iter().any(|&w| w < 0.0) {
                return Err(bad(format!("vertex {i} has weights {:?}", v.weights)));
            }
        }
        if self
            .skin
            .bind_world
            .iter()
            .any(|m| !m.is_finite() || m.determinant().abs() < 1e-12)
        {
            return Err(bad("a bind matrix is not invertible".into()));
        }
        Ok(())
    }

    /// Axis-aligned bounds of the bind-pose vertices.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for v in &self.vertices {
            let p = Vec3::from(v.position);
            lo = lo.min(p);
            hi = hi.max(p);
        }
        (lo, hi)
    }

    /// Bind-pose positions deformed by joint matrices (`world * inverse_bind` per joint), on the
    /// CPU: the reference the vertex shader is tested against, and what picking could refine to.
    pub fn skinned_positions(&self, joint_matrices: &[Mat4]) -> Vec<Vec3> {
        self.vertices
            .iter()
            .map(|v| {
                let p = Vec3::from(v.position);
                let mut out = Vec3::ZERO;
                for k in 0..4 {
                    let w = v.weights[k];
                    if w > 0.0 {
                        let m = joint_matrices
                            .get(v.joints[k] as usize)
                            .copied()
                            .unwrap_or(Mat4::IDENTITY);
                        out += w * m.transform_point3(p);
                    }
                }
                out
            })
            .collect()
    }
}

/// Normalises four influences in place: drops negatives, rescales to sum 1, and falls back to
/// full weight on the first joint when nothing is left.
pub fn normalise_weights(joints: &mut [u16; 4], weights: &mut [f32; 4]) {
    for w in weights.iter_mut() {
        if !w.is_finite() || *w < 0.0 {
            *w = 0.0;
        }
    }
    let sum: f32 = weights.iter().sum();
    if sum <= 1e-6 {
        *weights = [1.0, 0.0, 0.0, 0.0];
    } else {
        for w in weights.iter_mut() {
            *w /= sum;
        }
    }
    // A zero weight names joint 0, so that no joint appears twice with weight (glTF validators
    // reject duplicate influences).
    for k in 0..4 {
        if weights[k] == 0.0 {
            joints[k] = 0;
        }
    }
}
