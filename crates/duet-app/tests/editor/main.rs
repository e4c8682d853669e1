//! The editor's window driven through egui_kittest on the wgpu renderer (lavapipe where there is
//! no GPU): the default scene opens and streams its in-between, a drag on a keypose's numeric
//! field starts a new request whose chunks arrive, a bad checkpoint shows an error and leaves the
//! scene alone, undo restores the keypose, and the whole window matches a reference image.
//!
//! The reference is `tests/reference/editor.png` (also the README's `docs/editor.png`); after an
//! intended change of the window, `UPDATE_SNAPSHOTS=1 cargo test -p duet-app --test editor`
//! rewrites both.
#![allow(clippy::unwrap_used, clippy::expect_used)] // a test fails loudly by design

mod contacts;
mod posing;

use std::time::Duration;

use duet_app::editor::{Answer, EditorApp, Pending, QualityChoice, Startup};
use duet_engine::scene::{RootEdit, SceneEdit, Who};
use egui_kittest::kittest::Queryable;
use egui_kittest::{Harness, SnapshotOptions};

/// Steps the harness at most this often while waiting for the worker (each step waits a little
/// for an event, so this bounds the wait to about a minute).
const MAX_STEPS: usize = 3000;
const SIZE: [f32; 2] = [1280.0, 800.0];

/// A harness on the editor with the default scene, or `None` (with a message) when there is no
/// graphics adapter, outside CI.
fn editor() -> Option<Harness<'static, EditorApp>> {
    editor_with(Startup::default_scene())
}

/// A harness on the editor opened with `startup`, or `None` as [`editor`].
fn editor_with(startup: Startup) -> Option<Harness<'static, EditorApp>> {
    duet_tests::gpu()?;
    let mut setup = egui_kittest::wgpu::default_wgpu_setup();
    if let egui_wgpu::WgpuSetup::CreateNew(new) = &mut setup {
        // Pinned to Vulkan, as the renderer's image tests are: the reference was made there.
        new.instance_descriptor.backends = egui_wgpu::wgpu::Backends::VULKAN;
    }
    let harness = Harness::builder()
        .with_size(SIZE)
        .with_max_steps(MAX_STEPS as u64)
        .wgpu_setup(setup)
        .build_eframe(move |cc| EditorApp::new(cc, startup));
    Some(harness)
}

/// Steps until `done` holds, waiting for the worker between steps; panics after `MAX_STEPS`.
fn step_until(
    harness: &mut Harness<'static, EditorApp>,
    what: &str,
    done: impl Fn(&EditorApp) -> bool,
) {
    for _ in 0..MAX_STEPS {
        if done(harness.state()) {
            return;
        }
        harness
            .state_mut()
            .wait_for_event(Duration::from_millis(20));
        harness.step();
    }
    panic!(
        "gave up waiting for {what}; status: {:?}",
        harness.state().status()
    );
}

/// The editor with its first in-between complete, or `None` (with a message) when there is no
/// graphics adapter, outside CI.
fn ready_editor() -> Option<Harness<'static, EditorApp>> {
    let mut harness = editor()?;
    step_until(&mut harness, "the first in-between", ready_and_complete);
    Some(harness)
}

fn ready_and_complete(app: &EditorApp) -> bool {
    app.model_label().is_some()
        && app.requested_revision().is_some()
        && app.track().is_complete()
        && !app.track().frames()[0].is_empty()
}

/// Mean x of a frame's joints (m).
fn mean_x(frame: &[duet_motion::features::JointFeature]) -> f32 {
    frame.iter().map(|j| j.position.x).sum::<f32>() / frame.len() as f32
}

fn edit_of(app: &EditorApp, key: usize, character: usize) -> RootEdit {
    app.document().scene().keyposes[key].edits[character]
}

#[test]
fn dragging_a_keypose_field_streams_a_new_request_and_undo_restores_it() {
    let Some(mut harness) = ready_editor() else {
        return;
    };
    assert!(!harness.state().track().is_fallback());
    let first_request = harness.state().track().revision();
    let before = edit_of(harness.state(), 0, 0);
    let key_frame = harness.state().document().scene().keyposes[0].frame;
    let landed_before = mean_x(&harness.state().track().frames()[0][key_frame - 1]);

    // Drag the first keypose's "A x" field to the right.
    let field = harness.get_by_label("A x").rect().center();
    harness.drag_at(field);
    harness.step();
    for dx in [10.0, 20.0, 30.0, 40.0] {
        harness.hover_at(field + egui::vec2(dx, 0.0));
        harness.step();
    }
    harness.drop_at(field + egui::vec2(40.0, 0.0));
    harness.step();
    let after = edit_of(harness.state(), 0, 0);
    assert!(
        after.translation[0] > before.translation[0] + 0.05,
        "the drag moved A's x from {} to {}",
        before.translation[0],
        after.translation[0]
    );
    assert_eq!(after.translation[1], before.translation[1]);

    // A new request runs and the network's chunks arrive (not the interpolation the editor
    // shows when the worker fails), and they land on the moved keypose: A's keypose frame
    // moves by what the drag moved the keypose.
    step_until(&mut harness, "chunks of the new request", |app| {
        app.track().revision() > first_request && app.track().is_complete()
    });
    let track = harness.state().track();
    assert!(
        !track.is_fallback() && track.error().is_none(),
        "{:?}",
        track.error()
    );
    assert!(!track.chunk_starts().is_empty());
    let moved = mean_x(&track.frames()[0][key_frame - 1]) - landed_before;
    let dragged = after.translation[0] - before.translation[0];
    assert!(
        (moved - dragged).abs() < 0.01,
        "the keypose frame moved {moved} m for a {dragged} m drag"
    );

    // The drag was one undo step: undo brings the value back exactly.
    harness.get_by_label("Undo").click();
    harness.step();
    assert_eq!(edit_of(harness.state(), 0, 0), before);
    // Redo with the keyboard, undo with Ctrl+Z.
    harness.key_press_modifiers(
        egui::Modifiers::COMMAND | egui::Modifiers::SHIFT,
        egui::Key::Z,
    );
    harness.step();
    assert_eq!(edit_of(harness.state(), 0, 0), after);
    harness.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    harness.step();
    assert_eq!(edit_of(harness.state(), 0, 0), before);
}

/// Types `path` into the checkpoint field, presses "Open checkpoint" and waits for the error.
fn open_bad_checkpoint(harness: &mut Harness<'static, EditorApp>, path: &str) -> String {
    let field = harness.get_by_label("Checkpoint");
    field.click();
    harness.step();
    // Replace whatever the field holds.
    harness.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::A);
    harness.step();
    harness.get_by_label("Checkpoint").type_text(path);
    harness.step();
    harness.get_by_label("Open checkpoint").click();
    harness.step();
    step_until(harness, "the checkpoint error", |app| {
        app.status().error && app.status().text.contains(path)
    });
    harness.step();
    harness.state().status().text.clone()
}

#[test]
fn a_bad_checkpoint_shows_an_error_and_keeps_the_scene() {
    let Some(mut harness) = ready_editor() else {
        return;
    };
    let scene = harness.state().document().scene().clone();
    let model = harness.state().model_label().map(str::to_owned);

    let not_a_checkpoint = std::env::temp_dir().join(format!(
        "duet-editor-not-a-checkpoint-{}.safetensors",
        std::process::id()
    ));
    std::fs::write(&not_a_checkpoint, b"this is not a safetensors file").unwrap();
    let path = not_a_checkpoint.display().to_string();
    let message = open_bad_checkpoint(&mut harness, &path);
    // The message is on screen, in the status line.
    assert!(
        harness.query_by_label_contains(&path).is_some(),
        "the error is shown: {message}"
    );
    assert_eq!(harness.state().document().scene(), &scene);
    assert_eq!(harness.state().model_label().map(str::to_owned), model);
    let _ = std::fs::remove_file(&not_a_checkpoint);

    // A real checkpoint, for another skeleton (21 CMU joints, not the scene's Mixamo ones).
    let salsa = duet_tests::repo_root()
        .join("models")
        .join("salsa.safetensors");
    let path = salsa.display().to_string();
    let message = open_bad_checkpoint(&mut harness, &path);
    assert!(
        message.contains("joint") || message.contains("skeleton"),
        "the error says why: {message}"
    );
    assert!(harness.query_by_label_contains(&path).is_some());
    assert_eq!(harness.state().document().scene(), &scene);
    assert_eq!(harness.state().model_label().map(str::to_owned), model);
}

/// A checkpoint for another skeleton given at start-up is refused, and the refusal stays in
/// the status line when the partner index finishes building in the background.
#[test]
fn a_start_up_refusal_stays_on_screen_while_the_background_finishes() {
    // A scene the user named is not replaced by the model's shipped scene: the model is refused.
    let salsa = duet_tests::repo_root().join("models/salsa.safetensors");
    let startup = Startup {
        checkpoint: Some(salsa.clone()),
        scene_path: Some(scratch("named-scene").join("fight.json")),
        ..Startup::default_scene()
    };
    let Some(mut harness) = editor_with(startup) else {
        return;
    };
    let path = salsa.display().to_string();
    step_until(&mut harness, "the refusal", |app| {
        app.status().error && app.status().text.contains(&path)
    });
    let message = harness.state().status().text.clone();
    assert!(message.contains("another skeleton"), "{message}");
    step_until(&mut harness, "the partner index", EditorApp::partners_ready);
    for _ in 0..5 {
        harness.step();
    }
    assert_eq!(harness.state().status().text, message);
    assert!(harness.query_by_label_contains(&path).is_some());
    assert!(harness.state().model_label().is_none());
}

#[test]
fn the_editor_matches_its_reference_image() {
    // The full look, whatever the adapter would pick.
    matches_reference(QualityChoice::Full, "editor", Some("editor.png"));
}

/// The light look a software rasteriser gets by default: no antialiasing, a coarser shadow, the
/// selected keypose's ghosts only. It must differ from the full look (a quality choice that
/// was ignored would draw the full one and fail here), and match its own reference.
#[test]
fn the_light_look_matches_its_reference_image_and_is_not_the_full_one() {
    let Some(mut harness) = ready_editor() else {
        return;
    };
    harness.state_mut().set_quality(QualityChoice::Full);
    harness.step();
    harness.step();
    let full = harness.render().unwrap();
    harness.state_mut().set_quality(QualityChoice::Light);
    harness.step();
    harness.step();
    let light = harness.render().unwrap();
    let differing = full
        .pixels()
        .zip(light.pixels())
        .filter(|(a, b)| a.0.iter().zip(b.0).any(|(x, y)| x.abs_diff(y) > 8))
        .count();
    assert!(
        differing > 2000,
        "the light look differs from the full one in only {differing} pixels"
    );
    drop(harness);
    matches_reference(QualityChoice::Light, "editor_light", None);
}

/// The editor at `quality` against `tests/reference/NAME.png`; `docs`: the README screenshot
/// written beside it when the references are updated.
fn matches_reference(quality: QualityChoice, name: &str, docs: Option<&str>) {
    let Some(mut harness) = ready_editor() else {
        return;
    };
    harness.state_mut().set_quality(quality);
    harness.step();
    harness.step();
    let update = duet_tests::wants_update("UPDATE_SNAPSHOTS");
    if update && let Some(docs) = docs {
        // The README's screenshot, unmasked.
        let docs = duet_tests::repo_root().join("docs").join(docs);
        harness.render().unwrap().save(docs).unwrap();
    }
    // The status bar carries timings; everything else is deterministic.
    if let Some(status) = harness.query_by_label_contains("first chunk") {
        let mut rect = status.rect();
        rect.min.x = 0.0;
        harness.mask(rect.expand(4.0));
    }
    let reference = duet_tests::repo_root().join("tests").join("reference");
    // Software rasterisers differ in the last bit of anti-aliased edges and the motion in the
    // last float digit across CPUs: allow small per-pixel differences on a few pixels. The
    // allowance is far below what a change of the window makes: one panel label relabelled
    // ("Width" as "Wide") fails 705 pixels, removing the viewport gizmo 1750, one 8x8 IK
    // handle 64.
    let options = SnapshotOptions::new()
        .output_path(&reference)
        .threshold(2.0)
        .max_failed_pixels(40);
    harness.snapshot_options(name, &options);
}

/// Where a world point shows in the viewport `rect` (points), worked out here from the orbit
/// camera's parameters with a pinhole model, not with the camera's own matrices: the gizmo's
/// picking goes through those, and this checks them.
fn pinhole(camera: &duet_render::OrbitCamera, rect: egui::Rect, p: glam::Vec3) -> egui::Pos2 {
    use glam::Vec3;
    // The eye sits on a sphere about the target: yaw about +Y from +Z, pitch up from the ground.
    let (sy, cy) = camera.yaw.sin_cos();
    let (sp, cp) = camera.pitch.sin_cos();
    let eye = camera.target + camera.distance * Vec3::new(cp * sy, sp, cp * cy);
    let forward = (camera.target - eye).normalize_or_zero();
    let right = forward.cross(Vec3::Y).normalize_or_zero();
    let up = right.cross(forward);
    let rel = p - eye;
    let depth = rel.dot(forward);
    let half_height = (camera.fov_y * 0.5).tan() * depth;
    let half_width = half_height * rect.width() / rect.height();
    egui::pos2(
        rect.center().x + rel.dot(right) / half_width * rect.width() * 0.5,
        rect.center().y - rel.dot(up) / half_height * rect.height() * 0.5,
    )
}

/// Presses at `path[0]`, moves through the rest of `path` a frame at a time, and releases;
/// every frame of the drag draws what that frame's move made (not the frame before's).
fn drag_along(harness: &mut Harness<'static, EditorApp>, path: &[egui::Pos2]) {
    harness.hover_at(path[0]);
    harness.step();
    harness.drag_at(path[0]);
    harness.step();
    for &p in &path[1..] {
        harness.hover_at(p);
        harness.step();
        assert!(
            harness.state().viewport_is_current(),
            "a drag step reached the 3D view a frame late"
        );
    }
    harness.drop_at(path[path.len() - 1]);
    harness.step();
}

#[test]
fn dragging_the_viewport_gizmo_moves_and_turns_the_keypose_by_the_drag() {
    use glam::Vec3;
    let Some(mut harness) = ready_editor() else {
        return;
    };
    harness.step();
    let app = harness.state();
    let (camera, rect) = (app.camera(), app.viewport_rect().unwrap());
    let centre = app.gizmo_centre().unwrap();
    let ground = Vec3::new(centre.x, 0.0, centre.z);
    let before = edit_of(app, 0, 0);

    // The disc: from the keypose's root on the ground to a point 0.4 m along x and 0.25 m
    // along z, in eight frames.
    let offset = Vec3::new(0.4, 0.0, 0.25);
    let path: Vec<egui::Pos2> = (0..=8)
        .map(|i| pinhole(&camera, rect, ground + offset * (i as f32 / 8.0)))
        .collect();
    drag_along(&mut harness, &path);
    let moved = edit_of(harness.state(), 0, 0);
    for (axis, want) in [(0, 0.4), (1, 0.25)] {
        let got = moved.translation[axis] - before.translation[axis];
        assert!(
            (got - want).abs() < 0.01,
            "axis {axis}: moved {got} m, dragged {want} m"
        );
    }
    assert_eq!(moved.yaw_degrees, before.yaw_degrees);
    assert_eq!(
        harness.state().camera(),
        camera,
        "the camera took the gizmo's drag"
    );

    // The ring (0.75 m about the moved root): from its point on the camera's right, 40 degrees
    // round, in 5-degree steps. Angles are yaws: 0 along +z, positive towards +x.
    let ground = ground + offset;
    let start = camera.yaw + std::f32::consts::FRAC_PI_2;
    let path: Vec<egui::Pos2> = (0..=8)
        .map(|i| {
            let a = start + (5.0 * i as f32).to_radians();
            pinhole(
                &camera,
                rect,
                ground + 0.75 * Vec3::new(a.sin(), 0.0, a.cos()),
            )
        })
        .collect();
    drag_along(&mut harness, &path);
    let turned = edit_of(harness.state(), 0, 0);
    let got = turned.yaw_degrees - moved.yaw_degrees;
    assert!(
        (got - 40.0).abs() < 0.5,
        "turned {got} degrees for a 40-degree drag"
    );
    assert_eq!(turned.translation, moved.translation);
    // Each drag was one undo step.
    harness.get_by_label("Undo").click();
    harness.step();
    assert_eq!(edit_of(harness.state(), 0, 0), moved);
    harness.get_by_label("Undo").click();
    harness.step();
    assert_eq!(edit_of(harness.state(), 0, 0), before);
}

#[test]
fn dragging_a_timeline_marker_retimes_its_keypose() {
    let Some(mut harness) = ready_editor() else {
        return;
    };
    harness.step();
    let app = harness.state();
    let bar = app.timeline_bar().unwrap();
    let frames: Vec<usize> = app
        .document()
        .scene()
        .keyposes
        .iter()
        .map(|k| k.frame)
        .collect();
    let revision = app.track().revision();
    // Frame 0 at the bar's left edge, the last keypose at its right.
    let end = *frames.last().unwrap() as f32;
    let x = |frame: f32| bar.left() + bar.width() * frame / end;
    let y = bar.center().y;
    let (from, to) = (frames[1] as f32, 110.0);
    let path: Vec<egui::Pos2> = (0..=6)
        .map(|i| egui::pos2(x(from + (to - from) * i as f32 / 6.0), y))
        .collect();
    drag_along(&mut harness, &path);
    let after = keypose_frames(harness.state());
    assert_eq!(after, [frames[0], 110, frames[2]], "from {frames:?}");
    // The retimed scene is in-betweened anew.
    step_until(&mut harness, "the retimed in-between", |app| {
        app.track().revision() > revision && app.track().is_complete()
    });
    assert!(!harness.state().track().is_fallback());
}

/// The embedded model, whose joint map the default scene is on.
/// The frames of the scene's keyposes, in order.
fn keypose_frames(app: &EditorApp) -> Vec<usize> {
    app.document()
        .scene()
        .keyposes
        .iter()
        .map(|k| k.frame)
        .collect()
}

fn embedded_model() -> duet_nn::infer::Inbetweener {
    duet_nn::infer::Inbetweener::from_bytes(
        duet_engine::defaults::EMBEDDED_MODEL,
        std::path::Path::new("<embedded>"),
    )
    .unwrap()
}

/// The network joints' parents, from the embedded model's joint map.
fn parents() -> Vec<Option<usize>> {
    embedded_model().meta().joint_map.parents.clone()
}

/// Whether `j` lies at or below `top` (walking up the parents, written here independently).
fn below(parents: &[Option<usize>], mut j: usize, top: usize) -> bool {
    loop {
        if j == top {
            return true;
        }
        match parents[j] {
            Some(p) => j = p,
            None => return false,
        }
    }
}

fn joint_index(app: &EditorApp, name: &str) -> usize {
    app.document()
        .scene()
        .joints
        .iter()
        .position(|n| n == name)
        .unwrap()
}

/// A file dropped onto the window, as the windowing layer hands it to egui.
#[derive(Debug)]
struct Dropped(std::path::PathBuf);

impl egui::DroppedFile for Dropped {
    fn path(&self) -> &std::path::Path {
        &self.0
    }

    fn bytes(&self) -> Result<Vec<u8>, String> {
        std::fs::read(&self.0).map_err(|e| e.to_string())
    }
}

#[test]
fn dropping_a_checkpoint_and_a_scene_opens_each_and_refuses_another_kind() {
    let Some(mut harness) = ready_editor() else {
        return;
    };
    let dir = scratch("drop");
    let drop = |harness: &mut Harness<'static, EditorApp>, path: &std::path::Path| {
        harness
            .input_mut()
            .dropped_files
            .push(std::sync::Arc::new(Dropped(path.to_owned())));
        harness.step();
    };
    // A checkpoint: the shipped sparring model from its file.
    let model = duet_tests::repo_root().join("models/sparring.safetensors");
    drop(&mut harness, &model);
    step_until(&mut harness, "the dropped checkpoint", |app| {
        app.model_label()
            .is_some_and(|l| l.contains("sparring.safetensors"))
    });
    // A scene: the default scene with its second keypose moved a frame.
    let mut scene = harness.state().document().scene().clone();
    scene.keyposes[1].frame += 1;
    let path = dir.join("moved.json");
    duet_engine::storage::save_atomic(&path, &scene).unwrap();
    drop(&mut harness, &path);
    assert_eq!(harness.state().document().scene(), &scene);
    // Another kind of file: refused in the status line, the scene kept.
    let bvh = duet_tests::repo_root().join("assets/fixtures/two_bones.bvh");
    drop(&mut harness, &bvh);
    let status = harness.state().status();
    assert!(
        status.error && status.text.contains("two_bones.bvh"),
        "{status:?}"
    );
    assert_eq!(harness.state().document().scene(), &scene);
    // A BVH pair dropped together: the data set keyposes are picked from.
    drop_pair(&mut harness, &dir.join("pair"));
    let keys = harness.state().document().scene().keyposes.len();
    harness.get_by_label("Add from data set").click();
    harness.step();
    assert_eq!(harness.state().document().scene().keyposes.len(), keys + 1);
    let _ = std::fs::remove_dir_all(dir);
}

/// Writes a short sparring bout into `dir` and drops its two BVH files on the window together,
/// which opens them as the data set keyposes are picked from; returns the two files.
fn drop_pair(
    harness: &mut Harness<'static, EditorApp>,
    dir: &std::path::Path,
) -> [std::path::PathBuf; 2] {
    let bouts = duet_data::sparring::generate(&duet_data::sparring::SparringConfig {
        seconds: 4.0,
        seed: 9,
        bout_seconds: 4.0,
    })
    .unwrap();
    duet_data::sparring::write_bouts(dir, &bouts).unwrap();
    let files = [dir.join("000_a.bvh"), dir.join("000_b.bvh")];
    harness.input_mut().dropped_files.extend(
        files
            .clone()
            .map(|p| std::sync::Arc::new(Dropped(p)) as egui::DroppedFileHandle),
    );
    harness.step();
    let status = harness.state().status().clone();
    assert!(
        !status.error && status.text.contains("opened the pair"),
        "{status:?}"
    );
    files
}

/// The camera's right and up directions (unit), from its parameters.
fn camera_basis(camera: &duet_render::OrbitCamera) -> (glam::Vec3, glam::Vec3) {
    let (sy, cy) = camera.yaw.sin_cos();
    let (sp, cp) = camera.pitch.sin_cos();
    let eye = camera.target + camera.distance * glam::Vec3::new(cp * sy, sp, cp * cy);
    let forward = (camera.target - eye).normalize_or_zero();
    let right = forward.cross(glam::Vec3::Y).normalize_or_zero();
    (right, right.cross(forward))
}

/// Drags the IK handle at `from` (world) to `to` (world, in the plane through `from` facing the
/// camera) in eight frames, by pointer.
fn drag_handle(harness: &mut Harness<'static, EditorApp>, from: glam::Vec3, to: glam::Vec3) {
    let (camera, rect) = (
        harness.state().camera(),
        harness.state().viewport_rect().unwrap(),
    );
    let path: Vec<egui::Pos2> = (0..=8)
        .map(|i| pinhole(&camera, rect, from.lerp(to, i as f32 / 8.0)))
        .collect();
    drag_along(harness, &path);
}

/// The salsa model, which the default sparring scene refuses, opens on a scene made from a
/// salsa take (`duet scene`'s construction) and in-betweens it to the last keypose.
#[test]
fn the_salsa_model_opens_on_a_scene_from_a_salsa_take() {
    let Some(dir) = duet_tests::dataset("cmu-salsa") else {
        return;
    };
    let dataset = duet_data::PairDataset::open(&dir).unwrap();
    let [a, b] = dataset.take("04").unwrap().clips();
    let scene = duet_engine::defaults::scene_from_clips(
        &dataset.joint_map,
        [a, b],
        100,
        &[30, 60],
        "take 04",
    )
    .unwrap();
    let startup = Startup {
        scene,
        checkpoint: Some(duet_tests::repo_root().join("models/salsa.safetensors")),
        ..Startup::default_scene()
    };
    let Some(mut harness) = editor_with(startup) else {
        return;
    };
    step_until(&mut harness, "the salsa in-between", ready_and_complete);
    let app = harness.state();
    assert!(
        app.model_label()
            .is_some_and(|l| l.contains("salsa.safetensors")),
        "{:?}",
        app.model_label()
    );
    assert!(!app.status().error, "{:?}", app.status());
    assert_eq!(app.track().frames()[0].len(), 60);
    // Its export: the BVH on the full 43-joint skeleton, the GLB on the mannequins' 21.
    let out = scratch("salsa-export");
    let files = export(&mut harness, &out.join("take04"));
    let clip = duet_motion::bvh::read_file(&files[0], &Default::default()).unwrap();
    assert_eq!(clip.skeleton.len(), a.skeleton.len());
    assert_eq!(clip.frame_count(), 20 + 60);
    let _ = std::fs::remove_dir_all(out);
}

/// From a fresh clone, without the data: `duet edit --checkpoint models/salsa.safetensors` opens
/// the shipped salsa scene in place of the untouched default scene, says so, and streams (a
/// scene the user named is not replaced: `a_start_up_refusal_stays_on_screen_...`).
#[test]
fn the_salsa_model_opens_its_shipped_scene_in_place_of_the_untouched_default() {
    let salsa = duet_tests::repo_root().join("models/salsa.safetensors");
    let startup = Startup {
        checkpoint: Some(salsa.clone()),
        ..Startup::default_scene()
    };
    let Some(mut harness) = editor_with(startup) else {
        return;
    };
    step_until(&mut harness, "the salsa in-between", ready_and_complete);
    let app = harness.state();
    assert_eq!(app.document().scene().joints.len(), 21);
    assert!(!app.status().error, "{:?}", app.status());
    assert!(
        app.status().text.contains("assets/scenes/salsa.json"),
        "{:?}",
        app.status()
    );
    assert_eq!(app.track().frames()[0].len(), 150);
    assert!(!app.document().is_dirty());
}

/// Exports through the panel to `stem`; the two BVH files and the GLB, each checked to load.
fn export(
    harness: &mut Harness<'static, EditorApp>,
    stem: &std::path::Path,
) -> [std::path::PathBuf; 3] {
    // The panel's export section may lie below the fold: reached through accessibility.
    harness
        .get_by_label("Export to")
        .set_text_value_accesskit(&stem.display().to_string());
    harness.step();
    harness.get_by_label("Export BVH + GLB").click_accesskit();
    harness.step();
    let status = harness.state().status().clone();
    assert!(
        !status.error && status.text.starts_with("exported"),
        "{status:?}"
    );
    let name = stem.file_name().unwrap().to_string_lossy().into_owned();
    let files = ["_a.bvh", "_b.bvh", ".glb"].map(|s| stem.with_file_name(format!("{name}{s}")));
    for bvh in &files[..2] {
        duet_motion::bvh::read_file(bvh, &Default::default()).unwrap();
    }
    duet_render::gltf_io::load_character(&files[2]).unwrap();
    files
}

#[test]
fn export_writes_both_characters_and_refuses_to_replace_what_the_editor_read() {
    let Some(mut harness) = ready_editor() else {
        return;
    };
    let dir = scratch("export");
    let files = export(&mut harness, &dir.join("bout"));
    let frames = 20 + harness.state().track().frames()[0].len();
    for bvh in &files[..2] {
        let clip = duet_motion::bvh::read_file(bvh, &Default::default()).unwrap();
        assert_eq!(clip.frame_count(), frames);
    }
    // A pair dropped as the data set, then an export over its files: refused, both kept.
    let pair = dir.join("pair");
    let [a, _] = drop_pair(&mut harness, &pair);
    let before = std::fs::read(&a).unwrap();
    // The panel's export section may lie below the fold: reached through accessibility.
    harness
        .get_by_label("Export to")
        .set_text_value_accesskit(&pair.join("000").display().to_string());
    harness.step();
    harness.get_by_label("Export BVH + GLB").click_accesskit();
    harness.step();
    let status = harness.state().status().clone();
    assert!(
        status.error && status.text.contains("000_a.bvh"),
        "{status:?}"
    );
    assert_eq!(std::fs::read(&a).unwrap(), before);
    assert!(
        !pair.join("000.glb").exists(),
        "nothing written when one output is refused"
    );
    // Nor may a recording replace it.
    harness
        .get_by_label("Record to")
        .set_text_value_accesskit(&a.display().to_string());
    harness.step();
    harness
        .get_by_role_and_label(egui::accesskit::Role::Button, "Record")
        .click_accesskit();
    harness.step();
    let status = harness.state().status().clone();
    assert!(
        status.error && status.text.contains("cannot record"),
        "{status:?}"
    );
    assert_eq!(std::fs::read(&a).unwrap(), before);
    let _ = std::fs::remove_dir_all(dir);
}

/// The embedded model is a blend: the panel shows its prior share as a slider at the model's
/// own share, and setting it to 0 streams a new in-between, the network's alone.
#[test]
fn the_prior_share_slider_starts_at_the_models_share_and_moves_the_in_between() {
    let Some(mut harness) = ready_editor() else {
        return;
    };
    assert_eq!(harness.state().model_settings().prior_share, Some(0.3));
    let before = harness.state().track().frames()[0].clone();
    let serial = harness.state().track().revision();
    harness
        .get_by_role_and_label(egui::accesskit::Role::Slider, "Prior share")
        .set_value_accesskit(0.0);
    harness.step();
    assert_eq!(harness.state().model_settings().prior_share, Some(0.0));
    step_until(&mut harness, "the in-between at share 0", |app| {
        app.track().revision() != serial && ready_and_complete(app)
    });
    let after = &harness.state().track().frames()[0];
    assert_eq!(after.len(), before.len());
    let moved = before
        .iter()
        .zip(after)
        .map(|(a, b)| duet_nn::infer::mean_distance(a, b))
        .fold(0f32, f32::max);
    assert!(
        moved > 0.01,
        "the share moved the in-between {moved} m at most"
    );
}

/// An empty scratch folder for one test, `duet-NAME-PID` in the temporary folder.
fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("duet-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The scene in `path` as the editor would open it.
fn scene_on_disk(path: &std::path::Path) -> duet_engine::scene::SceneDoc {
    duet_engine::storage::load(path).unwrap()
}

#[test]
fn opening_or_closing_with_unsaved_changes_asks_first_and_undo_never_crosses_files() {
    let Some(mut harness) = ready_editor() else {
        return;
    };
    let dir = scratch("unsaved");
    let (a, b) = (dir.join("a.json"), dir.join("b.json"));
    harness.get_by_label("Scene path").click();
    harness.step();
    harness
        .get_by_label("Scene path")
        .type_text(&a.display().to_string());
    harness.step();
    harness.get_by_label("Save as").click();
    harness.step();
    let original = harness.state().document().scene().clone();
    assert_eq!(scene_on_disk(&a), original);
    assert!(!harness.state().document().is_dirty());
    let mut other = original.clone();
    other.keyposes[1].frame += 1;
    duet_engine::storage::save_atomic(&b, &other).unwrap();
    let moved = |app: &mut EditorApp| {
        assert!(app.apply_edit(SceneEdit::Translate {
            key: 0,
            who: Who::A,
            delta: [0.3, 0.0],
        }));
    };
    moved(harness.state_mut());
    let edited = harness.state().document().scene().clone();
    // Opening another scene waits for an answer; Cancel keeps the edits.
    harness.state_mut().open_scene(b.clone());
    // A dialog is laid out on its first frame and shown on the next.
    harness.step();
    harness.step();
    assert_eq!(harness.state().pending(), Some(&Pending::Open(b.clone())));
    assert_eq!(harness.state().document().scene(), &edited);
    harness.get_by_label("Cancel").click();
    harness.step();
    assert_eq!(harness.state().pending(), None);
    assert_eq!(harness.state().document().scene(), &edited);
    assert!(harness.state().document().is_dirty());
    // Discarding opens it, with a history of its own: undo cannot bring a's scene back into
    // b's file, and Save writes b's scene to b.
    harness.state_mut().open_scene(b.clone());
    // A dialog is laid out on its first frame and shown on the next.
    harness.step();
    harness.step();
    harness.get_by_label("Discard changes").click();
    harness.step();
    assert_eq!(harness.state().document().scene(), &other);
    assert!(!harness.state().document().is_dirty());
    assert!(!harness.state().document().can_undo());
    harness.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    harness.step();
    assert_eq!(harness.state().document().scene(), &other);
    harness.get_by_label("Save").click();
    harness.step();
    assert_eq!(scene_on_disk(&b), other);
    assert_eq!(
        scene_on_disk(&a),
        original,
        "the discarded edits never reach a"
    );
    // Closing with unsaved changes asks too; "Save first" saves, then closes.
    moved(harness.state_mut());
    let edited = harness.state().document().scene().clone();
    harness
        .input_mut()
        .viewports
        .entry(egui::ViewportId::ROOT)
        .or_default()
        .events
        .push(egui::ViewportEvent::Close);
    harness.step();
    harness.step();
    assert_eq!(harness.state().pending(), Some(&Pending::Quit));
    assert!(!harness.state().is_quitting());
    harness.get_by_label("Save first").click();
    harness.step();
    assert!(harness.state().is_quitting());
    assert_eq!(scene_on_disk(&b), edited);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_recovered_autosave_opens_as_unsaved_changes() {
    let dir = scratch("recover");
    let path = dir.join("fight.json");
    let saved = duet_engine::defaults::default_scene();
    duet_engine::storage::save_atomic(&path, &saved).unwrap();
    let mut lost = saved.clone();
    lost.keyposes[1].frame += 2;
    let autosave = duet_engine::storage::Autosave::path_for(Some(&path));
    duet_engine::storage::save_atomic(&autosave, &lost).unwrap();
    let mut startup = Startup::from_args(&duet_app::editor::Args {
        scene: Some(path.clone()),
        ..Default::default()
    })
    .unwrap();
    assert!(startup.recovered);
    // Without the user's recent files and an autosave of its own.
    startup.autosave = false;
    let Some(mut harness) = editor_with(startup) else {
        return;
    };
    let doc = harness.state().document();
    assert_eq!(doc.scene(), &lost);
    assert!(doc.is_dirty(), "the recovered work is not in the file yet");
    // Opened from the panel, a scene with a newer autosave comes back the same way (once the
    // work above is discarded).
    let other = dir.join("other.json");
    duet_engine::storage::save_atomic(&other, &saved).unwrap();
    duet_engine::storage::save_atomic(
        &duet_engine::storage::Autosave::path_for(Some(&other)),
        &lost,
    )
    .unwrap();
    harness.state_mut().open_scene(other.clone());
    harness.state_mut().answer(Answer::Discard);
    let doc = harness.state().document();
    assert_eq!(doc.scene(), &lost);
    assert!(doc.is_dirty());
    assert!(harness.state().status().text.contains("recovered"));
    // A corrupt autosave is said in the status line and kept aside, not ignored or deleted.
    let third = dir.join("third.json");
    duet_engine::storage::save_atomic(&third, &saved).unwrap();
    let broken = duet_engine::storage::Autosave::path_for(Some(&third));
    std::fs::write(&broken, b"{\"format\": 1, \"joi").unwrap();
    harness.state_mut().open_scene(third.clone());
    harness.state_mut().answer(Answer::Discard);
    let status = harness.state().status().clone();
    assert!(
        status.error && status.text.contains("third.json.autosave.json.corrupt"),
        "{status:?}"
    );
    assert_eq!(harness.state().document().scene(), &saved);
    assert!(dir.join("third.json.autosave.json.corrupt").exists());
    // At start-up too.
    std::fs::write(&broken, b"not json").unwrap();
    let startup = Startup::from_args(&duet_app::editor::Args {
        scene: Some(third.clone()),
        ..Default::default()
    })
    .unwrap();
    assert!(
        startup
            .notice
            .as_deref()
            .is_some_and(|n| n.contains("third.json.autosave.json.corrupt-2")),
        "{:?}",
        startup.notice
    );
    let _ = std::fs::remove_dir_all(dir);
}

/// The 3D view is redrawn when what it shows changes (the playhead, an edit, a new chunk), not
/// when the pointer moves over the panels.
#[test]
fn the_3d_view_is_redrawn_only_when_what_it_shows_changes() {
    let Some(mut harness) = ready_editor() else {
        return;
    };
    harness.step();
    harness.step();
    let before = harness.state().viewport_redraws();
    let undo = harness.get_by_label("Undo").rect().center();
    for dy in [0.0, 20.0, 40.0, 60.0, 80.0, 100.0] {
        harness.hover_at(undo + egui::vec2(0.0, dy));
        harness.step();
    }
    assert_eq!(
        harness.state().viewport_redraws(),
        before,
        "hovering the panel redrew the 3D view"
    );
    harness.state_mut().set_playback(7.0, false);
    harness.step();
    let moved = harness.state().viewport_redraws();
    assert!(moved > before, "moving the playhead did not redraw");
    // An edit: its chunks redraw the view as they arrive.
    harness.state_mut().apply_edit(SceneEdit::Translate {
        key: 0,
        who: Who::A,
        delta: [0.1, 0.0],
    });
    let revision = harness.state().requested_revision().unwrap_or(0);
    step_until(&mut harness, "the edit's in-between", |app| {
        app.requested_revision().is_some_and(|r| r > revision) && app.track().is_complete()
    });
    assert!(harness.state().viewport_redraws() > moved + 1);
}
