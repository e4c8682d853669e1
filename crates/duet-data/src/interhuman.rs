//! InterHuman (Liang et al. 2024, "InterGen"), processed format:
//! `motions_processed/person1/<id>.npy` (character a) and `motions_processed/person2/<id>.npy`
//! (b), one take per id, 30 fps, metres, **Z up**.
//!
//! Each file is a `T x 492` float32 array. The layout we assume (InterGen's `load_motion`):
//!
//! | columns   | content                                                                   |
//! |-----------|---------------------------------------------------------------------------|
//! | 0..186    | 62 joints x (x, y, z) global positions; the first 22 are the SMPL body   |
//! | 186..492  | 51 joints x 6D local rotations: SMPL body joints 1..=21, then 30 hand joints |
//!
//! A 6D rotation is the first two columns of the rotation matrix, `(R x, R y)`, as HumanML3D's
//! `quaternion_to_cont6d` writes it; it is rebuilt by Gram-Schmidt. The root's global orientation
//! is not stored.
//!
//! How that becomes a [`Clip`] on the 22-joint SMPL body (hands and the extra 40 points are
//! dropped; positions are turned to Y up with `(x, y, z) -> (x, z, -y)`):
//! - root translation: the pelvis position, every frame;
//! - root rotation: from the pelvis triangle. The frame `F` with X along right hip -> left hip and
//!   Y along pelvis -> spine1 (made orthogonal) is built per frame, and the root rotation is
//!   `F * F_smpl^-1`, with `F_smpl` the same frame of SMPL's neutral rest pose. Exact when the
//!   subject's pelvis has SMPL's neutral proportions, a small constant tilt otherwise;
//! - local rotations of joints 1..=21: from the 6D vectors;
//! - offsets: from the first frame, `offset_j = G_parent^-1 (p_j - p_parent)` with `G` the world
//!   rotations that the root rotation and the 6D rotations give at frame 0, so that the rest pose
//!   is the subject's own T-pose and frame 0 is reproduced exactly.

use std::path::{Path, PathBuf};

use duet_motion::{Clip, Joint, Pose, Skeleton, SourceInfo, UpAxis};
use glam::{Mat3, Quat, Vec3};

use crate::error::DataError;
use crate::npy;
use crate::take::{TAKE_FPS, Take};

/// The SMPL body joints, in SMPL order.
pub const SMPL_JOINTS: [&str; 22] = [
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
];

/// SMPL's kinematic tree (parent of each joint in [`SMPL_JOINTS`]).
pub const SMPL_PARENTS: [Option<usize>; 22] = [
    None,
    Some(0),
    Some(0),
    Some(0),
    Some(1),
    Some(2),
    Some(3),
    Some(4),
    Some(5),
    Some(6),
    Some(7),
    Some(8),
    Some(9),
    Some(9),
    Some(9),
    Some(12),
    Some(13),
    Some(14),
    Some(16),
    Some(17),
    Some(18),
    Some(19),
];

/// SMPL's neutral rest offsets from the pelvis to the left hip, right hip and spine1 (metres,
/// Y up, facing +Z): they fix the root's rest frame `F_smpl`.
pub const SMPL_PELVIS_OFFSETS: [Vec3; 3] = [
    Vec3::new(0.0713, -0.0910, -0.0043),
    Vec3::new(-0.0659, -0.0911, -0.0084),
    Vec3::new(-0.0025, 0.1089, -0.0267),
];

/// Columns per frame.
pub const COLUMNS: usize = 492;
const POSITION_JOINTS: usize = 62;
const BODY: usize = 22;

/// The InterHuman take ids under `base` (the `motions_processed` folder), sorted numerically
/// where they are numbers. A file in one person's folder without its partner is an error.
pub fn take_ids(base: &Path) -> Result<Vec<String>, DataError> {
    let list = |who: &str| -> Result<Vec<String>, DataError> {
        let dir = base.join(who);
        let entries = std::fs::read_dir(&dir).map_err(|source| DataError::Io {
            path: dir.clone(),
            source,
        })?;
        let mut ids: Vec<String> = entries
            .flatten()
            .filter_map(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                name.strip_suffix(".npy").map(str::to_owned)
            })
            .collect();
        ids.sort_by(|x, y| (x.len(), x).cmp(&(y.len(), y)));
        Ok(ids)
    };
    let (one, two) = (list("person1")?, list("person2")?);
    for (have, other, who) in [(&one, &two, "person2"), (&two, &one, "person1")] {
        if let Some(id) = have.iter().find(|id| !other.contains(id)) {
            return Err(DataError::invalid(
                base.join(who).join(format!("{id}.npy")),
                "missing: each InterHuman take needs person1/<id>.npy and person2/<id>.npy",
            ));
        }
    }
    Ok(one)
}

/// Loads take `id` from `base` (the `motions_processed` folder).
pub fn load_take(base: &Path, id: &str) -> Result<Take, DataError> {
    let file = |who: &str| -> PathBuf { base.join(who).join(format!("{id}.npy")) };
    let (pa, pb) = (file("person1"), file("person2"));
    let a = load_clip(&pa)?;
    let b = load_clip(&pb)?;
    Take::new(id, a, b, [&pa, &pb])
}

/// Reads one person's `.npy` file into a clip on the SMPL body.
pub fn load_clip(path: &Path) -> Result<Clip, DataError> {
    let array = npy::read_file(path)?;
    if array.shape.len() != 2 || array.shape[1] != COLUMNS || array.shape[0] == 0 {
        return Err(DataError::invalid(
            path,
            format!("shape {:?} is not T x {COLUMNS} with T >= 1", array.shape),
        ));
    }
    let to_y_up = UpAxis::Z.to_y_up();
    let mut positions = Vec::with_capacity(array.shape[0]);
    let mut locals = Vec::with_capacity(array.shape[0]);
    for (frame, row) in array.data.chunks_exact(COLUMNS).enumerate() {
        if row.iter().any(|v| !v.is_finite()) {
            return Err(DataError::NonFinite {
                path: path.to_owned(),
                frame,
            });
        }
        let p: Vec<Vec3> = (0..BODY)
            .map(|j| to_y_up * Vec3::from_slice(&row[3 * j..3 * j + 3]))
            .collect();
        let rot_base = 3 * POSITION_JOINTS;
        let mut l = vec![Quat::IDENTITY; BODY];
        for (j, slot) in l.iter_mut().enumerate().skip(1) {
            let s = &row[rot_base + 6 * (j - 1)..rot_base + 6 * j];
            *slot =
                from_6d(Vec3::from_slice(&s[..3]), Vec3::from_slice(&s[3..])).ok_or_else(|| {
                    DataError::invalid(
                        path,
                        format!(
                            "frame {frame}: the 6D rotation of {} is degenerate",
                            SMPL_JOINTS[j]
                        ),
                    )
                })?;
        }
        l[0] = root_rotation(&p).ok_or_else(|| {
            DataError::invalid(
                path,
                format!("frame {frame}: the pelvis triangle is degenerate"),
            )
        })?;
        positions.push(p);
        locals.push(l);
    }
    let skeleton = skeleton_from_first_frame(&positions[0], &locals[0])
        .map_err(|e| DataError::invalid(path, e.to_string()))?;
    let poses = positions
        .iter()
        .zip(locals)
        .map(|(p, rotations)| {
            let mut translations: Vec<Vec3> = skeleton.joints().iter().map(|j| j.offset).collect();
            translations[0] = p[0];
            Pose {
                translations,
                rotations,
            }
        })
        .collect();
    Ok(Clip {
        skeleton,
        fps: TAKE_FPS,
        poses,
        source: SourceInfo {
            fps: TAKE_FPS,
            up: UpAxis::Z,
            unit_scale: 1.0,
        },
    })
}

/// A rotation from its first two matrix columns, by Gram-Schmidt; `None` when degenerate.
pub fn from_6d(x: Vec3, y: Vec3) -> Option<Quat> {
    let x = x.try_normalize()?;
    let z = x.cross(y).try_normalize()?;
    let y = z.cross(x);
    let q = Quat::from_mat3(&Mat3::from_cols(x, y, z));
    let len = q.length();
    (len.is_finite() && len > 0.0).then(|| q / len)
}

/// The pelvis frame of a pose: X along right hip -> left hip, Y towards spine1, Z = X x Y.
fn pelvis_frame(left_hip: Vec3, right_hip: Vec3, spine: Vec3) -> Option<Mat3> {
    let x = (left_hip - right_hip).try_normalize()?;
    let y = (spine - x * spine.dot(x)).try_normalize()?;
    Some(Mat3::from_cols(x, y, x.cross(y)))
}

/// The root's world rotation from world positions (see the module doc).
fn root_rotation(p: &[Vec3]) -> Option<Quat> {
    let [lh, rh, sp] = SMPL_PELVIS_OFFSETS;
    let rest = pelvis_frame(lh, rh, sp)?;
    let now = pelvis_frame(p[1] - p[0], p[2] - p[0], p[3] - p[0])?;
    let q = Quat::from_mat3(&(now * rest.transpose()));
    let len = q.length();
    (len.is_finite() && len > 0.0).then(|| q / len)
}

/// The SMPL body with offsets that reproduce the first frame.
fn skeleton_from_first_frame(
    p: &[Vec3],
    locals: &[Quat],
) -> Result<Skeleton, duet_motion::SkeletonError> {
    let mut world = vec![Quat::IDENTITY; BODY];
    let mut joints = Vec::with_capacity(BODY);
    for j in 0..BODY {
        let offset = match SMPL_PARENTS[j] {
            None => {
                world[j] = locals[j];
                p[0]
            }
            Some(parent) => {
                world[j] = world[parent] * locals[j];
                world[parent].conjugate() * (p[j] - p[parent])
            }
        };
        joints.push(Joint::new(SMPL_JOINTS[j], SMPL_PARENTS[j], offset));
    }
    Skeleton::new(joints)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn six_d_round_trips() {
        let q = Quat::from_euler(glam::EulerRot::YXZ, 0.3, -1.2, 2.5);
        let back = from_6d(q * Vec3::X, q * Vec3::Y).unwrap();
        assert!(duet_motion::quat_distance(q, back) < 1e-5);
        assert!(from_6d(Vec3::ZERO, Vec3::Y).is_none());
        assert!(from_6d(Vec3::X, Vec3::X).is_none());
    }

    #[test]
    fn smpl_rest_pelvis_gives_identity_root() {
        let [lh, rh, sp] = SMPL_PELVIS_OFFSETS;
        let mut p = vec![Vec3::ZERO; BODY];
        (p[1], p[2], p[3]) = (lh * 1.2, rh * 1.2, sp * 1.2);
        let q = root_rotation(&p).unwrap();
        assert!(duet_motion::quat_distance(q, Quat::IDENTITY) < 1e-6);
    }
}
