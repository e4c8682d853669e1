//! The checkpoints shipped in `models/` load, fit their skeletons, and in-between.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a test fails loudly by design

use duet_motion::Transform;
use duet_motion::features::Frame;
use duet_motion::features::pose_features;
use duet_nn::infer::{Inbetweener, mean_distance};
use duet_tests::repo_root;
use glam::{Quat, Vec3};

/// Loads `name`, checks its skeleton and in-betweens a step from a held rest pose. No frame may
/// move further than `jump_limit` (m, mean over the joints) from the one before; the largest
/// such move is printed.
fn check(name: &str, joints: usize, jump_limit: f32) {
    let path = repo_root().join("models").join(name);
    let size = std::fs::metadata(&path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .len();
    assert!(size < 20 * 1024 * 1024, "{name} is {size} bytes");
    let model = Inbetweener::load(&path).unwrap();
    let meta = model.meta();
    assert_eq!(meta.joint_map.len(), joints, "{name}");
    assert!(meta.state.step > 0, "{name} was never trained");
    // Two characters at rest a metre apart, each asked to step forward and turn.
    let place = |x: f32, yaw: f32| -> Frame {
        let mut pose = meta.skeleton.rest_pose();
        pose.translations[0] += Vec3::new(x, 0.0, 0.0);
        pose.rotations[0] = Quat::from_rotation_y(yaw);
        let all = pose_features(&meta.skeleton, &pose, &Transform::IDENTITY);
        meta.joint_map.indices.iter().map(|&i| all[i]).collect()
    };
    let history = [vec![place(-0.5, 1.57); 20], vec![place(0.5, -1.57); 20]];
    let keys = [place(-0.3, 1.3), place(0.6, -1.8)];
    for frames_to_key in [29, 9] {
        let chunk = model
            .step(
                [&history[0], &history[1]],
                [&keys[0], &keys[1]],
                frames_to_key,
                None,
            )
            .unwrap();
        assert_eq!(chunk[0].len(), 10);
        assert!(chunk.iter().flatten().flatten().all(|f| f.is_finite()));
        for c in 0..2 {
            // It carries on from the history without a jump (a held rest pose is far from
            // either data set: the salsa model moves 9 cm on its first frame) and lands on a
            // keypose due inside the chunk. Quality is the business of the tests below.
            let mut previous = &history[c][19];
            let mut largest = 0f32;
            for (i, frame) in chunk[c].iter().enumerate() {
                let jump = mean_distance(previous, frame);
                assert!(
                    jump < jump_limit,
                    "{name}: character {c} jumps {jump} m at frame {i}"
                );
                largest = largest.max(jump);
                previous = frame;
            }
            println!("{name}: character {c} moves {largest} m in one frame at most");
            let end = mean_distance(&chunk[c][9], &keys[c]);
            if frames_to_key == 9 {
                assert!(
                    end < 1e-3,
                    "{name}: the keypose due on frame 10 is {end} m off"
                );
            }
        }
    }
}

/// The most a shipped model's frame may move from the one before in [`check`] (m), from a held
/// rest pose far from either data set.
const NO_JUMP: f32 = 0.15;

/// The most the shipped salsa blend's error in [`errors`] may be, as a fraction of its prior's
/// alone (share 1): on the test take the blend at its share of 0.5 scores 0.1914 m against the
/// prior's 0.1958 (0.978x; interpolation 0.2586). A network that added nothing would score the
/// prior's own, 1x; this asks for about half the gain measured.
const SALSA_NETWORK_GAIN: f64 = 0.99;

/// The most the shipped sparring blend's error in [`errors`] may be, as a fraction of its
/// prior's alone: on the unseen bouts the blend at its share of 0.3 scores 0.0706 m against the
/// prior's 0.0747 (0.945x; interpolation 0.0986), and is held to about half that gain.
const SPARRING_NETWORK_GAIN: f64 = 0.97;

/// The most an experiment's frame with a linear prior may move in [`check`] (m).
const OFF_DATA_JUMP: f32 = 0.25;

#[test]
fn sparring_model_loads_and_inbetweens() {
    check(
        "sparring.safetensors",
        duet_data::mixamo::JOINT_COUNT,
        NO_JUMP,
    );
}

#[test]
fn salsa_model_loads_and_inbetweens() {
    check(
        "salsa.safetensors",
        duet_data::cmu::SALSA_LIVE_JOINTS.len(),
        NO_JUMP,
    );
}

/// The two experiments with a linear prior under the network (models/README.md) load with a
/// prior of rank 64 and in-between, landing on the keypose. From the held rest pose, which is
/// far from the data the prior was fitted on, with the keypose 10 frames away, they move 11 to
/// 18 cm in one frame (the shipped models 6 to 9 cm), so they are held to [`OFF_DATA_JUMP`]
/// rather than [`NO_JUMP`]. Before the prior's inputs were bounded
/// (`duet_nn::linear_prior::INPUT_BOUND`) they moved 34 to 39 cm.
#[test]
fn linear_prior_experiments_load_and_inbetween() {
    for (name, joints) in [
        (
            "experiments/salsa-linear-prior.safetensors",
            duet_data::cmu::SALSA_LIVE_JOINTS.len(),
        ),
        (
            "experiments/sparring-linear-prior.safetensors",
            duet_data::mixamo::JOINT_COUNT,
        ),
    ] {
        let model = Inbetweener::load(&repo_root().join("models").join(name)).unwrap();
        assert_eq!(model.model().config.linear_prior, 64, "{name}");
        check(name, joints, OFF_DATA_JUMP);
    }
}

/// Mean joint distance of 30-frame in-betweens to the truth over `motions` (as drawn through
/// the skeleton when `reposed`), and the largest distance of a generated keypose frame to its
/// keypose.
fn errors(
    method: duet_eval::methods::Method<'_>,
    motions: &[duet_eval::motion::PairMotion],
    reposed: bool,
) -> (f64, f32) {
    use duet_eval::methods::{generate_as, truth};
    use duet_eval::motion::mean_distance;
    let conditions = duet_eval::conditions::short(motions, 20, 30, 10);
    assert!(conditions.len() > 20, "{} conditions", conditions.len());
    let (mut sum, mut n, mut worst_key) = (0f64, 0usize, 0f32);
    for cond in &conditions {
        let motion = &motions[cond.take];
        // One frame more than the horizon: the last is the keypose's frame.
        let longer = duet_eval::conditions::Condition {
            horizon: cond.horizon + 1,
            ..cond.clone()
        };
        let generated = generate_as(method, motion, &longer, 20, None, reposed).unwrap();
        let t = truth(motion, cond);
        for c in 0..2 {
            for (g, t) in generated[c].iter().zip(&t[c]) {
                sum += f64::from(mean_distance(g, t));
                n += 1;
            }
            let key = &motion.frames[c][cond.take_frame(cond.keys[0])];
            worst_key = worst_key.max(mean_distance(&generated[c][cond.horizon], key));
        }
    }
    (sum / n as f64, worst_key)
}

/// On the salsa test takes (the split written when the model was trained), the shipped model's
/// 30-frame in-betweens are closer to the capture than interpolation (mean joint distance of the
/// network's joints) and than its own linear prior alone (the blend at a share of 1: the prior
/// alone beats interpolation too, so that alone says nothing of the network), and every keypose
/// is met on its frame.
#[test]
fn salsa_model_beats_interpolation_on_the_test_takes() {
    use duet_data::split::{Part, Split};
    use duet_eval::methods::Method;
    use duet_eval::motion::PairMotion;
    let Some(dir) = duet_tests::dataset("cmu-salsa") else {
        return;
    };
    let model = Inbetweener::load(&repo_root().join("models/salsa.safetensors")).unwrap();
    let dataset = duet_data::PairDataset::open(&dir).unwrap();
    let split = Split::read(
        &repo_root().join("models/salsa.split.json"),
        &dataset.take_ids(),
    )
    .unwrap();
    let test: Vec<PairMotion> = split
        .part(Part::Test)
        .iter()
        .map(|id| PairMotion::from_take(dataset.take(id).unwrap(), &dataset.joint_map))
        .collect();
    let (m, key) = errors(Method::Model(&model), &test, false);
    let (p, _) = errors(Method::Model(&prior_alone(&model, "salsa")), &test, false);
    let (i, _) = errors(Method::Interpolation, &test, false);
    let (z, _) = errors(Method::ZeroVelocity, &test, false);
    println!(
        "model {m:.4} (prior share {:?}), its prior alone {p:.4}, interpolation {i:.4}, \
         zero velocity {z:.4}; keypose off by {key:.5}",
        model.prior_share()
    );
    assert!(m < i, "model {m} vs interpolation {i}");
    assert!(
        m < SALSA_NETWORK_GAIN * p,
        "model {m} vs its prior alone {p}: the network adds too little"
    );
    assert!(i < z, "interpolation {i} vs zero velocity {z}");
    assert!(key < 1e-3, "a keypose missed by {key}");
}

/// A second copy of a shipped blend (`name`, loaded again from `models/`) at a prior share of
/// 1: the linear prior alone, with the network's output given no weight.
fn prior_alone(model: &Inbetweener, name: &str) -> Inbetweener {
    let share = model.prior_share();
    assert!(
        share.is_some_and(|s| s > 0.0 && s < 1.0),
        "{name} is not a blend of a network and its prior: share {share:?}"
    );
    let path = repo_root().join(format!("models/{name}.safetensors"));
    let mut prior = Inbetweener::load(&path).unwrap();
    assert_eq!(prior.set_prior_share(1.0), Some(1.0), "{name}");
    prior
}

/// On bouts of a seed it was not trained on, the shipped sparring model's 30-frame in-betweens,
/// drawn through the skeleton as the editor draws them, are closer to the generator's motion
/// than interpolation and than its linear prior alone ([`SPARRING_NETWORK_GAIN`]), and every
/// keypose is met on its frame.
#[test]
fn sparring_model_beats_interpolation_on_unseen_bouts() {
    use duet_data::sparring::{SparringConfig, generate};
    use duet_eval::methods::Method;
    use duet_eval::motion::PairMotion;
    let model = Inbetweener::load(&repo_root().join("models/sparring.safetensors")).unwrap();
    let bouts = generate(&SparringConfig {
        seconds: 40.0,
        seed: 5,
        bout_seconds: 20.0,
    })
    .unwrap();
    let map = model.joint_map().clone();
    let motions: Vec<PairMotion> = bouts
        .into_iter()
        .map(|b| {
            let take = duet_data::Take::new(
                b.id.clone(),
                b.a,
                b.b,
                [std::path::Path::new("a.bvh"), std::path::Path::new("b.bvh")],
            )
            .unwrap();
            PairMotion::from_take(&take, &map)
        })
        .collect();
    let (m, key) = errors(Method::Model(&model), &motions, true);
    let (p, _) = errors(
        Method::Model(&prior_alone(&model, "sparring")),
        &motions,
        true,
    );
    let (i, _) = errors(Method::Interpolation, &motions, true);
    println!(
        "model {m:.4} m (prior share {:?}), its prior alone {p:.4} m, interpolation {i:.4} m \
         as drawn; keypose off by {key:.5}",
        model.prior_share()
    );
    assert!(m < i, "model {m} vs interpolation {i}");
    assert!(
        m < SPARRING_NETWORK_GAIN * p,
        "model {m} vs its prior alone {p}: the network adds too little"
    );
    assert!(key < 1e-3, "a keypose missed by {key}");
}

/// The shipped ablations run as many parameters at inference as the full model they are
/// compared with (within 5 %), counted as each runs: the paper's comparison at equal size.
#[test]
fn shipped_ablations_run_as_many_parameters_as_the_full_model() {
    use duet_nn::checkpoint;
    let dir = repo_root().join("models/ablations");
    for data in ["salsa", "sparring"] {
        let count = |name: &str| {
            let path = dir.join(format!("{data}-{name}.safetensors"));
            let (model, _) =
                checkpoint::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            model.inference_parameters()
        };
        let full = count("full");
        for ablation in ["no-interaction", "no-gan", "no-refiner"] {
            let n = count(ablation);
            let ratio = n as f64 / full as f64;
            println!("{data}-{ablation}: {n} parameters at inference, full {full}");
            assert!(
                (0.95..=1.05).contains(&ratio),
                "{data}-{ablation}: {n} vs {full}"
            );
        }
    }
}

/// How far two seeds of the latent put the characters apart 20 frames into 40-frame gaps of
/// `features` (each character's frames in world), checking that both seeds land on the
/// keypose.
fn sample_spread(file: &str, features: [&[Frame]; 2]) -> f32 {
    use duet_nn::infer::{Noise, ReachOptions};
    let model = Inbetweener::load(&repo_root().join(file)).unwrap();
    let (mut total, mut n) = (0.0, 0);
    // Four gaps spread over the take.
    let len = features[0].len().min(features[1].len());
    assert!(len > 100, "{len} frames");
    for start in (0..4).map(|i| 20 + i * (len - 60) / 4) {
        let history = [0, 1].map(|c| features[c][start - 20..start].to_vec());
        let key = [0, 1].map(|c| features[c][start + 39].clone());
        let run = |seed| {
            model
                .stream(
                    history.clone(),
                    &[(key.clone(), 40)],
                    &ReachOptions::default(),
                    Noise::Seeded(seed),
                    |_| std::ops::ControlFlow::Continue(()),
                )
                .unwrap()
                .frames
        };
        let (a, b) = (run(1), run(2));
        for c in 0..2 {
            total += mean_distance(&a[c][19], &b[c][19]);
            n += 1;
            assert!(
                mean_distance(&a[c][39], &key[c]) < 1e-3,
                "{file} missed a keypose"
            );
        }
    }
    total / n as f32
}

/// Asserts that `posterior` samples visibly different in-betweens (over 3 cm apart, and over
/// three times as far apart as `without`'s).
fn assert_samples_differ(posterior: &str, without: &str, features: [&[Frame]; 2]) {
    let (with, plain) = (
        sample_spread(posterior, features),
        sample_spread(without, features),
    );
    println!(
        "two seeds 20 frames into a 40-frame gap: {posterior} {with:.4} m, {without} {plain:.4} m"
    );
    assert!(
        with > 3.0 * plain && with > 0.03,
        "{posterior}: {with} vs {plain}"
    );
}

/// The sparring posterior experiments (`models/experiments/`): two seeds of the latent give
/// visibly different in-betweens of one gap on an unseen bout, where a model without a
/// posterior trained as long gives nearly the same one; both land on the keypose.
#[test]
fn the_posterior_experiment_samples_visibly_different_motion() {
    let model = Inbetweener::load(&repo_root().join("models/sparring.safetensors")).unwrap();
    let bout = unseen_bout(6);
    let features = [&bout[0], &bout[1]].map(|c| model.joint_map().clip_features(c));
    // Each posterior model against a model without one: the budget-matched full model, and
    // the sparring model without a posterior trained as long.
    for (posterior, without) in [
        (
            "models/experiments/sparring-posterior.safetensors",
            "models/ablations/sparring-full.safetensors",
        ),
        (
            "models/experiments/sparring-posterior-long.safetensors",
            "models/experiments/sparring-light-adversary.safetensors",
        ),
        (
            "models/experiments/sparring-posterior-average.safetensors",
            "models/experiments/sparring-light-adversary.safetensors",
        ),
    ] {
        assert_samples_differ(posterior, without, [&features[0], &features[1]]);
    }
}

/// The shipped sparring model, trained with a posterior and the mean latent, samples visibly
/// different in-betweens on an unseen bout, where the sparring model shipped before it (no
/// posterior) gives nearly the same one twice.
#[test]
fn the_shipped_sparring_model_samples_visibly_different_motion() {
    let model = Inbetweener::load(&repo_root().join("models/sparring.safetensors")).unwrap();
    let bout = unseen_bout(6);
    let features = [&bout[0], &bout[1]].map(|c| model.joint_map().clip_features(c));
    assert_samples_differ(
        "models/sparring.safetensors",
        "models/experiments/sparring-contact.safetensors",
        [&features[0], &features[1]],
    );
}

/// The shipped salsa model, trained with a posterior and the mean latent, samples visibly
/// different in-betweens on its test take, where the salsa model shipped before it (no
/// posterior) gives nearly the same one twice.
#[test]
fn the_shipped_salsa_model_samples_visibly_different_motion() {
    use duet_data::split::{Part, Split};
    use duet_eval::motion::PairMotion;
    let Some(dir) = duet_tests::dataset("cmu-salsa") else {
        return;
    };
    let dataset = duet_data::PairDataset::open(&dir).unwrap();
    let split = Split::read(
        &repo_root().join("models/salsa.split.json"),
        &dataset.take_ids(),
    )
    .unwrap();
    let id = &split.part(Part::Test)[0];
    let motion = PairMotion::from_take(dataset.take(id).unwrap(), &dataset.joint_map);
    assert_samples_differ(
        "models/salsa.safetensors",
        "models/experiments/salsa-redraw.safetensors",
        [&motion.frames[0], &motion.frames[1]],
    );
}

/// Each shipped model is drawn the way its validation takes chose (`duet drawing`): both were
/// trained with their arms and legs reaching their own hands and feet and are drawn so, as are
/// the budget-matched ablations trained on their settings, while the first posterior
/// experiment, trained drawn from rotations, hangs from its rotations; and the evaluation scores
/// a model as it is drawn.
#[test]
fn shipped_models_are_drawn_as_their_validation_takes_chose() {
    use duet_eval::conditions::short;
    use duet_eval::methods::{Method, generate, generate_as};
    use duet_eval::motion::PairMotion;
    let load = |name: &str| Inbetweener::load(&repo_root().join("models").join(name)).unwrap();
    let (salsa, sparring) = (load("salsa.safetensors"), load("sparring.safetensors"));
    assert!(salsa.meta().config.reach_limbs);
    assert!(sparring.meta().config.reach_limbs);
    for data in ["salsa", "sparring"] {
        for ablation in ["full", "no-interaction", "no-gan", "no-refiner"] {
            let name = format!("ablations/{data}-{ablation}.safetensors");
            assert!(load(&name).meta().config.reach_limbs, "{name}");
        }
    }
    assert!(
        !load("experiments/sparring-posterior.safetensors")
            .meta()
            .config
            .reach_limbs
    );
    let Some(dir) = duet_tests::dataset("cmu-salsa") else {
        return;
    };
    let dataset = duet_data::PairDataset::open(&dir).unwrap();
    let take = dataset.take("04").unwrap();
    let motion = PairMotion::from_take(take, &dataset.joint_map);
    let ends: Vec<usize> = motion.limbs.iter().map(|l| l.end).collect();
    assert_eq!(ends.len(), 4, "two arms and two legs");
    let cond = short(std::slice::from_ref(&motion), 20, 30, 1000)[0].clone();
    let own = generate(Method::Model(&salsa), &motion, &cond, 20, None).unwrap();
    let drawn = generate_as(Method::Model(&salsa), &motion, &cond, 20, None, true).unwrap();
    let from_rotations =
        [0, 1].map(|c| duet_eval::motion::repose(motion.skeleton.as_ref().unwrap(), &[], &own[c]));
    // Mean distance of the hands and feet from the network's own positions.
    let off = |frames: &[Frame], c: usize| -> f32 {
        let mut sum = 0.0;
        for (f, o) in frames.iter().zip(&own[c]) {
            sum += ends
                .iter()
                .map(|&e| f[e].position.distance(o[e].position))
                .sum::<f32>();
        }
        sum / (frames.len() * ends.len()) as f32
    };
    for c in 0..2 {
        let (reached, hanging) = (off(&drawn[c], c), off(&from_rotations[c], c));
        println!("character {c}: ends {reached:.4} m off as scored, {hanging:.4} m from rotations");
        assert!(reached < 0.005, "{reached}");
        assert!(
            hanging > 2.0 * reached + 0.01,
            "{hanging} against {reached}"
        );
    }
}

/// Mean foot sliding (m/s) of both fighters of a bout no shipped split contains, over 50-frame
/// in-betweens from five starts: `make` turns each start's 20 frames of history and the
/// keypose 50 frames on into the 50 frames that end on it. Each foot's planted height is the
/// bout's own.
fn unseen_foot_sliding(
    map: &duet_data::JointMap,
    make: impl Fn([Vec<Frame>; 2], [Frame; 2]) -> [Vec<Frame>; 2],
) -> f32 {
    use duet_data::stats::planted_heights;
    use duet_motion::metrics::{FOOT_CONTACT_HEIGHT, foot_sliding};
    let bout = unseen_bout(8);
    let clips = [&bout[0], &bout[1]];
    const STARTS: [usize; 5] = [60, 160, 260, 360, 460];
    let feet = &map.parts.feet;
    let features = clips.map(|c| map.clip_features(c));
    let foot_positions = |frames: &[Frame]| -> Vec<Vec<Vec3>> {
        frames
            .iter()
            .map(|f| feet.iter().map(|&j| f[j].position).collect())
            .collect()
    };
    let heights = features
        .each_ref()
        .map(|f| planted_heights(&foot_positions(f)));
    let mut total = 0.0;
    for start in STARTS {
        let history = [0, 1].map(|c| features[c][start - 20..start].to_vec());
        let key = [0, 1].map(|c| features[c][start + 49].clone());
        let made = make(history, key);
        for c in 0..2 {
            assert_eq!(made[c].len(), 50);
            total += foot_sliding(
                &foot_positions(&made[c]),
                &heights[c],
                clips[c].fps,
                FOOT_CONTACT_HEIGHT,
            )
            .unwrap();
        }
    }
    total / (2 * STARTS.len()) as f32
}

/// [`unseen_foot_sliding`] of a checkpoint's in-betweens (the network's own feet), which must
/// land every keypose.
fn model_foot_sliding(file: &str) -> f32 {
    model_foot_sliding_of(&Inbetweener::load(&repo_root().join(file)).unwrap(), file)
}

/// [`model_foot_sliding`] of a loaded model (`file` names it in messages).
fn model_foot_sliding_of(model: &Inbetweener, file: &str) -> f32 {
    use duet_nn::infer::ReachOptions;
    unseen_foot_sliding(model.joint_map(), |history, key| {
        let made = model
            .inbetween(history, &[(key.clone(), 50)], &ReachOptions::default())
            .unwrap()
            .frames;
        for c in 0..2 {
            assert!(
                mean_distance(&made[c][49], &key[c]) < 1e-3,
                "{file} missed a key"
            );
        }
        made.map(|frames| frames[..50].to_vec())
    })
}

/// The foot experiment (`models/experiments/sparring-foot.safetensors`, the foot term weighted
/// 20 times more) slides its feet along the floor markedly less than the recipe it changes
/// (`models/train-average.json`, here its budget-matched full model) on a bout neither was
/// trained on, and lands its keyposes as exactly.
#[test]
fn the_foot_experiment_slides_its_feet_less() {
    let foot = model_foot_sliding("models/experiments/sparring-foot.safetensors");
    let recipe = model_foot_sliding("models/ablations/sparring-full.safetensors");
    println!("foot sliding (m/s): foot experiment {foot:.3}, its recipe's full model {recipe:.3}");
    assert!(foot < 0.8 * recipe, "{foot} against {recipe}");
}

/// The shipped sparring model, trained with the contact term, slides its feet no more than
/// interpolation does on a bout it never saw (the goal for Foot@50), and less than
/// `sparring-light-adversary`, its recipe without the term.
#[test]
fn the_shipped_sparring_model_slides_its_feet_no_more_than_interpolation() {
    use duet_motion::baselines::interpolate_features;
    let file = "models/sparring.safetensors";
    let model = Inbetweener::load(&repo_root().join(file)).unwrap();
    let shipped = model_foot_sliding_of(&model, file);
    let before = model_foot_sliding("models/experiments/sparring-light-adversary.safetensors");
    let interpolation = unseen_foot_sliding(model.joint_map(), |history, key| {
        [0, 1].map(|c| {
            let last = &history[c][history[c].len() - 1];
            let mut frames = interpolate_features(last, &key[c], 49);
            frames.push(key[c].clone());
            frames
        })
    });
    println!(
        "foot sliding (m/s): shipped {shipped:.3}, interpolation {interpolation:.3}, \
         without the contact term {before:.3}"
    );
    assert!(
        shipped <= interpolation,
        "{shipped} against interpolation's {interpolation}"
    );
    assert!(
        shipped < 0.95 * before,
        "{shipped} against {before} without the contact term"
    );
}

/// Both fighters of a 20-second generated bout from `seed`, a seed no shipped split contains.
fn unseen_bout(seed: u64) -> [duet_motion::Clip; 2] {
    use duet_data::sparring::{SparringConfig, generate};
    let bout = generate(&SparringConfig {
        seconds: 20.0,
        seed,
        bout_seconds: 20.0,
    })
    .unwrap()
    .swap_remove(0);
    [bout.a, bout.b]
}

/// Over several keyposes in a row, as the editor streams them, the sparring experiment with a
/// linear prior keeps its fighters where they box: each segment after the first is planned
/// from the network's own arrival at the keypose before, and with the prior's inputs unbounded
/// those plans bent each segment further than the last until the fighters flew metres a
/// frame (docs/RESULTS.md, "Bounded inputs").
#[test]
fn the_sparring_linear_prior_experiment_stays_put_over_many_keyposes() {
    use duet_nn::infer::ReachOptions;
    let model = Inbetweener::load(
        &repo_root().join("models/experiments/sparring-linear-prior.safetensors"),
    )
    .unwrap();
    let bout = unseen_bout(8);
    let features = bout.each_ref().map(|c| model.joint_map().clip_features(c));
    let start = 60;
    let history = [0, 1].map(|c| features[c][start - 20..start].to_vec());
    let mut due = start - 1;
    let keyposes: Vec<([Frame; 2], usize)> = [60, 62, 65, 58, 63, 61, 64, 59]
        .into_iter()
        .map(|gap| {
            due += gap;
            ([0, 1].map(|c| features[c][due].clone()), gap)
        })
        .collect();
    assert!(due < features[0].len(), "the bout is too short");
    let made = model
        .inbetween(
            history.clone(),
            &keyposes,
            &ReachOptions {
                max_chunks: 0,
                ..ReachOptions::default()
            },
        )
        .unwrap();
    for c in 0..2 {
        let frames = &made.frames[c];
        assert_eq!(frames.len(), due + 1 - start, "character {c}");
        let largest = largest_step(&history[c][19], frames);
        println!(
            "character {c} moves {largest} m in one frame at most over {} frames",
            frames.len()
        );
        assert!(
            largest < OFF_DATA_JUMP,
            "character {c} moves {largest} m in one frame"
        );
    }
}

/// The largest move of any frame from the one before over `frames`, starting from `from` (m,
/// mean over the joints).
fn largest_step(from: &Frame, frames: &[Frame]) -> f32 {
    let mut previous = from;
    let mut largest = 0f32;
    for frame in frames {
        largest = largest.max(mean_distance(previous, frame));
        previous = frame;
    }
    largest
}

/// `model` in-betweens the longest gap the editor allows (`MAX_GAP_FRAMES`, 25 times the longest
/// trained one) from `history` towards `key`: it lands on its frame, stays finite, and moves no
/// frame further than [`LONGEST_GAP_JUMP`] from the one before.
fn lands_the_longest_gap(
    name: &str,
    model: &Inbetweener,
    history: [Vec<Frame>; 2],
    key: [Frame; 2],
) {
    use duet_engine::scene::MAX_GAP_FRAMES;
    use duet_nn::infer::ReachOptions;
    // The network's own frames: separating the two bodies pushes them frame by frame, and on
    // a gap this far outside training the pushes jump (printed below, not held to the bound).
    let made = model
        .inbetween(
            history.clone(),
            &[(key.clone(), MAX_GAP_FRAMES)],
            &ReachOptions::raw(),
        )
        .unwrap();
    let separated = model
        .inbetween(
            history.clone(),
            &[(key.clone(), MAX_GAP_FRAMES)],
            &ReachOptions::default(),
        )
        .unwrap();
    for c in 0..2 {
        let frames = &separated.frames[c];
        let off = mean_distance(&frames[MAX_GAP_FRAMES - 1], &key[c]);
        assert!(
            off < 1e-3,
            "{name} character {c} separated: {off} m off its keypose"
        );
        let step = largest_step(&history[c][history[c].len() - 1], frames);
        println!("{name} character {c}, separated: {step} m in one frame at most");
    }
    assert_eq!(made.reached[0].0, MAX_GAP_FRAMES, "{name}");
    for c in 0..2 {
        let frames = &made.frames[c];
        assert_eq!(frames.len(), MAX_GAP_FRAMES, "{name}");
        assert!(frames.iter().flatten().all(|j| j.is_finite()), "{name}");
        let off = mean_distance(&frames[MAX_GAP_FRAMES - 1], &key[c]);
        assert!(off < 1e-3, "{name} character {c}: {off} m off its keypose");
        let step = largest_step(&history[c][history[c].len() - 1], frames);
        let carried = largest_step(&history[c][0], &history[c][1..]);
        println!("{name} character {c}: {step} m in one frame at most (its history {carried} m)");
        assert!(
            step < LONGEST_GAP_JUMP,
            "{name} character {c} moves {step} m in one frame"
        );
    }
}

/// The most a shipped model's frame may move from the one before over the longest gap in
/// [`lands_the_longest_gap`] (m, mean over the joints). There the models move 2 to 4 mm a frame
/// (median) and 1.2 to 3.1 cm at most: salsa on its second frame, carrying on from a history
/// that moves up to 9 cm a frame, sparring on the frame that lands on its keypose. The truth's
/// own largest move is no measure here: salsa take 04 and the generated bout move up to 8 to 14
/// cm in one frame (median 1.2 to 5.4 cm), more than a 10 cm pop, which must fail. Twice the
/// largest the models move.
const LONGEST_GAP_JUMP: f32 = 0.06;

/// Both shipped models, each a network blended with a linear prior, cross the editor's longest
/// gap without a blow-up: the network reads the time to its keypose within the range it was
/// trained on (`duet_nn::inbetween::time_input` and the per-frame timing channel are clamped),
/// so 3000 frames look to it like the longest trained gap. With those clamps lifted, the
/// sparring model moves 19 cm in one frame here; with them, 1 to 3 cm ([`LONGEST_GAP_JUMP`]).
#[test]
fn the_shipped_models_cross_the_longest_gap_the_editor_allows() {
    let sparring = Inbetweener::load(&repo_root().join("models/sparring.safetensors")).unwrap();
    assert!(sparring.meta().config.prior_blend > 0.0);
    let bout = unseen_bout(8);
    let features = bout
        .each_ref()
        .map(|c| sparring.joint_map().clip_features(c));
    let history = [0, 1].map(|c| features[c][40..60].to_vec());
    let key = [0, 1].map(|c| features[c][300].clone());
    lands_the_longest_gap("sparring", &sparring, history, key);

    let Some(dir) = duet_tests::dataset("cmu-salsa") else {
        return;
    };
    let salsa = Inbetweener::load(&repo_root().join("models/salsa.safetensors")).unwrap();
    assert!(salsa.meta().config.prior_blend > 0.0);
    let dataset = duet_data::PairDataset::open(&dir).unwrap();
    let take = dataset.take("04").unwrap();
    let motion = duet_eval::motion::PairMotion::from_take(take, &dataset.joint_map);
    let history = [0, 1].map(|c| motion.frames[c][100..120].to_vec());
    let key = [0, 1].map(|c| motion.frames[c][400].clone());
    lands_the_longest_gap("salsa", &salsa, history, key);
}
