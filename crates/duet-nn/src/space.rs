//! The cross-space transform T of the paper (Sec. 4.1.2) on tensors: rigid transforms of pose
//! features, positions rotated and moved, forward and up vectors only rotated.

use candle_core::{Device, Result, Tensor};

/// Rigid transforms for a batch: rotation (N, 3, 3) and translation (N, 1, 3).
#[derive(Debug, Clone)]
pub struct Rigid {
    pub rotation: Tensor,
    pub translation: Tensor,
}

impl Rigid {
    /// From row-major 3x3 rotations and translations, one per sample.
    pub fn new(rotations: Vec<f32>, translations: Vec<f32>, device: &Device) -> Result<Self> {
        let n = translations.len() / 3;
        Ok(Self {
            rotation: Tensor::from_vec(rotations, (n, 3, 3), device)?,
            translation: Tensor::from_vec(translations, (n, 1, 3), device)?,
        })
    }

    /// Applies the transforms to features (N, T, J, 9).
    pub fn apply(&self, x: &Tensor) -> Result<Tensor> {
        let (n, t, j, c) = x.dims4()?;
        let groups = x.reshape((n, t * j * (c / 3), 3))?;
        // Row vectors: v' = v R^T.
        let rotated = groups.matmul(&self.rotation.transpose(1, 2)?.contiguous()?)?;
        // Only the position group (the first 3 of every 9 channels) moves.
        let mask: Vec<f32> = (0..t * j * (c / 3))
            .map(|g| if g % 3 == 0 { 1.0 } else { 0.0 })
            .collect();
        let mask = Tensor::from_vec(mask, (1, t * j * (c / 3), 1), x.device())?;
        let moved = rotated.broadcast_add(&mask.broadcast_mul(&self.translation)?)?;
        moved.reshape((n, t, j, c))
    }
}

/// A yaw rotation matrix (row-major) and translation from a rigid transform of duet-motion.
pub fn rigid_rows(t: &duet_motion::Transform) -> ([f32; 9], [f32; 3]) {
    let m = glam::Mat3::from_quat(t.rotation);
    let cols = m.to_cols_array();
    // glam is column-major; we want rows.
    let rows = [
        cols[0], cols[3], cols[6], cols[1], cols[4], cols[7], cols[2], cols[5], cols[8],
    ];
    (rows, t.translation.to_array())
}

#[cfg(test)]
mod tests {
    use super::*;
    use duet_motion::Transform;
    use duet_motion::features::JointFeature;
    use glam::{Quat, Vec3};

    #[test]
    fn matches_the_cpu_transform() {
        let t = Transform::new(Quat::from_rotation_y(0.7), Vec3::new(1.0, 0.0, -2.0));
        let f = JointFeature {
            position: Vec3::new(0.3, 1.2, 0.5),
            forward: Vec3::Z,
            up: Vec3::Y,
        };
        let (r, tr) = rigid_rows(&t);
        let rigid = Rigid::new(r.to_vec(), tr.to_vec(), &Device::Cpu).unwrap();
        let x = Tensor::from_vec(f.to_array().to_vec(), (1, 1, 1, 9), &Device::Cpu).unwrap();
        let y: Vec<f32> = rigid
            .apply(&x)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        let expected = f.transformed(&t).to_array();
        for (a, b) in y.iter().zip(expected) {
            assert!((a - b).abs() < 1e-5, "{y:?} vs {expected:?}");
        }
    }
}
