//! The colours of the paper's figures: keyposes solid blue (first character) and red (second),
//! in-between frames light blue and pink, ghosts (ground truth or a baseline) translucent grey.
//! Values are sRGB with alpha; the renderer converts them to linear light.

pub const KEY_A: [f32; 4] = [0.12, 0.30, 0.85, 1.0];
pub const KEY_B: [f32; 4] = [0.85, 0.13, 0.13, 1.0];
pub const BETWEEN_A: [f32; 4] = [0.55, 0.74, 1.0, 1.0];
pub const BETWEEN_B: [f32; 4] = [1.0, 0.62, 0.76, 1.0];
pub const GHOST: [f32; 4] = [0.55, 0.55, 0.58, 0.35];
pub const SKY: [f32; 4] = [0.90, 0.93, 0.97, 1.0];
pub const GROUND: [f32; 4] = [0.80, 0.80, 0.78, 1.0];
pub const TRAJECTORY_A: [f32; 4] = [0.10, 0.25, 0.75, 1.0];
pub const TRAJECTORY_B: [f32; 4] = [0.75, 0.10, 0.10, 1.0];

/// The keypose (solid) or in-between (light) colour of character 0 or 1.
pub fn character(index: usize, keypose: bool) -> [f32; 4] {
    match (index % 2, keypose) {
        (0, true) => KEY_A,
        (0, false) => BETWEEN_A,
        (_, true) => KEY_B,
        (_, false) => BETWEEN_B,
    }
}

/// sRGB to linear light, per channel (alpha is left alone).
pub fn to_linear(c: [f32; 4]) -> [f32; 4] {
    let f = |x: f32| {
        if x <= 0.04045 {
            x / 12.92
        } else {
            ((x + 0.055) / 1.055).powf(2.4)
        }
    };
    [f(c[0]), f(c[1]), f(c[2]), c[3]]
}
