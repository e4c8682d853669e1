//! What one frame shows, independent of the GPU: a camera, characters with their skinning
//! palettes and colours, and polylines (root trajectories).

use glam::{Mat4, Vec3};

use crate::camera::OrbitCamera;

/// Which character of the renderer (the index [`crate::gpu::SceneRenderer::add_character`]
/// returned).
pub type CharacterId = usize;

/// A character to draw: its palette (from [`crate::Character::joint_matrices`]) and an sRGB
/// colour; an alpha below one draws it as a translucent ghost after everything opaque.
#[derive(Clone, Debug, PartialEq)]
pub struct DrawCharacter {
    pub character: CharacterId,
    pub joint_matrices: Vec<Mat4>,
    pub color: [f32; 4],
}

/// A line through points, e.g. a root trajectory on the ground.
#[derive(Clone, Debug, PartialEq)]
pub struct Polyline {
    pub points: Vec<Vec3>,
    pub color: [f32; 4],
}

#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    pub camera: OrbitCamera,
    pub characters: Vec<DrawCharacter>,
    pub lines: Vec<Polyline>,
    /// Direction towards the sun.
    pub light_direction: Vec3,
}

impl Scene {
    pub fn new(camera: OrbitCamera) -> Self {
        Self {
            camera,
            characters: Vec::new(),
            lines: Vec::new(),
            light_direction: Vec3::new(0.45, 1.0, 0.6),
        }
    }
}
