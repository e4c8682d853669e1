//! Posing through the real window, on a keypose as a user leaves it: every gesture runs on each
//! of four root edits of the posed character (unmoved; turned 90 and 180 degrees; moved 1 m
//! and turned 45), its partner turned and moved differently, and a failure names the edit.
//! Expected poses are worked out here from the pose before the gesture, not read back from the
//! editor's own conversions.

use duet_app::editor::EditorApp;
use duet_engine::scene::{RootEdit, SceneEdit, Who};
use duet_motion::features::JointFeature;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use glam::{Quat, Vec3};

use super::{
    below, camera_basis, drag_along, drag_handle, embedded_model, export, joint_index, parents,
    pinhole, ready_editor, scratch, step_until,
};

/// The root edits every posing test runs on: the posed character's translation (x, z metres)
/// and yaw (degrees).
const ROOT_EDITS: [(&str, [f32; 2], f32); 4] = [
    ("unmoved", [0.0, 0.0], 0.0),
    ("turned 90 degrees", [0.0, 0.0], 90.0),
    ("turned 180 degrees", [0.0, 0.0], 180.0),
    ("moved 1 m and turned 45 degrees", [0.6, -0.8], 45.0),
];

/// The partner's edit in a case: turned the other way by half as much and moved elsewhere, so
/// that the two characters of the keypose are turned differently.
fn partner_edit(edit: RootEdit) -> RootEdit {
    RootEdit {
        translation: [-0.5 * edit.translation[1], 0.5 * edit.translation[0]],
        yaw_degrees: -0.5 * edit.yaw_degrees,
    }
}

type H = Harness<'static, EditorApp>;

/// Character `c` of keypose 0 as shown (world, edits applied).
fn shown(app: &EditorApp, c: usize) -> Vec<JointFeature> {
    app.document().scene().keypose_world(0, c)
}

/// Runs `check` (harness, posed character, case name) posing A, then B, each on every
/// [`ROOT_EDITS`] entry.
fn on_every_case(harness: &mut H, mut check: impl FnMut(&mut H, usize, &str)) {
    for posed in [0, 1] {
        on_each_root_edit(harness, posed, |harness, name| check(harness, posed, name));
    }
}

/// Runs `check` with posing on character `posed` of keypose 0, once per [`ROOT_EDITS`] entry,
/// and gives the keypose back exactly as it was after each.
fn on_each_root_edit(harness: &mut H, posed: usize, mut check: impl FnMut(&mut H, &str)) {
    let original = harness.state().document().scene().keyposes[0].clone();
    harness
        .state_mut()
        .select_who(if posed == 0 { Who::A } else { Who::B });
    for (name, translation, yaw_degrees) in ROOT_EDITS {
        let edit = RootEdit {
            translation,
            yaw_degrees,
        };
        let mut edits = [partner_edit(edit); 2];
        edits[posed] = edit;
        for (c, edit) in edits.into_iter().enumerate() {
            harness.state_mut().apply_edit(SceneEdit::SetEdit {
                key: 0,
                character: c,
                edit,
            });
        }
        harness.state_mut().select_joint(None);
        harness.step();
        harness.step();
        let name = format!("{name}, posing {}", ["A", "B"][posed]);
        check(harness, &name);
        let app = harness.state_mut();
        app.select_joint(None);
        app.apply_edit(SceneEdit::ResetPoses { key: 0 });
        for c in 0..2 {
            app.apply_edit(SceneEdit::SetEdit {
                key: 0,
                character: c,
                edit: original.edits[c],
            });
        }
        harness.step();
        assert_eq!(
            harness.state().document().scene().keyposes[0],
            original,
            "{name}: the keypose given back"
        );
    }
    harness.state_mut().select_who(Who::A);
}

/// The character's root frame (ground under the hips, facing where the body faces).
fn root(frame: &[JointFeature]) -> duet_motion::Transform {
    duet_engine::posing::root_of(frame, &embedded_model().meta().joint_map.body)
}

/// Asserts that every joint below `top` is `before` turned by `turn` about `pivot`, and that
/// every other joint stayed where it was.
fn assert_turned(
    name: &str,
    before: &[JointFeature],
    after: &[JointFeature],
    top: usize,
    pivot: Vec3,
    turn: Quat,
) {
    let parents = parents();
    for j in 0..before.len() {
        if below(&parents, j, top) {
            let want = pivot + turn * (before[j].position - pivot);
            let got = after[j].position;
            assert!(
                got.distance(want) < 0.005,
                "{name}: joint {j}: {got} vs {want}"
            );
            let forward = turn * before[j].forward;
            assert!(
                after[j].forward.distance(forward) < 0.02,
                "{name}: joint {j} faces {} not {forward}",
                after[j].forward
            );
        } else {
            assert!(
                after[j].position.distance(before[j].position) < 1e-5,
                "{name}: joint {j} above moved"
            );
        }
    }
}

#[test]
fn posing_a_ring_drag_turns_the_joint_about_its_axis_and_moves_only_its_children() {
    let Some(mut harness) = ready_editor() else {
        return;
    };
    let elbow = joint_index(harness.state(), "LeftForeArm");
    on_every_case(&mut harness, |harness, posed, name| {
        harness.state_mut().select_joint(Some(elbow));
        harness.step();
        harness.step();
        let app = harness.state();
        let (camera, rect) = (app.camera(), app.viewport_rect().unwrap());
        let rings = app.joint_gizmo().expect("the elbow's rings");
        let before = shown(app, posed);
        let partner = shown(app, 1 - posed);
        assert!(
            rings.centre.distance(before[elbow].position) < 1e-5,
            "{name}: the rings sit on the elbow as shown"
        );
        // The ring most face-on to the camera, dragged 30 degrees round in 6 steps.
        let view = (camera.target - rings.centre).normalize_or_zero();
        let axis = (0..3)
            .max_by(|&a, &b| {
                rings.axes[a]
                    .dot(view)
                    .abs()
                    .total_cmp(&rings.axes[b].dot(view).abs())
            })
            .unwrap();
        let n = rings.axes[axis];
        let u = rings.axes[(axis + 1) % 3];
        let v = n.cross(u);
        let on_ring = |degrees: f32| {
            let a = degrees.to_radians();
            rings.centre + 0.2 * (u * a.cos() + v * a.sin())
        };
        // Drag where nothing else could take the press or the path: as far on screen as
        // can be from the other two rings, the ball and the IK handles.
        let ring_at = |axis: usize, degrees: f32| {
            let (u, v) = (rings.axes[(axis + 1) % 3], rings.axes[(axis + 2) % 3]);
            let a = degrees.to_radians();
            rings.centre + 0.2 * (u * a.cos() + v * a.sin())
        };
        let handles = [
            "LeftHand",
            "RightHand",
            "LeftFoot",
            "RightFoot",
            "Head",
            "Hips",
        ];
        let obstacles: Vec<egui::Pos2> = (0..3)
            .filter(|&a| a != axis)
            .flat_map(|a| (0..72).map(move |i| (a, i as f32 * 5.0)))
            .map(|(a, d)| ring_at(a, d))
            .chain([rings.centre])
            .chain(handles.iter().map(|h| before[joint_index(app, h)].position))
            .map(|p| pinhole(&camera, rect, p))
            .collect();
        let clearance = |start: f32| {
            (0..=6)
                .map(|i| pinhole(&camera, rect, on_ring(start + 5.0 * i as f32)))
                .flat_map(|p| obstacles.iter().map(move |o| p.distance(*o)))
                .fold(f32::INFINITY, f32::min)
        };
        let start = (0..36)
            .map(|i| i as f32 * 10.0)
            .max_by(|&a, &b| clearance(a).total_cmp(&clearance(b)))
            .unwrap();
        let path: Vec<egui::Pos2> = (0..=6)
            .map(|i| pinhole(&camera, rect, on_ring(start + 5.0 * i as f32)))
            .collect();
        let revision = harness.state().requested_revision().unwrap();
        drag_along(harness, &path);
        let after = shown(harness.state(), posed);
        let turn = Quat::from_axis_angle(n, 30f32.to_radians());
        assert_turned(name, &before, &after, elbow, rings.centre, turn);
        assert_eq!(
            shown(harness.state(), 1 - posed),
            partner,
            "{name}: the partner is left alone"
        );
        assert!(
            harness.state().requested_revision().unwrap() > revision,
            "{name}: the drag sent no request"
        );
        harness.get_by_label("Undo").click();
        harness.step();
        assert_eq!(shown(harness.state(), posed), before, "{name}: undo");
    });
    // The last gesture's in-between arrives from the network.
    step_until(&mut harness, "the posed in-between", |app| {
        app.track().is_complete()
    });
    assert!(!harness.state().track().is_fallback());
}

/// Each joint's mirror by name (Left and Right swapped), worked out here.
fn mirror_by_name(names: &[String]) -> Vec<usize> {
    names
        .iter()
        .map(|n| {
            let other = if n.contains("Left") {
                n.replace("Left", "Right")
            } else {
                n.replace("Right", "Left")
            };
            names.iter().position(|m| *m == other).unwrap()
        })
        .collect()
}

#[test]
fn posing_mirror_reflects_positions_and_orientations_and_undo_restores_the_keypose() {
    let Some(mut harness) = ready_editor() else {
        return;
    };
    let names = harness.state().document().scene().joints.clone();
    let mirror = mirror_by_name(&names);
    let (l, r) = (
        joint_index(harness.state(), "LeftHand"),
        joint_index(harness.state(), "RightHand"),
    );
    on_every_case(&mut harness, |harness, posed, name| {
        let original = harness.state().document().scene().keyposes[0].clone();
        let before = shown(harness.state(), posed);
        let partner = shown(harness.state(), 1 - posed);
        let revision = harness.state().requested_revision().unwrap();
        harness.get_by_label("Mirror").click();
        harness.step();
        let once = shown(harness.state(), posed);
        assert_eq!(
            shown(harness.state(), 1 - posed),
            partner,
            "{name}: the partner is not touched"
        );
        // In the character's own root frame, each joint stands, faces and is upright as
        // its mirror joint did, reflected (x -> -x): positions and orientations, so that
        // the network gets no twisted hands or feet.
        let to_root = root(&before).inverse();
        let flip = |v: Vec3| Vec3::new(-v.x, v.y, v.z);
        for j in 0..before.len() {
            let (m, was) = (mirror[j], &before[mirror[j]]);
            let got = once[j].transformed(&to_root);
            let want = was.transformed(&to_root);
            assert!(
                got.position.distance(flip(want.position)) < 1e-3,
                "{name}: joint {} stands at {} not {} (mirror of {})",
                names[j],
                got.position,
                flip(want.position),
                names[m]
            );
            assert!(
                got.forward.distance(flip(want.forward)) < 1e-3
                    && got.up.distance(flip(want.up)) < 1e-3,
                "{name}: joint {} is turned wrong: forward {} up {}, want {} {}",
                names[j],
                got.forward,
                got.up,
                flip(want.forward),
                flip(want.up)
            );
        }
        assert!(
            before[l].transformed(&to_root).position.x.abs() > 0.05
                && before[r].transformed(&to_root).position.x.abs() > 0.05,
            "{name}: the hands stand off the body's plane"
        );
        harness.get_by_label("Mirror").click();
        harness.step();
        let twice = shown(harness.state(), posed);
        for (a, b) in twice.iter().zip(&before) {
            assert!(
                a.position.distance(b.position) < 1e-4,
                "{name}: mirrored twice"
            );
        }
        assert!(harness.state().requested_revision().unwrap() >= revision + 2);
        harness.get_by_label("Undo").click();
        harness.step();
        harness.get_by_label("Undo").click();
        harness.step();
        assert_eq!(
            harness.state().document().scene().keyposes[0],
            original,
            "{name}: undo twice, byte for byte"
        );
    });
}

#[test]
fn posing_the_turn_field_turns_about_the_local_axis_by_the_dragged_amount() {
    let Some(mut harness) = ready_editor() else {
        return;
    };
    let elbow = joint_index(harness.state(), "LeftForeArm");
    on_every_case(&mut harness, |harness, posed, name| {
        harness.state_mut().select_joint(Some(elbow));
        harness.step();
        let before = shown(harness.state(), posed);
        let x_axis = duet_engine::posing::local_axes(&before[elbow]).x_axis;
        let revision = harness.state().requested_revision().unwrap();
        // "Turn X" dragged 30 points to the right: half a degree a point, so about +15
        // degrees about the elbow's own X axis.
        let field = harness.get_by_label("Turn X").rect().center();
        harness.drag_at(field);
        harness.step();
        for dx in [10.0, 20.0, 30.0] {
            harness.hover_at(field + egui::vec2(dx, 0.0));
            harness.step();
        }
        harness.drop_at(field + egui::vec2(30.0, 0.0));
        harness.step();
        let after = shown(harness.state(), posed);
        let pivot = before[elbow].position;
        // The turn the elbow took, from its own orientation: about its X axis, by about +15.
        let (axis, angle) =
            (after[elbow].rotation() * before[elbow].rotation().inverse()).to_axis_angle();
        let degrees = angle.to_degrees() * axis.dot(x_axis).signum();
        let off = axis
            .angle_between(x_axis * axis.dot(x_axis).signum())
            .to_degrees();
        assert!(
            off < 2.0,
            "{name}: turned about an axis {off} degrees off the local X"
        );
        assert!(
            (7.5..=22.5).contains(&degrees),
            "{name}: the drag turned the elbow {degrees} degrees about X (about +15 wanted)"
        );
        let turn = Quat::from_axis_angle(x_axis, degrees.to_radians());
        assert_turned(name, &before, &after, elbow, pivot, turn);
        assert!(harness.state().requested_revision().unwrap() > revision);
        harness.get_by_label("Undo").click();
        harness.step();
        assert_eq!(shown(harness.state(), posed), before, "{name}: undo");
    });
}

#[test]
fn posing_reset_joint_resets_only_that_joint_and_reset_pose_the_keypose() {
    let Some(mut harness) = ready_editor() else {
        return;
    };
    let (shoulder, elbow) = (
        joint_index(harness.state(), "LeftArm"),
        joint_index(harness.state(), "LeftForeArm"),
    );
    on_every_case(&mut harness, |harness, posed, name| {
        let original = harness.state().document().scene().keyposes[0].clone();
        let before = shown(harness.state(), posed);
        // Two joints turned: the shoulder 20 degrees about Y, the elbow 30 about X.
        for (joint, axis, degrees) in [(shoulder, 1, 20.0), (elbow, 0, 30.0)] {
            harness.state_mut().select_joint(Some(joint));
            harness.state_mut().turn_selected_joint(axis, degrees);
            harness.step();
        }
        let revision = harness.state().requested_revision().unwrap();
        harness.state_mut().select_joint(Some(elbow));
        harness.step();
        harness.get_by_label("Reset joint").click();
        harness.step();
        assert!(harness.state().requested_revision().unwrap() > revision);
        let after = shown(harness.state(), posed);
        // The elbow has its captured turn relative to the shoulder back...
        let local = |f: &[JointFeature]| f[shoulder].rotation().inverse() * f[elbow].rotation();
        let off = local(&after).angle_between(local(&before)).to_degrees();
        assert!(
            off < 0.1,
            "{name}: the elbow is {off} degrees off its capture"
        );
        // ...and the shoulder keeps its turn: Reset joint is not Reset pose.
        let kept = after[shoulder]
            .rotation()
            .angle_between(before[shoulder].rotation())
            .to_degrees();
        assert!(
            (kept - 20.0).abs() < 0.5,
            "{name}: the shoulder is turned {kept} degrees, 20 wanted"
        );
        harness.get_by_label("Reset pose").click();
        harness.step();
        assert_eq!(
            harness.state().document().scene().keyposes[0],
            original,
            "{name}: Reset pose gives the keypose back as captured"
        );
    });
}

/// `pose` moved rigidly from the root frame `from` to the root frame `to`: the expected result
/// of putting one character's pose on another's root.
fn moved(
    pose: &[JointFeature],
    from: duet_motion::Transform,
    to: duet_motion::Transform,
) -> Vec<Vec3> {
    let t = to * from.inverse();
    pose.iter().map(|f| t.transform_point(f.position)).collect()
}

fn assert_near(name: &str, what: &str, got: &[JointFeature], want: &[Vec3]) {
    for (j, (g, w)) in got.iter().zip(want).enumerate() {
        let d = g.position.distance(*w);
        assert!(
            d < 0.01,
            "{name}: {what}: joint {j} is {d} m from where it belongs"
        );
    }
}

#[test]
fn posing_copy_and_swap_put_each_pose_on_the_other_characters_root() {
    let Some(mut harness) = ready_editor() else {
        return;
    };
    on_every_case(&mut harness, |harness, posed, name| {
        let other = 1 - posed;
        let (a, b) = (shown(harness.state(), posed), shown(harness.state(), other));
        let (ra, rb) = (root(&a), root(&b));
        let copy = ["Copy to B", "Copy to A"][posed];
        let revision = harness.state().requested_revision().unwrap();
        harness.get_by_label(copy).click();
        harness.step();
        assert!(harness.state().requested_revision().unwrap() > revision);
        let app = harness.state();
        assert_eq!(
            shown(app, posed),
            a,
            "{name}: {copy} leaves the posed one alone"
        );
        let copied = shown(app, other);
        assert_near(name, copy, &copied, &moved(&a, ra, rb));
        // It stands where the panel shows the partner: its root did not move.
        let (was, now) = (rb.translation, root(&copied).translation);
        assert!(
            now.distance(was) < 0.01,
            "{name}: {copy} moved the root {was} -> {now}"
        );
        harness.get_by_label("Undo").click();
        harness.step();
        assert_eq!(shown(harness.state(), other), b, "{name}: undo {copy}");
        // Swap: each takes the other's pose where it stands; one undo step.
        harness.get_by_label("Swap A and B").click();
        harness.step();
        let app = harness.state();
        assert_near(name, "swap", &shown(app, other), &moved(&a, ra, rb));
        assert_near(name, "swap", &shown(app, posed), &moved(&b, rb, ra));
        harness.get_by_label("Undo").click();
        harness.step();
        assert_eq!(shown(harness.state(), posed), a, "{name}: undo swap");
        assert_eq!(shown(harness.state(), other), b, "{name}: undo swap");
    });
}

#[test]
fn posing_an_ik_drag_brings_the_wrist_to_the_target_within_the_hinge_limits() {
    let Some(mut harness) = ready_editor() else {
        return;
    };
    let app = harness.state();
    let (shoulder, elbow, wrist) = (
        joint_index(app, "LeftArm"),
        joint_index(app, "LeftForeArm"),
        joint_index(app, "LeftHand"),
    );
    let hinge = |f: &[JointFeature]| {
        (f[shoulder].position - f[elbow].position)
            .angle_between(f[wrist].position - f[elbow].position)
            .to_degrees()
    };
    on_every_case(&mut harness, |harness, posed, name| {
        let camera = harness.state().camera();
        let before = shown(harness.state(), posed);
        let (right, up) = camera_basis(&camera);
        // A reachable target: the wrist follows within a centimetre.
        let target = before[wrist].position + 0.08 * right - 0.05 * up;
        drag_handle(harness, before[wrist].position, target);
        let after = shown(harness.state(), posed);
        let reached = after[wrist].position.distance(target);
        assert!(
            reached < 0.01,
            "{name}: the wrist is {reached} m from the target"
        );
        assert!(
            after[shoulder].position.distance(before[shoulder].position) < 1e-4,
            "{name}: the shoulder moved"
        );
        let angle = hinge(&after);
        assert!(
            (25.0 - 0.1..=179.0 + 0.1).contains(&angle),
            "{name}: elbow at {angle} degrees, outside 25 to 179"
        );
        harness.get_by_label("Undo").click();
        harness.step();
        // Out of reach, 80 cm on from the wrist away from the shoulder (in the plane the
        // handle moves in): the arm straightens to its limit, pointing at the target.
        let normal = (camera.eye() - camera.target).normalize_or_zero();
        let out = before[wrist].position - before[shoulder].position;
        let away = (out - normal * out.dot(normal)).normalize_or_zero();
        let target = before[wrist].position + 0.8 * away;
        drag_handle(harness, before[wrist].position, target);
        let after = shown(harness.state(), posed);
        let angle = hinge(&after);
        assert!(
            (angle - 179.0).abs() < 0.5,
            "{name}: out of reach, the elbow is at {angle} degrees, 179 wanted"
        );
        let aim = (after[wrist].position - after[shoulder].position)
            .angle_between(target - after[shoulder].position)
            .to_degrees();
        assert!(
            aim < 1.0,
            "{name}: the arm points {aim} degrees off the target"
        );
        harness.get_by_label("Undo").click();
        harness.step();
        assert_eq!(shown(harness.state(), posed), before, "{name}: undo");
    });
}

/// The feet joints that must stay put when the hips are dragged.
fn feet(app: &EditorApp) -> Vec<usize> {
    ["LeftFoot", "RightFoot", "LeftToeBase", "RightToeBase"]
        .iter()
        .map(|n| joint_index(app, n))
        .collect()
}

#[test]
fn posing_a_hips_drag_keeps_both_feet_within_a_centimetre() {
    let Some(mut harness) = ready_editor() else {
        return;
    };
    let hips = joint_index(harness.state(), "Hips");
    let feet = feet(harness.state());
    on_every_case(&mut harness, |harness, posed, name| {
        let before = shown(harness.state(), posed);
        let (right, up) = camera_basis(&harness.state().camera());
        let target = before[hips].position + 0.05 * right - 0.06 * up;
        drag_handle(harness, before[hips].position, target);
        let after = shown(harness.state(), posed);
        let followed = after[hips].position.distance(target);
        assert!(
            followed < 0.01,
            "{name}: the hips are {followed} m off the target"
        );
        for &f in &feet {
            let moved = after[f].position.distance(before[f].position);
            assert!(moved < 0.01, "{name}: foot joint {f} moved {moved} m");
        }
        harness.get_by_label("Undo").click();
        harness.step();
        assert_eq!(shown(harness.state(), posed), before, "{name}: undo");
    });
}

/// The issue's own steps, through the real window: turn keypose 1's A by 90 degrees, export,
/// drag A's hips sideways, export again; at the keypose's frame of the two BVH files both feet
/// stand within a centimetre of where they stood.
#[test]
fn posing_a_hips_drag_on_a_turned_keypose_keeps_the_feet_in_the_exported_bvh() {
    let Some(mut harness) = ready_editor() else {
        return;
    };
    let app = harness.state_mut();
    app.apply_edit(SceneEdit::SetEdit {
        key: 0,
        character: 0,
        edit: RootEdit {
            translation: [0.0, 0.0],
            yaw_degrees: 90.0,
        },
    });
    let complete = |harness: &mut H, what: &str| {
        let revision = harness.state().requested_revision().unwrap();
        step_until(harness, what, |app| {
            app.track().revision() >= revision && app.track().is_complete()
        });
        assert!(!harness.state().track().is_fallback(), "{what}");
    };
    harness.step();
    complete(&mut harness, "the turned keypose's in-between");
    let dir = scratch("hips-bvh");
    let turned = export(&mut harness, &dir.join("turned"));
    let hips = joint_index(harness.state(), "Hips");
    let before = shown(harness.state(), 0);
    let (right, _) = camera_basis(&harness.state().camera());
    drag_handle(
        &mut harness,
        before[hips].position,
        before[hips].position + 0.08 * right,
    );
    complete(&mut harness, "the dragged keypose's in-between");
    let dragged = export(&mut harness, &dir.join("dragged"));
    let read = |p: &std::path::Path| duet_motion::bvh::read_file(p, &Default::default()).unwrap();
    let (was, now) = (read(&turned[0]), read(&dragged[0]));
    let scene = harness.state().document().scene();
    let frame = scene.history[0].len() - 1 + scene.keyposes[0].frame;
    let (p0, p1) = (was.world_positions(frame), now.world_positions(frame));
    let index = |name: &str| was.skeleton.find(name).unwrap();
    let moved = p1[index("Hips")].distance(p0[index("Hips")]);
    assert!(moved > 0.05, "the hips moved only {moved} m in the BVH");
    for foot in ["LeftFoot", "RightFoot", "LeftToeBase", "RightToeBase"] {
        let d = p1[index(foot)].distance(p0[index(foot)]);
        assert!(d < 0.01, "{foot} moved {d} m in the exported BVH");
    }
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn posing_clicking_a_joint_on_the_keypose_selects_it() {
    let Some(mut harness) = ready_editor() else {
        return;
    };
    let elbow = joint_index(harness.state(), "LeftForeArm");
    on_every_case(&mut harness, |harness, posed, name| {
        let app = harness.state();
        let at = pinhole(
            &app.camera(),
            app.viewport_rect().unwrap(),
            shown(app, posed)[elbow].position,
        );
        assert_eq!(app.selection().joint, None, "{name}");
        harness.hover_at(at);
        harness.step();
        harness.drag_at(at);
        harness.step();
        harness.drop_at(at);
        harness.step();
        assert_eq!(harness.state().selection().joint, Some(elbow), "{name}");
        assert!(harness.state().joint_gizmo().is_some(), "{name}");
    });
}

#[test]
fn posing_a_partner_suggestion_lands_the_partner_where_the_data_placed_it() {
    let Some(mut harness) = ready_editor() else {
        return;
    };
    step_until(&mut harness, "the partner index", EditorApp::partners_ready);
    on_every_case(&mut harness, |harness, posed, name| {
        let before = harness.state().document().scene().keyposes[0].clone();
        let revision = harness.state().requested_revision().unwrap();
        harness.get_by_label("Suggest partner").click();
        harness.step();
        let suggestions = harness.state().partner_suggestions().to_vec();
        assert_eq!(suggestions.len(), 5, "{name}");
        assert!(
            suggestions
                .windows(2)
                .all(|w| w[0].distance <= w[1].distance),
            "{name}: not nearest first"
        );
        harness.get_by_label("Take 2").click();
        harness.step();
        let app = harness.state();
        let after = &app.document().scene().keyposes[0];
        assert_eq!(
            after.poses[posed], before.poses[posed],
            "{name}: posed one moved"
        );
        assert_eq!(
            after.edits, before.edits,
            "{name}: the panel's fields changed"
        );
        assert_near(
            name,
            "Take 2",
            &shown(app, 1 - posed),
            &suggestions[1]
                .partner
                .iter()
                .map(|f| f.position)
                .collect::<Vec<_>>(),
        );
        assert!(app.requested_revision().unwrap() > revision, "{name}");
    });
    // Both characters moved and turned together keep the pair as the data has it: the nearest
    // frame is the keypose's own, and taking it leaves the partner where it stands. (A query
    // that swapped the two characters would hand B the posed character's pose.)
    let app = harness.state_mut();
    app.select_who(Who::Both);
    app.apply_edit(SceneEdit::Rotate {
        key: 0,
        who: Who::Both,
        degrees: 120.0,
    });
    app.apply_edit(SceneEdit::Translate {
        key: 0,
        who: Who::Both,
        delta: [0.7, 0.7],
    });
    app.select_who(Who::A);
    harness.step();
    let partner = shown(harness.state(), 1);
    harness.get_by_label("Suggest partner").click();
    harness.step();
    let nearest = harness.state().partner_suggestions()[0].clone();
    assert!(nearest.distance < 1e-3, "{}", nearest.distance);
    harness.get_by_label("Take 1").click();
    harness.step();
    assert_near(
        "both turned 120 degrees and moved 1 m",
        "Take 1",
        &shown(harness.state(), 1),
        &partner.iter().map(|f| f.position).collect::<Vec<_>>(),
    );
}

#[test]
fn posing_the_ball_rolls_the_joint_the_way_the_mouse_goes_and_the_head_handle_aims_the_head() {
    let Some(mut harness) = ready_editor() else {
        return;
    };
    let app = harness.state();
    let (elbow, neck, head) = (
        joint_index(app, "LeftForeArm"),
        joint_index(app, "Neck"),
        joint_index(app, "Head"),
    );
    on_every_case(&mut harness, |harness, posed, name| {
        harness.state_mut().select_joint(Some(elbow));
        harness.step();
        let camera = harness.state().camera();
        let before = shown(harness.state(), posed);
        // The ball: from the elbow 4 cm to the right across the plane facing the camera,
        // which rolls the joint about the axis in that plane perpendicular to the drag, a
        // radian per ring radius (0.2 m): 0.2 radians here.
        let (right, _) = camera_basis(&camera);
        let pivot = before[elbow].position;
        drag_handle(harness, pivot, pivot + 0.04 * right);
        let after = shown(harness.state(), posed);
        let normal = (camera.eye() - camera.target).normalize_or_zero();
        let turn = Quat::from_axis_angle(normal.cross(right).normalize_or_zero(), 0.2);
        assert_turned(name, &before, &after, elbow, pivot, turn);
        harness.get_by_label("Undo").click();
        harness.step();
        // The head handle: dragged 6 cm to the right, the neck turns to aim it there.
        harness.state_mut().select_joint(None);
        harness.step();
        let before = shown(harness.state(), posed);
        let target = before[head].position + 0.06 * right;
        drag_handle(harness, before[head].position, target);
        let after = shown(harness.state(), posed);
        assert!(
            after[neck].position.distance(before[neck].position) < 1e-5,
            "{name}: the neck moved"
        );
        let aimed = (after[head].position - after[neck].position).normalize_or_zero();
        let wanted = (target - after[neck].position).normalize_or_zero();
        let off = aimed.angle_between(wanted).to_degrees();
        assert!(off < 1.0, "{name}: the head points {off} degrees off");
        harness.get_by_label("Undo").click();
        harness.step();
    });
}
