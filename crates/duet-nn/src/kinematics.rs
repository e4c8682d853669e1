//! Forward kinematics on tensors, differentiable: joint positions as the editor draws them from
//! the network's features. Each joint's rotation is rebuilt from its forward and up vectors by
//! Gram-Schmidt (as [`duet_motion::features::JointFeature::rotation`] does), and every bone
//! hangs at the skeleton's length from its parent's rotation; only joints with position channels
//! (the root) take their position from the features. A loss on these positions sees what a user
//! sees: a hip rotation error swings the whole body, a stretched bone costs nothing.

use candle_core::{D, Device, Result, Tensor};
use duet_motion::Skeleton;

/// The skeleton of the network's joints as constant tensors.
#[derive(Debug, Clone)]
pub struct DrawnSkeleton {
    /// (1, 1, J, 1) each: the offset of every joint from its parent, in the parent's frame
    /// (zero for anchored joints).
    offset: [Tensor; 3],
    /// (J): the parent of every joint (anchored joints point at themselves).
    parents: Tensor,
    /// (J): the nearest anchored ancestor-or-self of every joint.
    anchors: Tensor,
    /// (J, J): `path[j][k]` is 1 when bone k lies between j's anchor and j.
    path: Tensor,
    joints: usize,
    /// Limbs drawn onto their own predicted positions, as `duet_motion::reach` draws them.
    reach: Option<Reach>,
}

/// The limbs of a [`DrawnSkeleton`] that reaches, as constant tensors.
#[derive(Debug, Clone)]
struct Reach {
    limbs: Vec<duet_motion::reach::Limb>,
    /// Per limb: the upper and lower bone's lengths.
    lengths: Vec<(f64, f64)>,
    /// (J, 2L): column 2l moves limb l's middle joint, column 2l + 1 its end and everything
    /// below it.
    moves: Tensor,
}

/// Smallest length a forward or up vector is divided by.
const EPS: f64 = 1e-6;

impl DrawnSkeleton {
    /// The skeleton whose joints are the network's, in order (a joint map's reduced skeleton).
    pub fn new(skeleton: &Skeleton, device: &Device) -> Result<Self> {
        let joints = skeleton.joints();
        let n = joints.len();
        let anchored: Vec<bool> = joints
            .iter()
            .map(|j| j.parent.is_none() || j.has_position_channels())
            .collect();
        let parents: Vec<u32> = joints
            .iter()
            .enumerate()
            .map(|(i, j)| match j.parent {
                Some(p) if !anchored[i] => p as u32,
                _ => i as u32,
            })
            .collect();
        let mut anchors = vec![0u32; n];
        let mut path = vec![0f32; n * n];
        for i in 0..n {
            // Walk up to the anchor; parents come before children in a skeleton.
            let mut k = i;
            while !anchored[k] {
                path[i * n + k] = 1.0;
                k = parents[k] as usize;
            }
            anchors[i] = k as u32;
        }
        let axis = |a: usize| -> Result<Tensor> {
            let v: Vec<f32> = joints
                .iter()
                .enumerate()
                .map(|(i, j)| if anchored[i] { 0.0 } else { j.offset[a] })
                .collect();
            Tensor::from_vec(v, (1, 1, n, 1), device)
        };
        Ok(Self {
            offset: [axis(0)?, axis(1)?, axis(2)?],
            parents: Tensor::from_vec(parents, n, device)?,
            anchors: Tensor::from_vec(anchors, n, device)?,
            path: Tensor::from_vec(path, (n, n), device)?,
            joints: n,
            reach: None,
        })
    }

    /// The same skeleton with `limbs` drawn onto their own predicted positions (see
    /// [`duet_motion::reach::reach`]): the end on its own position, the middle joint as near
    /// its own as the bone lengths allow. Limbs that do not fit the skeleton are left out.
    pub fn reaching(
        mut self,
        skeleton: &Skeleton,
        limbs: &[duet_motion::reach::Limb],
    ) -> Result<Self> {
        let n = self.joints;
        let limbs: Vec<_> = limbs
            .iter()
            .copied()
            .filter(|l| l.end < n && skeleton.parent(l.end) == Some(l.middle))
            .filter(|l| skeleton.parent(l.middle) == Some(l.upper))
            .collect();
        if limbs.is_empty() {
            self.reach = None;
            return Ok(self);
        }
        let below = |end: usize, j: usize| {
            let mut k = Some(j);
            while let Some(i) = k {
                if i == end {
                    return true;
                }
                k = skeleton.parent(i);
            }
            false
        };
        let columns = 2 * limbs.len();
        let mut moves = vec![0f32; n * columns];
        for (l, limb) in limbs.iter().enumerate() {
            moves[limb.middle * columns + 2 * l] = 1.0;
            for j in 0..n {
                if below(limb.end, j) {
                    moves[j * columns + 2 * l + 1] = 1.0;
                }
            }
        }
        let length = |j: usize| f64::from(skeleton.joint(j).offset.length());
        self.reach = Some(Reach {
            lengths: limbs
                .iter()
                .map(|l| (length(l.middle), length(l.end)))
                .collect(),
            limbs,
            moves: Tensor::from_vec(moves, (n, columns), self.path.device())?,
        });
        Ok(self)
    }

    pub fn joints(&self) -> usize {
        self.joints
    }

    /// Drawn joint positions (N, T, J, 3) of absolute features (N, T, J, 9) in any frame.
    /// Works in the dtype of `features` (f64 for gradient checks).
    pub fn positions(&self, features: &Tensor) -> Result<Tensor> {
        let dtype = features.dtype();
        features.dims4()?; // (N, T, J, 9), or an error
        let unit = |v: &Tensor| -> Result<Tensor> {
            let length = (v.sqr()?.sum_keepdim(D::Minus1)? + EPS)?.sqrt()?;
            v.broadcast_div(&length)
        };
        let forward = unit(&features.narrow(3, 3, 3)?)?;
        let up = features.narrow(3, 6, 3)?;
        let along = (&up * &forward)?.sum_keepdim(D::Minus1)?;
        let up = unit(&(up - forward.broadcast_mul(&along)?)?)?;
        let side = cross(&up, &forward)?;
        // The parent's axes, and the bone each joint hangs on: R_parent * offset.
        let parent = |v: &Tensor| v.contiguous()?.index_select(&self.parents, 2);
        let o = |a: usize| self.offset[a].to_dtype(dtype);
        let bones = ((parent(&side)?.broadcast_mul(&o(0)?)?
            + parent(&up)?.broadcast_mul(&o(1)?)?)?
            + parent(&forward)?.broadcast_mul(&o(2)?)?)?;
        // Sum the bones from each joint's anchor: one (J x J) product over all frames.
        let summed = spread(&self.path.to_dtype(dtype)?, &bones)?;
        let anchors = features
            .narrow(3, 0, 3)?
            .contiguous()?
            .index_select(&self.anchors, 2)?;
        let drawn = (anchors + summed)?;
        match &self.reach {
            Some(reach) => reach.apply(&drawn, &features.narrow(3, 0, 3)?),
            None => Ok(drawn),
        }
    }
}

impl Reach {
    /// `drawn` (N, T, J, 3) with each limb's middle joint and end (and what hangs below it)
    /// moved to where reaching its own `predicted` positions (N, T, J, 3) puts them.
    fn apply(&self, drawn: &Tensor, predicted: &Tensor) -> Result<Tensor> {
        let dtype = drawn.dtype();
        let joint = |x: &Tensor, i: usize| x.narrow(2, i, 1);
        let dot = |a: &Tensor, b: &Tensor| (a * b)?.sum_keepdim(D::Minus1);
        let eps = 1e-9;
        let mut shifts = Vec::with_capacity(2 * self.limbs.len());
        for (limb, &(l1, l2)) in self.limbs.iter().zip(&self.lengths) {
            let root = joint(drawn, limb.upper)?;
            let to_target = (joint(predicted, limb.end)? - &root)?;
            let distance = (dot(&to_target, &to_target)? + eps)?.sqrt()?;
            let dir = to_target.broadcast_div(&distance)?;
            let d = distance.clamp((l1 - l2).abs() + 1e-6, l1 + l2)?;
            // The middle joint's side of the line: toward its own predicted position.
            let toward = (joint(predicted, limb.middle)? - &root)?;
            let off_line = (&toward - dir.broadcast_mul(&dot(&toward, &dir)?)?)?;
            let side = off_line.broadcast_div(&(dot(&off_line, &off_line)? + eps)?.sqrt()?)?;
            let along = ((d.sqr()? + (l1 * l1 - l2 * l2))? / (&d * 2.0)?)?;
            let across = ((along.sqr()?.neg()? + l1 * l1)?.relu()? + eps)?.sqrt()?;
            let middle = ((&root + dir.broadcast_mul(&along)?)? + side.broadcast_mul(&across)?)?;
            let end = (&root + dir.broadcast_mul(&d)?)?;
            shifts.push((middle - joint(drawn, limb.middle)?)?);
            shifts.push((end - joint(drawn, limb.end)?)?);
        }
        // (N, T, 2L, 3) spread over the joints they move: one (J x 2L) product.
        drawn + spread(&self.moves.to_dtype(dtype)?, &Tensor::cat(&shifts, 2)?)?
    }
}

/// `matrix` (J, K) applied along the joint axis of `x` (N, T, K, 3): (N, T, J, 3), every frame
/// and axis in one product.
fn spread(matrix: &Tensor, x: &Tensor) -> Result<Tensor> {
    let (n, t, k, _) = x.dims4()?;
    let j = matrix.dim(0)?;
    matrix
        .matmul(&x.permute((2, 0, 1, 3))?.reshape((k, n * t * 3))?)?
        .reshape((j, n, t, 3))?
        .permute((1, 2, 0, 3))
}

/// Cross product along the last axis (length 3).
fn cross(a: &Tensor, b: &Tensor) -> Result<Tensor> {
    let c = |t: &Tensor, i: usize| t.narrow(D::Minus1, i, 1);
    let (ax, ay, az) = (c(a, 0)?, c(a, 1)?, c(a, 2)?);
    let (bx, by, bz) = (c(b, 0)?, c(b, 1)?, c(b, 2)?);
    Tensor::cat(
        &[
            ((&ay * &bz)? - (&az * &by)?)?,
            ((&az * &bx)? - (&ax * &bz)?)?,
            ((&ax * &by)? - (&ay * &bx)?)?,
        ],
        D::Minus1,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{DType, Var};
    use duet_motion::features::{JointFeature, pose_features};
    use duet_motion::skeleton::{Channel, Joint};
    use duet_motion::{Pose, Transform};
    use glam::{Quat, Vec3};

    fn chain() -> Skeleton {
        use Channel::*;
        let joint = |name: &str, parent, offset: Vec3| Joint {
            name: name.into(),
            parent,
            offset,
            channels: if parent.is_none() {
                vec![
                    Xposition, Yposition, Zposition, Zrotation, Xrotation, Yrotation,
                ]
            } else {
                vec![Zrotation, Xrotation, Yrotation]
            },
            end_site: None,
        };
        Skeleton::new(vec![
            joint("hips", None, Vec3::ZERO),
            joint("spine", Some(0), Vec3::new(0.0, 0.3, 0.0)),
            joint("arm", Some(1), Vec3::new(0.2, 0.1, 0.0)),
            joint("hand", Some(2), Vec3::new(0.3, 0.0, 0.05)),
            joint("leg", Some(0), Vec3::new(-0.1, -0.4, 0.0)),
        ])
        .unwrap_or_else(|e| panic!("{e}"))
    }

    fn posed(s: &Skeleton) -> Pose {
        let mut pose = s.rest_pose();
        pose.translations[0] = Vec3::new(0.4, 0.9, -1.0);
        pose.rotations[0] = Quat::from_rotation_y(0.8);
        pose.rotations[1] = Quat::from_rotation_x(0.4);
        pose.rotations[2] = Quat::from_euler(glam::EulerRot::YXZ, 0.3, -0.6, 1.1);
        pose.rotations[3] = Quat::from_rotation_z(-0.7);
        pose.rotations[4] = Quat::from_rotation_x(-0.9);
        pose
    }

    fn features_tensor(s: &Skeleton, pose: &Pose, dtype: DType) -> Tensor {
        to_tensor(&pose_features(s, pose, &Transform::IDENTITY), dtype)
    }

    /// One frame of features as a (1, 1, J, 9) tensor.
    fn to_tensor(features: &[JointFeature], dtype: DType) -> Tensor {
        let f: Vec<f32> = features.iter().flat_map(|f| f.to_array()).collect();
        Tensor::from_vec(f, (1, 1, features.len(), 9), &Device::Cpu)
            .and_then(|t| t.to_dtype(dtype))
            .unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn matches_the_skeletons_own_forward_kinematics() {
        let s = chain();
        let pose = posed(&s);
        let drawn = DrawnSkeleton::new(&s, &Device::Cpu).unwrap_or_else(|e| panic!("{e}"));
        // Stretch every non-root position channel: drawing ignores them.
        let x = features_tensor(&s, &pose, DType::F32);
        let stretch = Tensor::from_vec(
            (0..s.len() * 9)
                .map(|i| if i >= 9 && i % 9 < 3 { 0.5 } else { 0.0 })
                .collect::<Vec<f32>>(),
            (1, 1, s.len(), 9),
            &Device::Cpu,
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let x = (x + stretch).unwrap_or_else(|e| panic!("{e}"));
        let got: Vec<f32> = drawn
            .positions(&x)
            .and_then(|p| p.flatten_all())
            .and_then(|p| p.to_vec1())
            .unwrap_or_else(|e| panic!("{e}"));
        for (j, p) in s.world_positions(&pose).iter().enumerate() {
            let q = Vec3::new(got[j * 3], got[j * 3 + 1], got[j * 3 + 2]);
            assert!(p.distance(q) < 1e-5, "joint {j}: {p} vs {q}");
        }
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let s = chain();
        let drawn = DrawnSkeleton::new(&s, &Device::Cpu).unwrap_or_else(|e| panic!("{e}"));
        check_gradient(&s, &drawn, &features_tensor(&s, &posed(&s), DType::F64));
    }

    #[test]
    fn reaching_gradient_matches_finite_differences() {
        let case = reaching_case();
        check_gradient(
            &case.skeleton,
            &case.drawn,
            &to_tensor(&case.features, DType::F64),
        );
    }

    fn check_gradient(s: &Skeleton, drawn: &DrawnSkeleton, features: &Tensor) {
        // Skewed, unnormalised vectors, as a network predicts them.
        let base = (features
            + Tensor::randn(0f64, 0.1, (1, 1, s.len(), 9), &Device::Cpu)
                .unwrap_or_else(|e| panic!("{e}")))
        .unwrap_or_else(|e| panic!("{e}"));
        let target = Tensor::randn(0f64, 1.0, (1, 1, s.len(), 3), &Device::Cpu)
            .unwrap_or_else(|e| panic!("{e}"));
        let loss =
            |x: &Tensor| -> Result<Tensor> { (drawn.positions(x)? - &target)?.sqr()?.sum_all() };
        let var = Var::from_tensor(&base).unwrap_or_else(|e| panic!("{e}"));
        let grads = loss(var.as_tensor())
            .and_then(|l| l.backward())
            .unwrap_or_else(|e| panic!("{e}"));
        let analytic: Vec<f64> = grads
            .get(var.as_tensor())
            .map(|g| g.flatten_all().and_then(|g| g.to_vec1()))
            .unwrap_or_else(|| panic!("no gradient"))
            .unwrap_or_else(|e| panic!("{e}"));
        let values: Vec<f64> = base
            .flatten_all()
            .and_then(|b| b.to_vec1())
            .unwrap_or_else(|e| panic!("{e}"));
        let h = 1e-6;
        let at = |v: &[f64]| -> f64 {
            let t = Tensor::from_vec(v.to_vec(), (1, 1, s.len(), 9), &Device::Cpu)
                .unwrap_or_else(|e| panic!("{e}"));
            loss(&t)
                .and_then(|l| l.to_scalar::<f64>())
                .unwrap_or_else(|e| panic!("{e}"))
        };
        let mut largest = 0f64;
        for i in 0..values.len() {
            let (mut plus, mut minus) = (values.clone(), values.clone());
            plus[i] += h;
            minus[i] -= h;
            let numeric = (at(&plus) - at(&minus)) / (2.0 * h);
            largest = largest.max(numeric.abs());
            assert!(
                (numeric - analytic[i]).abs() < 1e-5 * (1.0 + numeric.abs()),
                "channel {i}: finite differences {numeric}, backward {}",
                analytic[i]
            );
        }
        // The check means something only if the loss depends on the rotations.
        assert!(largest > 1e-2, "{largest}");
    }

    /// The chain's arm as a limb (spine, arm, hand), its drawn skeleton reaching it, and features
    /// whose arm and hand were predicted away from where the rotations put them.
    struct ReachingCase {
        skeleton: Skeleton,
        limbs: Vec<duet_motion::reach::Limb>,
        drawn: DrawnSkeleton,
        features: Vec<JointFeature>,
    }

    fn reaching_case() -> ReachingCase {
        let s = chain();
        let limbs =
            vec![duet_motion::reach::Limb::ending_at(&s, 3).unwrap_or_else(|| panic!("no limb"))];
        let mut features = pose_features(&s, &posed(&s), &Transform::IDENTITY);
        features[3].position += Vec3::new(-0.05, 0.04, 0.06);
        features[2].position += Vec3::new(0.0, 0.05, -0.02);
        let drawn = DrawnSkeleton::new(&s, &Device::Cpu)
            .and_then(|d| d.reaching(&s, &limbs))
            .unwrap_or_else(|e| panic!("{e}"));
        ReachingCase {
            skeleton: s,
            limbs,
            drawn,
            features,
        }
    }

    #[test]
    fn reaching_matches_the_drawing_of_duet_motion() {
        let ReachingCase {
            skeleton: s,
            limbs,
            drawn,
            features,
        } = reaching_case();
        let got: Vec<f32> = drawn
            .positions(&to_tensor(&features, DType::F32))
            .and_then(|p| p.flatten_all())
            .and_then(|p| p.to_vec1())
            .unwrap_or_else(|e| panic!("{e}"));
        let pose = duet_motion::features::features_to_pose_reaching(
            &s,
            &features,
            &Transform::IDENTITY,
            &limbs,
        );
        for (j, p) in s.world_positions(&pose).iter().enumerate() {
            let q = Vec3::new(got[j * 3], got[j * 3 + 1], got[j * 3 + 2]);
            assert!(p.distance(q) < 1e-4, "joint {j}: {p} vs {q}");
        }
        // The hand is where it was predicted, not where the rotations put it.
        let hand = Vec3::new(got[9], got[10], got[11]);
        assert!(hand.distance(features[3].position) < 1e-4);
    }
}
