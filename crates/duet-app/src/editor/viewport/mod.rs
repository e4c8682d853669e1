//! The 3D viewport: an egui_wgpu paint callback that draws a [`duet_render::Scene`] with
//! [`duet_render::gpu::SceneRenderer`] (kept in the callback resources), and the mouse camera:
//! drag to orbit, right or middle drag (or shift-drag) to pan, scroll to zoom.

mod target;

use std::sync::Arc;

use duet_render::gpu::Quality;
use duet_render::{OrbitCamera, Scene, SkinnedMesh, wgpu};
use egui_wgpu::{CallbackResources, CallbackTrait, ScreenDescriptor};
use glam::Vec2;

pub use target::ViewportGpu;

/// The character meshes the renderer should hold; a new generation replaces them all (a model
/// for another skeleton needs other mannequins).
#[derive(Debug, Default)]
pub struct MeshSet {
    pub generation: u64,
    pub meshes: Vec<SkinnedMesh>,
    /// The same characters in fewer triangles (same skins), drawn at [`Quality::Light`]; empty
    /// where there is none, and then `meshes` are drawn.
    pub light: Vec<SkinnedMesh>,
}

impl MeshSet {
    /// The meshes the 3D view draws at `quality`.
    pub fn at(&self, quality: Quality) -> &[SkinnedMesh] {
        if quality == Quality::Light && self.light.len() == self.meshes.len() {
            &self.light
        } else {
            &self.meshes
        }
    }
}

/// What the GPU side needs to know about egui's target, read once from the render state.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceInfo {
    pub target_format: wgpu::TextureFormat,
    /// Whether the adapter can multisample the scene 4x.
    pub msaa: bool,
    /// The quality the adapter gets unless the user chooses ([`Quality::for_adapter`]).
    pub quality: Quality,
}

impl SurfaceInfo {
    pub fn from_render_state(state: &egui_wgpu::RenderState) -> Self {
        let features = state
            .adapter
            .get_texture_format_features(wgpu::TextureFormat::Rgba8UnormSrgb);
        Self {
            target_format: state.target_format,
            msaa: features.flags.sample_count_supported(4),
            quality: Quality::for_adapter(state.adapter.get_info().device_type),
        }
    }
}

/// One frame of the viewport, handed to egui_wgpu.
struct ViewportCallback {
    scene: Scene,
    size: [u32; 2],
    meshes: Arc<MeshSet>,
    surface: SurfaceInfo,
    quality: Quality,
}

impl CallbackTrait for ViewportCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        _screen: &ScreenDescriptor,
        encoder: &mut wgpu::CommandEncoder,
        resources: &mut CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        if resources
            .get::<ViewportGpu>()
            .is_none_or(|gpu| gpu.quality != self.quality)
        {
            resources.insert(ViewportGpu::new(
                device,
                self.surface.msaa,
                self.surface.target_format,
                self.quality,
            ));
        }
        if let Some(gpu) = resources.get_mut::<ViewportGpu>() {
            if gpu.meshes_generation != self.meshes.generation {
                gpu.reset_renderer(device);
                for mesh in self.meshes.at(self.quality) {
                    gpu.renderer.add_character(device, mesh);
                }
                gpu.meshes_generation = self.meshes.generation;
            }
            gpu.draw(device, queue, encoder, &self.scene, self.size);
        }
        Vec::new()
    }

    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &CallbackResources,
    ) {
        if let Some(gpu) = resources.get::<ViewportGpu>() {
            gpu.blit(pass);
        }
    }
}

/// Allocates the viewport in the remaining space of `ui` and applies the camera's mouse input
/// (unless the gizmo holds the mouse). The caller applies its own input to the response, then
/// draws with [`paint`], so that what a drag changed is drawn in the same frame.
pub fn allocate(
    ui: &mut egui::Ui,
    camera: &mut OrbitCamera,
    gizmo_has_mouse: bool,
) -> egui::Response {
    let (rect, response) =
        ui.allocate_exact_size(ui.available_size(), egui::Sense::click_and_drag());
    response.widget_info(|| egui::WidgetInfo::labeled(egui::Role::Canvas, true, "3D viewport"));
    let response = response.on_hover_cursor(egui::CursorIcon::Crosshair);
    if !gizmo_has_mouse {
        apply_camera_input(ui, &response, camera, rect);
    }
    response
}

/// Queues the scene's paint callback into `rect` at `quality`. The callback draws the scene only
/// when it differs from the one it drew last (else it copies the last image again).
pub fn paint(
    ui: &egui::Ui,
    rect: egui::Rect,
    scene: Scene,
    meshes: &Arc<MeshSet>,
    surface: Option<SurfaceInfo>,
    quality: Quality,
) {
    match surface {
        Some(surface) => {
            let ppp = ui.ctx().pixels_per_point() * quality.render_scale();
            let size = [
                (rect.width() * ppp).round().max(1.0) as u32,
                (rect.height() * ppp).round().max(1.0) as u32,
            ];
            ui.painter().add(egui_wgpu::Callback::new_paint_callback(
                rect,
                ViewportCallback {
                    scene,
                    size,
                    meshes: meshes.clone(),
                    surface,
                    quality,
                },
            ));
        }
        None => {
            ui.painter().text(
                rect.center(),
                egui::Align2::CENTER_CENTER,
                "no wgpu renderer: the 3D view is unavailable",
                egui::FontId::proportional(14.0),
                ui.visuals().warn_fg_color,
            );
        }
    }
}

fn apply_camera_input(
    ui: &egui::Ui,
    response: &egui::Response,
    camera: &mut OrbitCamera,
    rect: egui::Rect,
) {
    let delta = response.drag_delta();
    let shift = ui.input(|i| i.modifiers.shift);
    if response.dragged_by(egui::PointerButton::Primary) && !shift {
        camera.orbit(-delta.x * 0.008, delta.y * 0.008);
    } else if response.dragged_by(egui::PointerButton::Secondary)
        || response.dragged_by(egui::PointerButton::Middle)
        || (response.dragged_by(egui::PointerButton::Primary) && shift)
    {
        camera.pan(Vec2::new(delta.x, delta.y), rect.height());
    }
    if response.hovered() {
        let scroll = ui.input(|i| i.smooth_scroll_delta.y);
        if scroll != 0.0 {
            camera.zoom((-scroll * 0.002).exp());
        }
    }
}

/// The viewport pixel (origin at the viewport's top left) of a screen position.
pub fn local_pixel(rect: egui::Rect, pos: egui::Pos2) -> Vec2 {
    Vec2::new(pos.x - rect.min.x, pos.y - rect.min.y)
}

/// The viewport's size in points as a vector, for camera rays and projections.
pub fn size_of(rect: egui::Rect) -> Vec2 {
    Vec2::new(rect.width().max(1.0), rect.height().max(1.0))
}
