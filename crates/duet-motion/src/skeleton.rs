//! Skeletons: joint names, the parent tree, rest offsets and the channel layout a file animates.

use std::collections::HashMap;

use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};

use crate::pose::Pose;
use crate::transform::Transform;

/// One animated degree of freedom of a joint, as BVH names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Channel {
    Xposition,
    Yposition,
    Zposition,
    Xrotation,
    Yrotation,
    Zrotation,
}

impl Channel {
    /// Parses a BVH channel name; BVH files in the wild differ in case, so this ignores it.
    pub fn parse(name: &str) -> Option<Self> {
        match name.to_ascii_lowercase().as_str() {
            "xposition" => Some(Self::Xposition),
            "yposition" => Some(Self::Yposition),
            "zposition" => Some(Self::Zposition),
            "xrotation" => Some(Self::Xrotation),
            "yrotation" => Some(Self::Yrotation),
            "zrotation" => Some(Self::Zrotation),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Xposition => "Xposition",
            Self::Yposition => "Yposition",
            Self::Zposition => "Zposition",
            Self::Xrotation => "Xrotation",
            Self::Yrotation => "Yrotation",
            Self::Zrotation => "Zrotation",
        }
    }

    pub fn is_rotation(self) -> bool {
        matches!(self, Self::Xrotation | Self::Yrotation | Self::Zrotation)
    }

    /// 0, 1 or 2 for the X, Y or Z axis.
    pub fn axis_index(self) -> usize {
        match self {
            Self::Xposition | Self::Xrotation => 0,
            Self::Yposition | Self::Yrotation => 1,
            Self::Zposition | Self::Zrotation => 2,
        }
    }
}

/// A joint of a skeleton. `offset` is the rest translation from the parent, in the parent's frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Joint {
    pub name: String,
    pub parent: Option<usize>,
    pub offset: Vec3,
    /// The channels a BVH file animates, in file order. Kept so that a file writes back with the
    /// layout it was read with.
    pub channels: Vec<Channel>,
    /// The BVH `End Site` offset, if the joint has one (it marks the tip of a leaf bone).
    pub end_site: Option<Vec3>,
}

impl Joint {
    /// A joint with the common channel layout: a root (no parent) moves and turns
    /// (`Xposition Yposition Zposition Zrotation Xrotation Yrotation`), every other joint turns
    /// (`Zrotation Xrotation Yrotation`), the order Mixamo and CMU files use. No End Site.
    pub fn new(name: impl Into<String>, parent: Option<usize>, offset: Vec3) -> Self {
        let rotations = [Channel::Zrotation, Channel::Xrotation, Channel::Yrotation];
        let channels = match parent {
            None => [Channel::Xposition, Channel::Yposition, Channel::Zposition]
                .into_iter()
                .chain(rotations)
                .collect(),
            Some(_) => rotations.to_vec(),
        };
        Self {
            name: name.into(),
            parent,
            offset,
            channels,
            end_site: None,
        }
    }

    pub fn has_position_channels(&self) -> bool {
        self.channels.iter().any(|c| !c.is_rotation())
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SkeletonError {
    #[error("a skeleton needs at least one joint")]
    Empty,
    #[error("joint {index} ('{name}') must have its parent before it; only joint 0 is the root")]
    BadParent { index: usize, name: String },
    #[error("joint name '{0}' appears more than once")]
    DuplicateName(String),
    #[error("joint '{0}' has a non-finite offset")]
    NonFiniteOffset(String),
}

/// A tree of joints stored parents-first (joint 0 is the root), so that forward kinematics is a
/// single pass.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Vec<Joint>", into = "Vec<Joint>")]
pub struct Skeleton {
    joints: Vec<Joint>,
    by_name: HashMap<String, usize>,
}

impl TryFrom<Vec<Joint>> for Skeleton {
    type Error = SkeletonError;
    fn try_from(joints: Vec<Joint>) -> Result<Self, SkeletonError> {
        Self::new(joints)
    }
}

impl From<Skeleton> for Vec<Joint> {
    fn from(skeleton: Skeleton) -> Self {
        skeleton.joints
    }
}

impl Skeleton {
    pub fn new(joints: Vec<Joint>) -> Result<Self, SkeletonError> {
        if joints.is_empty() {
            return Err(SkeletonError::Empty);
        }
        let mut by_name = HashMap::with_capacity(joints.len());
        for (index, joint) in joints.iter().enumerate() {
            let parent_ok = match joint.parent {
                None => index == 0,
                Some(p) => p < index,
            };
            if !parent_ok {
                return Err(SkeletonError::BadParent {
                    index,
                    name: joint.name.clone(),
                });
            }
            if !joint.offset.is_finite() || !joint.end_site.unwrap_or(Vec3::ZERO).is_finite() {
                return Err(SkeletonError::NonFiniteOffset(joint.name.clone()));
            }
            if by_name.insert(joint.name.clone(), index).is_some() {
                return Err(SkeletonError::DuplicateName(joint.name.clone()));
            }
        }
        Ok(Self { joints, by_name })
    }

    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    pub fn len(&self) -> usize {
        self.joints.len()
    }

    pub fn is_empty(&self) -> bool {
        self.joints.is_empty()
    }

    pub fn joint(&self, index: usize) -> &Joint {
        &self.joints[index]
    }

    pub fn parent(&self, index: usize) -> Option<usize> {
        self.joints[index].parent
    }

    /// Index of the joint with this name. A `mixamorig:`-style namespace prefix on either side is
    /// ignored, so "Hips" finds "mixamorig:Hips".
    pub fn find(&self, name: &str) -> Option<usize> {
        if let Some(&i) = self.by_name.get(name) {
            return Some(i);
        }
        let bare = strip_namespace(name);
        self.joints
            .iter()
            .position(|j| strip_namespace(&j.name) == bare)
    }

    /// The first of `names` that the skeleton has.
    pub fn find_any(&self, names: &[&str]) -> Option<usize> {
        names.iter().find_map(|n| self.find(n))
    }

    /// Total number of BVH channels over all joints.
    pub fn channel_count(&self) -> usize {
        self.joints.iter().map(|j| j.channels.len()).sum()
    }

    /// The rest pose: every joint at its offset, no rotation.
    pub fn rest_pose(&self) -> Pose {
        Pose {
            translations: self.joints.iter().map(|j| j.offset).collect(),
            rotations: vec![Quat::IDENTITY; self.joints.len()],
        }
    }

    /// World transforms of every joint for a pose (forward kinematics).
    pub fn world_transforms(&self, pose: &Pose) -> Vec<Transform> {
        let mut world: Vec<Transform> = Vec::with_capacity(self.joints.len());
        for (j, joint) in self.joints.iter().enumerate() {
            let local = Transform::new(pose.rotations[j], pose.translations[j]);
            let global = match joint.parent {
                Some(p) => world[p] * local,
                None => local,
            };
            world.push(global);
        }
        world
    }

    /// World positions of every joint for a pose.
    pub fn world_positions(&self, pose: &Pose) -> Vec<Vec3> {
        self.world_transforms(pose)
            .into_iter()
            .map(|t| t.translation)
            .collect()
    }

    /// Height of the rest pose: the vertical extent of all joints and end sites (Y up).
    pub fn rest_height(&self) -> f32 {
        let world = self.world_transforms(&self.rest_pose());
        let mut lo = f32::INFINITY;
        let mut hi = f32::NEG_INFINITY;
        for (j, t) in world.iter().enumerate() {
            let mut points = vec![t.translation];
            if let Some(end) = self.joints[j].end_site {
                points.push(t.transform_point(end));
            }
            for p in points {
                lo = lo.min(p.y);
                hi = hi.max(p.y);
            }
        }
        (hi - lo).max(0.0)
    }

    /// Multiplies every offset by `factor` (a change of unit).
    pub fn scale(&mut self, factor: f32) {
        for joint in &mut self.joints {
            joint.offset *= factor;
            if let Some(end) = &mut joint.end_site {
                *end *= factor;
            }
        }
    }

    /// Changes the basis of every offset: `offset' = basis * offset` (an axis conversion).
    pub fn rotate_basis(&mut self, basis: Quat) {
        for joint in &mut self.joints {
            joint.offset = basis * joint.offset;
            if let Some(end) = &mut joint.end_site {
                *end = basis * *end;
            }
        }
    }

    /// For each joint, the index of its left/right counterpart (itself for centre joints).
    ///
    /// Names pair by the patterns of the common rigs: Mixamo `LeftArm`/`RightArm` (with or
    /// without a `mixamorig:` prefix), `leftEye`/`rightEye`, CMU `lShldr`/`rShldr` (a lower-case
    /// `l` or `r` before an upper-case letter) and suffixes `_L`/`_R`, `.L`/`.R`.
    pub fn mirror_map(&self) -> Vec<usize> {
        (0..self.joints.len())
            .map(|j| {
                mirrored_name(&self.joints[j].name)
                    .and_then(|other| self.by_name.get(&other).copied())
                    .unwrap_or(j)
            })
            .collect()
    }
}

fn strip_namespace(name: &str) -> &str {
    name.rsplit(':').next().unwrap_or(name)
}

/// The name of the joint on the other side of the body, if `name` follows a left/right pattern.
pub fn mirrored_name(name: &str) -> Option<String> {
    let (prefix, bare) = match name.rfind(':') {
        Some(i) => name.split_at(i + 1),
        None => ("", name),
    };
    let swap = |s: &str| -> Option<String> {
        const PREFIXES: [(&str, &str); 4] = [
            ("Left", "Right"),
            ("Right", "Left"),
            ("left", "right"),
            ("right", "left"),
        ];
        for (from, to) in PREFIXES {
            if let Some(rest) = s.strip_prefix(from) {
                return Some(format!("{to}{rest}"));
            }
        }
        const SUFFIXES: [(&str, &str); 6] = [
            ("_L", "_R"),
            ("_R", "_L"),
            (".L", ".R"),
            (".R", ".L"),
            ("_l", "_r"),
            ("_r", "_l"),
        ];
        for (from, to) in SUFFIXES {
            if let Some(rest) = s.strip_suffix(from) {
                return Some(format!("{rest}{to}"));
            }
        }
        // CMU/Daz style: `lShldr`, `rThigh`.
        let mut chars = s.chars();
        let first = chars.next()?;
        let second = chars.next()?;
        if second.is_ascii_uppercase() {
            let other = match first {
                'l' => 'r',
                'r' => 'l',
                'L' => 'R',
                'R' => 'L',
                _ => return None,
            };
            return Some(format!("{other}{}", &s[1..]));
        }
        None
    };
    swap(bare).map(|b| format!("{prefix}{b}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn joint(name: &str, parent: Option<usize>, offset: Vec3) -> Joint {
        Joint {
            name: name.into(),
            parent,
            offset,
            channels: vec![Channel::Zrotation, Channel::Xrotation, Channel::Yrotation],
            end_site: None,
        }
    }

    #[test]
    fn mirrored_names_follow_rig_patterns() {
        assert_eq!(mirrored_name("LeftArm").as_deref(), Some("RightArm"));
        assert_eq!(
            mirrored_name("mixamorig:RightHandIndex1").as_deref(),
            Some("mixamorig:LeftHandIndex1")
        );
        assert_eq!(mirrored_name("lShldr").as_deref(), Some("rShldr"));
        assert_eq!(mirrored_name("rButtock").as_deref(), Some("lButtock"));
        assert_eq!(mirrored_name("leftEye").as_deref(), Some("rightEye"));
        assert_eq!(mirrored_name("hand_L").as_deref(), Some("hand_R"));
        assert_eq!(mirrored_name("hip"), None);
        assert_eq!(mirrored_name("Hips"), None);
        assert_eq!(mirrored_name("neck"), None);
        assert_eq!(mirrored_name("Spine1"), None);
    }

    #[test]
    fn rejects_bad_trees() {
        assert_eq!(Skeleton::new(vec![]), Err(SkeletonError::Empty));
        let bad = vec![
            joint("a", None, Vec3::ZERO),
            joint("b", Some(2), Vec3::X),
            joint("c", Some(0), Vec3::X),
        ];
        assert!(matches!(
            Skeleton::new(bad),
            Err(SkeletonError::BadParent { index: 1, .. })
        ));
        let dup = vec![joint("a", None, Vec3::ZERO), joint("a", Some(0), Vec3::X)];
        assert!(matches!(
            Skeleton::new(dup),
            Err(SkeletonError::DuplicateName(_))
        ));
        let nan = vec![joint("a", None, Vec3::ZERO), joint("b", Some(0), Vec3::NAN)];
        assert!(matches!(
            Skeleton::new(nan),
            Err(SkeletonError::NonFiniteOffset(_))
        ));
    }

    #[test]
    fn forward_kinematics_chains_rotations() {
        let s = Skeleton::new(vec![
            joint("root", None, Vec3::ZERO),
            joint("a", Some(0), Vec3::X),
            joint("b", Some(1), Vec3::X),
        ])
        .unwrap();
        let mut pose = s.rest_pose();
        // Turning the root 90 degrees about Y sends +X to -Z.
        pose.rotations[0] = Quat::from_rotation_y(std::f32::consts::FRAC_PI_2);
        let p = s.world_positions(&pose);
        assert!((p[2] - Vec3::new(0.0, 0.0, -2.0)).length() < 1e-6);
        assert_eq!(s.find("mixamorig:a"), Some(1));
        assert_eq!(s.mirror_map(), vec![0, 1, 2]);
    }
}
