//! `duet mannequin --skeleton mixamo|FILE.bvh --out FILE.glb`: writes the skinned mannequin of a
//! skeleton. The shipped ones are regenerated with
//! `duet mannequin --skeleton mixamo --out assets/mannequin_mixamo.glb` and
//! `duet mannequin --skeleton ../shared/data/cmu-salsa/60_01_scaled.bvh --out assets/mannequin_cmu_salsa.glb`.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use duet_motion::bvh;
use duet_render::colors;

use crate::UnitArgs;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// `mixamo` for the paper's 52-joint skeleton, or a BVH file whose skeleton to use (a CMU
    /// salsa skeleton is reduced to its 21 live joints).
    #[arg(long)]
    skeleton: String,
    /// Where to write the `.glb`.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    units: UnitArgs,
}

pub fn run(args: &Args) -> Result<()> {
    if args
        .out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
        != Some("glb")
    {
        bail!("the output {} must end in .glb", args.out.display());
    }
    let (skeleton, name) = if args.skeleton.eq_ignore_ascii_case("mixamo") {
        (duet_data::mixamo::skeleton(), "mannequin_mixamo".to_owned())
    } else {
        let path = PathBuf::from(&args.skeleton);
        let clip = bvh::read_file(&path, &args.units.load_options(None))
            .with_context(|| format!("cannot load {}", path.display()))?;
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "mannequin".into());
        (
            super::characters::mannequin_skeleton(&clip.skeleton)?,
            format!("mannequin_{stem}"),
        )
    };
    let bytes = super::characters::mannequin_glb(&skeleton, &name, colors::KEY_A)?;
    duet_render::gltf_io::write_file(&args.out, &bytes)?;
    // Read it back the way any character is loaded, so a file that would not load is never left
    // behind silently.
    let mesh = duet_render::gltf_io::load_character(&args.out)?;
    println!(
        "wrote {}: {} joints, {} vertices, {} triangles, {} bytes",
        args.out.display(),
        mesh.skin.names.len(),
        mesh.vertices.len(),
        mesh.indices.len() / 3,
        bytes.len()
    );
    Ok(())
}
