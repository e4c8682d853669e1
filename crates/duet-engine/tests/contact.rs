//! The two bodies on the embedded model: an in-between that walks one boxer through the other
//! without separation keeps them apart with it, and a contact the scene sets is held.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a test fails loudly by design

use std::path::Path;

use duet_engine::defaults::{EMBEDDED_MODEL, default_scene};
use duet_engine::scene::{SceneContact, SceneDoc, SceneEdit};
use duet_motion::features::Frame;
use duet_nn::infer::{Inbetweener, ReachOptions, SETTLE_RAMP_FRAMES};

fn model() -> Inbetweener {
    Inbetweener::from_bytes(EMBEDDED_MODEL, Path::new("embedded")).unwrap()
}

/// The default scene with B's middle keypose moved to stand where A stands at it, so that B
/// must come through A to get there and away again.
fn through(scene: &SceneDoc) -> SceneDoc {
    let mut scene = scene.clone();
    let key = 1;
    let a = scene.keyposes[key].shown_root(0);
    let b = scene.keyposes[key].shown_root(1);
    // Past A by half a metre, on the far side from where B stood.
    let target = a + (a - b).normalize_or_zero() * 0.5;
    scene
        .apply_edit(SceneEdit::Translate {
            key,
            who: duet_engine::Who::B,
            delta: [target.x - b.x, target.z - b.z],
        })
        .unwrap();
    scene.validate().unwrap();
    scene
}

/// The deepest overlap on each generated frame that is at least the ramp away from a keypose
/// frame and from the history (frames nearer are eased and may keep some).
fn overlaps_away_from_keys(
    model: &Inbetweener,
    scene: &SceneDoc,
    frames: &[Vec<Frame>; 2],
) -> Vec<f32> {
    let keys: Vec<usize> = scene.keyposes.iter().map(|k| k.frame).collect();
    (0..frames[0].len())
        .filter(|&i| {
            let frame = i + 1;
            frame > SETTLE_RAMP_FRAMES
                && keys
                    .iter()
                    .all(|&k| k.abs_diff(frame) >= SETTLE_RAMP_FRAMES)
        })
        .map(|i| model.bodies().penetration([&frames[0][i], &frames[1][i]]))
        .collect()
}

#[test]
fn separation_keeps_a_boxer_from_walking_through_the_other() {
    let model = model();
    let scene = through(&default_scene());
    let run = |options: &ReachOptions| {
        model
            .inbetween(scene.history_frames(), &scene.keys(), options)
            .unwrap()
            .frames
    };
    let raw = run(&ReachOptions::raw());
    let separated = run(&ReachOptions::default());
    let worst = |f: &[Vec<Frame>; 2]| {
        overlaps_away_from_keys(&model, &scene, f)
            .into_iter()
            .fold(0f32, f32::max)
    };
    let (before, after) = (worst(&raw), worst(&separated));
    eprintln!("deepest overlap away from keyposes: {before:.3} m raw, {after:.3} m separated");
    assert!(
        before > 0.1,
        "the raw in-between should pass through: {before}"
    );
    // The largest frame-to-frame jump of any joint, printed: a walk-through is cleared by
    // pushes that change from frame to frame, and this says by how much.
    let jump = |f: &[Vec<Frame>; 2]| {
        let mut worst = 0f32;
        for c in 0..2 {
            for w in f[c].windows(2) {
                for (x, y) in w[0].iter().zip(&w[1]) {
                    worst = worst.max(x.position.distance(y.position));
                }
            }
        }
        worst
    };
    let (raw_jump, separated_jump) = (jump(&raw), jump(&separated));
    eprintln!(
        "largest joint jump between frames: {raw_jump:.3} m raw, {separated_jump:.3} m separated"
    );
    // The measure the evaluation counts by: no frame overlapping more than 3 cm.
    assert!(after < 0.03, "separated, it still overlaps by {after} m");
    // Keyposes stay exact.
    for (k, key) in scene.keyposes.iter().enumerate() {
        let i = key.frame - 1;
        for c in 0..2 {
            let wanted = scene.keypose_world(k, c);
            let worst = separated[c][i]
                .iter()
                .zip(&wanted)
                .map(|(a, b)| a.position.distance(b.position))
                .fold(0f32, f32::max);
            let raw_worst = raw[c][i]
                .iter()
                .zip(&wanted)
                .map(|(a, b)| a.position.distance(b.position))
                .fold(0f32, f32::max);
            assert!(
                worst <= raw_worst + 1e-6,
                "keypose {k} character {c}: {worst} vs {raw_worst}"
            );
        }
    }
}

#[test]
fn a_contact_is_held_over_its_frames() {
    let model = model();
    let mut scene = default_scene();
    scene.apply_edit(SceneEdit::Remove { key: 1 }).unwrap();
    let contact = SceneContact {
        character: 0,
        joint: "RightHand".into(),
        partner_joint: "LeftHand".into(),
        offset: [0.0, 0.0, 0.0],
        first: 60,
        last: 119,
    };
    scene.contacts.push(contact);
    scene.validate().unwrap();
    let held = scene.held_contacts();
    let run = |options: &ReachOptions| {
        model
            .inbetween(scene.history_frames(), &scene.keys(), options)
            .unwrap()
            .frames
    };
    let with = run(&ReachOptions {
        contacts: held.clone(),
        ..ReachOptions::default()
    });
    let without = run(&ReachOptions::default());
    let (hand, partner) = (held[0].held.joint, held[0].held.partner_joint);
    // Where a joint is drawn (and exported): the frame re-posed through the skeleton.
    let (map, skeleton) = (model.joint_map(), &model.meta().skeleton);
    let reach = model.model().config.reach_limbs;
    let drawn =
        |f: &Frame| map.select(&skeleton.world_positions(&map.full_pose(skeleton, f, reach)));
    let miss = |f: &[Vec<Frame>; 2], frame: usize| {
        drawn(&f[0][frame - 1])[hand].distance(drawn(&f[1][frame - 1])[partner])
    };
    for frame in 60..=119 {
        assert!(
            miss(&with, frame) < 0.01,
            "frame {frame}: {} m apart",
            miss(&with, frame)
        );
    }
    assert!((60..=119).any(|f| miss(&without, f) > 0.05));
}
