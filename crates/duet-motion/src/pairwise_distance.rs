//! Pairwise joint distances between two characters and their per-frame deltas: the interaction
//! signal of the paper (Sec. 4.2.1):
//! `d^t = { |x_i^t - y_j^t|^2 - |x_i^(t-1) - y_j^(t-1)|^2 | i, j in J }`.

use glam::Vec3;

/// Squared distances between every joint of `a` in `a_joints` and every joint of `b` in
/// `b_joints`, row-major (`a_joints.len() x b_joints.len()`).
pub fn squared_distances(
    a: &[Vec3],
    b: &[Vec3],
    a_joints: &[usize],
    b_joints: &[usize],
) -> Vec<f32> {
    let mut out = Vec::with_capacity(a_joints.len() * b_joints.len());
    for &i in a_joints {
        for &j in b_joints {
            out.push(a[i].distance_squared(b[j]));
        }
    }
    out
}

/// PJD dynamics over a window: for frames `1..n` the change of every pair's squared distance
/// since the previous frame (`n - 1` rows of `a_joints.len() * b_joints.len()` values).
/// `a` and `b` are frames x joints world positions of the two characters.
pub fn pjd_deltas(
    a: &[Vec<Vec3>],
    b: &[Vec<Vec3>],
    a_joints: &[usize],
    b_joints: &[usize],
) -> Vec<Vec<f32>> {
    let frames: Vec<Vec<f32>> = a
        .iter()
        .zip(b)
        .map(|(x, y)| squared_distances(x, y, a_joints, b_joints))
        .collect();
    frames
        .windows(2)
        .map(|w| {
            w[1].iter()
                .zip(&w[0])
                .map(|(now, before)| now - before)
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deltas_follow_the_papers_equation() {
        // One joint each: b walks away from a along x, 1 m per frame.
        let a = vec![vec![Vec3::ZERO]; 3];
        let b: Vec<Vec<Vec3>> = (0..3).map(|t| vec![Vec3::X * (t as f32 + 1.0)]).collect();
        let d = pjd_deltas(&a, &b, &[0], &[0]);
        // 2^2 - 1^2 = 3, 3^2 - 2^2 = 5.
        assert_eq!(d, vec![vec![3.0], vec![5.0]]);
        let sq = squared_distances(&[Vec3::ZERO, Vec3::Y], &[Vec3::X], &[0, 1], &[0]);
        assert_eq!(sq, vec![1.0, 2.0]);
    }
}
