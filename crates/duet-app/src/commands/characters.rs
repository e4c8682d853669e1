//! Characters for the commands that draw or export motion: a user's `.glb`, or a mannequin built
//! for the motion's skeleton.

use std::path::Path;

use anyhow::{Context, Result};
use duet_motion::Skeleton;
use duet_render::gltf_io::{self, ExportCharacter};
use duet_render::mannequin::Detail;
use duet_render::{Character, SkinnedMesh, colors};

/// The skeleton a mannequin is built on: the CMU salsa skeleton loses its finger and eye joints
/// (they carry no motion), any other skeleton is used as it is.
pub fn mannequin_skeleton(skeleton: &Skeleton) -> Result<Skeleton> {
    if duet_data::cmu::is_salsa(skeleton) {
        Ok(duet_data::cmu::live_skeleton(skeleton)?)
    } else {
        Ok(skeleton.clone())
    }
}

/// The mannequin of a skeleton as GLB bytes (what `duet mannequin` writes).
pub fn mannequin_glb(skeleton: &Skeleton, name: &str, color: [f32; 4]) -> Result<Vec<u8>> {
    mannequin_glb_at(skeleton, name, color, Detail::Full)
}

/// [`mannequin_glb`] at a chosen tessellation.
fn mannequin_glb_at(
    skeleton: &Skeleton,
    name: &str,
    color: [f32; 4],
    detail: Detail,
) -> Result<Vec<u8>> {
    let mesh = duet_render::mannequin::generate_at(skeleton, name, detail)?;
    let character = ExportCharacter {
        name,
        prefix: "",
        skeleton,
        mesh: &mesh,
        color,
        poses: None,
    };
    Ok(gltf_io::to_glb(&[character], 30.0)?)
}

/// A character for motion on `skeleton`: the user's file, or a mannequin. The mannequin goes
/// through the GLB writer and reader, the path every user character takes.
pub fn load(skeleton: &Skeleton, user: Option<&Path>, index: usize) -> Result<Character> {
    // The loader's refusals name the file, what is wrong with it and what is accepted.
    let mesh: SkinnedMesh = match user {
        Some(path) => gltf_io::load_character(path)?,
        None => mannequin_mesh(skeleton, index, Detail::Full)?,
    };
    let character = Character::new(mesh, skeleton);
    match user {
        Some(path) => character.with_context(|| {
            format!(
                "the character {} does not fit the motion's skeleton",
                path.display()
            )
        }),
        None => character.context("the mannequin does not fit the motion's skeleton"),
    }
}

/// The mannequin mesh of character `index` for motion on `skeleton` at `detail`, through the GLB
/// writer and reader as [`load`] makes it: every detail comes out with the same skin.
pub fn mannequin_mesh(skeleton: &Skeleton, index: usize, detail: Detail) -> Result<SkinnedMesh> {
    let body = mannequin_skeleton(skeleton)?;
    let bytes = mannequin_glb_at(&body, "mannequin", colors::character(index, true), detail)?;
    Ok(gltf_io::from_slice(&bytes, "mannequin", None)?)
}
