//! Bind group layouts and render pipelines, created once per renderer.

use crate::gpu::RendererConfig;
use crate::gpu::uniforms::{Globals, Instance, LineVertex};
use crate::mesh::SkinnedVertex;
use crate::shaders;

pub const SHADOW_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

#[derive(Debug)]
pub struct Layouts {
    pub globals: wgpu::BindGroupLayout,
    pub shadow_globals: wgpu::BindGroupLayout,
    pub instance: wgpu::BindGroupLayout,
}

#[derive(Debug)]
pub struct Pipelines {
    pub character: wgpu::RenderPipeline,
    pub ghost: wgpu::RenderPipeline,
    pub shadow: wgpu::RenderPipeline,
    pub ground: wgpu::RenderPipeline,
    pub lines: wgpu::RenderPipeline,
}

fn uniform_entry(
    binding: u32,
    visibility: wgpu::ShaderStages,
    size: usize,
    dynamic: bool,
) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: dynamic,
            min_binding_size: wgpu::BufferSize::new(size as u64),
        },
        count: None,
    }
}

impl Layouts {
    pub fn new(device: &wgpu::Device) -> Self {
        let both = wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT;
        let globals = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("duet globals"),
            entries: &[
                uniform_entry(0, both, size_of::<Globals>(), false),
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Depth,
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 2,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Comparison),
                    count: None,
                },
            ],
        });
        // The shadow pass renders into the shadow map, so it may not also bind it.
        let shadow_globals = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("duet shadow globals"),
            entries: &[uniform_entry(
                0,
                wgpu::ShaderStages::VERTEX,
                size_of::<Globals>(),
                false,
            )],
        });
        let instance = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("duet instance"),
            entries: &[uniform_entry(0, both, size_of::<Instance>(), true)],
        });
        Self {
            globals,
            shadow_globals,
            instance,
        }
    }
}

impl Pipelines {
    pub fn new(device: &wgpu::Device, layouts: &Layouts, config: &RendererConfig) -> Self {
        let module = |label: &str, source: &str| {
            device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(label),
                source: wgpu::ShaderSource::Wgsl(source.into()),
            })
        };
        let character_module = module("character.wgsl", shaders::CHARACTER);
        let ground_module = module("ground.wgsl", shaders::GROUND);
        let lines_module = module("lines.wgsl", shaders::LINES);
        let layout = |label: &str, groups: &[Option<&wgpu::BindGroupLayout>]| {
            device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some(label),
                bind_group_layouts: groups,
                immediate_size: 0,
            })
        };
        let character_layout = layout(
            "duet character",
            &[Some(&layouts.globals), Some(&layouts.instance)],
        );
        let shadow_layout = layout(
            "duet shadow",
            &[Some(&layouts.shadow_globals), Some(&layouts.instance)],
        );
        let globals_layout = layout("duet ground", &[Some(&layouts.globals)]);

        let skinned = wgpu::VertexBufferLayout {
            array_stride: size_of::<SkinnedVertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Uint16x4, 3 => Float32x4],
        };
        let line_vertex = wgpu::VertexBufferLayout {
            array_stride: size_of::<LineVertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x4],
        };
        let depth = |write: bool, bias: wgpu::DepthBiasState, format: wgpu::TextureFormat| {
            wgpu::DepthStencilState {
                format,
                depth_write_enabled: Some(write),
                depth_compare: Some(wgpu::CompareFunction::LessEqual),
                stencil: wgpu::StencilState::default(),
                bias,
            }
        };
        let msaa = wgpu::MultisampleState {
            count: config.sample_count,
            mask: !0,
            alpha_to_coverage_enabled: false,
        };
        let back_culled = wgpu::PrimitiveState {
            cull_mode: Some(wgpu::Face::Back),
            ..Default::default()
        };
        let target = |blend: Option<wgpu::BlendState>| {
            [Some(wgpu::ColorTargetState {
                format: config.color_format,
                blend,
                write_mask: wgpu::ColorWrites::ALL,
            })]
        };
        let opaque_target = target(None);
        let blended_target = target(Some(wgpu::BlendState::ALPHA_BLENDING));
        let vertex = |module, entry, buffers| wgpu::VertexState {
            module,
            entry_point: Some(entry),
            compilation_options: Default::default(),
            buffers,
        };
        let fragment = |module, targets| {
            Some(wgpu::FragmentState {
                module,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets,
            })
        };
        let skinned_buffers = [Some(skinned)];
        let line_buffers = [Some(line_vertex)];

        let character = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("duet character"),
            layout: Some(&character_layout),
            vertex: vertex(&character_module, "vs_main", &skinned_buffers),
            primitive: back_culled,
            depth_stencil: Some(depth(true, Default::default(), config.depth_format)),
            multisample: msaa,
            fragment: fragment(&character_module, &opaque_target),
            multiview_mask: None,
            cache: None,
        });
        // Ghosts blend over what is already drawn and write no depth, so that they never hide
        // the characters behind them.
        let ghost = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("duet ghost"),
            layout: Some(&character_layout),
            vertex: vertex(&character_module, "vs_main", &skinned_buffers),
            primitive: back_culled,
            depth_stencil: Some(depth(false, Default::default(), config.depth_format)),
            multisample: msaa,
            fragment: fragment(&character_module, &blended_target),
            multiview_mask: None,
            cache: None,
        });
        let shadow = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("duet shadow"),
            layout: Some(&shadow_layout),
            vertex: vertex(&character_module, "vs_shadow", &skinned_buffers),
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: Some(depth(
                true,
                wgpu::DepthBiasState {
                    constant: 2,
                    slope_scale: 2.0,
                    clamp: 0.0,
                },
                SHADOW_FORMAT,
            )),
            multisample: wgpu::MultisampleState::default(),
            fragment: None,
            multiview_mask: None,
            cache: None,
        });
        let ground = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("duet ground"),
            layout: Some(&globals_layout),
            vertex: vertex(&ground_module, "vs_main", &[]),
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: Some(depth(true, Default::default(), config.depth_format)),
            multisample: msaa,
            fragment: fragment(&ground_module, &opaque_target),
            multiview_mask: None,
            cache: None,
        });
        let lines = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("duet lines"),
            layout: Some(&globals_layout),
            vertex: vertex(&lines_module, "vs_main", &line_buffers),
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::LineList,
                ..Default::default()
            },
            depth_stencil: Some(depth(false, Default::default(), config.depth_format)),
            multisample: msaa,
            fragment: fragment(&lines_module, &blended_target),
            multiview_mask: None,
            cache: None,
        });
        Self {
            character,
            ghost,
            shadow,
            ground,
            lines,
        }
    }
}
