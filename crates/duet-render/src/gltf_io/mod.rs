//! glTF 2.0 in and out: skinned characters as `.glb`, written with the `gltf` crate's JSON types
//! and read back with its document API.

mod builder;
mod read;
mod write;

pub use read::{CHARACTER_ACCEPTED, from_slice, load_character};
pub use write::{ExportCharacter, to_glb};

use std::path::Path;

use crate::RenderError;

/// Writes GLB bytes to a file, whole or not at all (through a temporary file).
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<(), RenderError> {
    duet_motion::output::write_atomic(path, bytes).map_err(|source| RenderError::Io {
        path: path.to_owned(),
        source,
    })
}

#[cfg(test)]
mod tests;
