//! Which joints the network sees. A dataset's skeleton often carries joints that hold no motion
//! (CMU never captured fingers or eyes); feeding them to the network would only cost capacity.
//! The full skeleton is kept on the clips for BVH export; the map picks the joints the features
//! are computed on and gives their parents within the reduced set, for the graph convolutions.
//!
//! The map also names body-part roles (hands, feet, head, torso) by joint name, for the
//! interaction statistics and the metrics.

use duet_motion::features::{JointFeature, features_to_pose_reaching, pose_features};
use duet_motion::reach::Limb;
use duet_motion::root::BodyJoints;
use duet_motion::{Clip, Joint, Pose, Skeleton, Transform};
use glam::Vec3;
use serde::{Deserialize, Serialize};

/// The 21 CMU salsa joints that carry motion, in the order the network sees them.
pub const CMU_SALSA_JOINTS: [&str; 21] = [
    "hip", "abdomen", "chest", "neck", "head", "lCollar", "lShldr", "lForeArm", "lHand", "rCollar",
    "rShldr", "rForeArm", "rHand", "lButtock", "lThigh", "lShin", "lFoot", "rButtock", "rThigh",
    "rShin", "rFoot",
];

const HANDS: &[&str] = &[
    "lHand",
    "rHand",
    "LeftHand",
    "RightHand",
    "left_wrist",
    "right_wrist",
];
/// Ankles and toes: both take part in foot contact where a rig has them.
const FEET: &[&str] = &[
    "lFoot",
    "rFoot",
    "LeftFoot",
    "RightFoot",
    "LeftToeBase",
    "RightToeBase",
    "left_ankle",
    "right_ankle",
    "left_foot",
    "right_foot",
];
const HEAD: &[&str] = &["head", "Head"];
const TORSO: &[&str] = &[
    "hip", "abdomen", "chest", "neck", "Hips", "Spine", "Spine1", "Spine2", "Neck", "pelvis",
    "spine1", "spine2", "spine3",
];

/// Body-part roles as indices into the reduced joint set. A rig with unfamiliar names may leave
/// some empty; the statistics that need them then report nothing rather than a wrong number.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct BodyParts {
    pub hands: Vec<usize>,
    pub feet: Vec<usize>,
    pub head: Vec<usize>,
    pub torso: Vec<usize>,
}

/// The joints the network sees.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointMap {
    /// For each reduced joint, its index in the full skeleton.
    pub indices: Vec<usize>,
    pub names: Vec<String>,
    /// Parents within the reduced set: the nearest kept ancestor.
    pub parents: Vec<Option<usize>>,
    /// The root-defining joints, as reduced indices, so roots can be computed from features.
    pub body: BodyJoints,
    pub parts: BodyParts,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum JointMapError {
    #[error("the skeleton has no joint '{0}'")]
    Missing(String),
    #[error("the joint map must start with the skeleton's root '{0}'")]
    RootFirst(String),
    #[error("joint '{0}' is listed before its parent '{1}'")]
    ParentAfterChild(String, String),
    #[error("joint '{0}' is listed twice")]
    Duplicate(String),
    #[error("the reduced joints cannot define a character root: {0}")]
    NoRoot(String),
    #[error("it is not the map of its skeleton: {0}")]
    Inconsistent(String),
}

impl JointMap {
    /// Checks a map read from a file against the skeleton it came with: it must be exactly the
    /// map [`JointMap::from_names`] derives from its names, so every index it holds (into the
    /// skeleton, between its joints, of the body parts) is in range and consistent.
    pub fn check_against(&self, skeleton: &Skeleton) -> Result<(), JointMapError> {
        if self.indices.len() != self.names.len() || self.parents.len() != self.names.len() {
            return Err(JointMapError::Inconsistent(format!(
                "{} indices, {} names, {} parents",
                self.indices.len(),
                self.names.len(),
                self.parents.len()
            )));
        }
        let names: Vec<&str> = self.names.iter().map(String::as_str).collect();
        let derived = Self::from_names(skeleton, &names)?;
        if derived.indices != self.indices {
            return Err(JointMapError::Inconsistent("joint indices differ".into()));
        }
        if derived.parents != self.parents {
            return Err(JointMapError::Inconsistent("parents differ".into()));
        }
        if derived.body != self.body || derived.parts != self.parts {
            return Err(JointMapError::Inconsistent("body joints differ".into()));
        }
        Ok(())
    }

    /// Every joint of the skeleton (the Mixamo rig: all 52).
    pub fn all(skeleton: &Skeleton) -> Result<Self, JointMapError> {
        let names: Vec<&str> = skeleton.joints().iter().map(|j| j.name.as_str()).collect();
        Self::from_names(skeleton, &names)
    }

    /// The 21 CMU salsa joints: no fingers, no eyes.
    pub fn cmu_salsa(skeleton: &Skeleton) -> Result<Self, JointMapError> {
        Self::from_names(skeleton, &CMU_SALSA_JOINTS)
    }

    /// The CMU map when the skeleton has the CMU/Daz names, else every joint.
    pub fn detect(skeleton: &Skeleton) -> Result<Self, JointMapError> {
        if CMU_SALSA_JOINTS.iter().all(|n| skeleton.find(n).is_some()) {
            Self::cmu_salsa(skeleton)
        } else {
            Self::all(skeleton)
        }
    }

    /// The named joints, in this order. The first must be the skeleton's root (it carries the
    /// translation) and every joint must come after its nearest kept ancestor.
    pub fn from_names(skeleton: &Skeleton, names: &[&str]) -> Result<Self, JointMapError> {
        let mut indices = Vec::with_capacity(names.len());
        for name in names {
            let index = skeleton
                .find(name)
                .ok_or_else(|| JointMapError::Missing((*name).to_owned()))?;
            if indices.contains(&index) {
                return Err(JointMapError::Duplicate((*name).to_owned()));
            }
            indices.push(index);
        }
        if indices.first() != Some(&0) {
            return Err(JointMapError::RootFirst(skeleton.joint(0).name.clone()));
        }
        let mut parents = Vec::with_capacity(indices.len());
        for (k, &full) in indices.iter().enumerate() {
            let mut ancestor = skeleton.parent(full);
            let parent = loop {
                match ancestor {
                    None => break None,
                    Some(a) => match indices.iter().position(|&i| i == a) {
                        Some(p) => break Some(p),
                        None => ancestor = skeleton.parent(a),
                    },
                }
            };
            if let Some(p) = parent.filter(|&p| p > k) {
                return Err(JointMapError::ParentAfterChild(
                    names[k].to_owned(),
                    names[p].to_owned(),
                ));
            }
            parents.push(parent);
        }
        let mut map = Self {
            names: indices
                .iter()
                .map(|&i| skeleton.joint(i).name.clone())
                .collect(),
            indices,
            parents,
            body: BodyJoints {
                hips: 0,
                left_hip: 0,
                right_hip: 0,
                left_shoulder: 0,
                right_shoulder: 0,
            },
            parts: BodyParts::default(),
        };
        let reduced = map.reduced_skeleton(skeleton);
        map.body = BodyJoints::find(&reduced).map_err(|e| JointMapError::NoRoot(e.to_string()))?;
        let role = |list: &[&str]| -> Vec<usize> {
            let mut found: Vec<usize> = list.iter().filter_map(|n| reduced.find(n)).collect();
            found.sort_unstable();
            found.dedup();
            found
        };
        map.parts = BodyParts {
            hands: role(HANDS),
            feet: role(FEET),
            head: role(HEAD),
            torso: role(TORSO),
        };
        Ok(map)
    }

    pub fn len(&self) -> usize {
        self.indices.len()
    }

    pub fn is_empty(&self) -> bool {
        self.indices.is_empty()
    }

    /// Whether a skeleton has this map's joints at this map's indices (every clip of a dataset
    /// must, since the network reads joints by position).
    pub fn fits(&self, skeleton: &Skeleton) -> bool {
        self.indices
            .iter()
            .zip(&self.names)
            .all(|(&i, name)| i < skeleton.len() && skeleton.joint(i).name == *name)
    }

    /// The reduced skeleton: kept joints only, each offset spanning the dropped joints between it
    /// and its kept parent. Rest rotations are the identity, so a rest-pose world difference is
    /// also the offset in the parent's frame. No channels beyond the root's rotation: it is for
    /// the network's graph and for roots, not for export (export uses the full skeleton).
    pub fn reduced_skeleton(&self, full: &Skeleton) -> Skeleton {
        let rest = full.world_positions(&full.rest_pose());
        let joints: Vec<Joint> = self
            .indices
            .iter()
            .zip(&self.parents)
            .map(|(&i, parent)| {
                let source = full.joint(i);
                let offset = match parent {
                    Some(p) => rest[i] - rest[self.indices[*p]],
                    None => source.offset,
                };
                Joint {
                    name: source.name.clone(),
                    parent: *parent,
                    offset,
                    channels: source.channels.clone(),
                    end_site: None,
                }
            })
            .collect();
        // The map was validated against this skeleton: parents come first and names are unique.
        Skeleton::new(joints).unwrap_or_else(|_| full.clone())
    }

    /// World-space features of the network's joints for a pose of the full skeleton.
    pub fn features(&self, full: &Skeleton, pose: &Pose) -> Vec<JointFeature> {
        let all = pose_features(full, pose, &Transform::IDENTITY);
        self.indices
            .iter()
            .filter_map(|&i| all.get(i).copied())
            .collect()
    }

    /// [`Self::features`] for every frame of a clip.
    pub fn clip_features(&self, clip: &Clip) -> Vec<Vec<JointFeature>> {
        clip.poses
            .iter()
            .map(|pose| self.features(&clip.skeleton, pose))
            .collect()
    }

    /// A full-skeleton pose from world-space features of the network's joints: those joints'
    /// rotations and the root's position from the features, every other joint (fingers, eyes)
    /// at rest; with `reach_limbs`, the arms and legs turned to reach the features' own hand
    /// and foot positions ([`Self::limbs`]). Features for fewer joints than the map leave the
    /// rest at rest too.
    pub fn full_pose(&self, full: &Skeleton, frame: &[JointFeature], reach_limbs: bool) -> Pose {
        let reduced = self.reduced_skeleton(full);
        let limbs = if reach_limbs {
            self.limbs_of(&reduced)
        } else {
            Vec::new()
        };
        self.full_pose_on(full, &reduced, &limbs, frame)
    }

    /// [`Self::full_pose`] with the reduced skeleton ([`Self::reduced_skeleton`]) and the
    /// limbs to reach (none, or [`Self::limbs`]) made once by the caller, for one frame after
    /// another.
    pub fn full_pose_on(
        &self,
        full: &Skeleton,
        reduced: &Skeleton,
        limbs: &[Limb],
        frame: &[JointFeature],
    ) -> Pose {
        let mut pose = full.rest_pose();
        if frame.len() != self.len() {
            return pose;
        }
        let local = features_to_pose_reaching(reduced, frame, &Transform::IDENTITY, limbs);
        for (r, &i) in self.indices.iter().enumerate() {
            if i >= full.len() {
                continue;
            }
            pose.rotations[i] = local.rotations[r];
            if full.joint(i).has_position_channels() {
                pose.translations[i] = local.translations[r];
            }
        }
        pose
    }

    /// The arms and legs, as limbs of the reduced skeleton drawn to reach their hands' and
    /// feet's own positions: a hand or foot joint whose parent is not one too (an ankle, not
    /// a toe) ends one.
    pub fn limbs(&self, full: &Skeleton) -> Vec<Limb> {
        self.limbs_of(&self.reduced_skeleton(full))
    }

    fn limbs_of(&self, reduced: &Skeleton) -> Vec<Limb> {
        let ends = || self.parts.hands.iter().chain(&self.parts.feet);
        ends()
            .filter(|&&end| !ends().any(|&e| Some(e) == reduced.parent(end)))
            .filter_map(|&end| Limb::ending_at(reduced, end))
            .collect()
    }

    /// World positions of the reduced joints from the full skeleton's positions.
    pub fn select(&self, full_world: &[Vec3]) -> Vec<Vec3> {
        self.indices.iter().map(|&i| full_world[i]).collect()
    }

    /// Each foot joint's height above the floor in the skeleton's rest pose: where the joint sits
    /// when the foot is planted (an ankle is well above the ground). Matches `parts.feet`.
    pub fn planted_heights(&self, skeleton: &Skeleton) -> Vec<f32> {
        let world = skeleton.world_transforms(&skeleton.rest_pose());
        let mut floor = f32::INFINITY;
        for (j, t) in world.iter().enumerate() {
            floor = floor.min(t.translation.y);
            if let Some(end) = skeleton.joint(j).end_site {
                floor = floor.min(t.transform_point(end).y);
            }
        }
        self.parts
            .feet
            .iter()
            .map(|&f| world[self.indices[f]].translation.y - floor)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mixamo_keeps_all_52_with_roles() {
        let s = crate::mixamo::skeleton();
        let map = JointMap::detect(&s).unwrap();
        assert_eq!(map.len(), 52);
        assert_eq!(
            map.parents,
            s.joints().iter().map(|j| j.parent).collect::<Vec<_>>()
        );
        assert_eq!(map.parts.hands.len(), 2);
        assert_eq!(map.parts.feet.len(), 4);
        assert_eq!(map.names[map.parts.head[0]], "Head");
        assert_eq!(map.parts.torso.len(), 5);
        // Toes rest on the floor, ankles 7 cm above it.
        let heights = map.planted_heights(&s);
        let toe = map
            .parts
            .feet
            .iter()
            .position(|&f| map.names[f] == "LeftToeBase")
            .unwrap();
        let ankle = map
            .parts
            .feet
            .iter()
            .position(|&f| map.names[f] == "LeftFoot")
            .unwrap();
        assert!(heights[toe].abs() < 1e-5, "{heights:?}");
        assert!((heights[ankle] - 0.07).abs() < 1e-5, "{heights:?}");
    }

    #[test]
    fn features_and_full_pose_round_trip() {
        let s = crate::mixamo::skeleton();
        let names = [
            "Hips",
            "LeftUpLeg",
            "RightUpLeg",
            "Spine2",
            "LeftArm",
            "RightArm",
        ];
        let map = JointMap::from_names(&s, &names).unwrap();
        let mut pose = s.rest_pose();
        pose.translations[0] += Vec3::new(0.3, 0.0, -1.2);
        pose.rotations[0] = glam::Quat::from_rotation_y(0.7);
        let spine2 = s.find("Spine2").unwrap();
        pose.rotations[spine2] = glam::Quat::from_rotation_x(0.4);
        let features = map.features(&s, &pose);
        assert_eq!(features.len(), names.len());
        let back = map.full_pose(&s, &features, false);
        // The kept joints land where they were; a dropped joint in between (Spine, Spine1) is
        // at rest, so compare world positions of the kept ones only.
        let again = map.features(&s, &back);
        for (a, b) in features.iter().zip(&again) {
            assert!(a.position.distance(b.position) < 1e-4, "{a:?} {b:?}");
        }
        assert!(back.translations[0].distance(pose.translations[0]) < 1e-5);
        // A frame of the wrong length gives the rest pose rather than a panic.
        assert_eq!(map.full_pose(&s, &features[..2], true), s.rest_pose());
    }

    #[test]
    fn arms_and_legs_are_drawn_onto_their_hands_and_feet() {
        let s = crate::mixamo::skeleton();
        let map = JointMap::detect(&s).unwrap();
        let name = |j: usize| map.names[j].as_str();
        let limbs = map.limbs(&s);
        let ends: Vec<&str> = limbs.iter().map(|l| name(l.end)).collect();
        // Ankles end the legs, not toes.
        assert_eq!(ends, ["LeftHand", "RightHand", "LeftFoot", "RightFoot"]);
        let leg = limbs[2];
        assert_eq!(
            (name(leg.upper), name(leg.middle)),
            ("LeftUpLeg", "LeftLeg")
        );

        // A frame whose left ankle and right wrist were predicted away from where the rotations
        // put them: the drawn pose puts them there, bone lengths kept; consistent joints stay.
        let mut pose = s.rest_pose();
        pose.rotations[s.find("LeftUpLeg").unwrap()] = glam::Quat::from_rotation_x(-0.5);
        pose.rotations[s.find("LeftLeg").unwrap()] = glam::Quat::from_rotation_x(0.8);
        pose.rotations[s.find("RightForeArm").unwrap()] = glam::Quat::from_rotation_y(0.9);
        let mut features = map.features(&s, &pose);
        let ankle = map.names.iter().position(|n| n == "LeftFoot").unwrap();
        let wrist = map.names.iter().position(|n| n == "RightHand").unwrap();
        features[ankle].position += Vec3::new(0.04, 0.05, -0.06);
        features[wrist].position += Vec3::new(0.0, -0.1, 0.08);
        let drawn = map.features(&s, &map.full_pose(&s, &features, true));
        for j in [ankle, wrist] {
            let miss = drawn[j].position.distance(features[j].position);
            assert!(miss < 1e-4, "{} missed by {miss}", name(j));
        }
        // Drawn from rotations alone, they stay where the rotations put them.
        let rotations = map.features(&s, &map.full_pose(&s, &features, false));
        assert!(rotations[ankle].position.distance(features[ankle].position) > 0.05);
        let head = map.names.iter().position(|n| n == "Head").unwrap();
        assert!(drawn[head].position.distance(features[head].position) < 1e-4);
        let lengths = |f: &[JointFeature]| -> Vec<f32> {
            (1..f.len())
                .map(|j| f[j].position.distance(f[map.parents[j].unwrap()].position))
                .collect()
        };
        let rest = lengths(&map.features(&s, &pose));
        for (a, b) in lengths(&drawn).iter().zip(&rest) {
            assert!((a - b).abs() < 1e-4, "a bone stretched: {a} against {b}");
        }
    }

    #[test]
    fn dropped_joints_fold_into_the_offsets() {
        let s = crate::mixamo::skeleton();
        let names = [
            "Hips",
            "LeftUpLeg",
            "RightUpLeg",
            "Spine2",
            "LeftArm",
            "RightArm",
            "Head",
        ];
        let map = JointMap::from_names(&s, &names).unwrap();
        // Head's nearest kept ancestor is Spine2 (Neck is dropped), Spine2's is Hips.
        assert_eq!(
            map.parents,
            vec![None, Some(0), Some(0), Some(0), Some(3), Some(3), Some(3)]
        );
        let reduced = map.reduced_skeleton(&s);
        let full = s.world_positions(&s.rest_pose());
        let small = reduced.world_positions(&reduced.rest_pose());
        for (k, &i) in map.indices.iter().enumerate() {
            assert!((full[i] - small[k]).length() < 1e-6, "{}", names[k]);
        }
        assert!(map.fits(&s));
    }

    #[test]
    fn bad_maps_are_refused() {
        let s = crate::mixamo::skeleton();
        assert_eq!(
            JointMap::from_names(&s, &["Hips", "Tail"]),
            Err(JointMapError::Missing("Tail".into()))
        );
        assert!(matches!(
            JointMap::from_names(&s, &["Spine", "Hips"]),
            Err(JointMapError::RootFirst(_))
        ));
        assert!(matches!(
            JointMap::from_names(&s, &["Hips", "LeftForeArm", "LeftArm"]),
            Err(JointMapError::ParentAfterChild(..))
        ));
        assert!(matches!(
            JointMap::from_names(&s, &["Hips", "Spine", "Spine"]),
            Err(JointMapError::Duplicate(_))
        ));
        assert!(matches!(
            JointMap::from_names(&s, &["Hips", "Spine"]),
            Err(JointMapError::NoRoot(_))
        ));
    }
}
