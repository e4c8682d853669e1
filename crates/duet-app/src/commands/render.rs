//! `duet render --motion A.bvh B.bvh [--keys K.json] --out out.gif|out.mp4|DIR`: draws two
//! characters headless (no window or display server) and writes a GIF, an MP4 (through ffmpeg) or
//! a folder of PNGs.
//!
//! `--keys` names a JSON file `{"keys": [30, 60]}`: output frames (at `--fps`) at which the
//! characters stand in a keypose and are drawn solid blue and red; every other frame is drawn in
//! the in-between colours, light blue and pink. Without `--keys` every frame is drawn solid.

use duet_motion::output;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use duet_motion::{Clip, bvh};
use duet_render::camera::CameraAngles;
use duet_render::capture::FrameSink;
use duet_render::offscreen::{OffscreenOptions, OffscreenRenderer};
use duet_render::{Character, DrawCharacter, OrbitCamera, Polyline, Scene, colors};
use glam::Vec3;

use crate::UnitArgs;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The two characters' BVH files (first drawn blue, second red).
    #[arg(long, num_args = 2, required = true, value_names = ["A.bvh", "B.bvh"])]
    motion: Vec<PathBuf>,
    /// JSON `{"keys": [frame, ...]}`: frames drawn solid as keyposes.
    #[arg(long)]
    keys: Option<PathBuf>,
    /// Two more BVH files drawn as translucent ghosts (ground truth or a baseline).
    #[arg(long, num_args = 2, value_names = ["GA.bvh", "GB.bvh"])]
    ghost: Vec<PathBuf>,
    /// Draw each character's root path on the ground.
    #[arg(long)]
    trajectories: bool,
    /// A skinned `.glb` character to use for both instead of the generated mannequins.
    #[arg(long)]
    character: Option<PathBuf>,
    /// `out.gif`, `out.mp4`, or a folder for a PNG sequence.
    #[arg(long)]
    out: PathBuf,
    #[arg(long, default_value_t = 640)]
    width: u32,
    #[arg(long, default_value_t = 360)]
    height: u32,
    /// Output frame rate; the motion is resampled to it.
    #[arg(long, default_value_t = 30.0)]
    fps: f32,
    /// Render at most this many seconds from the start.
    #[arg(long)]
    seconds: Option<f32>,
    /// View: front, side, top, three-quarter, or YAW,PITCH in degrees.
    #[arg(long, default_value = "three-quarter")]
    camera: CameraAngles,
    /// Turn off 4x multisampling.
    #[arg(long)]
    no_msaa: bool,
    /// Turn off the shadow map.
    #[arg(long)]
    no_shadows: bool,
    #[command(flatten)]
    units: UnitArgs,
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Keys {
    keys: Vec<usize>,
}

fn read_keys(path: &Path) -> Result<BTreeSet<usize>> {
    let text = duet_motion::budget::read_text(path, duet_motion::budget::MAX_JSON_BYTES)?;
    let keys: Keys = serde_json::from_str(&text)
        .with_context(|| format!("{} is not {{\"keys\": [frame, ...]}}", path.display()))?;
    Ok(keys.keys.into_iter().collect())
}

/// A clip and the character that shows it.
struct Actor {
    clip: Clip,
    character: Character,
    name: String,
}

fn load_actor(path: &Path, args: &Args, index: usize) -> Result<Actor> {
    let mut clip = bvh::read_file(path, &args.units.load_options(None))
        .with_context(|| format!("cannot load {}", path.display()))?;
    // Cut to --seconds before resampling: only what is drawn is resampled (and budgeted).
    if let Some(seconds) = args.seconds {
        let keep = (f64::from(seconds) * f64::from(clip.fps)).ceil() as usize + 1;
        clip.poses.truncate(keep.max(1));
    }
    let clip = clip
        .try_resampled(args.fps)
        .with_context(|| format!("cannot resample {}", path.display()))?;
    let character = super::characters::load(&clip.skeleton, args.character.as_deref(), index)?;
    Ok(Actor {
        clip,
        character,
        name: path.display().to_string(),
    })
}

/// A box around every joint of every actor over the clip (every 5th frame is enough), with the
/// floor in it.
fn motion_bounds(actors: &[&Actor], frames: usize) -> (Vec3, Vec3) {
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    for actor in actors {
        for f in (0..frames.min(actor.clip.frame_count())).step_by(5) {
            for p in actor.clip.world_positions(f) {
                if p.is_finite() {
                    lo = lo.min(p);
                    hi = hi.max(p);
                }
            }
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return (Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 2.0, 1.0));
    }
    (lo.min(Vec3::new(lo.x, 0.0, lo.z)), hi)
}

pub fn run(args: &Args) -> Result<()> {
    if !(args.fps.is_finite() && args.fps > 0.0 && args.fps <= 240.0) {
        bail!("--fps {} is outside (0, 240]", args.fps);
    }
    if let Some(seconds) = args.seconds
        && !(seconds.is_finite() && seconds > 0.0 && seconds <= 86_400.0)
    {
        bail!("--seconds {seconds} is outside (0, 86400]");
    }
    super::check_image_size(args.width, args.height)?;
    let inputs: Vec<&Path> = args
        .motion
        .iter()
        .chain(&args.ghost)
        .chain(&args.keys)
        .chain(&args.character)
        .map(PathBuf::as_path)
        .collect();
    check_recording(&args.out, &inputs)?;
    let keys = match &args.keys {
        Some(path) => Some(read_keys(path)?),
        None => None,
    };
    let actors = [
        load_actor(&args.motion[0], args, 0)?,
        load_actor(&args.motion[1], args, 1)?,
    ];
    let ghosts: Vec<Actor> = args
        .ghost
        .iter()
        .enumerate()
        .map(|(i, p)| load_actor(p, args, i))
        .collect::<Result<_>>()?;
    let mut frames = actors[0]
        .clip
        .frame_count()
        .min(actors[1].clip.frame_count());
    if let Some(seconds) = args.seconds {
        if !(seconds.is_finite() && seconds > 0.0) {
            bail!("--seconds {seconds} must be positive");
        }
        frames = frames.min((seconds * args.fps).round().max(1.0) as usize);
    }

    let mut options = OffscreenOptions::new(args.width, args.height);
    options.msaa = !args.no_msaa;
    options.shadows = !args.no_shadows;
    let mut renderer = OffscreenRenderer::new(options)?;
    let ids: Vec<usize> = actors
        .iter()
        .chain(&ghosts)
        .map(|a| renderer.add_character(&a.character.mesh))
        .collect();

    let all: Vec<&Actor> = actors.iter().chain(&ghosts).collect();
    let (lo, hi) = motion_bounds(&all, frames);
    let mut camera = OrbitCamera {
        yaw: args.camera.yaw_deg.to_radians(),
        pitch: args.camera.pitch_deg.to_radians(),
        ..Default::default()
    };
    camera.fit(lo, hi, args.width as f32 / args.height as f32);
    let lines: Vec<Polyline> = if args.trajectories {
        actors
            .iter()
            .enumerate()
            .map(|(i, a)| Polyline {
                points: (0..frames)
                    .map(|f| a.clip.world_positions(f)[0] * Vec3::new(1.0, 0.0, 1.0))
                    .collect(),
                color: if i == 0 {
                    colors::TRAJECTORY_A
                } else {
                    colors::TRAJECTORY_B
                },
            })
            .collect()
    } else {
        Vec::new()
    };

    let mut sink = FrameSink::create(&args.out, args.width, args.height, args.fps)?;
    let mut render_time = 0.0f64;
    let started = Instant::now();
    for f in 0..frames {
        let keypose = keys.as_ref().is_none_or(|k| k.contains(&f));
        let mut scene = Scene::new(camera);
        scene.lines = lines.clone();
        for (i, actor) in all.iter().enumerate() {
            let frame = f.min(actor.clip.frame_count().saturating_sub(1));
            let matrices = actor
                .character
                .joint_matrices(&actor.clip.skeleton, &actor.clip.poses[frame])
                .with_context(|| format!("frame {frame} of {}", actor.name))?;
            let color = if i < 2 {
                colors::character(i, keypose)
            } else {
                colors::GHOST
            };
            scene.characters.push(DrawCharacter {
                character: ids[i],
                joint_matrices: matrices,
                color,
            });
        }
        let t = Instant::now();
        let image = renderer.render(&scene)?;
        render_time += t.elapsed().as_secs_f64();
        sink.push(&image)
            .with_context(|| format!("cannot write frame {f} to {}", args.out.display()))?;
    }
    sink.finish()?;
    let total = started.elapsed().as_secs_f64();
    println!(
        "wrote {}: {frames} frames at {}x{} ({:.1} s of motion); offscreen rendering {:.1} frames/s, {:.1} frames/s with encoding, on {} ({}x MSAA)",
        args.out.display(),
        args.width,
        args.height,
        frames as f32 / args.fps,
        frames as f64 / render_time.max(1e-9),
        frames as f64 / total.max(1e-9),
        renderer.gpu().adapter.name,
        renderer.samples(),
    );
    Ok(())
}

/// Refuses a recording target that would replace one of `inputs` or a file of another kind: a
/// `.gif` or `.mp4` may replace only a file of its kind, PNG frames go to a folder.
pub(crate) fn check_recording(out: &Path, inputs: &[&Path]) -> Result<()> {
    match output::Kind::from_extension(out) {
        Some(kind @ (output::Kind::Gif | output::Kind::Mp4)) => output::check(out, kind, inputs)?,
        _ if out.is_file() => bail!(
            "{} exists and is a file: PNG frames go to a folder (or give .gif or .mp4)",
            out.display()
        ),
        _ => {}
    }
    Ok(())
}
