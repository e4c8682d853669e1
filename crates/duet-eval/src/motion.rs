//! The motion of a take as the evaluation sees it: world-space features of the network's joints
//! for both characters, and the positions and global rotations derived from them.

use duet_data::split::{Part, Split};
use duet_data::{JointMap, PairDataset, Take};
use duet_motion::body::BodyModel;
use duet_motion::features::Frame;
use duet_motion::features::{features_to_pose_reaching, pose_features};
use duet_motion::metrics::{MetricError, PositionStats, mpjpe};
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

/// MPJPE in centimetres: the mean over frames, sequences and joints of the distance between
/// each generated joint and its truth, positions in metres (the salsa takes are about 0.66 x
/// metres and are not rescaled, so their centimetres are theirs).
pub fn mpjpe_cm(pred: &[Vec<Vec<Vec3>>], truth: &[Vec<Vec<Vec3>>]) -> Result<f32, MetricError> {
    Ok(100.0 * mpjpe(pred, truth)?)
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mpjpe_is_in_centimetres() {
        // Every joint of both sequences 2 cm off the truth, in some direction.
        let truth: Vec<Vec<Vec<Vec3>>> = (0..2)
            .map(|s| {
                (0..5)
                    .map(|t| {
                        (0..4)
                            .map(|j| Vec3::new(j as f32, 0.9, (s + t) as f32))
                            .collect()
                    })
                    .collect()
            })
            .collect();
        let pred: Vec<Vec<Vec<Vec3>>> = truth
            .iter()
            .map(|seq| {
                seq.iter()
                    .enumerate()
                    .map(|(t, f)| {
                        let dir = Quat::from_rotation_y(t as f32) * Vec3::new(0.6, 0.8, 0.0);
                        f.iter().map(|&p| p + 0.02 * dir).collect()
                    })
                    .collect()
            })
            .collect();
        let cm = mpjpe_cm(&pred, &truth).unwrap();
        assert!((cm - 2.0).abs() < 1e-4, "{cm}");
        assert_eq!(mpjpe_cm(&truth, &truth).unwrap(), 0.0);
    }
}
