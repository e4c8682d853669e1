//! The GPU side of the renderer. [`SceneRenderer`] keeps pipelines, buffers and the shadow map;
//! it takes the device, queue, encoder and render pass from outside, so the same code draws into
//! an egui paint callback (`prepare` in the callback's prepare, `paint` in its paint) and into
//! the offscreen target of [`crate::offscreen`].

mod pipelines;
mod uniforms;

use glam::{Mat4, Vec3};
use wgpu::util::DeviceExt;

use crate::colors;
use crate::mesh::SkinnedMesh;
use crate::scene::{CharacterId, Scene};
use pipelines::{Layouts, Pipelines, SHADOW_FORMAT};
use uniforms::{Globals, Instance, LineVertex, light_view_projection};

/// How much the 3D view draws. Software rasterisers (llvmpipe, lavapipe) spend most of a frame
/// on multisampling and the shadow map, so they get the light look by default.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Quality {
    /// 4x MSAA where the adapter allows it and a 2048-texel shadow map.
    #[default]
    Full,
    /// No multisampling, a 1024-texel shadow map looked up once a pixel, the scene drawn at
    /// [`Self::render_scale`] of the view's size; callers draw fewer ghosts.
    Light,
}

impl Quality {
    /// The quality an adapter gets unless the user chooses: light on a CPU adapter, full on
    /// any GPU.
    pub fn for_adapter(device_type: wgpu::DeviceType) -> Self {
        match device_type {
            wgpu::DeviceType::Cpu => Self::Light,
            _ => Self::Full,
        }
    }

    /// The share of the view's pixels (per side) the scene is drawn at, then stretched to the
    /// view: a software rasteriser's time goes with the number of pixels it shades.
    pub fn render_scale(self) -> f32 {
        match self {
            Self::Full => 1.0,
            Self::Light => 0.6,
        }
    }

    /// The renderer's configuration at this quality; `adapter_msaa`: whether the adapter can
    /// multisample the colour format 4x.
    pub fn config(self, color_format: wgpu::TextureFormat, adapter_msaa: bool) -> RendererConfig {
        let samples = if self == Self::Full && adapter_msaa {
            4
        } else {
            1
        };
        let mut config = RendererConfig::new(color_format, samples);
        if self == Self::Light {
            config.shadow_map_size = 1024;
            config.soft_shadows = false;
        }
        config
    }
}

/// How the renderer's pipelines are built. The colour format, depth format and sample count must
/// match the render pass `paint` is given.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RendererConfig {
    pub color_format: wgpu::TextureFormat,
    pub depth_format: wgpu::TextureFormat,
    pub sample_count: u32,
    pub shadows: bool,
    pub shadow_map_size: u32,
    /// Soften the shadows' edges with 3x3 percentage-closer filtering (else one tap: nine
    /// times fewer shadow lookups on every pixel of the ground).
    pub soft_shadows: bool,
    /// Diagnostic: upload identity palettes, drawing every character in its bind pose. The
    /// image tests turn it on to prove they notice broken skinning.
    pub identity_palettes: bool,
}

impl RendererConfig {
    pub fn new(color_format: wgpu::TextureFormat, sample_count: u32) -> Self {
        Self {
            color_format,
            depth_format: wgpu::TextureFormat::Depth32Float,
            sample_count,
            shadows: true,
            shadow_map_size: 2048,
            soft_shadows: true,
            identity_palettes: false,
        }
    }
}

#[derive(Debug)]
struct GpuMesh {
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    index_count: u32,
    /// Bind-pose joint positions, to place the shadow frustum around the posed joints.
    bind_positions: Vec<Vec3>,
}

/// One character of the prepared frame.
#[derive(Clone, Copy, Debug)]
struct Draw {
    mesh: CharacterId,
    slot: u32,
    ghost: bool,
}

#[derive(Debug)]
pub struct SceneRenderer {
    config: RendererConfig,
    layouts: Layouts,
    pipelines: Pipelines,
    globals: wgpu::Buffer,
    globals_group: wgpu::BindGroup,
    shadow_globals_group: wgpu::BindGroup,
    shadow_view: wgpu::TextureView,
    instance_stride: u64,
    instance_capacity: u64,
    instances: wgpu::Buffer,
    instance_group: wgpu::BindGroup,
    meshes: Vec<GpuMesh>,
    lines: Option<(wgpu::Buffer, u32)>,
    draws: Vec<Draw>,
}

impl SceneRenderer {
    pub fn new(device: &wgpu::Device, config: RendererConfig) -> Self {
        let layouts = Layouts::new(device);
        let pipelines = Pipelines::new(device, &layouts, &config);
        let globals = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("duet globals"),
            size: size_of::<Globals>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let size = config.shadow_map_size.clamp(16, 8192);
        let shadow_view = device
            .create_texture(&wgpu::TextureDescriptor {
                label: Some("duet shadow map"),
                size: wgpu::Extent3d {
                    width: size,
                    height: size,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: SHADOW_FORMAT,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                    | wgpu::TextureUsages::TEXTURE_BINDING,
                view_formats: &[],
            })
            .create_view(&Default::default());
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("duet shadow sampler"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            compare: Some(wgpu::CompareFunction::LessEqual),
            ..Default::default()
        });
        let globals_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("duet globals"),
            layout: &layouts.globals,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: globals.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&shadow_view),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::Sampler(&sampler),
                },
            ],
        });
        let shadow_globals_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("duet shadow globals"),
            layout: &layouts.shadow_globals,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: globals.as_entire_binding(),
            }],
        });
        let alignment = u64::from(device.limits().min_uniform_buffer_offset_alignment.max(16));
        let instance_stride = (size_of::<Instance>() as u64).div_ceil(alignment) * alignment;
        let (instances, instance_group) =
            Self::instance_buffer(device, &layouts, instance_stride, 4);
        Self {
            config,
            layouts,
            pipelines,
            globals,
            globals_group,
            shadow_globals_group,
            shadow_view,
            instance_stride,
            instance_capacity: 4,
            instances,
            instance_group,
            meshes: Vec::new(),
            lines: None,
            draws: Vec::new(),
        }
    }

    pub fn config(&self) -> &RendererConfig {
        &self.config
    }

    fn instance_buffer(
        device: &wgpu::Device,
        layouts: &Layouts,
        stride: u64,
        capacity: u64,
    ) -> (wgpu::Buffer, wgpu::BindGroup) {
        let buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("duet instances"),
            size: stride * capacity,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("duet instances"),
            layout: &layouts.instance,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: &buffer,
                    offset: 0,
                    size: wgpu::BufferSize::new(size_of::<Instance>() as u64),
                }),
            }],
        });
        (buffer, group)
    }

    /// Uploads a mesh; scenes refer to it by the returned id. The mesh must be valid
    /// ([`SkinnedMesh::validate`]), as every loader and the mannequin generator ensure.
    pub fn add_character(&mut self, device: &wgpu::Device, mesh: &SkinnedMesh) -> CharacterId {
        let vertices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("duet character vertices"),
            contents: bytemuck::cast_slice(&mesh.vertices),
            usage: wgpu::BufferUsages::VERTEX,
        });
        let indices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("duet character indices"),
            contents: bytemuck::cast_slice(&mesh.indices),
            usage: wgpu::BufferUsages::INDEX,
        });
        self.meshes.push(GpuMesh {
            vertices,
            indices,
            index_count: mesh.indices.len() as u32,
            bind_positions: mesh
                .skin
                .bind_world
                .iter()
                .map(|m| m.w_axis.truncate())
                .collect(),
        });
        self.meshes.len() - 1
    }

    /// Uploads a frame and records the shadow pass into `encoder`. Characters whose id is
    /// unknown are skipped.
    pub fn prepare(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        scene: &Scene,
        aspect: f32,
    ) {
        let valid: Vec<_> = scene
            .characters
            .iter()
            .filter(|c| c.character < self.meshes.len())
            .collect();
        let needed = valid.len().max(1) as u64;
        if needed > self.instance_capacity {
            let capacity = needed.next_power_of_two();
            (self.instances, self.instance_group) =
                Self::instance_buffer(device, &self.layouts, self.instance_stride, capacity);
            self.instance_capacity = capacity;
        }
        // Opaque characters first, ghosts after, so that ghosts blend over everything solid.
        self.draws.clear();
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for (slot, c) in valid.iter().enumerate() {
            let palette: Vec<Mat4> = if self.config.identity_palettes {
                vec![Mat4::IDENTITY; c.joint_matrices.len()]
            } else {
                c.joint_matrices.clone()
            };
            let instance = Instance::new(colors::to_linear(c.color), &palette);
            queue.write_buffer(
                &self.instances,
                slot as u64 * self.instance_stride,
                bytemuck::bytes_of(&instance),
            );
            for (m, p) in palette.iter().zip(&self.meshes[c.character].bind_positions) {
                let q = m.transform_point3(*p);
                if q.is_finite() {
                    lo = lo.min(q);
                    hi = hi.max(q);
                }
            }
            self.draws.push(Draw {
                mesh: c.character,
                slot: slot as u32,
                ghost: c.color[3] < 0.999,
            });
        }
        self.draws.sort_by_key(|d| d.ghost);
        let (centre, radius) = if lo.is_finite() && hi.is_finite() {
            // Limbs reach past the joints; the margin keeps hands and head inside the frustum.
            ((lo + hi) * 0.5, (hi - lo).length() * 0.5 + 0.5)
        } else {
            (scene.camera.target, 2.0)
        };
        let light_dir = scene.light_direction.try_normalize().unwrap_or(Vec3::Y);
        let light = light_view_projection(light_dir, centre, radius);
        let eye = scene.camera.eye();
        let globals = Globals {
            view_proj: scene.camera.view_projection(aspect).to_cols_array_2d(),
            light_view_proj: light.to_cols_array_2d(),
            light_dir: light_dir.extend(0.0).to_array(),
            eye: eye.extend(1.0).to_array(),
            sky: colors::to_linear(colors::SKY),
            ground: colors::to_linear(colors::GROUND),
            params: [
                if self.config.color_format.is_srgb() {
                    0.0
                } else {
                    1.0
                },
                match (self.config.shadows, self.config.soft_shadows) {
                    (false, _) => 0.0,
                    (true, true) => 1.0,
                    (true, false) => 2.0,
                },
                1.0 / self.config.shadow_map_size.clamp(16, 8192) as f32,
                grid_spacing(radius),
            ],
        };
        queue.write_buffer(&self.globals, 0, bytemuck::bytes_of(&globals));
        self.lines = line_vertices(scene).map(|v| {
            let buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("duet lines"),
                contents: bytemuck::cast_slice(&v),
                usage: wgpu::BufferUsages::VERTEX,
            });
            (buffer, v.len() as u32)
        });

        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("duet shadow pass"),
            color_attachments: &[],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &self.shadow_view,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        if self.config.shadows {
            pass.set_pipeline(&self.pipelines.shadow);
            pass.set_bind_group(0, &self.shadow_globals_group, &[]);
            for draw in self.draws.iter().filter(|d| !d.ghost) {
                self.draw_mesh(&mut pass, *draw);
            }
        }
    }

    fn draw_mesh(&self, pass: &mut wgpu::RenderPass<'_>, draw: Draw) {
        let mesh = &self.meshes[draw.mesh];
        pass.set_bind_group(
            1,
            &self.instance_group,
            &[(u64::from(draw.slot) * self.instance_stride) as u32],
        );
        pass.set_vertex_buffer(0, mesh.vertices.slice(..));
        pass.set_index_buffer(mesh.indices.slice(..), wgpu::IndexFormat::Uint32);
        pass.draw_indexed(0..mesh.index_count, 0, 0..1);
    }

    /// Draws the prepared frame into a pass whose targets match the config.
    pub fn paint(&self, pass: &mut wgpu::RenderPass<'_>) {
        pass.set_bind_group(0, &self.globals_group, &[]);
        pass.set_pipeline(&self.pipelines.ground);
        pass.draw(0..6, 0..1);
        pass.set_pipeline(&self.pipelines.character);
        for draw in self.draws.iter().filter(|d| !d.ghost) {
            self.draw_mesh(pass, *draw);
        }
        if let Some((buffer, count)) = &self.lines {
            pass.set_pipeline(&self.pipelines.lines);
            pass.set_vertex_buffer(0, buffer.slice(..));
            pass.draw(0..*count, 0..1);
        }
        pass.set_pipeline(&self.pipelines.ghost);
        pass.set_bind_group(0, &self.globals_group, &[]);
        for draw in self.draws.iter().filter(|d| d.ghost) {
            self.draw_mesh(pass, *draw);
        }
    }
}

/// Grid lines every 0.5 m near the characters, every 1 m (or more) when the view is wide.
fn grid_spacing(radius: f32) -> f32 {
    if radius < 4.0 {
        0.5
    } else {
        (radius / 4.0).round().max(1.0)
    }
}

/// Polylines as a line list, in linear colour; lines just above the floor so they are not lost
/// in it.
fn line_vertices(scene: &Scene) -> Option<Vec<LineVertex>> {
    let mut out = Vec::new();
    for line in &scene.lines {
        let color = colors::to_linear(line.color);
        for pair in line.points.windows(2) {
            if pair[0].is_finite() && pair[1].is_finite() {
                for p in pair {
                    out.push(LineVertex {
                        position: (*p + Vec3::Y * 0.005).to_array(),
                        color,
                    });
                }
            }
        }
    }
    (!out.is_empty()).then_some(out)
}
