//! `duet bench --editor [--width 1280 --height 720 --frames 60]`: the editor's two figures.
//!
//! - Latency from an edit to the first new chunk ready for the renderer, measured by the engine
//!   (`duet_engine::bench::edit_latency`: the worker idle and the worker streaming, against one
//!   network step), and once more through the editor itself (edit, request, poll, track).
//! - Frames per second of the editor: the real UI (panels, timeline, plots and the viewport's
//!   paint callback) drawn headless at the given size while the motion plays, against the plain
//!   offscreen renderer drawing the same scene at the same size in the same run.

use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use duet_engine::scene::{SceneEdit, Who};
use duet_render::offscreen::{OffscreenOptions, OffscreenRenderer};

use crate::editor::headless::Headless;
use crate::editor::{EditorApp, QualityChoice, Startup};

#[derive(Debug, clap::Args)]
pub struct EditorArgs {
    /// Measure the editor: edit-to-chunk latency and viewport frames per second.
    #[arg(long)]
    pub editor: bool,
    /// Edits timed for the latency.
    #[arg(long, default_value_t = 30)]
    pub edits: usize,
}

/// Waits (bounded) until the editor's latest request is complete.
fn settle(app: &mut EditorApp, headless: &mut Headless) -> Result<()> {
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        app.wait_for_event(Duration::from_millis(20));
        headless.frame(app, 1.0 / 60.0)?;
        if app.model_label().is_some()
            && app.requested_revision().is_some()
            && app.track().is_complete()
        {
            return Ok(());
        }
        if Instant::now() > deadline {
            bail!(
                "the editor did not finish its in-between: {}",
                app.status().text
            );
        }
    }
}

/// Milliseconds from each of `edits` edits to the first chunk of its request, through the
/// editor (its request, its worker, its track).
fn through_editor(
    app: &mut EditorApp,
    headless: &mut Headless,
    edits: usize,
    edit: impl Fn(&mut EditorApp, usize),
) -> Result<duet_engine::bench::Stats> {
    let mut times = Vec::with_capacity(edits);
    for k in 0..edits {
        let start = Instant::now();
        edit(app, k);
        app.sync_request();
        while app.first_chunk_latency().is_none() {
            if !app.wait_for_event(Duration::from_secs(10)) && start.elapsed().as_secs() > 30 {
                bail!("no chunk within 30 s of an edit");
            }
        }
        times.push(start.elapsed().as_secs_f64() * 1e3);
        settle(app, headless)?;
    }
    Ok(duet_engine::bench::Stats::of(times))
}

/// How the window is driven while a request streams.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Drive {
    /// As the window does now: asleep until the worker wakes it, then one frame.
    Woken,
    /// As it did before the worker could wake it: frames back to back while generating.
    Steady,
}

/// Milliseconds from each of `edits` root edits to the end of the first frame that draws its
/// first chunk, frames drawn (and waited for on the GPU) as `drive` says.
fn edit_to_screen(
    app: &mut EditorApp,
    headless: &mut Headless,
    edits: usize,
    drive: Drive,
) -> Result<duet_engine::bench::Stats> {
    let mut times = Vec::with_capacity(edits);
    for k in 0..edits {
        let delta = if k % 2 == 0 { 0.05 } else { -0.05 };
        let start = Instant::now();
        app.apply_edit(SceneEdit::Translate {
            key: 0,
            who: Who::A,
            delta: [delta, 0.0],
        });
        // The frame of the edit itself: its ghost moves and its request goes out.
        headless.frame(app, 1.0 / 60.0)?;
        // A frame polls the worker before it draws: once the first chunk is in after a frame,
        // that frame drew it.
        while app.first_chunk_latency().is_none() {
            if drive == Drive::Woken {
                app.wait_for_event(Duration::from_secs(1));
            }
            headless.frame(app, 1.0 / 60.0)?;
            if start.elapsed() > Duration::from_secs(30) {
                bail!("no chunk on screen within 30 s of an edit");
            }
        }
        times.push(start.elapsed().as_secs_f64() * 1e3);
        settle(app, headless)?;
    }
    Ok(duet_engine::bench::Stats::of(times))
}

/// Frames per second of the window over `frames` frames while a keypose is dragged: each frame
/// one more small move of the keypose (one new request), as a mouse drag makes.
fn dragging_fps(app: &mut EditorApp, headless: &mut Headless, frames: usize) -> Result<f64> {
    let start = Instant::now();
    for k in 0..frames {
        let delta = if (k / 10) % 2 == 0 { 0.01 } else { -0.01 };
        app.apply_edit(SceneEdit::Translate {
            key: 0,
            who: Who::A,
            delta: [delta, 0.0],
        });
        app.poll_worker();
        headless.frame(app, 1.0 / 30.0)?;
    }
    let fps = frames as f64 / start.elapsed().as_secs_f64().max(1e-9);
    settle(app, headless)?;
    Ok(fps)
}

/// Frames per second of the window while the motion plays.
fn playing_fps(app: &mut EditorApp, headless: &mut Headless, frames: usize) -> Result<f64> {
    app.set_playback(0.0, true);
    for _ in 0..3 {
        headless.frame(app, 1.0 / 30.0)?;
    }
    let start = Instant::now();
    for _ in 0..frames {
        headless.frame(app, 1.0 / 30.0)?;
    }
    let fps = frames as f64 / start.elapsed().as_secs_f64().max(1e-9);
    app.set_playback(0.0, false);
    Ok(fps)
}

/// What a user sees, at the adapter's own quality and at the full one, in one run.
fn what_the_user_sees(
    app: &mut EditorApp,
    headless: &mut Headless,
    edits: usize,
    frames: usize,
    engine_ms: f64,
) -> Result<()> {
    println!(
        "what reaches the screen at {}x{} on {} (the engine's own first chunk: {engine_ms:.2} ms):",
        headless.size()[0],
        headless.size()[1],
        headless.adapter_name()
    );
    let auto = app.quality();
    for (choice, name) in [
        (QualityChoice::Auto, format!("auto ({auto:?})")),
        (QualityChoice::Full, "full".to_owned()),
    ] {
        app.set_quality(choice);
        settle(app, headless)?;
        let woken = edit_to_screen(app, headless, edits, Drive::Woken)?;
        let steady = edit_to_screen(app, headless, edits, Drive::Steady)?;
        let drag = dragging_fps(app, headless, frames)?;
        let play = playing_fps(app, headless, frames)?;
        println!("  quality {name}:");
        println!(
            "    edit to the frame showing its chunk, window woken by the worker: median {:6.1} ms  p90 {:6.1} ms  ({:.1}x the engine)",
            woken.median_ms,
            woken.p90_ms,
            woken.median_ms / engine_ms.max(1e-9)
        );
        println!(
            "    the same, frames drawn back to back while generating:          median {:6.1} ms  p90 {:6.1} ms  ({:.1}x the engine)",
            steady.median_ms,
            steady.p90_ms,
            steady.median_ms / engine_ms.max(1e-9)
        );
        println!(
            "    frames/s while a keypose is dragged: {drag:6.1}   while it plays: {play:6.1}"
        );
    }
    app.set_quality(QualityChoice::Auto);
    Ok(())
}

pub fn run(args: &EditorArgs, width: u32, height: u32, frames: usize) -> Result<()> {
    if frames == 0 || args.edits == 0 {
        bail!("--frames and --edits must be at least 1");
    }
    let report = duet_engine::bench::edit_latency(args.edits)
        .map_err(|e| anyhow::anyhow!("the latency benchmark failed: {e}"))?;
    print!("{report}");
    let engine_ms = report.idle.median_ms;

    let mut headless = Headless::new(width, height)?;
    let mut app = EditorApp::with_surface(Some(headless.surface()), Startup::default_scene());
    settle(&mut app, &mut headless)?;
    // The partner index is built on a thread of its own when the editor opens: let it finish,
    // so that it does not take a core from what is measured.
    let deadline = Instant::now() + Duration::from_secs(120);
    while !app.partners_ready() {
        headless.frame(&mut app, 1.0 / 60.0)?;
        if Instant::now() > deadline {
            bail!("the partner index was not built within 120 s");
        }
    }
    what_the_user_sees(&mut app, &mut headless, args.edits, frames, engine_ms)?;

    // Through the editor: an edit, the next frame's request, polling until the first chunk;
    // first the root drag's edit, then the joint ring's (the elbow turned about its local Z,
    // the edit a ring drag makes), in the same run.
    let root = through_editor(&mut app, &mut headless, args.edits, |app, k| {
        let delta = if k % 2 == 0 { 0.05 } else { -0.05 };
        app.apply_edit(SceneEdit::Translate {
            key: 0,
            who: Who::A,
            delta: [delta, 0.0],
        });
    })?;
    let elbow = app
        .document()
        .scene()
        .joints
        .iter()
        .position(|n| n.contains("ForeArm") || n == "lradius" || n == "LeftElbow")
        .unwrap_or(1);
    app.select_joint(Some(elbow));
    let ring = through_editor(&mut app, &mut headless, args.edits, |app, k| {
        let degrees = if k % 2 == 0 { 5.0 } else { -5.0 };
        app.turn_selected_joint(2, degrees);
    })?;
    for (what, stats) in [
        ("root drag (edit, request, poll)", &root),
        ("joint ring drag (pose, request, poll)", &ring),
    ] {
        println!(
            "  through the editor, {what}: median {:6.2} ms  p90 {:6.2} ms  (min {:.2}, max {:.2})",
            stats.median_ms, stats.p90_ms, stats.min_ms, stats.max_ms
        );
    }
    println!(
        "  ratio joint ring / root drag: {:.2}x",
        ring.median_ms / root.median_ms.max(1e-9)
    );

    // A partner-suggestion query on the index of the sparring bouts, against a frame at 60 Hz.
    let mut queries = Vec::new();
    for _ in 0..args.edits {
        let start = Instant::now();
        app.suggest_partners();
        queries.push(start.elapsed().as_secs_f64() * 1e3);
    }
    let q = duet_engine::bench::Stats::of(queries);
    println!(
        "  partner suggestion query ({} candidates): median {:6.2} ms  p90 {:6.2} ms; {:.2}x a 16.7 ms frame",
        app.partner_suggestions().len(),
        q.median_ms,
        q.p90_ms,
        q.median_ms / 16.7
    );

    // The editor's frames while the motion plays.
    app.set_playback(0.0, true);
    for _ in 0..3 {
        headless.frame(&mut app, 1.0 / 30.0)?;
    }
    let start = Instant::now();
    for _ in 0..frames {
        headless.frame(&mut app, 1.0 / 30.0)?;
    }
    let editor_s = start.elapsed().as_secs_f64();
    let editor_fps = frames as f64 / editor_s.max(1e-9);

    // Baseline: the same scenes through the plain offscreen renderer at the same size.
    let scenes = app.playback_scenes(frames + 3);
    let Some(meshes) = app.meshes() else {
        bail!("the editor has no model loaded");
    };
    let mut renderer = OffscreenRenderer::new(OffscreenOptions::new(width, height))
        .context("cannot open the offscreen renderer")?;
    for mesh in &meshes.meshes {
        renderer.add_character(mesh);
    }
    for scene in scenes.iter().take(3) {
        renderer.render(scene)?;
    }
    let start = Instant::now();
    for scene in scenes.iter().skip(3) {
        renderer.render(scene)?;
    }
    let plain_s = start.elapsed().as_secs_f64();
    let plain_fps = (scenes.len().saturating_sub(3)) as f64 / plain_s.max(1e-9);
    println!(
        "editor frames at {width}x{height} on {} ({frames} frames, motion playing):",
        headless.adapter_name()
    );
    println!(
        "  editor UI with viewport (headless egui_wgpu, real UI): {editor_fps:7.1} frames/s, {:6.2} ms/frame",
        1e3 * editor_s / frames as f64
    );
    println!(
        "  plain duet_render scene (offscreen, same scenes):       {plain_fps:7.1} frames/s, {:6.2} ms/frame",
        1e3 * plain_s / scenes.len().saturating_sub(3).max(1) as f64
    );
    println!(
        "  ratio editor / plain: {:.2}x",
        editor_fps / plain_fps.max(1e-9)
    );
    Ok(())
}
