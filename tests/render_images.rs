//! Image tests of the renderer on the software Vulkan rasteriser (lavapipe): two mannequins 2 m
//! apart show up blue and red where their hips and heads project, with nothing but floor and sky
//! around them; a bent elbow keeps its forearm attached; the frame matches a committed reference
//! within a tolerance, and each check fails when skinning is broken on purpose.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use duet_motion::{Pose, Skeleton};
use duet_render::offscreen::{Gpu, OffscreenOptions, OffscreenRenderer};
use duet_render::{Character, DrawCharacter, OrbitCamera, Scene, colors};
use duet_tests::{gpu, repo_root};
use glam::{Quat, Vec2, Vec3};
use image::RgbaImage;

const W: u32 = 256;
const H: u32 = 192;

/// What a pixel shows, in sRGB bytes.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Class {
    Blue,
    Red,
    /// Floor, grid, shadow or sky: no saturated colour.
    Neutral,
    Other,
}

fn classify(p: &image::Rgba<u8>) -> Class {
    let [r, g, b, _] = p.0.map(i32::from);
    if r.max(g).max(b) - r.min(g).min(b) < 30 {
        Class::Neutral
    } else if b > r + 40 && b > g + 20 {
        Class::Blue
    } else if r > g + 50 && r > b + 50 {
        Class::Red
    } else {
        Class::Other
    }
}

fn skeleton() -> Skeleton {
    duet_data::mixamo::skeleton()
}

/// Left forearm bent 90 degrees up, right arm down: a pose where skinning shows.
fn pose(s: &Skeleton, x: f32) -> Pose {
    let mut pose = s.rest_pose();
    pose.rotations[s.find("LeftForeArm").unwrap()] =
        Quat::from_rotation_z(std::f32::consts::FRAC_PI_2);
    pose.rotations[s.find("RightArm").unwrap()] = Quat::from_rotation_z(1.2);
    pose.translations[0].x += x;
    pose
}

struct Fixture {
    skeleton: Skeleton,
    character: Character,
    poses: [Pose; 2],
}

fn fixture() -> Fixture {
    let skeleton = skeleton();
    let character =
        Character::load(&repo_root().join("assets/mannequin_mixamo.glb"), &skeleton).unwrap();
    let poses = [pose(&skeleton, -1.0), pose(&skeleton, 1.0)];
    Fixture {
        skeleton,
        character,
        poses,
    }
}

fn front_camera() -> OrbitCamera {
    let mut camera = OrbitCamera {
        yaw: 0.0,
        pitch: 0.15,
        ..Default::default()
    };
    camera.fit(
        Vec3::new(-1.9, 0.0, -0.3),
        Vec3::new(1.9, 1.8, 0.3),
        W as f32 / H as f32,
    );
    camera
}

fn render(gpu: &Gpu, f: &Fixture, camera: OrbitCamera, identity_palettes: bool) -> RgbaImage {
    let mut options = OffscreenOptions::new(W, H);
    options.identity_palettes = identity_palettes;
    let mut renderer = OffscreenRenderer::with_gpu(gpu.clone(), options).unwrap();
    let id = renderer.add_character(&f.character.mesh);
    let mut scene = Scene::new(camera);
    for (i, pose) in f.poses.iter().enumerate() {
        let joint_matrices = f.character.joint_matrices(&f.skeleton, pose).unwrap();
        scene.characters.push(DrawCharacter {
            character: id,
            joint_matrices,
            color: colors::character(i, true),
        });
    }
    renderer.render(&scene).unwrap()
}

/// World position of a named joint of character `i`.
fn joint(f: &Fixture, i: usize, name: &str) -> Vec3 {
    f.skeleton.world_positions(&f.poses[i])[f.skeleton.find(name).unwrap()]
}

fn class_at(image: &RgbaImage, p: Vec2) -> Class {
    let (x, y) = (
        p.x.round().clamp(0.0, (W - 1) as f32) as u32,
        p.y.round().clamp(0.0, (H - 1) as f32) as u32,
    );
    classify(image.get_pixel(x, y))
}

/// The checks of the first test, as a list of failures (empty when the frame is right).
fn colour_regions(image: &RgbaImage, f: &Fixture, camera: &OrbitCamera) -> Vec<String> {
    let size = Vec2::new(W as f32, H as f32);
    let mut failures = Vec::new();
    let mut boxes = Vec::new();
    for (i, want) in [(0, Class::Blue), (1, Class::Red)] {
        let hips = camera.project(joint(f, i, "Hips"), size).unwrap();
        let head = camera
            .project(joint(f, i, "Head") + Vec3::Y * 0.09, size)
            .unwrap();
        for (what, p) in [("hips", hips), ("head", head)] {
            let got = class_at(image, p);
            if got != want {
                failures.push(format!(
                    "character {i} {what} at {p}: {got:?}, want {want:?}"
                ));
            }
        }
        // Everything this character may cover: its joints' box plus the body's thickness.
        let mut lo = Vec2::splat(f32::INFINITY);
        let mut hi = Vec2::splat(f32::NEG_INFINITY);
        for p in f.skeleton.world_positions(&f.poses[i]) {
            for d in [Vec3::ZERO, Vec3::Y * 0.22, Vec3::X * 0.15, -Vec3::X * 0.15] {
                let q = camera.project(p + d, size).unwrap();
                lo = lo.min(q);
                hi = hi.max(q);
            }
        }
        boxes.push((lo - Vec2::splat(3.0), hi + Vec2::splat(3.0)));
    }
    let mut counts = [0usize; 2];
    for (x, y, p) in image.enumerate_pixels() {
        let q = Vec2::new(x as f32, y as f32);
        let inside = |k: usize| q.cmpge(boxes[k].0).all() && q.cmple(boxes[k].1).all();
        match classify(p) {
            Class::Neutral => {}
            Class::Blue if inside(0) => counts[0] += 1,
            Class::Red if inside(1) => counts[1] += 1,
            // Anti-aliased edges mix a body colour with the floor; near a body that is fine.
            Class::Other if inside(0) || inside(1) => {}
            other => failures.push(format!("{other:?} pixel at {q} outside the characters")),
        }
    }
    // A character of ~1.75 m in a 192-pixel-high frame covers a few hundred pixels.
    for (i, n) in counts.iter().enumerate() {
        if *n < 300 {
            failures.push(format!("character {i} covers only {n} pixels"));
        }
    }
    failures.truncate(8);
    failures
}

#[test]
fn two_characters_show_in_their_colours_where_they_stand() {
    let Some(gpu) = gpu() else { return };
    let f = fixture();
    let camera = front_camera();
    let image = render(&gpu, &f, camera, false);
    let failures = colour_regions(&image, &f, &camera);
    if !failures.is_empty() {
        let out = std::env::temp_dir().join("duet-two-characters.png");
        image.save(&out).unwrap();
        panic!("{failures:#?} (frame saved to {})", out.display());
    }
    // Broken skinning (identity palettes: both bodies stacked at the origin in their bind pose)
    // must fail the same checks.
    let broken = render(&gpu, &f, camera, true);
    assert!(
        !colour_regions(&broken, &f, &camera).is_empty(),
        "the check cannot see broken skinning"
    );
}

/// Samples along the bent arm of character 0: shoulder to elbow to wrist, in a close-up.
fn arm_gaps(image: &RgbaImage, f: &Fixture, camera: &OrbitCamera) -> Vec<Vec2> {
    let size = Vec2::new(W as f32, H as f32);
    let chain = ["LeftArm", "LeftForeArm", "LeftHand"].map(|n| joint(f, 0, n));
    let mut gaps = Vec::new();
    for pair in chain.windows(2) {
        for k in 0..=24 {
            let p = pair[0].lerp(pair[1], k as f32 / 24.0);
            let q = camera.project(p, size).unwrap();
            if class_at(image, q) != Class::Blue {
                gaps.push(q);
            }
        }
    }
    gaps
}

#[test]
fn a_bent_elbow_keeps_its_forearm_attached() {
    let Some(gpu) = gpu() else { return };
    let f = fixture();
    let elbow = joint(&f, 0, "LeftForeArm");
    let mut camera = OrbitCamera {
        yaw: 0.0,
        pitch: 0.0,
        ..Default::default()
    };
    camera.fit(
        elbow - Vec3::new(0.35, 0.1, 0.1),
        elbow + Vec3::new(0.15, 0.35, 0.1),
        W as f32 / H as f32,
    );
    let image = render(&gpu, &f, camera, false);
    let gaps = arm_gaps(&image, &f, &camera);
    if !gaps.is_empty() {
        let out = std::env::temp_dir().join("duet-elbow.png");
        image.save(&out).unwrap();
        panic!(
            "the arm is not covered at {gaps:?} (frame saved to {})",
            out.display()
        );
    }
    let broken = render(&gpu, &f, camera, true);
    assert!(
        !arm_gaps(&broken, &f, &camera).is_empty(),
        "the check cannot see broken skinning"
    );
}

/// Mean absolute difference per channel over the frame, and the fraction of character pixels
/// (in either image: not floor, grid, shadow or sky) off by more than 32 in any channel.
fn difference(a: &RgbaImage, b: &RgbaImage) -> (f64, f64) {
    let mut sum = 0u64;
    let (mut off, mut character) = (0usize, 0usize);
    for (p, q) in a.pixels().zip(b.pixels()) {
        let d: Vec<u8> = (0..3).map(|c| p.0[c].abs_diff(q.0[c])).collect();
        sum += d.iter().map(|&x| u64::from(x)).sum::<u64>();
        if classify(p) != Class::Neutral || classify(q) != Class::Neutral {
            character += 1;
            off += usize::from(d.iter().any(|&x| x > 32));
        }
    }
    let n = (a.width() * a.height()) as f64;
    (sum as f64 / (3.0 * n), off as f64 / character.max(1) as f64)
}

/// A frame matches the reference when it is close on average and few of the characters' pixels
/// are far off: the tolerance absorbs rasteriser differences along edges (well under 1 %), not a
/// forearm turned by 10 degrees (several percent; the test checks that it fails).
fn matches(a: &RgbaImage, b: &RgbaImage) -> bool {
    let (mean, off) = difference(a, b);
    a.dimensions() == b.dimensions() && mean < 1.5 && off < 0.01
}

#[test]
fn the_frame_matches_the_committed_reference() {
    let Some(gpu) = gpu() else { return };
    let f = fixture();
    let image = render(&gpu, &f, front_camera(), false);
    let path = repo_root().join("tests/reference/two_mannequins.png");
    if duet_tests::wants_update("UPDATE_REFERENCE") {
        image.save(&path).unwrap();
    }
    let reference = image::open(&path)
        .expect("reference image missing: run with UPDATE_REFERENCE=1")
        .to_rgba8();
    if !matches(&image, &reference) {
        let out = std::env::temp_dir().join("duet-reference-actual.png");
        image.save(&out).unwrap();
        panic!(
            "frame differs from {} by {:?} (saved to {})",
            path.display(),
            difference(&image, &reference),
            out.display()
        );
    }
    let broken = render(&gpu, &f, front_camera(), true);
    assert!(
        !matches(&broken, &reference),
        "the comparison cannot see broken skinning: {:?}",
        difference(&broken, &reference)
    );
    // One forearm turned a little further is a different frame.
    let mut moved = fixture();
    let elbow = moved.skeleton.find("LeftForeArm").unwrap();
    moved.poses[0].rotations[elbow] *= Quat::from_rotation_z(10f32.to_radians());
    let moved = render(&gpu, &moved, front_camera(), false);
    println!(
        "difference to the reference: as rendered {:?}, one forearm 10 degrees on {:?}",
        difference(&image, &reference),
        difference(&moved, &reference)
    );
    assert!(
        !matches(&moved, &reference),
        "the comparison cannot see a moved forearm: {:?}",
        difference(&moved, &reference)
    );
}

#[test]
fn picking_finds_the_character_and_joint_under_the_cursor() {
    // CPU only: a ray through the projected head of the red character picks its head; a ray
    // at the sky picks nothing.
    let f = fixture();
    let camera = front_camera();
    let size = Vec2::new(W as f32, H as f32);
    let palettes: Vec<Vec<glam::Mat4>> = f
        .poses
        .iter()
        .map(|p| f.character.joint_matrices(&f.skeleton, p).unwrap())
        .collect();
    let characters: Vec<(&Character, &[glam::Mat4])> = palettes
        .iter()
        .map(|m| (&f.character, m.as_slice()))
        .collect();
    let head = camera
        .project(joint(&f, 1, "Head") + Vec3::Y * 0.09, size)
        .unwrap();
    let hit = duet_render::picking::pick(&camera, head, size, &characters).unwrap();
    assert_eq!((hit.character, hit.joint_name.as_str()), (1, "Head"));
    let knee = camera
        .project(joint(&f, 0, "LeftLeg") - Vec3::Y * 0.1, size)
        .unwrap();
    let hit = duet_render::picking::pick(&camera, knee, size, &characters).unwrap();
    assert_eq!((hit.character, hit.joint_name.as_str()), (0, "LeftLeg"));
    assert!(duet_render::picking::pick(&camera, Vec2::new(5.0, 5.0), size, &characters).is_none());
}

/// Each side within the device's texture limit, the whole past what may be read back: a clear
/// refusal, not a wgpu panic.
#[test]
fn an_image_too_large_to_read_back_is_refused() {
    let Some(gpu) = gpu() else { return };
    let max = gpu.device.limits().max_texture_dimension_2d;
    let err = OffscreenRenderer::with_gpu(gpu.clone(), OffscreenOptions::new(max, max))
        .expect_err("refused");
    assert!(err.to_string().contains("readback buffer"), "{err}");
    assert!(OffscreenRenderer::with_gpu(gpu, OffscreenOptions::new(64, 48)).is_ok());
}
