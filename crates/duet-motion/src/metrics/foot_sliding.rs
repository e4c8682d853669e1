//! Height-weighted foot sliding (Zhang et al. 2018).

use super::{MetricError, finite_vec3, same_len};
use glam::Vec3;

/// Height threshold `H` below which a foot counts (partly) as planted: 2.5 cm, as in Zhang et
/// al. 2018 and "Motion In-Betweening for Densely Interacting Characters".
pub const FOOT_CONTACT_HEIGHT: f32 = 0.025;

/// Contact weight of a foot at height `h` above its planted height:
/// `clamp(2 - 2^(h / H), 0, 1)` (Zhang et al. 2018, "Mode-Adaptive Neural Networks for
/// Quadruped Motion Control"). It is 1 on the ground, falls to 0 at `h = H`, and stays 1 below
/// the ground. A non-positive or non-finite `threshold_h` is treated as the limit `H -> 0`
/// (1 at or below the ground, 0 above) and a NaN `h` gives 0, so no NaN escapes.
pub fn foot_contact_weight(h: f32, threshold_h: f32) -> f32 {
    if h.is_nan() {
        return 0.0;
    }
    if !(threshold_h.is_finite() && threshold_h > 0.0) {
        return if h <= 0.0 { 1.0 } else { 0.0 };
    }
    (2.0 - (h / threshold_h).exp2()).clamp(0.0, 1.0)
}

/// Foot sliding: mean over consecutive frame pairs and feet of `v * w`, where `v` is the foot's
/// horizontal (XZ) speed in m/s and `w = foot_contact_weight(h, threshold_h)` with `h` the
/// foot's height at the later frame above `contact_heights[i]`, clamped to >= 0 (Zhang et al.
/// 2018, as used by "Motion In-Betweening for Densely Interacting Characters").
///
/// `feet` is frames x foot joints of world positions (Y up, metres); `contact_heights` holds
/// each foot joint's height when planted (ankles sit above the floor). Needs >= 2 frames.
pub fn foot_sliding(
    feet: &[Vec<Vec3>],
    contact_heights: &[f32],
    fps: f32,
    threshold_h: f32,
) -> Result<f32, MetricError> {
    if !(fps.is_finite() && fps > 0.0) {
        return Err(MetricError::InvalidParameter {
            what: "fps",
            value: f64::from(fps),
        });
    }
    if !(threshold_h.is_finite() && threshold_h > 0.0) {
        return Err(MetricError::InvalidParameter {
            what: "threshold_h",
            value: f64::from(threshold_h),
        });
    }
    if contact_heights.is_empty() {
        return Err(MetricError::Empty { what: "feet" });
    }
    if !contact_heights.iter().all(|h| h.is_finite()) {
        return Err(MetricError::NonFinite {
            what: "contact heights",
        });
    }
    if feet.len() < 2 {
        return Err(MetricError::TooFew {
            what: "foot frames",
            needed: 2,
            got: feet.len(),
        });
    }
    for frame in feet {
        same_len("feet per frame", contact_heights.len(), frame.len())?;
        for &p in frame {
            finite_vec3("foot positions", p)?;
        }
    }
    let mut total = 0.0f64;
    for pair in feet.windows(2) {
        for ((&a, &b), &rest) in pair[0].iter().zip(&pair[1]).zip(contact_heights) {
            let v = (b - a).with_y(0.0).length() * fps;
            let h = (b.y - rest).max(0.0);
            total += f64::from(v * foot_contact_weight(h, threshold_h));
        }
    }
    let samples = (feet.len() - 1) * contact_heights.len();
    Ok((total / samples as f64) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    const H: f32 = FOOT_CONTACT_HEIGHT;

    #[test]
    fn weight_values() {
        assert_eq!(foot_contact_weight(0.0, H), 1.0);
        assert_eq!(foot_contact_weight(H, H), 0.0);
        assert_eq!(foot_contact_weight(3.0 * H, H), 0.0);
        // 2 - 2^(1/2) = 0.585786
        assert!((foot_contact_weight(H / 2.0, H) - (2.0 - 2f32.sqrt())).abs() < 1e-6);
        assert_eq!(foot_contact_weight(-1.0, H), 1.0);
        assert_eq!(foot_contact_weight(f32::NAN, H), 0.0);
        assert_eq!(foot_contact_weight(0.0, 0.0), 1.0);
        assert_eq!(foot_contact_weight(0.01, 0.0), 0.0);
    }

    /// Two feet gliding along +x at 1 m/s, sampled at 30 fps, at the given height above rest.
    fn glide(height: f32) -> Vec<Vec<Vec3>> {
        (0..10)
            .map(|i| {
                let x = i as f32 / 30.0;
                vec![
                    Vec3::new(x, 0.1 + height, 0.0),
                    Vec3::new(x, 0.05 + height, 0.3),
                ]
            })
            .collect()
    }

    #[test]
    fn planted_foot_is_zero() {
        let feet = vec![vec![Vec3::new(0.2, 0.1, 0.4), Vec3::new(-0.2, 0.05, 0.4)]; 5];
        assert_eq!(foot_sliding(&feet, &[0.1, 0.05], 30.0, H).unwrap(), 0.0);
    }

    #[test]
    fn glide_on_ground_is_speed() {
        let v = foot_sliding(&glide(0.0), &[0.1, 0.05], 30.0, H).unwrap();
        assert!((v - 1.0).abs() < 1e-4, "{v}");
        // Vertical motion alone is not sliding.
        let lift: Vec<Vec<Vec3>> = (0..4)
            .map(|i| vec![Vec3::new(0.0, -(i as f32), 0.0)])
            .collect();
        assert_eq!(foot_sliding(&lift, &[0.0], 30.0, H).unwrap(), 0.0);
    }

    #[test]
    fn glide_in_air_is_zero() {
        // Just above H: (0.1 + H) - 0.1 rounds to a hair under H in f32, which is why the test
        // does not sit exactly on the threshold.
        assert_eq!(
            foot_sliding(&glide(H * 1.001), &[0.1, 0.05], 30.0, H).unwrap(),
            0.0
        );
        // Exactly at H with an exactly representable rest height.
        let at_h: Vec<Vec<Vec3>> = (0..3).map(|i| vec![Vec3::new(i as f32, H, 0.0)]).collect();
        assert_eq!(foot_sliding(&at_h, &[0.0], 30.0, H).unwrap(), 0.0);
        assert_eq!(
            foot_sliding(&glide(0.5), &[0.1, 0.05], 30.0, H).unwrap(),
            0.0
        );
    }

    #[test]
    fn errors_not_panics() {
        let g = glide(0.0);
        assert!(foot_sliding(&g, &[0.1], 30.0, H).is_err());
        assert!(foot_sliding(&g, &[], 30.0, H).is_err());
        assert!(foot_sliding(&g[..1], &[0.1, 0.05], 30.0, H).is_err());
        assert!(foot_sliding(&[], &[0.1, 0.05], 30.0, H).is_err());
        assert!(foot_sliding(&g, &[0.1, 0.05], 0.0, H).is_err());
        assert!(foot_sliding(&g, &[0.1, 0.05], 30.0, f32::NAN).is_err());
        assert!(foot_sliding(&g, &[0.1, f32::INFINITY], 30.0, H).is_err());
        let bad = vec![vec![Vec3::NAN, Vec3::ZERO]; 2];
        assert!(foot_sliding(&bad, &[0.1, 0.05], 30.0, H).is_err());
    }
}
