//! Rendering without a window: a device of our own (or shared between renderers, as tests do),
//! a multisampled colour target resolved to sRGB, and a read-back to an image.

use crate::RenderError;
use crate::gpu::{RendererConfig, SceneRenderer};
use crate::mesh::SkinnedMesh;
use crate::scene::{CharacterId, Scene};

const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;

/// A device and queue, cheap to clone and share between offscreen renderers.
#[derive(Clone, Debug)]
pub struct Gpu {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub adapter: wgpu::AdapterInfo,
    /// The largest MSAA sample count (up to 4) the adapter allows for our colour target.
    pub max_samples: u32,
}

impl Gpu {
    /// Opens the default adapter, honouring `WGPU_BACKEND` (e.g. `vulkan` for lavapipe).
    pub fn new() -> Result<Self, RenderError> {
        Self::from_descriptor(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
    }

    /// Opens an adapter of the given backends only (tests pin Vulkan so images are comparable).
    pub fn with_backends(backends: wgpu::Backends) -> Result<Self, RenderError> {
        let mut descriptor = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        descriptor.backends = backends;
        Self::from_descriptor(descriptor)
    }

    fn from_descriptor(descriptor: wgpu::InstanceDescriptor) -> Result<Self, RenderError> {
        let quiet = QuietWaylandProbe::start();
        let instance = wgpu::Instance::new(descriptor);
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            ..Default::default()
        }));
        drop(quiet);
        let adapter = adapter.map_err(|e| {
            RenderError::NoAdapter(format!(
                "{e}; headless rendering needs a Vulkan driver, e.g. the software one \
                 (apt-get install mesa-vulkan-drivers libvulkan1)"
            ))
        })?;
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("duet offscreen"),
            required_features: wgpu::Features::empty(),
            required_limits: wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits()),
            ..Default::default()
        }))
        .map_err(|e| RenderError::Gpu(e.to_string()))?;
        let features = adapter.get_texture_format_features(COLOR_FORMAT);
        let max_samples = if features.flags.sample_count_supported(4) {
            4
        } else {
            1
        };
        Ok(Self {
            device,
            queue,
            adapter: adapter.get_info(),
            max_samples,
        })
    }
}

/// Stderr sent to `/dev/null` while the Vulkan instance is made and its adapters listed, but only
/// where no Wayland connection can succeed (no `WAYLAND_SOCKET`, and neither `WAYLAND_DISPLAY` nor
/// `XDG_RUNTIME_DIR` an absolute path): there Mesa's device-select layer still tries one, and
/// libwayland prints "error: XDG_RUNTIME_DIR is invalid or not set in the environment." twice
/// for a render that then succeeds. wgpu enables `VK_KHR_wayland_surface` whenever the driver has
/// it (no instance flag turns it off), the layer is disabled only through the environment, and
/// this workspace sets no environment variables (`set_var` is unsafe). A failure to list
/// adapters is still reported, by our own error; stderr is restored on drop.
#[derive(Debug)]
struct QuietWaylandProbe {
    #[cfg(unix)]
    saved: Option<std::os::fd::OwnedFd>,
}

impl QuietWaylandProbe {
    #[cfg(unix)]
    fn start() -> Self {
        let none = Self { saved: None };
        let absolute = |name: &str| {
            std::env::var_os(name).is_some_and(|v| std::path::Path::new(&v).is_absolute())
        };
        if std::env::var_os("WAYLAND_SOCKET").is_some()
            || absolute("WAYLAND_DISPLAY")
            || absolute("XDG_RUNTIME_DIR")
        {
            return none;
        }
        let Ok(saved) = rustix::io::dup(std::io::stderr()) else {
            return none;
        };
        let Ok(null) = std::fs::OpenOptions::new().write(true).open("/dev/null") else {
            return none;
        };
        if rustix::stdio::dup2_stderr(&null).is_err() {
            return none;
        }
        Self { saved: Some(saved) }
    }

    #[cfg(not(unix))]
    fn start() -> Self {
        Self {}
    }
}

impl Drop for QuietWaylandProbe {
    fn drop(&mut self) {
        #[cfg(unix)]
        if let Some(saved) = self.saved.take() {
            // Nothing to report to if this fails: stderr itself is what failed.
            let _ = rustix::stdio::dup2_stderr(&saved);
        }
    }
}

/// Options of an offscreen renderer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OffscreenOptions {
    pub width: u32,
    pub height: u32,
    /// 4x MSAA where the adapter allows it.
    pub msaa: bool,
    pub shadows: bool,
    pub identity_palettes: bool,
}

impl OffscreenOptions {
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            msaa: true,
            shadows: true,
            identity_palettes: false,
        }
    }
}

#[derive(Debug)]
pub struct OffscreenRenderer {
    gpu: Gpu,
    renderer: SceneRenderer,
    width: u32,
    height: u32,
    msaa_view: Option<wgpu::TextureView>,
    color: wgpu::Texture,
    color_view: wgpu::TextureView,
    depth_view: wgpu::TextureView,
    readback: wgpu::Buffer,
    padded_row: u32,
}

impl OffscreenRenderer {
    /// A renderer with a device of its own.
    pub fn new(options: OffscreenOptions) -> Result<Self, RenderError> {
        Self::with_gpu(Gpu::new()?, options)
    }

    pub fn with_gpu(gpu: Gpu, options: OffscreenOptions) -> Result<Self, RenderError> {
        let (width, height) = (options.width, options.height);
        let max = gpu.device.limits().max_texture_dimension_2d;
        if width == 0 || height == 0 || width > max || height > max {
            return Err(RenderError::Gpu(format!(
                "image size {width}x{height} is outside 1..={max}"
            )));
        }
        // Each side may be legal and the readback buffer (rows padded to 256 bytes) still pass
        // the device's limit, or the budget's: refuse here rather than in a wgpu panic.
        let row = (u64::from(width) * 4).div_ceil(256) * 256;
        let readback = row * u64::from(height);
        let limit = gpu
            .device
            .limits()
            .max_buffer_size
            .min(duet_motion::budget::MAX_IMAGE_PIXELS * 4);
        if readback > limit {
            return Err(RenderError::Gpu(format!(
                "image size {width}x{height} needs a {readback}-byte readback buffer; at most {limit} bytes are allowed"
            )));
        }
        let samples = if options.msaa { gpu.max_samples } else { 1 };
        let mut config = RendererConfig::new(COLOR_FORMAT, samples);
        config.shadows = options.shadows;
        config.identity_palettes = options.identity_palettes;
        let renderer = SceneRenderer::new(&gpu.device, config);
        let size = wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        };
        let texture = |label, format, sample_count, usage| {
            gpu.device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size,
                mip_level_count: 1,
                sample_count,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let color = texture(
            "duet colour",
            COLOR_FORMAT,
            1,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        );
        let color_view = color.create_view(&Default::default());
        let msaa_view = (samples > 1).then(|| {
            texture(
                "duet msaa",
                COLOR_FORMAT,
                samples,
                wgpu::TextureUsages::RENDER_ATTACHMENT,
            )
            .create_view(&Default::default())
        });
        let depth_view = texture(
            "duet depth",
            config.depth_format,
            samples,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        )
        .create_view(&Default::default());
        let padded_row = (width * 4).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT)
            * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let readback = gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("duet readback"),
            size: u64::from(padded_row) * u64::from(height),
            usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
            mapped_at_creation: false,
        });
        Ok(Self {
            gpu,
            renderer,
            width,
            height,
            msaa_view,
            color,
            color_view,
            depth_view,
            readback,
            padded_row,
        })
    }

    pub fn gpu(&self) -> &Gpu {
        &self.gpu
    }

    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// The MSAA sample count in use.
    pub fn samples(&self) -> u32 {
        self.renderer.config().sample_count
    }

    pub fn add_character(&mut self, mesh: &SkinnedMesh) -> CharacterId {
        self.renderer.add_character(&self.gpu.device, mesh)
    }

    /// Renders a frame and reads it back as RGBA (sRGB).
    pub fn render(&mut self, scene: &Scene) -> Result<image::RgbaImage, RenderError> {
        let device = &self.gpu.device;
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("duet frame"),
        });
        self.renderer.prepare(
            device,
            &self.gpu.queue,
            &mut encoder,
            scene,
            self.width as f32 / self.height as f32,
        );
        {
            let sky = crate::colors::to_linear(crate::colors::SKY);
            let (view, resolve_target) = match &self.msaa_view {
                Some(msaa) => (msaa, Some(&self.color_view)),
                None => (&self.color_view, None),
            };
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("duet main pass"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view,
                    depth_slice: None,
                    resolve_target,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: f64::from(sky[0]),
                            g: f64::from(sky[1]),
                            b: f64::from(sky[2]),
                            a: 1.0,
                        }),
                        // The multisampled target is only needed until it is resolved.
                        store: if resolve_target.is_some() {
                            wgpu::StoreOp::Discard
                        } else {
                            wgpu::StoreOp::Store
                        },
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &self.depth_view,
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
        }
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &self.color,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &self.readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(self.padded_row),
                    rows_per_image: Some(self.height),
                },
            },
            wgpu::Extent3d {
                width: self.width,
                height: self.height,
                depth_or_array_layers: 1,
            },
        );
        self.gpu.queue.submit([encoder.finish()]);

        let slice = self.readback.slice(..);
        let (sender, receiver) = std::sync::mpsc::sync_channel(1);
        slice.map_async(wgpu::MapMode::Read, move |result| {
            // The receiver waits below; if it has gone, nobody needs the result.
            let _ = sender.send(result);
        });
        device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| RenderError::Gpu(e.to_string()))?;
        receiver
            .recv()
            .map_err(|e| RenderError::Gpu(e.to_string()))?
            .map_err(|e| RenderError::Gpu(e.to_string()))?;
        let mut pixels = Vec::with_capacity((self.width * self.height * 4) as usize);
        {
            let data = slice
                .get_mapped_range()
                .map_err(|e| RenderError::Gpu(e.to_string()))?;
            for row in data.chunks_exact(self.padded_row as usize) {
                pixels.extend_from_slice(&row[..(self.width * 4) as usize]);
            }
        }
        self.readback.unmap();
        image::RgbaImage::from_raw(self.width, self.height, pixels)
            .ok_or_else(|| RenderError::Image("read-back size mismatch".into()))
    }
}
