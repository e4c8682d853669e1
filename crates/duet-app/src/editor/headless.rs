//! The editor without a window: an egui context, a wgpu device of its own and egui_wgpu's
//! renderer drawing every frame of the real editor UI (viewport paint callback included) into a
//! texture. `duet bench --editor` times frames with it.

use anyhow::{Context, Result, anyhow};
use duet_render::wgpu;

use super::app::EditorApp;
use super::viewport::SurfaceInfo;

/// What eframe's window gets on the adapters duet runs on (`egui_wgpu::preferred_framebuffer_format`
/// picks a non-sRGB format first), so that egui draws here as in the window.
const TARGET_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

pub struct Headless {
    ctx: egui::Context,
    state: egui_wgpu::RenderState,
    target: wgpu::TextureView,
    size: [u32; 2],
    time: f64,
}

impl std::fmt::Debug for Headless {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Headless({}x{})", self.size[0], self.size[1])
    }
}

impl Headless {
    /// A device on the default adapter (honouring `WGPU_BACKEND`) and a `width` x `height` target.
    pub fn new(width: u32, height: u32) -> Result<Self> {
        let setup = egui_wgpu::WgpuSetup::without_display_handle();
        let instance = pollster::block_on(setup.new_instance());
        let config = egui_wgpu::WgpuConfiguration {
            wgpu_setup: setup,
            ..Default::default()
        };
        let mut state = pollster::block_on(egui_wgpu::RenderState::create(
            &config,
            &instance,
            None,
            egui_wgpu::RendererOptions::default(),
        ))
        .map_err(|e| anyhow!("no graphics adapter for the editor: {e}"))?;
        state.target_format = TARGET_FORMAT;
        *state.renderer.write() = egui_wgpu::Renderer::new(
            &state.device,
            TARGET_FORMAT,
            egui_wgpu::RendererOptions::default(),
        );
        let target = state
            .device
            .create_texture(&wgpu::TextureDescriptor {
                label: Some("duet headless editor"),
                size: wgpu::Extent3d {
                    width,
                    height,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: TARGET_FORMAT,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
                view_formats: &[],
            })
            .create_view(&Default::default());
        Ok(Self {
            ctx: egui::Context::default(),
            state,
            target,
            size: [width, height],
            time: 0.0,
        })
    }

    pub fn surface(&self) -> SurfaceInfo {
        SurfaceInfo::from_render_state(&self.state)
    }

    /// The frame's size in pixels.
    pub fn size(&self) -> [u32; 2] {
        self.size
    }

    pub fn adapter_name(&self) -> String {
        self.state.adapter.get_info().name
    }

    /// Runs one frame of the editor (logic and UI) `dt` seconds after the last, draws it, and
    /// waits until the GPU has finished.
    pub fn frame(&mut self, app: &mut EditorApp, dt: f64) -> Result<()> {
        self.time += dt;
        let size = egui::vec2(self.size[0] as f32, self.size[1] as f32);
        let input = egui::RawInput {
            screen_rect: Some(egui::Rect::from_min_size(egui::Pos2::ZERO, size)),
            time: Some(self.time),
            predicted_dt: dt as f32,
            ..Default::default()
        };
        let mut output = self.ctx.run_ui(input, |ui| {
            app.frame_logic(ui.ctx());
            app.frame_ui(ui);
        });
        let device = &self.state.device;
        let queue = &self.state.queue;
        let mut renderer = self.state.renderer.write();
        // Texture deltas must be drained (epaint checks that none is dropped unapplied).
        let set: Vec<_> = output.textures_delta.set.drain().collect();
        let free: Vec<_> = output.textures_delta.free.drain().collect();
        for (id, deltas) in &set {
            for delta in deltas {
                renderer.update_texture(device, queue, *id, delta);
            }
        }
        let ppp = output.pixels_per_point;
        let jobs = self.ctx.tessellate(output.shapes, ppp);
        let screen = egui_wgpu::ScreenDescriptor {
            size_in_pixels: self.size,
            pixels_per_point: ppp,
        };
        let mut encoder = device.create_command_encoder(&Default::default());
        let extra = renderer.update_buffers(device, queue, &mut encoder, &jobs, &screen);
        {
            let mut pass = encoder
                .begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("duet headless editor"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view: &self.target,
                        resolve_target: None,
                        depth_slice: None,
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                            store: wgpu::StoreOp::Store,
                        },
                    })],
                    ..Default::default()
                })
                .forget_lifetime();
            renderer.render(&mut pass, &jobs, &screen);
        }
        queue.submit(extra.into_iter().chain(std::iter::once(encoder.finish())));
        device
            .poll(wgpu::PollType::wait_indefinitely())
            .context("the GPU did not finish the frame")?;
        for id in &free {
            renderer.free_texture(id);
        }
        Ok(())
    }
}
