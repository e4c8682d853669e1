//! Uniform data as the shaders lay it out.

use glam::{Mat4, Vec3};

use crate::mesh::MAX_JOINTS;

/// `Globals` of the WGSL sources.
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct Globals {
    pub view_proj: [[f32; 4]; 4],
    pub light_view_proj: [[f32; 4]; 4],
    pub light_dir: [f32; 4],
    pub eye: [f32; 4],
    pub sky: [f32; 4],
    pub ground: [f32; 4],
    pub params: [f32; 4],
}

/// `Instance` of `character.wgsl`: colour then the palette.
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct Instance {
    pub color: [f32; 4],
    pub joints: [[[f32; 4]; 4]; MAX_JOINTS],
}

impl Instance {
    pub fn new(color: [f32; 4], palette: &[Mat4]) -> Self {
        let mut joints = [Mat4::IDENTITY.to_cols_array_2d(); MAX_JOINTS];
        for (slot, m) in joints.iter_mut().zip(palette) {
            // A non-finite matrix would smear NaNs over the screen: collapse those vertices instead.
            *slot = if m.is_finite() {
                m.to_cols_array_2d()
            } else {
                Mat4::ZERO.to_cols_array_2d()
            };
        }
        Self { color, joints }
    }
}

/// A line vertex of `lines.wgsl`.
#[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct LineVertex {
    pub position: [f32; 3],
    pub color: [f32; 4],
}

/// An orthographic light frustum around a sphere, for the shadow map.
pub fn light_view_projection(direction: Vec3, centre: Vec3, radius: f32) -> Mat4 {
    let dir = direction.try_normalize().unwrap_or(Vec3::Y);
    let up = if dir.y.abs() > 0.99 { Vec3::Z } else { Vec3::Y };
    let r = radius.max(0.1);
    let view = glam::camera::rh::view::look_at_mat4(centre + dir * (2.0 * r), centre, up);
    let projection = glam::camera::rh::proj::directx::orthographic(-r, r, -r, r, 0.01, 4.0 * r);
    projection * view
}
