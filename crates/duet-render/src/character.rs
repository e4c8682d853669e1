//! A character ready to draw and pick: a skinned mesh bound to one of our skeletons.

use std::path::Path;

use duet_motion::{Pose, Skeleton};
use glam::{Mat4, Vec3};

use crate::mesh::SkinnedMesh;
use crate::rig::Rig;
use crate::{RenderError, gltf_io};

/// A bone as a capsule for picking: from `from` to `to`, owned by skin joint `joint`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoneCapsule {
    pub joint: usize,
    pub from: Vec3,
    pub to: Vec3,
    pub radius: f32,
}

#[derive(Clone, Debug)]
pub struct Character {
    pub mesh: SkinnedMesh,
    pub rig: Rig,
    /// Body radius around each skin joint's bones, measured on the mesh.
    radii: Vec<f32>,
}

impl Character {
    /// Binds a mesh to a skeleton by joint name.
    pub fn new(mesh: SkinnedMesh, skeleton: &Skeleton) -> Result<Self, RenderError> {
        mesh.validate()?;
        let rig = Rig::new(skeleton, &mesh.skin)?;
        let radii = measure_radii(&mesh);
        Ok(Self { mesh, rig, radii })
    }

    /// Loads a user's (or our) skinned `.glb`/`.gltf` character and binds it to `skeleton`.
    pub fn load(path: &Path, skeleton: &Skeleton) -> Result<Self, RenderError> {
        Self::new(gltf_io::load_character(path)?, skeleton)
    }

    /// The skinning palette for a pose of the skeleton this character was bound to.
    pub fn joint_matrices(
        &self,
        skeleton: &Skeleton,
        pose: &Pose,
    ) -> Result<Vec<Mat4>, RenderError> {
        self.rig.joint_matrices(skeleton, pose)
    }

    /// The skin joints' world positions under a palette.
    pub fn joint_positions(&self, matrices: &[Mat4]) -> Vec<Vec3> {
        self.rig.joint_positions(matrices)
    }

    /// Capsules around the posed bones: one from each joint to each child, and a ball at each
    /// leaf, sized from the mesh.
    pub fn bone_capsules(&self, matrices: &[Mat4]) -> Vec<BoneCapsule> {
        let p = self.joint_positions(matrices);
        let parents = &self.mesh.skin.parents;
        let mut out = Vec::new();
        let mut has_child = vec![false; p.len()];
        for (j, parent) in parents.iter().enumerate() {
            if let Some(a) = *parent {
                has_child[a] = true;
                out.push(BoneCapsule {
                    joint: a,
                    from: p[a],
                    to: p[j],
                    radius: self.radii[a],
                });
            }
        }
        for j in 0..p.len() {
            if !has_child[j] {
                out.push(BoneCapsule {
                    joint: j,
                    from: p[j],
                    to: p[j],
                    radius: self.radii[j],
                });
            }
        }
        out
    }
}

/// For each joint, the mean distance from its bind position of the vertices it dominates,
/// capped so that one long piece (a torso) does not swallow the picks of its neighbours.
fn measure_radii(mesh: &SkinnedMesh) -> Vec<f32> {
    let n = mesh.skin.names.len();
    let (lo, hi) = mesh.bounds();
    let fallback = ((hi - lo).max_element() * 0.04).max(1e-3);
    let bind: Vec<Vec3> = mesh
        .skin
        .bind_world
        .iter()
        .map(|m| m.w_axis.truncate())
        .collect();
    let mut sum = vec![0.0f32; n];
    let mut count = vec![0usize; n];
    for v in &mesh.vertices {
        let k = (0..4)
            .max_by(|&a, &b| v.weights[a].total_cmp(&v.weights[b]))
            .unwrap_or(0);
        let j = v.joints[k] as usize;
        // Distance to the segments from this joint to its children, else to the joint itself.
        let p = Vec3::from(v.position);
        let d = (0..n)
            .filter(|&c| mesh.skin.parents[c] == Some(j))
            .map(|c| segment_distance(p, bind[j], bind[c]))
            .fold(None, |m: Option<f32>, d| Some(m.map_or(d, |m| m.min(d))))
            .unwrap_or_else(|| (p - bind[j]).length());
        sum[j] += d;
        count[j] += 1;
    }
    (0..n)
        .map(|j| {
            if count[j] > 0 {
                (sum[j] / count[j] as f32).min(fallback * 4.0)
            } else {
                fallback
            }
        })
        .collect()
}

pub(crate) fn segment_distance(p: Vec3, a: Vec3, b: Vec3) -> f32 {
    let ab = b - a;
    let t = if ab.length_squared() > 1e-12 {
        ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).length()
}
