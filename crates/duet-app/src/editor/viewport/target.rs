//! The viewport's own render target. The 3D scene needs a depth buffer and multisampling that
//! egui's render pass does not have (and a test harness's pass never has), so the scene is drawn
//! into textures of its own during the callback's `prepare` and copied into egui's pass by a
//! one-triangle blit during `paint`.

use duet_render::gpu::{Quality, RendererConfig, SceneRenderer};
use duet_render::wgpu;

/// The colour format the scene is drawn in; the blit reads it through a view of the same bytes
/// without the sRGB decode when egui's target stores encoded values itself.
const SCENE_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
const SCENE_FORMAT_RAW: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

const BLIT_WGSL: &str = r#"
struct Out { @builtin(position) position: vec4<f32>, @location(0) uv: vec2<f32> };

@vertex
fn vs(@builtin(vertex_index) i: u32) -> Out {
    // One triangle covering the viewport rectangle egui set for this callback.
    let uv = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u));
    var out: Out;
    out.position = vec4<f32>(uv.x * 2.0 - 1.0, 1.0 - uv.y * 2.0, 0.0, 1.0);
    out.uv = uv;
    return out;
}

@group(0) @binding(0) var scene: texture_2d<f32>;
@group(0) @binding(1) var scene_sampler: sampler;

@fragment
fn fs(in: Out) -> @location(0) vec4<f32> {
    return vec4<f32>(textureSample(scene, scene_sampler, in.uv).rgb, 1.0);
}
"#;

/// Colour (resolved), optional multisampled colour, depth, and the blit's bind group, for one
/// viewport size.
#[derive(Debug)]
struct Textures {
    size: [u32; 2],
    msaa: Option<wgpu::TextureView>,
    color: wgpu::TextureView,
    depth: wgpu::TextureView,
    blit_group: wgpu::BindGroup,
}

/// Everything the viewport keeps on the GPU between frames; it lives in egui_wgpu's callback
/// resources.
#[derive(Debug)]
pub struct ViewportGpu {
    pub renderer: SceneRenderer,
    /// Which set of character meshes the renderer holds (see `ViewportCallback::meshes`).
    pub meshes_generation: u64,
    /// The quality the renderer and the targets were built for.
    pub quality: Quality,
    config: RendererConfig,
    samples: u32,
    /// What the colour target holds now: the scene and size last drawn. A frame that would
    /// draw the same again only blits (a hover over the panel repaints egui, not the scene).
    drawn: Option<(duet_render::Scene, [u32; 2])>,
    blit: wgpu::RenderPipeline,
    blit_layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    /// True when egui's target is not sRGB, so the blit must hand over encoded values.
    raw_view: bool,
    textures: Option<Textures>,
}

impl ViewportGpu {
    /// Builds the pipelines for egui's target format (`target_format`, one sample per pixel)
    /// at `quality`.
    pub fn new(
        device: &wgpu::Device,
        adapter_msaa: bool,
        target_format: wgpu::TextureFormat,
        quality: Quality,
    ) -> Self {
        let config = quality.config(SCENE_FORMAT, adapter_msaa);
        let samples = config.sample_count;
        let renderer = SceneRenderer::new(device, config);
        let blit_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("duet viewport blit"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("duet viewport blit"),
            source: wgpu::ShaderSource::Wgsl(BLIT_WGSL.into()),
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("duet viewport blit"),
            bind_group_layouts: &[Some(&blit_layout)],
            immediate_size: 0,
        });
        let blit = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("duet viewport blit"),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: target_format,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            primitive: Default::default(),
            depth_stencil: None,
            multisample: Default::default(),
            multiview_mask: None,
            cache: None,
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("duet viewport blit"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        Self {
            renderer,
            meshes_generation: u64::MAX,
            quality,
            config,
            samples,
            drawn: None,
            blit,
            blit_layout,
            sampler,
            raw_view: !target_format.is_srgb(),
            textures: None,
        }
    }

    /// Replaces the renderer (dropping its meshes), keeping the target and blit.
    pub fn reset_renderer(&mut self, device: &wgpu::Device) {
        self.renderer = SceneRenderer::new(device, self.config);
        self.drawn = None;
    }

    fn ensure_size(&mut self, device: &wgpu::Device, size: [u32; 2]) {
        if self.textures.as_ref().is_some_and(|t| t.size == size) {
            return;
        }
        let extent = wgpu::Extent3d {
            width: size[0],
            height: size[1],
            depth_or_array_layers: 1,
        };
        let texture = |label, format, samples, usage, view_formats: &[wgpu::TextureFormat]| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: extent,
                mip_level_count: 1,
                sample_count: samples,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats,
            })
        };
        let color = texture(
            "duet viewport colour",
            SCENE_FORMAT,
            1,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
            &[SCENE_FORMAT_RAW],
        );
        let msaa = (self.samples > 1).then(|| {
            texture(
                "duet viewport msaa",
                SCENE_FORMAT,
                self.samples,
                wgpu::TextureUsages::RENDER_ATTACHMENT,
                &[],
            )
            .create_view(&Default::default())
        });
        let depth = texture(
            "duet viewport depth",
            DEPTH_FORMAT,
            self.samples,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
            &[],
        )
        .create_view(&Default::default());
        let sample_view = color.create_view(&wgpu::TextureViewDescriptor {
            format: Some(if self.raw_view {
                SCENE_FORMAT_RAW
            } else {
                SCENE_FORMAT
            }),
            ..Default::default()
        });
        let blit_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("duet viewport blit"),
            layout: &self.blit_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(&sample_view),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::Sampler(&self.sampler),
                },
            ],
        });
        self.textures = Some(Textures {
            size,
            msaa,
            color: color.create_view(&Default::default()),
            depth,
            blit_group,
        });
    }

    /// Uploads `scene` and draws it into the viewport's textures (shadow pass and main pass),
    /// unless they hold that scene at that size already. True when it drew.
    pub fn draw(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        scene: &duet_render::Scene,
        size: [u32; 2],
    ) -> bool {
        let size = [size[0].max(1), size[1].max(1)];
        if self
            .drawn
            .as_ref()
            .is_some_and(|(s, at)| *at == size && s == scene)
        {
            return false;
        }
        self.ensure_size(device, size);
        self.drawn = Some((scene.clone(), size));
        let aspect = size[0] as f32 / size[1] as f32;
        self.renderer.prepare(device, queue, encoder, scene, aspect);
        let Some(textures) = &self.textures else {
            return false;
        };
        let (view, resolve_target) = match &textures.msaa {
            Some(msaa) => (msaa, Some(&textures.color)),
            None => (&textures.color, None),
        };
        let sky = duet_render::colors::to_linear(duet_render::colors::SKY);
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("duet viewport"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view,
                resolve_target,
                depth_slice: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color {
                        r: f64::from(sky[0]),
                        g: f64::from(sky[1]),
                        b: f64::from(sky[2]),
                        a: 1.0,
                    }),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &textures.depth,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Discard,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        self.renderer.paint(&mut pass);
        true
    }

    /// Copies the drawn scene into egui's pass (whose viewport egui set to the widget's rect).
    pub fn blit(&self, pass: &mut wgpu::RenderPass<'static>) {
        if let Some(textures) = &self.textures {
            pass.set_pipeline(&self.blit);
            pass.set_bind_group(0, &textures.blit_group, &[]);
            pass.draw(0..3, 0..1);
        }
    }
}
