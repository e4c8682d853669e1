//! duet's renderer: two skinned characters on a lit ground with shadows, drawn with wgpu.
//!
//! A leaf of the workspace: it knows skeletons, poses and meshes (`duet-motion`), never the editor
//! or the network. The pieces, from the bottom up:
//!
//! - [`mannequin`] builds a skinned body around any skeleton; [`gltf_io`] writes and reads skinned
//!   `.glb` characters and exports two-character animations;
//! - [`rig`] drives any skin from one of our skeletons by joint name;
//! - [`camera`] orbits, pans and zooms, and [`picking`] finds the character and joint under a
//!   screen point;
//! - [`gpu`] holds the GPU resources with `prepare`/`paint` methods that take a device, queue and
//!   render pass from outside (an egui paint callback), and [`offscreen`] owns a device and reads
//!   frames back; [`capture`] writes them as PNG, GIF or MP4.

pub mod camera;
pub mod capture;
pub mod character;
pub mod colors;
pub mod gltf_io;
pub mod gpu;
pub mod mannequin;
pub mod mesh;
pub mod offscreen;
pub mod picking;
pub mod rig;
pub mod scene;
pub mod shaders;

/// The wgpu this crate draws with, for callers that hand it devices and passes.
pub use wgpu;

pub use camera::OrbitCamera;
pub use character::Character;
pub use mesh::{Skin, SkinnedMesh, SkinnedVertex};
pub use offscreen::OffscreenRenderer;
pub use rig::Rig;
pub use scene::{DrawCharacter, Polyline, Scene};

/// What can go wrong in the renderer.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("mesh '{name}': {why}")]
    BadMesh { name: String, why: String },
    #[error("skeleton {0}")]
    BadSkeleton(String),
    #[error(
        "only {matched} of the character's joints match the skeleton by name, {needed} are needed \
         (character joints: {skin}, ...; skeleton joints: {skeleton}, ...)"
    )]
    TooFewJoints {
        matched: usize,
        needed: usize,
        skin: String,
        skeleton: String,
    },
    #[error("a pose of {pose} joints does not fit a skeleton of {skeleton}")]
    PoseMismatch { pose: usize, skeleton: usize },
    #[error("the pose is not finite (NaN or infinite values)")]
    NonFinitePose,
    /// The command was interrupted (Ctrl-C): a frame sink takes no more frames.
    #[error("interrupted")]
    Interrupted,
    #[error("glTF: {0}")]
    Gltf(String),
    /// A character file that cannot be used: which file, what is wrong with it, and (in `why`)
    /// what would be accepted.
    #[error("cannot load the character {}: {why}", path.display())]
    BadCharacter {
        path: std::path::PathBuf,
        why: String,
    },
    #[error("cannot read or write {path}: {source}")]
    Io {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    #[error("no graphics adapter: {0}")]
    NoAdapter(String),
    #[error("GPU: {0}")]
    Gpu(String),
    #[error("image: {0}")]
    Image(String),
    #[error("video: {0}")]
    Video(String),
}
