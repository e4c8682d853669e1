//! The CMU salsa skeleton's live joints. The CMU conversion carries 43 joints, but fingers and
//! eyes were never captured: their channels hold no motion. These 21 are the ones that move.

use duet_motion::{Joint, Pose, Skeleton, SkeletonError};

/// The 21 joints of the CMU salsa files that carry motion, parents first: the joint map's list.
pub use crate::joint_map::CMU_SALSA_JOINTS as SALSA_LIVE_JOINTS;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SubsetError {
    #[error("the skeleton has no joint named '{0}'")]
    Missing(String),
    #[error("joint '{0}' is kept but the root joint and its other ancestors are not")]
    Orphan(String),
    #[error(transparent)]
    Skeleton(#[from] SkeletonError),
}

/// True when `skeleton` has every live joint of the CMU salsa skeleton.
pub fn is_salsa(skeleton: &Skeleton) -> bool {
    SALSA_LIVE_JOINTS.iter().all(|n| skeleton.find(n).is_some())
}

/// The salsa skeleton reduced to its 21 live joints.
pub fn live_skeleton(skeleton: &Skeleton) -> Result<Skeleton, SubsetError> {
    subset(skeleton, &SALSA_LIVE_JOINTS)
}

/// Keeps the named joints (in the skeleton's order), re-parenting each to its nearest kept
/// ancestor; the offsets of dropped joints in between are folded in (BVH rest poses carry no
/// rotation, so offsets add up).
pub fn subset(skeleton: &Skeleton, names: &[&str]) -> Result<Skeleton, SubsetError> {
    let mut keep = vec![false; skeleton.len()];
    for name in names {
        let j = skeleton
            .find(name)
            .ok_or_else(|| SubsetError::Missing((*name).to_owned()))?;
        keep[j] = true;
    }
    let mut new_index = vec![None; skeleton.len()];
    let mut joints: Vec<Joint> = Vec::new();
    for (j, joint) in skeleton.joints().iter().enumerate() {
        if !keep[j] {
            continue;
        }
        let mut offset = joint.offset;
        let mut parent = joint.parent;
        while let Some(p) = parent {
            if keep[p] {
                break;
            }
            offset += skeleton.joint(p).offset;
            parent = skeleton.parent(p);
        }
        let parent = match parent {
            Some(p) => new_index[p],
            None if j == 0 => None,
            None => return Err(SubsetError::Orphan(joint.name.clone())),
        };
        new_index[j] = Some(joints.len());
        joints.push(Joint {
            name: joint.name.clone(),
            parent,
            offset,
            channels: joint.channels.clone(),
            end_site: joint.end_site,
        });
    }
    Ok(Skeleton::new(joints)?)
}

/// A pose of `full` carried onto `reduced`, one of its [`subset`]s: every kept joint ends where
/// it is in `full` (its world rotation and position), whatever the dropped joints between it
/// and its kept parent did.
pub fn subset_pose(full: &Skeleton, reduced: &Skeleton, pose: &Pose) -> Result<Pose, SubsetError> {
    let world = full.world_transforms(pose);
    let index = |j: usize| -> Result<usize, SubsetError> {
        let name = &reduced.joint(j).name;
        full.find(name)
            .ok_or_else(|| SubsetError::Missing(name.clone()))
    };
    let (mut translations, mut rotations) = (Vec::new(), Vec::new());
    for j in 0..reduced.len() {
        let own = world[index(j)?];
        let local = match reduced.parent(j) {
            Some(p) => world[index(p)?].inverse().mul_transform(&own),
            None => own,
        };
        translations.push(local.translation);
        rotations.push(local.rotation);
    }
    Ok(Pose {
        translations,
        rotations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use duet_motion::Channel;
    use glam::Vec3;

    #[test]
    fn dropping_a_middle_joint_folds_its_offset_into_the_child() {
        let joint = |name: &str, parent: Option<usize>, offset: Vec3| Joint {
            name: name.into(),
            parent,
            offset,
            channels: vec![Channel::Zrotation],
            end_site: None,
        };
        let s = Skeleton::new(vec![
            joint("hip", None, Vec3::ZERO),
            joint("middle", Some(0), Vec3::new(0.0, 1.0, 0.0)),
            joint("tip", Some(1), Vec3::new(0.5, 0.0, 0.0)),
            joint("eye", Some(2), Vec3::X),
        ])
        .unwrap();
        let reduced = subset(&s, &["hip", "tip"]).unwrap();
        assert_eq!(reduced.len(), 2);
        assert_eq!(reduced.parent(1), Some(0));
        assert_eq!(reduced.joint(1).offset, Vec3::new(0.5, 1.0, 0.0));
        let rest = |s: &Skeleton, name| s.world_positions(&s.rest_pose())[s.find(name).unwrap()];
        assert_eq!(rest(&reduced, "tip"), rest(&s, "tip"));
        assert_eq!(
            subset(&s, &["hip", "nose"]),
            Err(SubsetError::Missing("nose".into()))
        );
        assert!(matches!(
            subset(&s, &["tip", "eye"]),
            Err(SubsetError::Orphan(_))
        ));
        // A pose that turns the dropped joint: the kept ones end where they are in the full one.
        let mut pose = s.rest_pose();
        pose.rotations[0] = glam::Quat::from_rotation_y(0.4);
        pose.rotations[1] = glam::Quat::from_rotation_z(0.9);
        pose.rotations[2] = glam::Quat::from_rotation_x(-0.3);
        pose.translations[0] = Vec3::new(1.0, 0.5, -2.0);
        let carried = subset_pose(&s, &reduced, &pose).unwrap();
        let (a, b) = (
            s.world_transforms(&pose),
            reduced.world_transforms(&carried),
        );
        for (name, k) in [("hip", 0), ("tip", 1)] {
            let j = s.find(name).unwrap();
            assert!(a[j].translation.distance(b[k].translation) < 1e-5, "{name}");
            assert!(a[j].rotation.angle_between(b[k].rotation) < 1e-4, "{name}");
        }
    }
}
