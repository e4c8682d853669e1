//! `duet bench --render [--width 1280 --height 720 --frames 60]`: frames per second of offscreen
//! rendering of two Mixamo mannequins in motion, with and without MSAA and shadows, each against
//! the plain configuration measured in the same run.

use std::time::Instant;

use anyhow::{Result, bail};
use duet_motion::{Pose, Skeleton};
use duet_render::offscreen::{Gpu, OffscreenOptions, OffscreenRenderer};
use duet_render::{DrawCharacter, OrbitCamera, Scene, colors};
use glam::{Quat, Vec3};

#[derive(Debug, clap::Args)]
pub struct RenderArgs {
    /// Measure offscreen rendering.
    #[arg(long)]
    pub render: bool,
    /// Image width in pixels, for --render and --editor.
    #[arg(long, default_value_t = 1280)]
    pub width: u32,
    /// Image height in pixels, for --render and --editor.
    #[arg(long, default_value_t = 720)]
    pub height: u32,
    /// Frames timed per configuration (after 3 warm-up frames).
    #[arg(long, default_value_t = 60)]
    pub frames: usize,
}

/// A deterministic walk-like motion: arms and legs swing, the body turns slowly.
fn pose_at(skeleton: &Skeleton, t: f32, phase: f32) -> Pose {
    let mut pose = skeleton.rest_pose();
    let swing = (t * 4.0 + phase).sin();
    let mut turn = |name: &str, q: Quat| {
        if let Some(j) = skeleton.find(name) {
            pose.rotations[j] = q;
        }
    };
    turn(
        "LeftArm",
        Quat::from_rotation_z(-1.1) * Quat::from_rotation_y(0.6 * swing),
    );
    turn(
        "RightArm",
        Quat::from_rotation_z(1.1) * Quat::from_rotation_y(0.6 * swing),
    );
    turn("LeftForeArm", Quat::from_rotation_y(-1.2 - 0.3 * swing));
    turn("RightForeArm", Quat::from_rotation_y(1.2 - 0.3 * swing));
    turn("LeftUpLeg", Quat::from_rotation_x(-0.5 * swing));
    turn("RightUpLeg", Quat::from_rotation_x(0.5 * swing));
    turn("LeftLeg", Quat::from_rotation_x(0.6 * (1.0 + swing)));
    turn("RightLeg", Quat::from_rotation_x(0.6 * (1.0 - swing)));
    pose.rotations[0] = Quat::from_rotation_y(0.3 * t);
    pose
}

pub fn run(args: &RenderArgs) -> Result<()> {
    if args.frames == 0 {
        bail!("--frames must be at least 1");
    }
    let skeleton = duet_data::mixamo::skeleton();
    let character = super::characters::load(&skeleton, None, 0)?;
    let gpu = Gpu::new()?;
    println!(
        "offscreen rendering, {}x{}, 2 Mixamo mannequins ({} triangles each), {} frames per configuration, on {} ({:?})",
        args.width,
        args.height,
        character.mesh.indices.len() / 3,
        args.frames,
        gpu.adapter.name,
        gpu.adapter.device_type
    );
    let configurations = [
        (false, false, "plain"),
        (false, true, "shadows"),
        (true, false, "4x MSAA"),
        (true, true, "4x MSAA + shadows"),
    ];
    let mut baseline = None;
    for (msaa, shadows, label) in configurations {
        if msaa && gpu.max_samples < 4 {
            println!("{label:>20}: skipped, the adapter has no 4x MSAA for this format");
            continue;
        }
        let mut options = OffscreenOptions::new(args.width, args.height);
        options.msaa = msaa;
        options.shadows = shadows;
        let mut renderer = OffscreenRenderer::with_gpu(gpu.clone(), options)?;
        let id = renderer.add_character(&character.mesh);
        let mut camera = OrbitCamera {
            yaw: 0.6,
            pitch: 0.25,
            ..Default::default()
        };
        camera.fit(
            Vec3::new(-1.6, 0.0, -0.6),
            Vec3::new(1.6, 1.8, 0.6),
            args.width as f32 / args.height as f32,
        );
        let mut frame = |k: usize| -> Result<()> {
            let t = k as f32 / 30.0;
            let mut scene = Scene::new(camera);
            for (i, x) in [-1.0f32, 1.0].into_iter().enumerate() {
                let mut pose = pose_at(&skeleton, t, i as f32 * 1.5);
                pose.translations[0] += Vec3::new(x, 0.0, 0.0);
                let joint_matrices = character.joint_matrices(&skeleton, &pose)?;
                scene.characters.push(DrawCharacter {
                    character: id,
                    joint_matrices,
                    color: colors::character(i, true),
                });
            }
            renderer.render(&scene)?;
            Ok(())
        };
        for k in 0..3 {
            frame(k)?;
        }
        let start = Instant::now();
        for k in 0..args.frames {
            frame(k)?;
        }
        let seconds = start.elapsed().as_secs_f64();
        let fps = args.frames as f64 / seconds.max(1e-9);
        let base = *baseline.get_or_insert(fps);
        println!(
            "{label:>20}: {fps:7.1} frames/s, {:6.2} ms/frame, {:.2}x the plain rate",
            1000.0 * seconds / args.frames as f64,
            fps / base
        );
    }
    Ok(())
}
