//! The WGSL sources of `shaders/` (top level of the repository), compiled in.

pub const CHARACTER: &str = include_str!("../../../shaders/character.wgsl");
pub const GROUND: &str = include_str!("../../../shaders/ground.wgsl");
pub const LINES: &str = include_str!("../../../shaders/lines.wgsl");

/// Every shader with its file name, for validation.
pub const ALL: [(&str, &str); 3] = [
    ("character.wgsl", CHARACTER),
    ("ground.wgsl", GROUND),
    ("lines.wgsl", LINES),
];
