//! Contacts through the real window: Add contact from the Pose tools holds the selected hand to
//! the partner's nearest point and undo takes it out again, a joint that is not a hand, foot or
//! head is refused with a message, dragging an end of a contact's timeline bar retimes it (one
//! undo step), keyposes with two hands together offer a contact, keyposes whose characters
//! overlap say so in the status line, and the Separate bodies toggle asks for a new in-between.
//! Expected contacts are worked out here from the body model, not read back from the editor.

use duet_app::editor::EditorApp;
use duet_engine::scene::{RootEdit, SceneContact, SceneEdit, Who};
use duet_motion::features::JointFeature;
use duet_motion::separation::Bodies;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use glam::Vec3;

use super::{embedded_model, joint_index, keypose_frames, parents, ready_editor, step_until};

type H = Harness<'static, EditorApp>;

/// Both characters' bodies as the inference models them, built here from the embedded model.
fn bodies() -> Bodies {
    let model = embedded_model();
    let meta = model.meta();
    Bodies::new(&meta.skeleton, &meta.joint_map.indices)
}

fn contacts(app: &EditorApp) -> Vec<SceneContact> {
    app.document().scene().contacts.clone()
}

/// Selects keypose `key` as the keypose list does (the playhead to its frame), and `joint` of
/// A to pose.
fn select_on_keypose(harness: &mut H, key: usize, joint: &str) {
    let frame = harness.state().document().scene().keyposes[key].frame;
    let j = joint_index(harness.state(), joint);
    let app = harness.state_mut();
    app.set_playback(frame as f32, false);
    app.select_who(Who::A);
    app.select_joint(Some(j));
    harness.step();
    harness.step();
}

#[test]
fn add_contact_holds_the_selected_hand_to_the_partners_nearest_point_and_undo_removes_it() {
    let Some(mut harness) = ready_editor() else {
        return;
    };
    // The second keypose (frame 95), A's right hand.
    select_on_keypose(&mut harness, 1, "RightHand");
    let revision = harness.state().track().revision();
    harness.get_by_label("Add contact").click();
    harness.step();
    let status = harness.state().status().clone();
    let added = contacts(harness.state());
    assert_eq!(added.len(), 1, "{status:?}");
    let contact = &added[0];
    assert!(!status.error, "{status:?}");
    assert_eq!(
        (contact.character, contact.joint.as_str()),
        (0, "RightHand")
    );
    // 30 frames about the keypose's frame.
    assert_eq!((contact.first, contact.last), (80, 110));

    // The point is on B's body, the nearest point of it to A's hand as the keypose shows them.
    let scene = harness.state().document().scene().clone();
    let [a, b] = [0, 1].map(|c| scene.keypose_world(1, c));
    let hand = a[joint_index(harness.state(), "RightHand")].position;
    let partner: &JointFeature = &b[joint_index(harness.state(), &contact.partner_joint)];
    let point = partner.position + partner.rotation() * Vec3::from(contact.offset);
    let bodies = bodies();
    let capsules = bodies.model().capsules(&b);
    let on_surface = capsules
        .iter()
        .map(|c| c.signed_distance(point))
        .fold(f32::INFINITY, f32::min);
    assert!(on_surface.abs() < 1e-3, "{on_surface} m from B's body");
    let nearest = capsules
        .iter()
        .map(|c| c.signed_distance(hand))
        .fold(f32::INFINITY, f32::min);
    assert!(
        (hand.distance(point) - nearest).abs() < 1e-3,
        "the point is {} m from the hand, B's body {nearest} m",
        hand.distance(point)
    );
    // The panel lists it, and the scene with it is in-betweened anew.
    assert!(
        harness
            .query_by_label_contains("1. A's RightHand to B's")
            .is_some()
    );
    step_until(&mut harness, "the in-between with the contact", |app| {
        app.track().revision() > revision && app.track().is_complete()
    });
    assert!(!harness.state().track().is_fallback());
    assert_eq!(harness.state().contact_markers_at(95).len(), 1);

    // One undo step: undo takes it out, redo puts it back.
    harness.get_by_label("Undo").click();
    harness.step();
    assert!(contacts(harness.state()).is_empty());
    harness.key_press_modifiers(
        egui::Modifiers::COMMAND | egui::Modifiers::SHIFT,
        egui::Key::Z,
    );
    harness.step();
    assert_eq!(contacts(harness.state()), added);
    // Remove in the panel, and undo brings it back.
    harness.get_by_label("Remove contact 1").click();
    harness.step();
    assert!(contacts(harness.state()).is_empty());
    // The list goes on the next frame, and what is below it moves up.
    harness.step();
    harness.get_by_label("Undo").click();
    harness.step();
    assert_eq!(contacts(harness.state()), added);
}

#[test]
fn a_contact_from_a_joint_that_is_not_a_hand_foot_or_head_is_refused_with_a_message() {
    let Some(mut harness) = ready_editor() else {
        return;
    };
    select_on_keypose(&mut harness, 1, "RightForeArm");
    let revision = harness.state().document().revision();
    harness.get_by_label("Add contact").click();
    harness.step();
    // The status line is drawn before the panel: the message shows on the next frame.
    harness.step();
    let status = harness.state().status().clone();
    assert!(status.error, "{status:?}");
    // The editor's own refusal, before any edit is tried.
    assert!(
        status.text.starts_with("cannot add a contact")
            && status
                .text
                .contains("RightForeArm is not a hand, foot or head"),
        "{status:?}"
    );
    assert!(
        harness
            .query_by_label_contains("RightForeArm is not")
            .is_some()
    );
    assert!(contacts(harness.state()).is_empty());
    assert_eq!(harness.state().document().revision(), revision);
}

/// Presses at `from`, moves to `to` in six steps, a frame each, and releases.
fn drag(harness: &mut H, from: egui::Pos2, to: egui::Pos2) {
    let path: Vec<egui::Pos2> = (0..=6)
        .map(|i| from + (to - from) * (i as f32 / 6.0))
        .collect();
    super::drag_along(harness, &path);
}

#[test]
fn dragging_an_end_of_a_contacts_timeline_bar_retimes_it_in_one_undo_step() {
    let Some(mut harness) = ready_editor() else {
        return;
    };
    let contact = SceneContact {
        character: 0,
        joint: "RightHand".to_owned(),
        partner_joint: "Head".to_owned(),
        offset: [0.0, 0.1, 0.1],
        first: 60,
        last: 90,
    };
    assert!(
        harness
            .state_mut()
            .apply_edit(SceneEdit::AddContact(contact.clone()))
    );
    harness.step();
    harness.step();
    let app = harness.state();
    let bar = app.timeline_bar().unwrap();
    let span = app.timeline_contact_bar(0).unwrap();
    let end = app.document().scene().keyposes.last().unwrap().frame as f32;
    let x = |frame: f32| bar.left() + bar.width() * frame / end;
    // The bar spans the contact's frames.
    assert!((span.left() - x(60.0)).abs() < 0.5, "{span:?}");
    assert!((span.right() - x(90.0)).abs() < 0.5, "{span:?}");
    let y = span.center().y;

    // Its first frame back to 40, its last on to 120: each drag one edit.
    drag(&mut harness, egui::pos2(x(60.0), y), egui::pos2(x(40.0), y));
    let after = contacts(harness.state());
    assert_eq!((after[0].first, after[0].last), (40, 90));
    drag(
        &mut harness,
        egui::pos2(x(90.0), y),
        egui::pos2(x(120.0), y),
    );
    let after = contacts(harness.state());
    assert_eq!((after[0].first, after[0].last), (40, 120));
    // The rest of the contact is as it was, and the keyposes did not move.
    assert_eq!(after[0].offset, contact.offset);
    assert_eq!(keypose_frames(harness.state()), [45, 95, 150]);
    // Past the last keypose it stops there.
    drag(
        &mut harness,
        egui::pos2(x(120.0), y),
        egui::pos2(bar.right() + 5.0, y),
    );
    assert_eq!(contacts(harness.state())[0].last, 150);

    harness.get_by_label("Undo").click();
    harness.step();
    assert_eq!(contacts(harness.state())[0].last, 120);
    harness.get_by_label("Undo").click();
    harness.step();
    assert_eq!(
        (
            contacts(harness.state())[0].first,
            contacts(harness.state())[0].last
        ),
        (40, 90)
    );
    harness.get_by_label("Undo").click();
    harness.step();
    assert_eq!(contacts(harness.state()), [contact]);
}

/// Brings A's right hand to B's left hand at keypose `key`: A moved on the ground most of the
/// way, then its arm bent by IK so the wrist comes 5 cm short of B's.
fn hands_together(harness: &mut H, key: usize) {
    let (rh, lh) = (
        joint_index(harness.state(), "RightHand"),
        joint_index(harness.state(), "LeftHand"),
    );
    let scene = harness.state().document().scene().clone();
    let (a, b) = (scene.keypose_world(key, 0), scene.keypose_world(key, 1));
    let gap = b[lh].position - a[rh].position;
    let edit = scene.keyposes[key].edits[0];
    assert!(harness.state_mut().apply_edit(SceneEdit::SetEdit {
        key,
        character: 0,
        edit: RootEdit {
            translation: [
                edit.translation[0] + 0.6 * gap.x,
                edit.translation[1] + 0.6 * gap.z,
            ],
            ..edit
        },
    }));
    let a = harness.state().document().scene().keypose_world(key, 0);
    let target = b[lh].position + (a[rh].position - b[lh].position).normalize_or_zero() * 0.05;
    let parents = parents();
    let chain = duet_engine::posing::Chain::ending_at(&parents, rh).unwrap();
    let posed = duet_engine::posing::two_bone_ik(&a, &parents, chain, target);
    assert!(harness.state_mut().apply_edit(SceneEdit::SetPose {
        key,
        character: 0,
        pose: posed,
    }));
    let a = harness.state().document().scene().keypose_world(key, 0);
    let b = harness.state().document().scene().keypose_world(key, 1);
    let apart = a[rh].position.distance(b[lh].position);
    assert!(
        apart < 0.06,
        "keypose {key}: the wrists are {apart} m apart"
    );
}

#[test]
fn keyposes_with_two_hands_together_offer_a_contact_that_add_holds() {
    let Some(mut harness) = ready_editor() else {
        return;
    };
    harness.step();
    // The default scene's hands are half a metre apart or more: nothing is offered.
    assert!(harness.state().contact_offers().is_empty());
    assert!(harness.query_by_label_contains("Offer:").is_none());
    hands_together(&mut harness, 0);
    // One keypose is not enough.
    harness.step();
    assert!(
        harness
            .state()
            .contact_offers()
            .iter()
            .all(|o| o.contact.joint != "RightHand" && o.contact.partner_joint != "RightHand"),
        "{:?}",
        harness.state().contact_offers()
    );
    hands_together(&mut harness, 1);
    harness.step();
    harness.step();
    let wanted = "Offer: A's RightHand holds B's LeftHand, frames 45–95";
    assert!(
        harness.query_by_label_contains(wanted).is_some(),
        "{:?}",
        harness.state().contact_offers()
    );
    let offers = harness.state().contact_offers();
    let i = offers
        .iter()
        .position(|o| o.contact.joint == "RightHand" && o.contact.partner_joint == "LeftHand")
        .unwrap();
    // Offered once, A holding B: not again the other way round.
    assert!(
        !offers
            .iter()
            .any(|o| o.contact.joint == "LeftHand" && o.contact.partner_joint == "RightHand"),
        "{offers:?}"
    );
    let revision = harness.state().document().revision();
    harness.get_all_by_label("Add").nth(i).unwrap().click();
    harness.step();
    let added = contacts(harness.state());
    assert_eq!(added, [offers[i].contact.clone()]);
    assert_eq!((added[0].first, added[0].last), (45, 95));
    // The point held is where A's wrist stands beside B's at the two keyposes.
    let scene = harness.state().document().scene().clone();
    let (rh, lh) = (
        joint_index(harness.state(), "RightHand"),
        joint_index(harness.state(), "LeftHand"),
    );
    for key in [0, 1] {
        let (a, b) = (scene.keypose_world(key, 0), scene.keypose_world(key, 1));
        let point = b[lh].position + b[lh].rotation() * Vec3::from(added[0].offset);
        assert!(
            point.distance(a[rh].position) < 0.05,
            "keypose {key}: the point is {} m from A's wrist",
            point.distance(a[rh].position)
        );
    }
    // The in-between holds it between the keyposes: the viewport's marker is green there.
    let request = harness.state().track().revision();
    step_until(&mut harness, "the in-between with the contact", |app| {
        app.track().revision() >= request && app.track().is_complete()
    });
    for t in [50, 70, 90] {
        let markers = harness.state().contact_markers_at(t);
        assert!(
            markers.len() == 1 && markers[0].is_held(),
            "frame {t}: {markers:?}"
        );
    }
    assert!(harness.state().contact_markers_at(100).is_empty());
    // A taken offer is no longer offered; undo takes the contact out and offers it again.
    harness.step();
    assert!(harness.query_by_label_contains(wanted).is_none());
    // Nor the same two hands the other way round.
    assert!(
        harness
            .query_by_label_contains("Offer: B's LeftHand holds A's RightHand")
            .is_none(),
        "{:?}",
        harness.state().contact_offers()
    );
    harness.get_by_label("Undo").click();
    harness.step();
    harness.step();
    assert!(contacts(harness.state()).is_empty());
    assert!(harness.state().document().revision() > revision);
    assert!(harness.query_by_label_contains(wanted).is_some());
}

#[test]
fn overlapping_keyposes_are_named_in_the_status_line_and_separation_can_be_turned_off() {
    let Some(mut harness) = ready_editor() else {
        return;
    };
    assert!(harness.state().overlap_note().is_none());
    assert!(harness.state().model_settings().separate);
    // A walked into B at the second keypose.
    let scene = harness.state().document().scene().clone();
    let (a, b) = (scene.keypose_world(1, 0), scene.keypose_world(1, 1));
    let step = b[0].position - a[0].position;
    let revision = harness.state().track().revision();
    assert!(harness.state_mut().apply_edit(SceneEdit::SetEdit {
        key: 1,
        character: 0,
        edit: RootEdit {
            translation: [0.8 * step.x, 0.8 * step.z],
            yaw_degrees: 0.0,
        },
    }));
    step_until(&mut harness, "the overlap report", |app| {
        app.track().revision() > revision && app.track().is_complete()
    });
    harness.step();
    let note = harness.state().overlap_note().unwrap_or_default();
    assert!(
        note.starts_with("keypose 2 (frame 95): A and B overlap by ")
            && note.ends_with(" cm — keyposes are kept as posed"),
        "{note:?}"
    );
    assert!(
        harness
            .query_by_label_contains("keypose 2 (frame 95): A and B overlap by")
            .is_some()
    );
    // Turning separation off asks for the in-between again, without it: the bodies come
    // closer than separation left them.
    let separated = harness.state().track().frames().clone();
    let revision = harness.state().track().revision();
    harness.get_by_label("Separate bodies").click();
    harness.step();
    assert!(!harness.state().model_settings().separate);
    step_until(&mut harness, "the in-between without separation", |app| {
        app.track().revision() > revision && app.track().is_complete()
    });
    let track = harness.state().track();
    assert!(!track.is_fallback());
    // Summed over the frames: the keypose itself overlaps either way, as posed.
    let bodies = bodies();
    let overlap = |frames: &[Vec<Vec<JointFeature>>; 2]| -> f32 {
        frames[0]
            .iter()
            .zip(&frames[1])
            .map(|(a, b)| bodies.penetration([a, b]))
            .sum()
    };
    let (on, off) = (overlap(&separated), overlap(track.frames()));
    assert!(
        off > on + 0.1,
        "{off} m of overlap summed over the frames without separation, {on} m with it"
    );
}
