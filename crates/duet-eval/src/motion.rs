//! The motion of a take as the evaluation sees it: world-space features of the network's joints
//! for both characters, and the positions and global rotations derived from them.

use duet_data::split::{Part, Split};
use duet_data::{JointMap, PairDataset, Take};
use duet_motion::body::BodyModel;
use duet_motion::features::Frame;
use duet_motion::features::{features_to_pose_reaching, pose_features};
use duet_motion::metrics::{MetricError, PositionStats};
use duet_motion::reach::Limb;
use duet_motion::{Skeleton, Transform};
use glam::{Quat, Vec3};

/// Both characters of one take, frame by frame.
#[derive(Clone, Debug)]
pub struct PairMotion {
    pub id: String,
    pub frames: [Vec<Frame>; 2],
    /// The network joints' skeleton, through which generated frames are re-posed (see
    /// [`repose`]); `None` scores frames as generated.
    pub skeleton: Option<Skeleton>,
    /// The skeleton's arms and legs, drawn to reach their hands' and feet's own positions.
    pub limbs: Vec<Limb>,
    /// Each character's body, capsules on its own full skeleton for the frames' joints (the
    /// joint map's indices into it), what penetration is measured with
    /// ([`crate::penetration`]); `None` leaves penetration unscored.
    pub bodies: Option<[BodyModel; 2]>,
}

impl PairMotion {
    pub fn from_take(take: &Take, map: &JointMap) -> Self {
        let frames = take.clips().map(|clip| map.clip_features(clip));
        Self {
            id: take.id.clone(),
            frames,
            skeleton: Some(map.reduced_skeleton(&take.a.skeleton)),
            limbs: map.limbs(&take.a.skeleton),
            bodies: Some(
                take.clips()
                    .map(|clip| BodyModel::new(&clip.skeleton, &map.indices)),
            ),
        }
    }

    /// Every take of `dataset` in `part` of `split`.
    pub fn of_part(dataset: &PairDataset, split: &Split, part: Part) -> Vec<Self> {
        split
            .part(part)
            .iter()
            .filter_map(|id| dataset.take(id))
            .map(|take| Self::from_take(take, &dataset.joint_map))
            .collect()
    }

    pub fn len(&self) -> usize {
        self.frames[0].len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Joint positions of each frame.
pub fn positions(frames: &[Frame]) -> Vec<Vec<Vec3>> {
    frames
        .iter()
        .map(|f| f.iter().map(|j| j.position).collect())
        .collect()
}

/// Per-joint position statistics of both characters of `motions` (L2P's normalisation; the
/// training takes').
pub fn position_stats(motions: &[PairMotion]) -> Result<PositionStats, MetricError> {
    let sequences: Vec<Vec<Vec<Vec3>>> = motions
        .iter()
        .flat_map(|m| m.frames.iter().map(|f| positions(f)))
        .collect();
    PositionStats::from_sequences(&sequences)
}

/// Global joint rotations of each frame.
pub fn rotations(frames: &[Frame]) -> Vec<Vec<Quat>> {
    frames
        .iter()
        .map(|f| f.iter().map(|j| j.rotation()).collect())
        .collect()
}

pub use duet_nn::infer::mean_distance;

/// Frames as the editor draws them and BVH export writes them: each joint's rotation from its
/// features, the root's position, every bone at the skeleton's length, and each of `limbs`
/// turned to reach its hand's or foot's own position. A network predicts each joint's position
/// on its own, so its raw positions may stretch bones; what a user sees is this.
pub fn repose(skeleton: &Skeleton, limbs: &[Limb], frames: &[Frame]) -> Vec<Frame> {
    frames
        .iter()
        .map(|f| {
            let pose = features_to_pose_reaching(skeleton, f, &Transform::IDENTITY, limbs);
            pose_features(skeleton, &pose, &Transform::IDENTITY)
        })
        .collect()
}
