use super::*;
use duet_motion::Joint;
use glam::Quat;

fn arm() -> Skeleton {
    let joint = Joint::new;
    Skeleton::new(vec![
        joint("Hips", None, Vec3::new(0.0, 1.0, 0.0)),
        joint("LeftArm", Some(0), Vec3::new(0.2, 0.4, 0.0)),
        joint("LeftForeArm", Some(1), Vec3::new(0.28, 0.0, 0.0)),
        joint("LeftHand", Some(2), Vec3::new(0.26, 0.0, 0.0)),
        joint("LeftHandIndex1", Some(3), Vec3::new(0.08, 0.0, 0.0)),
    ])
    .unwrap()
}

#[test]
fn every_vertex_is_weighted_to_real_joints_and_fingers_get_none() {
    let s = arm();
    let mesh = generate(&s, "arm").unwrap();
    mesh.validate().unwrap();
    let finger = s.find("LeftHandIndex1").unwrap() as u16;
    for v in &mesh.vertices {
        for k in 0..4 {
            assert!(v.weights[k] == 0.0 || v.joints[k] != finger);
        }
    }
}

#[test]
fn an_elbow_bent_90_degrees_leaves_no_gap() {
    let s = arm();
    let mesh = generate(&s, "arm").unwrap();
    let mut pose = s.rest_pose();
    pose.rotations[2] = Quat::from_rotation_z(std::f32::consts::FRAC_PI_2);
    let world = s.world_transforms(&pose);
    let matrices: Vec<Mat4> = world
        .iter()
        .zip(&mesh.skin.bind_world)
        .map(|(t, b)| Mat4::from_rotation_translation(t.rotation, t.translation) * b.inverse())
        .collect();
    let skinned = mesh.skinned_positions(&matrices);
    // Around the elbow, on the outside of the bend, the surface is continuous: points sampled
    // along the outer arc all have a skinned vertex nearby.
    let elbow = world[2].translation;
    let radius = BodyPart::Forearm.radius() * s.rest_height() / REFERENCE_HEIGHT;
    for i in 0..=8 {
        let a = std::f32::consts::FRAC_PI_2 * i as f32 / 8.0;
        // The outer side of a bend of the forearm up (+Y) is -Y then +X.
        let probe = elbow + Vec3::new(a.sin(), -a.cos(), 0.0) * radius;
        let nearest = skinned
            .iter()
            .map(|p| (*p - probe).length())
            .fold(f32::INFINITY, f32::min);
        // Linear blending pulls the outer corner in a little (cos 45 at 90 degrees), no more.
        assert!(nearest < 0.75 * radius, "gap of {nearest} at {a}");
    }
    // And nothing came loose: every vertex stays near the posed bones.
    let bones = [
        (world[0].translation, world[1].translation),
        (world[1].translation, world[2].translation),
        (world[2].translation, world[3].translation),
    ];
    let reach =
        3.0 * BodyPart::Thigh.radius() * s.rest_height() / REFERENCE_HEIGHT + 0.1 * s.rest_height();
    for p in &skinned {
        let d = bones
            .iter()
            .map(|(a, b)| crate::character::segment_distance(*p, *a, *b))
            .fold(f32::INFINITY, f32::min);
        assert!(d < reach, "a vertex {d} from the skeleton");
    }
}

#[test]
fn the_mixamo_sized_body_is_a_closed_manifold_per_piece() {
    let mesh = generate(&arm(), "arm").unwrap();
    let (lo, hi) = mesh.bounds();
    assert!(hi.x - lo.x > 0.6, "arm spans its bones");
    assert!(mesh.indices.len() / 3 > 1000);
    // Each piece is closed on vertices of its own, so the whole mesh is too: every directed
    // edge once, and its reverse once. (A piece indexing another's vertices doubles edges.)
    let mut edges = std::collections::HashMap::new();
    for t in mesh.indices.chunks_exact(3) {
        for edge in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            *edges.entry(edge).or_insert(0usize) += 1;
        }
    }
    for (&(a, b), &n) in &edges {
        assert_eq!(n, 1, "edge {a}-{b} is in {n} triangles");
        assert_eq!(edges.get(&(b, a)), Some(&1), "edge {a}-{b} has no twin");
    }
}

/// The shipped Mixamo mannequin's skeleton: its bind pose, every joint unturned.
fn mixamo_skeleton() -> Skeleton {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/mannequin_mixamo.glb");
    let skin = crate::gltf_io::load_character(&path)
        .expect("the shipped mannequin loads")
        .skin;
    let at = |j: usize| skin.bind_world[j].w_axis.truncate();
    Skeleton::new(
        skin.names
            .iter()
            .enumerate()
            .map(|(j, name)| {
                let parent = skin.parents[j];
                Joint::new(name.clone(), parent, at(j) - parent.map_or(Vec3::ZERO, at))
            })
            .collect(),
    )
    .unwrap()
}

/// Each vertex's distance to the nearest capsule of the body model, sorted.
fn distances_to_body(skeleton: &Skeleton, mesh: &SkinnedMesh) -> Vec<f32> {
    let joints: Vec<usize> = (0..skeleton.len()).collect();
    let body = duet_motion::body::BodyModel::new(skeleton, &joints);
    let rest = duet_motion::features::pose_features(
        skeleton,
        &skeleton.rest_pose(),
        &duet_motion::Transform::IDENTITY,
    );
    let capsules = body.capsules(&rest);
    let mut off: Vec<f32> = mesh
        .vertices
        .iter()
        .map(|v| {
            let p = Vec3::from(v.position);
            capsules
                .iter()
                .map(|c| c.signed_distance(p))
                .fold(f32::INFINITY, f32::min)
                .abs()
        })
        .collect();
    off.sort_by(f32::total_cmp);
    off
}

/// What separation and the penetration metric measure is what is drawn: the mannequin's
/// surface lies on the body model's capsules.
#[test]
fn the_mesh_lies_on_the_body_model() {
    let skeleton = mixamo_skeleton();
    let mesh = generate(&skeleton, "mixamo").unwrap();
    let off = distances_to_body(&skeleton, &mesh);
    let at = |q: f32| off[((off.len() - 1) as f32 * q) as usize];
    eprintln!(
        "surface to capsules: median {:.4} m, 90% {:.4} m, 99% {:.4} m",
        at(0.5),
        at(0.9),
        at(0.99)
    );
    // Measured: median 6 mm, 90 % 3.1 cm, 99 % 6 cm (the pelvis block, the shoulders and the
    // neck are drawn rounder than two capsules and a cone follow).
    assert!(at(0.5) < 0.01, "half the surface within {} m", at(0.5));
    assert!(at(0.9) < 0.04, "90% of the surface within {} m", at(0.9));
}

/// The light mannequin (what software rasterisers draw) has the full one's skin, so the same
/// palettes pose it, at most 40 % of its triangles (measured: 4 672 against 13 104), and still
/// lies on the body model.
#[test]
fn the_light_mannequin_is_the_same_body_in_fewer_triangles() {
    let skeleton = mixamo_skeleton();
    let full = generate(&skeleton, "mixamo").unwrap();
    let light = generate_at(&skeleton, "mixamo", Detail::Light).unwrap();
    assert_eq!(light.skin.names, full.skin.names);
    assert_eq!(light.skin.parents, full.skin.parents);
    assert_eq!(light.skin.bind_world, full.skin.bind_world);
    let (full_tris, light_tris) = (full.indices.len() / 3, light.indices.len() / 3);
    eprintln!("triangles: full {full_tris}, light {light_tris}");
    assert!(
        light_tris * 5 <= full_tris * 2,
        "light {light_tris} triangles against full {full_tris}"
    );
    let off = distances_to_body(&skeleton, &light);
    let at = |q: f32| off[((off.len() - 1) as f32 * q) as usize];
    assert!(at(0.5) < 0.01, "half the surface within {} m", at(0.5));
    assert!(at(0.9) < 0.04, "90% of the surface within {} m", at(0.9));
}
