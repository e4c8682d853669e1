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
    /// Also render a still of the mannequin in its rest pose to this PNG.
    #[arg(long)]
    still: Option<PathBuf>,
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
    duet_motion::output::check(&args.out, duet_motion::output::Kind::Glb, &[])?;
    if let Some(still) = &args.still {
        duet_motion::output::check(still, duet_motion::output::Kind::Png, &[&args.out])?;
    }
    if args.skeleton.trim().is_empty() {
        bail!("--skeleton is empty: give `mixamo` or a BVH file whose skeleton to use");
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
    // Read back the way any character is loaded, so a file that would not load is never
    // written; the still is made before anything is written, and the two files are written
    // together: a still that cannot be written leaves no GLB behind, and the other way round.
    let mesh = duet_render::gltf_io::from_slice(&bytes, &name, None).with_context(|| {
        format!(
            "the mannequin for {} does not load back",
            args.out.display()
        )
    })?;
    let still = match &args.still {
        Some(path) => Some((path, render_still(&skeleton, mesh.clone())?)),
        None => None,
    };
    if let Some((path, png)) = &still {
        duet_motion::output::write_atomic(path, png)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    if let Err(e) = duet_render::gltf_io::write_file(&args.out, &bytes) {
        if let Some((path, _)) = &still {
            let _ = std::fs::remove_file(path);
        }
        return Err(e.into());
    }
    if let Some((path, _)) = &still {
        println!("wrote {}", path.display());
    }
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

/// The mannequin standing in its rest pose, seen from the front three-quarter, as PNG bytes.
fn render_still(
    skeleton: &duet_motion::Skeleton,
    mesh: duet_render::SkinnedMesh,
) -> Result<Vec<u8>> {
    use duet_render::offscreen::{OffscreenOptions, OffscreenRenderer};
    use duet_render::{Character, DrawCharacter, OrbitCamera, Scene};
    let character = Character::new(mesh, skeleton)?;
    let mut renderer = OffscreenRenderer::new(OffscreenOptions::new(480, 480))?;
    let id = renderer.add_character(&character.mesh);
    // Stand it on the floor: a skeleton whose root sits at the origin (as CMU's does) would
    // otherwise stand in it.
    let (lo, hi) = character.mesh.bounds();
    let lift = glam::Vec3::Y * -lo.y;
    let mut camera = OrbitCamera {
        yaw: 0.5,
        pitch: 0.2,
        ..Default::default()
    };
    camera.fit(lo + lift, hi + lift, 1.0);
    let mut scene = Scene::new(camera);
    let mut pose = skeleton.rest_pose();
    pose.translations[0] += lift;
    let joint_matrices = character.joint_matrices(skeleton, &pose)?;
    scene.characters.push(DrawCharacter {
        character: id,
        joint_matrices,
        color: colors::KEY_A,
    });
    let mut png = Vec::new();
    renderer
        .render(&scene)?
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .context("cannot encode the still as PNG")?;
    Ok(png)
}
