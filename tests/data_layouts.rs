//! Every dataset layout on folders the tests write themselves: manifest pairs with per-file
//! units and up axis, ReMoCap folders, InterHuman `.npy` files; the errors bad input gives; and
//! training windows on synthetic motion.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a test fails loudly by design

use std::path::{Path, PathBuf};

use duet_data::interhuman::{SMPL_JOINTS, SMPL_PARENTS, SMPL_PELVIS_OFFSETS};
use duet_data::rng::SplitMix64;
use duet_data::windows::{self, WindowConfig, WindowSource};
use duet_data::{DataError, DatasetKind, PairDataset};
use duet_motion::bvh::write_file;
use duet_motion::features::{CHANNELS, JointFeature};
use duet_motion::root::character_root;
use duet_motion::{Channel, Clip, Joint, Pose, Skeleton, SourceInfo, UpAxis};
use glam::{EulerRot, Quat, Vec3};

/// A fresh folder under the system temp dir, unique per test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("duet-layouts-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Mixamo motion: the character walks along +X while turning and swinging every joint.
fn mixamo_clip(frames: usize, phase: f32, start: Vec3) -> Clip {
    let skeleton = duet_data::mixamo::skeleton();
    let poses = (0..frames)
        .map(|f| {
            let t = f as f32 / 30.0 + phase;
            let mut pose = skeleton.rest_pose();
            pose.translations[0] =
                start + Vec3::new(0.4 * t, 0.95 + 0.02 * (3.0 * t).sin(), 0.1 * t.sin());
            pose.rotations[0] = Quat::from_rotation_y(phase + 0.8 * t.sin());
            for (j, q) in pose.rotations.iter_mut().enumerate().skip(1) {
                let k = j as f32;
                *q = Quat::from_euler(
                    EulerRot::ZXY,
                    0.3 * (t + k).sin(),
                    0.2 * (1.3 * t + k).cos(),
                    0.1 * (0.7 * t).sin(),
                );
            }
            pose
        })
        .collect();
    Clip {
        skeleton,
        fps: 30.0,
        poses,
        source: SourceInfo {
            fps: 30.0,
            up: UpAxis::Y,
            unit_scale: 1.0,
        },
    }
}

fn max_distance(a: &Clip, b: &Clip) -> f32 {
    assert_eq!(a.frame_count(), b.frame_count());
    (0..a.frame_count())
        .flat_map(|f| {
            let (pa, pb) = (a.world_positions(f), b.world_positions(f));
            pa.iter()
                .zip(&pb)
                .map(|(x, y)| x.distance(*y))
                .collect::<Vec<_>>()
        })
        .fold(0.0, f32::max)
}

/// The clip in centimetres with Z up, as some exporters write it.
fn in_cm_z_up(clip: &Clip) -> Clip {
    let mut c = clip.clone();
    c.scale(100.0);
    c.rotate_basis(UpAxis::Z.to_y_up().conjugate());
    c
}

#[test]
fn manifest_pairs_with_per_file_scale_and_up() {
    let dir = scratch("manifest");
    let (a, b) = (
        mixamo_clip(45, 0.0, Vec3::ZERO),
        mixamo_clip(45, 1.0, Vec3::new(0.0, 0.0, 1.2)),
    );
    write_file(dir.join("000_a.bvh"), &a).unwrap();
    write_file(dir.join("000_b.bvh"), &in_cm_z_up(&b)).unwrap();
    std::fs::write(
        dir.join("manifest.json"),
        r#"{"name": "fixture", "pairs": [{"take": "000", "a": "000_a.bvh",
            "b": {"path": "000_b.bvh", "scale": 0.01, "up": "z"}}]}"#,
    )
    .unwrap();
    let data = PairDataset::open(&dir).unwrap();
    assert_eq!(
        (data.name.as_str(), data.kind),
        ("fixture", DatasetKind::Manifest)
    );
    assert_eq!(data.take_ids(), ["000"]);
    assert_eq!(data.joint_map.len(), 52, "Mixamo: every joint");
    let take = &data.takes[0];
    assert!(
        max_distance(&take.a, &a) < 1e-4,
        "{}",
        max_distance(&take.a, &a)
    );
    assert!(
        max_distance(&take.b, &b) < 1e-4,
        "{}",
        max_distance(&take.b, &b)
    );
    // Read without the per-file options, the same file is 100 times too large.
    std::fs::write(
        dir.join("manifest.json"),
        r#"{"name": "fixture", "pairs": [{"take": "000", "a": "000_a.bvh", "b": "000_b.bvh"}]}"#,
    )
    .unwrap();
    let raw = PairDataset::open(&dir).unwrap();
    assert!(raw.takes[0].b.poses[0].translations[0].length() > 100.0);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn mismatched_frame_counts_name_both_files() {
    let dir = scratch("mismatch");
    write_file(dir.join("000_a.bvh"), &mixamo_clip(40, 0.0, Vec3::ZERO)).unwrap();
    write_file(dir.join("000_b.bvh"), &mixamo_clip(41, 0.0, Vec3::X)).unwrap();
    std::fs::write(
        dir.join("manifest.json"),
        r#"{"name": "x", "pairs": [{"take": "000", "a": "000_a.bvh", "b": "000_b.bvh"}]}"#,
    )
    .unwrap();
    let err = PairDataset::open(&dir).unwrap_err();
    assert!(
        matches!(err, DataError::FrameCountMismatch { .. }),
        "{err:?}"
    );
    let text = err.to_string();
    assert!(
        text.contains("000_a.bvh") && text.contains("000_b.bvh"),
        "{text}"
    );
    assert!(text.contains("40") && text.contains("41"), "{text}");
    // A manifest that is not one.
    std::fs::write(
        dir.join("manifest.json"),
        r#"{"name": "x", "pairs": [{"take": "000"}]}"#,
    )
    .unwrap();
    let text = PairDataset::open(&dir).unwrap_err().to_string();
    assert!(text.contains("manifest.json"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn remocap_folders_in_centimetres() {
    let dir = scratch("remocap");
    let clips = [
        mixamo_clip(35, 0.0, Vec3::ZERO),
        mixamo_clip(35, 2.0, Vec3::Z),
    ];
    for seq in ["lindy_01", "lindy_02"] {
        for (who, clip) in clips.iter().enumerate() {
            let mut cm = clip.clone();
            cm.scale(100.0);
            let folder = dir.join(seq).join(who.to_string());
            std::fs::create_dir_all(&folder).unwrap();
            write_file(folder.join("motion.bvh"), &cm).unwrap();
        }
    }
    let data = PairDataset::open(&dir).unwrap();
    assert_eq!(data.kind, DatasetKind::ReMoCap);
    assert_eq!(data.take_ids(), ["lindy_01", "lindy_02"]);
    assert!(max_distance(&data.takes[1].b, &clips[1]) < 1e-5);
    // One dancer without the other.
    std::fs::remove_file(dir.join("lindy_02/1/motion.bvh")).unwrap();
    let text = PairDataset::open(&dir).unwrap_err().to_string();
    assert!(
        text.contains("lindy_02") && text.contains("motion.bvh"),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// An SMPL body whose pelvis has SMPL's neutral proportions (scaled) and whose other bones do
/// not: the loader must take their lengths from the data.
fn smpl_skeleton() -> Skeleton {
    let [lh, rh, sp] = SMPL_PELVIS_OFFSETS.map(|v| v * 1.05);
    let offsets = [
        Vec3::ZERO,
        lh,
        rh,
        sp,
        Vec3::new(0.01, -0.38, 0.0),
        Vec3::new(-0.01, -0.39, 0.0),
        Vec3::new(0.0, 0.13, 0.01),
        Vec3::new(0.0, -0.40, -0.03),
        Vec3::new(0.0, -0.41, -0.03),
        Vec3::new(0.0, 0.05, 0.02),
        Vec3::new(0.02, -0.06, 0.12),
        Vec3::new(-0.02, -0.06, 0.12),
        Vec3::new(0.0, 0.21, -0.03),
        Vec3::new(0.07, 0.11, -0.01),
        Vec3::new(-0.07, 0.11, -0.01),
        Vec3::new(0.0, 0.09, 0.05),
        Vec3::new(0.12, 0.04, -0.01),
        Vec3::new(-0.12, 0.04, -0.01),
        Vec3::new(0.26, -0.01, -0.02),
        Vec3::new(-0.27, -0.01, -0.02),
        Vec3::new(0.25, 0.01, 0.0),
        Vec3::new(-0.25, 0.01, 0.0),
    ];
    let joints = (0..22)
        .map(|j| Joint {
            name: SMPL_JOINTS[j].into(),
            parent: SMPL_PARENTS[j],
            offset: offsets[j],
            channels: vec![Channel::Zrotation, Channel::Xrotation, Channel::Yrotation],
            end_site: None,
        })
        .collect();
    Skeleton::new(joints).unwrap()
}

/// One person's motion: world positions (Y up) and local rotations per frame.
fn smpl_motion(skeleton: &Skeleton, frames: usize, phase: f32) -> Vec<Pose> {
    (0..frames)
        .map(|f| {
            let t = f as f32 / 30.0 + phase;
            let mut pose = skeleton.rest_pose();
            pose.translations[0] = Vec3::new(0.3 * t, 0.9 + 0.03 * t.sin(), phase);
            pose.rotations[0] = Quat::from_rotation_y(phase + 0.7 * t)
                * Quat::from_rotation_x(0.2 * (2.0 * t).sin());
            for (j, q) in pose.rotations.iter_mut().enumerate().skip(1) {
                let k = j as f32;
                *q = Quat::from_euler(
                    EulerRot::YXZ,
                    0.4 * (t + k).sin(),
                    0.3 * (1.7 * t + k).cos(),
                    0.2 * (0.9 * t + 2.0 * k).sin(),
                );
            }
            pose
        })
        .collect()
}

/// An `.npy` file (format 1.0) of a C-order `<f4` array, written independently of the reader.
fn npy_bytes(rows: usize, cols: usize, values: &[f32]) -> Vec<u8> {
    let mut header =
        format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({rows}, {cols}), }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend((header.len() as u16).to_le_bytes());
    out.extend(header.as_bytes());
    for v in values {
        out.extend(v.to_le_bytes());
    }
    out
}

/// InterHuman's layout: 62 Z-up positions (22 body + 40 we ignore), then 6D local rotations of
/// body joints 1..=21 and 30 hand joints (identity here).
fn interhuman_file(skeleton: &Skeleton, poses: &[Pose]) -> Vec<u8> {
    let mut values = Vec::new();
    for pose in poses {
        let world = skeleton.world_positions(pose);
        for p in &world {
            values.extend([p.x, -p.z, p.y]); // Y up to Z up
        }
        values.extend(std::iter::repeat_n(7.0, 40 * 3));
        for q in &pose.rotations[1..] {
            values.extend((*q * Vec3::X).to_array());
            values.extend((*q * Vec3::Y).to_array());
        }
        for _ in 0..30 {
            values.extend([1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
        }
    }
    assert_eq!(values.len(), poses.len() * 492);
    npy_bytes(poses.len(), 492, &values)
}

fn write_interhuman(dir: &Path, id: &str, person: u8, bytes: &[u8]) {
    let folder = dir
        .join("motions_processed")
        .join(format!("person{person}"));
    std::fs::create_dir_all(&folder).unwrap();
    std::fs::write(folder.join(format!("{id}.npy")), bytes).unwrap();
}

#[test]
fn interhuman_npy_positions_and_6d_rotations() {
    let dir = scratch("interhuman");
    let skeleton = smpl_skeleton();
    let motions = [
        smpl_motion(&skeleton, 40, 0.0),
        smpl_motion(&skeleton, 40, 1.0),
    ];
    for id in ["7", "12"] {
        for (k, poses) in motions.iter().enumerate() {
            write_interhuman(&dir, id, k as u8 + 1, &interhuman_file(&skeleton, poses));
        }
    }
    let data = PairDataset::open(&dir).unwrap();
    assert_eq!(data.kind, DatasetKind::InterHuman);
    assert_eq!(data.take_ids(), ["7", "12"], "numeric order");
    assert_eq!(data.joint_map.len(), 22);
    assert_eq!(data.joint_map.parts.feet.len(), 4);
    let take = &data.takes[1];
    let mut worst = 0f32;
    for (clip, poses) in take.clips().into_iter().zip(&motions) {
        assert_eq!(clip.frame_count(), 40);
        for (f, pose) in poses.iter().enumerate() {
            let expected = skeleton.world_positions(pose);
            for (p, q) in clip.world_positions(f).iter().zip(&expected) {
                worst = worst.max(p.distance(*q));
            }
        }
        // Bone offsets come from the data, not from a template.
        for j in 1..22 {
            let d = clip
                .skeleton
                .joint(j)
                .offset
                .distance(skeleton.joint(j).offset);
            assert!(d < 1e-4, "{}: {d}", SMPL_JOINTS[j]);
        }
    }
    assert!(worst < 1e-4, "world positions off by {worst} m");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn malformed_npy_is_an_error_naming_the_file() {
    let dir = scratch("npy-bad");
    let skeleton = smpl_skeleton();
    let good = interhuman_file(&skeleton, &smpl_motion(&skeleton, 5, 0.0));
    write_interhuman(&dir, "1", 2, &good);
    let cases: [(Vec<u8>, &str); 4] = [
        (b"not numpy at all".to_vec(), "magic"),
        (good[..good.len() - 3].to_vec(), "bytes of data"),
        (npy_bytes(2, 10, &[0.0; 20]), "shape [2, 10]"),
        (
            {
                let mut v = vec![0.0f32; 492];
                v[3] = f32::NAN;
                npy_bytes(1, 492, &v)
            },
            "frame 0",
        ),
    ];
    for (bytes, needle) in cases {
        write_interhuman(&dir, "1", 1, &bytes);
        let text = PairDataset::open(&dir).unwrap_err().to_string();
        assert!(text.contains("person1") && text.contains("1.npy"), "{text}");
        assert!(text.contains(needle), "{text} should mention {needle}");
    }
    // A zero 6D rotation cannot be a rotation.
    let mut zero = vec![0.0f32; 492];
    zero[3..6].copy_from_slice(&[0.1, -0.1, 0.0]); // left hip
    zero[6..9].copy_from_slice(&[-0.1, -0.1, 0.0]); // right hip
    zero[9..12].copy_from_slice(&[0.0, 0.0, 0.1]); // spine1, 10 cm up in Z-up
    write_interhuman(&dir, "1", 1, &npy_bytes(1, 492, &zero));
    let text = PairDataset::open(&dir).unwrap_err().to_string();
    assert!(text.contains("6D rotation of left_hip"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_folder_with_no_known_layout_says_what_it_looked_for() {
    let dir = scratch("empty");
    std::fs::write(dir.join("notes.txt"), "nothing").unwrap();
    let text = PairDataset::open(&dir).unwrap_err().to_string();
    assert!(
        text.contains("manifest.json") && text.contains("60_NN_scaled.bvh"),
        "{text}"
    );
    std::fs::write(dir.join("60_01_scaled.bvh"), "HIERARCHY").unwrap();
    let text = PairDataset::open(&dir).unwrap_err().to_string();
    assert!(text.contains("61_01_scaled.bvh"), "{text}");
    assert!(PairDataset::open(dir.join("nope")).is_err());
    let _ = std::fs::remove_dir_all(&dir);
}

fn feature(slice: &[f32], joint: usize) -> JointFeature {
    JointFeature::from_slice(
        slice[joint * CHANNELS..(joint + 1) * CHANNELS]
            .try_into()
            .unwrap(),
    )
}

fn root7(r: &[f32]) -> duet_motion::Transform {
    duet_motion::Transform::new(Quat::from_slice(&r[3..7]), Vec3::from_slice(&r[..3]))
}

#[test]
fn windows_on_synthetic_pairs() {
    let dir = scratch("windows");
    write_file(dir.join("a.bvh"), &mixamo_clip(130, 0.0, Vec3::ZERO)).unwrap();
    write_file(
        dir.join("b.bvh"),
        &mixamo_clip(130, 2.0, Vec3::new(0.5, 0.0, 1.5)),
    )
    .unwrap();
    std::fs::write(
        dir.join("manifest.json"),
        r#"{"name": "w", "pairs": [{"take": "t", "a": "a.bvh", "b": "b.bvh"}]}"#,
    )
    .unwrap();
    let data = PairDataset::open(&dir).unwrap();
    let ids = data.take_ids();
    let config = WindowConfig {
        stride: 7,
        mirror: false,
        seed: 3,
        ..WindowConfig::default()
    };
    let w = windows::sample(&data, &ids, &config).unwrap();
    // Starts 0, 7, ..., 77: a keyframe at start + 50 must lie inside the 130 frames.
    assert_eq!(
        w.specs.iter().map(|s| s.start).collect::<Vec<_>>(),
        (0..=77).step_by(7).collect::<Vec<_>>()
    );
    let j = data.joint_map.len();
    for (n, spec) in w.specs.iter().enumerate() {
        assert!(
            (50..=70).contains(&(spec.keyframe - spec.start)) && spec.keyframe < 130,
            "{spec:?}"
        );
        for c in 0..2 {
            let positions: Vec<Vec3> = (0..j)
                .map(|k| feature(w.keypose(n, c), k).position)
                .collect();
            let root = character_root(&positions, &data.joint_map.body);
            assert!(
                root.translation.length() < 1e-4
                    && (root.rotation * Vec3::Z - Vec3::Z).length() < 1e-4
            );
            // The partner's root, moved by this character's root, is the partner's world root.
            let mine = root7(&w.keypose_root[(n * 2 + c) * 7..]);
            let theirs = root7(&w.keypose_root[(n * 2 + 1 - c) * 7..]);
            let rel = root7(&w.partner_root[(n * 2 + c) * 7..]);
            assert!(((mine * rel).translation - theirs.translation).length() < 1e-4);
            // Context frame 0 moved back to world is the clip's frame at the window's start.
            let clip = data.takes[0].clips()[c];
            let world = clip.world_positions(spec.start)[0];
            let local = feature(w.frame(n, 0, c), 0).position;
            assert!((mine.transform_point(local) - world).length() < 1e-4);
        }
    }
    assert_eq!(
        windows::sample(&data, &ids, &config).unwrap(),
        w,
        "deterministic"
    );

    // Mirroring keeps each character's identity: a stays a, reflected.
    let fixed = WindowConfig {
        key_min: 60,
        key_max: 60,
        mirror: true,
        ..config.clone()
    };
    let m = windows::sample(&data, &ids, &fixed).unwrap();
    // Starts 0..=63 leave room for a keyframe at +60: 10 windows, each also mirrored.
    assert_eq!(m.len(), 2 * 10);
    let (plain, mirrored): (Vec<usize>, Vec<usize>) =
        (0..m.len()).partition(|&n| !m.specs[n].mirrored);
    for (&p, &q) in plain.iter().zip(&mirrored) {
        assert_eq!(m.specs[p].start, m.specs[q].start);
        for c in 0..2 {
            let (rp, rq) = (
                root7(&m.keypose_root[(p * 2 + c) * 7..]),
                root7(&m.keypose_root[(q * 2 + c) * 7..]),
            );
            assert!((rp.translation * Vec3::new(-1.0, 1.0, 1.0) - rq.translation).length() < 1e-4);
        }
    }
    let bad = WindowConfig {
        key_min: 70,
        key_max: 50,
        ..WindowConfig::default()
    };
    assert!(windows::sample(&data, &ids, &bad).is_err());
    assert!(windows::sample(&data, &["nope".into()], &config).is_err());

    // Drawn afresh: any start, a new keyframe each draw, each window the one `sample` cuts
    // for that start and keyframe.
    let redraw = WindowConfig {
        mirror: true,
        redraw: true,
        ..config.clone()
    };
    let source = WindowSource::new(&data, &ids, &redraw).unwrap();
    // Starts 0..=79 (a keyframe at +50 inside 130 frames), as recorded and mirrored.
    assert_eq!(source.len(), 2 * 80);
    let mut rng = SplitMix64::new(11);
    let drawn = source.draw(&mut rng, 400);
    assert_eq!(drawn.len(), 400);
    let pairs: std::collections::BTreeSet<_> = drawn
        .specs
        .iter()
        .map(|s| (s.mirrored, s.start, s.keyframe))
        .collect();
    let starts: std::collections::BTreeSet<_> =
        drawn.specs.iter().map(|s| (s.mirrored, s.start)).collect();
    assert!(
        pairs.len() > starts.len() + 100,
        "{} start-keyframe pairs from {} starts: keyframes are redrawn",
        pairs.len(),
        starts.len()
    );
    assert!(starts.iter().all(|&(_, s)| s <= 79) && starts.len() > 120);
    for (n, spec) in drawn.specs.iter().enumerate().take(40) {
        let offset = spec.keyframe - spec.start;
        assert!(
            (50..=70).contains(&offset) && spec.keyframe < 130,
            "{spec:?}"
        );
        let exact = WindowConfig {
            stride: 1,
            key_min: offset,
            key_max: offset,
            ..redraw.clone()
        };
        let cut = windows::sample(&data, &ids, &exact).unwrap();
        let m = cut
            .specs
            .iter()
            .position(|s| s == spec)
            .expect("sample cuts the same window");
        for c in 0..2 {
            assert_eq!(drawn.keypose(n, c), cut.keypose(m, c));
            for t in [0, 19, 20, 49] {
                assert_eq!(
                    drawn.frame(n, t, c),
                    cut.frame(m, t, c),
                    "{spec:?} frame {t}"
                );
            }
        }
    }
    let again = source.draw(&mut SplitMix64::new(11), 400);
    assert_eq!(again, drawn, "the same stream draws the same windows");

    // At other speeds: the take resampled, so that at twice the speed its frame k is the
    // capture's frame 2k. Every keypose drawn lies on the capture's frame k or 2k, both occur,
    // and the sped-up take adds its starts (a keyframe at +50 inside 65 frames: 0..=14).
    let twice = WindowConfig {
        mirror: false,
        speeds: vec![2.0],
        ..redraw.clone()
    };
    let source = WindowSource::new(&data, &ids, &twice).unwrap();
    assert_eq!(source.len(), 80 + 15);
    let root_at = |c: usize, f: usize| {
        let world = data.takes[0].clips()[c].world_positions(f);
        let positions: Vec<Vec3> = data.joint_map.indices.iter().map(|&i| world[i]).collect();
        character_root(&positions, &data.joint_map.body).translation
    };
    let drawn = source.draw(&mut SplitMix64::new(12), 200);
    let (mut plain, mut fast) = (0, 0);
    for (n, spec) in drawn.specs.iter().enumerate() {
        let root = root7(&drawn.keypose_root[n * 2 * 7..]).translation;
        let k = spec.keyframe;
        if (root - root_at(0, k)).length() < 1e-4 {
            plain += 1;
        } else {
            assert!((root - root_at(0, 2 * k)).length() < 1e-4, "{spec:?}");
            fast += 1;
        }
    }
    assert!(plain > 100 && fast > 5, "{plain} and {fast}");
    for bad in [0.0, -1.0, f32::NAN, 10.0] {
        let config = WindowConfig {
            speeds: vec![bad],
            ..twice.clone()
        };
        assert!(WindowSource::new(&data, &ids, &config).is_err(), "{bad}");
    }
    assert!(WindowSource::new(&data, &["nope".into()], &redraw).is_err());
    let _ = std::fs::remove_dir_all(&dir);
}
