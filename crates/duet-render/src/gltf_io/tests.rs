use duet_motion::{Joint, Skeleton};
use glam::{Quat, Vec3};

use super::*;
use crate::mannequin;

fn skeleton() -> Skeleton {
    let joint = Joint::new;
    Skeleton::new(vec![
        joint("Hips", None, Vec3::new(0.0, 1.0, 0.0)),
        joint("Spine", Some(0), Vec3::new(0.0, 0.3, 0.0)),
        joint("Head", Some(1), Vec3::new(0.0, 0.4, 0.0)),
        joint("LeftUpLeg", Some(0), Vec3::new(0.1, -0.05, 0.0)),
        joint("LeftLeg", Some(3), Vec3::new(0.0, -0.45, 0.0)),
        joint("LeftFoot", Some(4), Vec3::new(0.0, -0.45, 0.0)),
    ])
    .unwrap()
}

#[test]
fn a_mannequin_survives_write_and_read() {
    let s = skeleton();
    let mesh = mannequin::generate(&s, "m").unwrap();
    let poses = vec![s.rest_pose(); 3];
    let c = ExportCharacter {
        name: "m",
        prefix: "m:",
        skeleton: &s,
        mesh: &mesh,
        color: [0.2, 0.4, 0.9, 1.0],
        poses: Some(&poses),
    };
    let bytes = to_glb(&[c], 30.0).unwrap();
    let back = from_slice(&bytes, "m", None).unwrap();
    assert_eq!(back.vertices.len(), mesh.vertices.len());
    assert_eq!(back.indices, mesh.indices);
    assert_eq!(back.skin.parents, mesh.skin.parents);
    assert_eq!(back.skin.names[2], "m:Head");
    for (a, b) in back.skin.bind_world.iter().zip(&mesh.skin.bind_world) {
        assert!(a.abs_diff_eq(*b, 1e-5));
    }
    for (a, b) in back.vertices.iter().zip(&mesh.vertices) {
        assert_eq!(a.joints, b.joints);
        assert!(Vec3::from(a.position).abs_diff_eq(Vec3::from(b.position), 1e-6));
    }
    let doc = gltf::Gltf::from_slice(&bytes).unwrap();
    assert_eq!(doc.animations().count(), 1);
}

#[test]
fn joints_listed_children_first_are_reordered() {
    // Hand-built skin order (child before parent) must come back parents-first.
    let s = skeleton();
    let mesh = mannequin::generate(&s, "m").unwrap();
    let bytes = to_glb(
        &[ExportCharacter {
            name: "m",
            prefix: "",
            skeleton: &s,
            mesh: &mesh,
            color: [1.0; 4],
            poses: None,
        }],
        30.0,
    )
    .unwrap();
    let mut gltf = gltf::Gltf::from_slice(&bytes).unwrap();
    let mut root = gltf.document.clone().into_json();
    root.skins[0].joints.reverse();
    let blob = gltf.blob.take().unwrap();
    // Reversing the joint list changes what JOINTS_0 indices mean; the reader must still put
    // parents first and keep names with their nodes.
    let json = gltf::json::serialize::to_vec(&root).unwrap();
    let glb = gltf::binary::Glb {
        header: gltf::binary::Header {
            magic: *b"glTF",
            version: 2,
            length: 0,
        },
        json: json.into(),
        bin: Some(blob.into()),
    };
    let back = from_slice(&glb.to_vec().unwrap(), "m", None).unwrap();
    assert_eq!(back.skin.names[0], "Hips");
    for (j, p) in back.skin.parents.iter().enumerate() {
        assert!(p.is_none_or(|p| p < j));
    }
    // Every vertex is still bound to the joints it was, by name, with the same weights: in the
    // file, index k now names the joint that was n - 1 - k.
    let n = mesh.skin.names.len();
    assert_eq!(back.vertices.len(), mesh.vertices.len());
    for (a, b) in back.vertices.iter().zip(&mesh.vertices) {
        for i in 0..4 {
            if b.weights[i] > 0.0 {
                assert_eq!(
                    back.skin.names[usize::from(a.joints[i])],
                    mesh.skin.names[n - 1 - usize::from(b.joints[i])]
                );
                assert!((a.weights[i] - b.weights[i]).abs() < 1e-6);
            }
        }
    }
    let _ = Quat::IDENTITY;
}

#[test]
fn malformed_files_are_errors_not_panics() {
    let s = skeleton();
    let mesh = mannequin::generate(&s, "m").unwrap();
    let bytes = to_glb(
        &[ExportCharacter {
            name: "m",
            prefix: "",
            skeleton: &s,
            mesh: &mesh,
            color: [1.0; 4],
            poses: None,
        }],
        30.0,
    )
    .unwrap();
    for cut in [0, 11, 40, bytes.len() / 2, bytes.len() - 5] {
        assert!(
            from_slice(&bytes[..cut], "cut", None).is_err(),
            "cut at {cut}"
        );
    }
    assert!(from_slice(b"not a gltf at all", "junk", None).is_err());
    // A valid header whose binary chunk is shorter than the JSON claims.
    let mut gltf = gltf::Gltf::from_slice(&bytes).unwrap();
    let blob = gltf.blob.take().unwrap();
    let json = gltf::json::serialize::to_vec(&gltf.document.into_json()).unwrap();
    let glb = gltf::binary::Glb {
        header: gltf::binary::Header {
            magic: *b"glTF",
            version: 2,
            length: 0,
        },
        json: json.into(),
        bin: Some(blob[..blob.len() / 3].to_vec().into()),
    };
    let err = from_slice(&glb.to_vec().unwrap(), "short", None).unwrap_err();
    assert!(err.to_string().contains("glTF"), "{err}");
}

/// A GLB header that declares fewer bytes than the header itself panicked inside the `gltf`
/// crate ("attempt to subtract with overflow"); a file's refusal names it and says what a
/// character is.
#[test]
fn a_glb_header_shorter_than_itself_is_refused_not_a_panic() {
    let mut bytes = b"glTF".to_vec();
    for word in [2u32, 4, 0, 0] {
        bytes.extend_from_slice(&word.to_le_bytes());
    }
    let err = from_slice(&bytes, "short", None).unwrap_err().to_string();
    assert!(err.contains("declares 4 bytes, too few"), "{err}");
    let path = std::env::temp_dir().join(format!("duet-short-{}.glb", std::process::id()));
    std::fs::write(&path, &bytes).unwrap();
    let err = load_character(&path).unwrap_err().to_string();
    let _ = std::fs::remove_file(&path);
    assert!(
        err.starts_with(&format!("cannot load the character {}: ", path.display())),
        "{err}"
    );
    assert!(err.ends_with(CHARACTER_ACCEPTED), "{err}");
}
