//! Driving a skinned mesh from one of our skeletons by joint name. Rest poses may differ (a user's
//! character in a slightly different T-pose, other bone lengths): they are reconciled through
//! global rotations, so each mesh joint turns in the world as our joint of the same name turns
//! away from its own rest pose, and keeps its own bone lengths.

use duet_motion::{Pose, Skeleton, Transform};
use glam::{Mat4, Quat, Vec3};

use crate::RenderError;
use crate::mesh::Skin;

/// At least this many joints (or all of a smaller skeleton) must match by name.
pub const MIN_MATCHED_JOINTS: usize = 8;

/// The binding of a skin to a skeleton: which of our joints drives each skin joint.
#[derive(Clone, Debug)]
pub struct Rig {
    /// For each skin joint, our joint of the same name.
    driver: Vec<Option<usize>>,
    /// Our skeleton's rest world transforms.
    rest: Vec<Transform>,
    skin_parents: Vec<Option<usize>>,
    bind_world: Vec<Mat4>,
    bind_inverse: Vec<Mat4>,
    bind_position: Vec<Vec3>,
    /// Character units per skeleton unit, for the root's travel.
    scale: f32,
    matched: usize,
}

fn bare(name: &str) -> String {
    name.rsplit(':').next().unwrap_or(name).to_ascii_lowercase()
}

impl Rig {
    /// Binds `skin` to `skeleton` by joint name (case and a `mixamorig:`-style prefix ignored).
    pub fn new(skeleton: &Skeleton, skin: &Skin) -> Result<Self, RenderError> {
        let ours: std::collections::HashMap<String, usize> = skeleton
            .joints()
            .iter()
            .enumerate()
            .map(|(i, j)| (bare(&j.name), i))
            .collect();
        let driver: Vec<Option<usize>> = skin
            .names
            .iter()
            .map(|n| ours.get(&bare(n)).copied())
            .collect();
        let matched = driver.iter().flatten().count();
        let needed = MIN_MATCHED_JOINTS
            .min(skeleton.len())
            .min(skin.names.len())
            .max(1);
        if matched < needed {
            let missing: Vec<&str> = skeleton
                .joints()
                .iter()
                .take(6)
                .map(|j| j.name.as_str())
                .collect();
            return Err(RenderError::TooFewJoints {
                matched,
                needed,
                skin: skin
                    .names
                    .iter()
                    .take(6)
                    .cloned()
                    .collect::<Vec<_>>()
                    .join(", "),
                skeleton: missing.join(", "),
            });
        }
        let rest = skeleton.world_transforms(&skeleton.rest_pose());
        let bind_position: Vec<Vec3> = skin
            .bind_world
            .iter()
            .map(|m| m.w_axis.truncate())
            .collect();
        // Root travel is scaled by the ratio of the two skeletons' sizes, measured over the
        // joints they share (a mesh's own extent would count its skin and hair too).
        let extent = |ys: &mut dyn Iterator<Item = f32>| {
            let (lo, hi) = ys.fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), y| {
                (lo.min(y), hi.max(y))
            });
            hi - lo
        };
        let pairs: Vec<(usize, usize)> = driver
            .iter()
            .enumerate()
            .filter_map(|(j, k)| k.map(|k| (j, k)))
            .collect();
        let theirs = extent(&mut pairs.iter().map(|&(j, _)| bind_position[j].y));
        let ours = extent(&mut pairs.iter().map(|&(_, k)| rest[k].translation.y));
        let scale = if ours.is_finite() && theirs.is_finite() && ours > 1e-6 && theirs > 1e-6 {
            theirs / ours
        } else {
            1.0
        };
        Ok(Self {
            driver,
            rest,
            skin_parents: skin.parents.clone(),
            bind_inverse: skin.bind_world.iter().map(|m| m.inverse()).collect(),
            bind_position: skin
                .bind_world
                .iter()
                .map(|m| m.w_axis.truncate())
                .collect(),
            bind_world: skin.bind_world.clone(),
            scale,
            matched,
        })
    }

    /// How many skin joints found a driver.
    pub fn matched(&self) -> usize {
        self.matched
    }

    /// The skinning palette (`posed world * inverse bind`, one per skin joint) for a pose of our
    /// skeleton. A pose that is not finite (or of another skeleton) is an error, not NaN vertices.
    pub fn joint_matrices(
        &self,
        skeleton: &Skeleton,
        pose: &Pose,
    ) -> Result<Vec<Mat4>, RenderError> {
        if pose.joint_count() != self.rest.len() || pose.translations.len() != self.rest.len() {
            return Err(RenderError::PoseMismatch {
                pose: pose.joint_count(),
                skeleton: self.rest.len(),
            });
        }
        if !pose.is_finite() {
            return Err(RenderError::NonFinitePose);
        }
        let world = skeleton.world_transforms(pose);
        let n = self.driver.len();
        // Per skin joint: the change of global rotation since rest, and the posed position.
        let mut delta = vec![Quat::IDENTITY; n];
        let mut position = vec![Vec3::ZERO; n];
        let mut out = Vec::with_capacity(n);
        for j in 0..n {
            let parent = self.skin_parents[j];
            delta[j] = match self.driver[j] {
                Some(k) => duet_motion::normalize_or_identity(
                    world[k].rotation * self.rest[k].rotation.conjugate(),
                ),
                None => parent.map(|p| delta[p]).unwrap_or(Quat::IDENTITY),
            };
            position[j] = match (self.driver[j], parent) {
                // The root of our skeleton carries the travel, scaled to the character's size.
                (Some(0), _) => {
                    self.bind_position[j]
                        + (world[0].translation - self.rest[0].translation) * self.scale
                }
                (_, Some(p)) => {
                    position[p] + delta[p] * (self.bind_position[j] - self.bind_position[p])
                }
                (_, None) => self.bind_position[j],
            };
            let posed = Mat4::from_translation(position[j])
                * Mat4::from_quat(delta[j])
                * Mat4::from_translation(-self.bind_position[j])
                * self.bind_world[j];
            out.push(posed * self.bind_inverse[j]);
        }
        if out.iter().any(|m| !m.is_finite()) {
            return Err(RenderError::NonFinitePose);
        }
        Ok(out)
    }

    /// World positions of every skin joint for a pose (for picking and bounds).
    pub fn joint_positions(&self, matrices: &[Mat4]) -> Vec<Vec3> {
        matrices
            .iter()
            .zip(&self.bind_position)
            .map(|(m, p)| m.transform_point3(*p))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn driving_the_own_skin_reproduces_forward_kinematics() {
        let s = duet_motion_test_skeleton();
        let rest = s.world_transforms(&s.rest_pose());
        let skin = Skin {
            names: s
                .joints()
                .iter()
                .map(|j| format!("mixamorig:{}", j.name))
                .collect(),
            parents: s.joints().iter().map(|j| j.parent).collect(),
            bind_world: rest
                .iter()
                .map(|t| Mat4::from_rotation_translation(t.rotation, t.translation))
                .collect(),
        };
        let rig = Rig::new(&s, &skin).unwrap();
        let mut pose = s.rest_pose();
        pose.rotations[1] = Quat::from_rotation_z(0.7);
        pose.rotations[2] = Quat::from_rotation_y(-0.4);
        pose.translations[0] += Vec3::new(0.5, 0.0, 1.0);
        let m = rig.joint_matrices(&s, &pose).unwrap();
        let world = s.world_transforms(&pose);
        for j in 0..s.len() {
            let want = Mat4::from_rotation_translation(world[j].rotation, world[j].translation)
                * skin.bind_world[j].inverse();
            assert!(m[j].abs_diff_eq(want, 1e-5), "joint {j}");
        }
        pose.rotations[2] = Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0);
        assert!(matches!(
            rig.joint_matrices(&s, &pose),
            Err(RenderError::NonFinitePose)
        ));
    }

    #[test]
    fn too_few_matching_names_is_a_clear_error() {
        let s = duet_motion_test_skeleton();
        let skin = Skin {
            names: vec!["Armature".into(), "Bone".into()],
            parents: vec![None, Some(0)],
            bind_world: vec![Mat4::IDENTITY; 2],
        };
        let err = Rig::new(&s, &skin).unwrap_err();
        assert!(err.to_string().contains("0 of"), "{err}");
    }

    fn duet_motion_test_skeleton() -> Skeleton {
        use duet_motion::Joint;
        let joint = Joint::new;
        Skeleton::new(vec![
            joint("Hips", None, Vec3::new(0.0, 1.0, 0.0)),
            joint("Spine", Some(0), Vec3::new(0.0, 0.2, 0.0)),
            joint("LeftArm", Some(1), Vec3::new(0.2, 0.3, 0.0)),
            joint("LeftForeArm", Some(2), Vec3::new(0.3, 0.0, 0.0)),
        ])
        .unwrap()
    }
}
