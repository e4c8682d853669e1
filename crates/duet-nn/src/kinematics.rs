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
        })
    }

    pub fn joints(&self) -> usize {
        self.joints
    }

    /// Drawn joint positions (N, T, J, 3) of absolute features (N, T, J, 9) in any frame.
    /// Works in the dtype of `features` (f64 for gradient checks).
    pub fn positions(&self, features: &Tensor) -> Result<Tensor> {
        let dtype = features.dtype();
        let (n, t, j, _) = features.dims4()?;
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
        let by_joint = bones.permute((2, 0, 1, 3))?.reshape((j, n * t * 3))?;
        let summed = self
            .path
            .to_dtype(dtype)?
            .matmul(&by_joint)?
            .reshape((j, n, t, 3))?
            .permute((1, 2, 0, 3))?;
        let anchors = features
            .narrow(3, 0, 3)?
            .contiguous()?
            .index_select(&self.anchors, 2)?;
        anchors + summed
    }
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
    use duet_motion::features::pose_features;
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
        let f: Vec<f32> = pose_features(s, pose, &Transform::IDENTITY)
            .iter()
            .flat_map(|f| f.to_array())
            .collect();
        Tensor::from_vec(f, (1, 1, s.len(), 9), &Device::Cpu)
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
        // Skewed, unnormalised vectors, as a network predicts them.
        let base = (features_tensor(&s, &posed(&s), DType::F64)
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
}
