//! Euler angles in BVH channel order, computed in f64 so that joints near gimbal lock (the CMU
//! root turns about Y by ~90 degrees) survive a write and re-read.

use glam::{DQuat, DVec3, EulerRot, Quat};

use crate::skeleton::Channel;

const AXES: [DVec3; 3] = [DVec3::X, DVec3::Y, DVec3::Z];

/// Composes rotation channels in file order: `[Z, X, Y]` with angles `[a, b, c]` (degrees) is
/// `Rz(a) * Rx(b) * Ry(c)`.
pub(crate) fn compose(channels: &[(Channel, f64)]) -> Quat {
    let q = channels
        .iter()
        .filter(|(c, _)| c.is_rotation())
        .fold(DQuat::IDENTITY, |acc, (c, deg)| {
            acc * DQuat::from_axis_angle(AXES[c.axis_index()], deg.to_radians())
        });
    q.as_quat()
}

/// The intrinsic Euler order matching three distinct rotation channels, if they are that.
pub(crate) fn euler_order(rotations: &[Channel]) -> Option<EulerRot> {
    use Channel::{Xrotation as X, Yrotation as Y, Zrotation as Z};
    Some(match rotations {
        [X, Y, Z] => EulerRot::XYZ,
        [X, Z, Y] => EulerRot::XZY,
        [Y, X, Z] => EulerRot::YXZ,
        [Y, Z, X] => EulerRot::YZX,
        [Z, X, Y] => EulerRot::ZXY,
        [Z, Y, X] => EulerRot::ZYX,
        _ => None?,
    })
}

/// Decomposes a rotation into angles (degrees) for the given order, in that order.
pub(crate) fn decompose(q: Quat, order: EulerRot) -> [f64; 3] {
    let q = q.as_dquat();
    let len = q.length();
    let q = if len > 0.0 { q / len } else { DQuat::IDENTITY };
    let (a, b, c) = q.to_euler(order);
    [a.to_degrees(), b.to_degrees(), c.to_degrees()]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quat_distance;
    use Channel::{Xrotation as X, Yrotation as Y, Zrotation as Z};

    #[test]
    fn every_order_round_trips() {
        let orders = [
            [X, Y, Z],
            [X, Z, Y],
            [Y, X, Z],
            [Y, Z, X],
            [Z, X, Y],
            [Z, Y, X],
        ];
        for channels in orders {
            let order = euler_order(&channels).unwrap();
            // Include an angle close to gimbal lock.
            for angles in [
                [10.0, -35.0, 170.0],
                [-103.167999, 86.470299, -95.482903],
                [0.0, 89.9, 45.0],
            ] {
                let listed: Vec<(Channel, f64)> = channels.iter().copied().zip(angles).collect();
                let q = compose(&listed);
                let back = decompose(q, order);
                let again = compose(&channels.iter().copied().zip(back).collect::<Vec<_>>());
                assert!(quat_distance(q, again) < 1e-5, "{channels:?} {angles:?}");
            }
        }
    }

    #[test]
    fn file_order_is_left_to_right_product() {
        let q = compose(&[(Z, 30.0), (X, 40.0), (Y, 50.0)]);
        let expected = Quat::from_rotation_z(30f32.to_radians())
            * Quat::from_rotation_x(40f32.to_radians())
            * Quat::from_rotation_y(50f32.to_radians());
        assert!(quat_distance(q, expected) < 1e-5);
        assert_eq!(euler_order(&[Z, Z, Y]), None);
    }
}
