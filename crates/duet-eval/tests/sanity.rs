//! Sanity of the evaluation harness on generated sparring bouts (no data folder needed): the
//! ground truth scores zero against itself, the interaction evaluator tells held-out truth from
//! interpolation, and two runs with one seed give the same report.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a test fails loudly by design

use std::path::{Path, PathBuf};

use duet_data::sparring::{SparringConfig, generate};
use duet_data::{JointMap, Take};
use duet_eval::harness::{EvalConfig, Inputs, evaluate};
use duet_eval::methods::Method;
use duet_eval::motion::PairMotion;
use duet_nn::ModelConfig;
use duet_nn::infer::Inbetweener;

struct Fixture {
    train: Vec<PairMotion>,
    test: Vec<PairMotion>,
    map: JointMap,
    key_joints: Vec<usize>,
}

fn fixture() -> Fixture {
    let bouts = generate(&SparringConfig {
        seconds: 90.0,
        seed: 11,
        bout_seconds: 30.0,
    })
    .unwrap();
    let map = JointMap::detect(&bouts[0].a.skeleton).unwrap();
    let motions: Vec<PairMotion> = bouts
        .into_iter()
        .map(|b| {
            let take = Take::new(
                b.id.clone(),
                b.a,
                b.b,
                [Path::new("a.bvh"), Path::new("b.bvh")],
            )
            .unwrap();
            PairMotion::from_take(&take, &map)
        })
        .collect();
    let (train, test) = motions.split_at(motions.len() - 1);
    let key_joints = ModelConfig::for_joint_map(&map).key_joints;
    Fixture {
        train: train.to_vec(),
        test: test.to_vec(),
        map,
        key_joints,
    }
}

fn config(cache: PathBuf) -> EvalConfig {
    EvalConfig {
        stride: 60,
        samples: 3,
        diversity_conditions: 2,
        seed: 5,
        cache_dir: cache,
        net_steps: 300,
        ..EvalConfig::default()
    }
}

fn inputs(f: &Fixture) -> Inputs<'_> {
    Inputs {
        dataset: "sparring-test",
        train: &f.train,
        test: &f.test,
        joint_map: &f.map,
        key_joints: &f.key_joints,
    }
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("duet-eval-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn ground_truth_is_zero_against_itself_and_the_evaluator_prefers_it() {
    let f = fixture();
    let cache = temp("truth");
    let methods = [
        ("ground truth".to_owned(), Method::GroundTruth),
        ("interpolation".to_owned(), Method::Interpolation),
        ("zero velocity".to_owned(), Method::ZeroVelocity),
    ];
    let report = evaluate(&inputs(&f), &methods, &config(cache.clone()), &mut |_| {}).unwrap();
    let truth = report.method("ground truth").unwrap();
    // The truth is re-posed through the skeleton like every other row: what is left is the
    // round-off of forward kinematics, so a re-posing that bends a bone shows here.
    for v in truth
        .l2p_world
        .iter()
        .chain(&truth.l2p_pair)
        .chain(&truth.l2q)
    {
        assert!(v.unwrap().abs() < 1e-3, "{truth:?}");
    }
    for v in &truth.mpjpe_cm {
        assert!(v.unwrap().abs() < 0.1, "{truth:?}");
    }
    // NPSS sums cumulative spectra: identical inputs leave round-off only.
    for v in &truth.npss {
        assert!(v.unwrap().abs() < 1e-3, "{truth:?}");
    }
    for v in &truth.fid {
        assert!(v.unwrap().abs() < 1e-3, "{truth:?}");
    }
    // Its penetration is its own: nothing beyond itself, on every 50-frame condition's frames.
    let pen = truth.penetration.unwrap();
    assert_eq!(pen.frames, 50 * report.conditions[1], "{pen:?}");
    assert!(pen.beyond_truth_cm < 0.05, "{pen:?}");
    assert_eq!(pen.beyond_truth_over_pct, 0.0, "{pen:?}");
    for row in &report.methods {
        assert!(row.penetration.is_some(), "{row:?}");
    }
    // The field's ordering on motion that moves: interpolation lies between the truth and the
    // held pose, and its error grows with the gap.
    let interp = report.method("interpolation").unwrap();
    let zero = report.method("zero velocity").unwrap();
    for h in 0..2 {
        let (i, z) = (interp.l2p_world[h].unwrap(), zero.l2p_world[h].unwrap());
        assert!(
            0.1 < i && i < 0.8 * z,
            "L2P[{h}] interpolation {i} vs zero velocity {z}"
        );
        let (i, z) = (interp.l2q[h].unwrap(), zero.l2q[h].unwrap());
        assert!(
            0.01 < i && i < 0.8 * z,
            "L2Q[{h}] interpolation {i} vs zero velocity {z}"
        );
    }
    assert!(interp.l2p_world[0] < interp.l2p_world[1], "{interp:?}");
    assert!(interp.l2p_pair[0] < interp.l2p_pair[1], "{interp:?}");
    assert!(interp.mpjpe_cm[0] < zero.mpjpe_cm[0], "{interp:?}");
    // Held out (the test bout): real windows look more real than interpolated ones, by a margin.
    let [real, fake] = report.evaluator.held_out.map(Option::unwrap);
    println!("evaluator held out: truth {real:.3}, interpolation {fake:.3}");
    assert!(real > fake + 0.2, "truth {real} vs interpolation {fake}");
    // The same holds for the table's interaction column.
    assert!(truth.interaction[2].unwrap() > interp.interaction[2].unwrap());
    let _ = std::fs::remove_dir_all(cache);
}

#[test]
fn one_seed_gives_one_report_and_the_metric_networks_are_cached() {
    let f = fixture();
    // Read at run time: a path fixed at compile time is another checkout's when two share a
    // target folder.
    let path = std::env::var_os("CARGO_MANIFEST_DIR")
        .map_or_else(|| env!("CARGO_MANIFEST_DIR").into(), PathBuf::from)
        .join("../../models/sparring.safetensors");
    let model = Inbetweener::load(&path).unwrap();
    let methods = [("sparring".to_owned(), Method::Model(&model))];
    let (cache_a, cache_b) = (temp("seed-a"), temp("seed-b"));
    // Two fresh caches: the metric networks are trained twice and must come out the same.
    let a = evaluate(&inputs(&f), &methods, &config(cache_a.clone()), &mut |_| {}).unwrap();
    let b = evaluate(&inputs(&f), &methods, &config(cache_b.clone()), &mut |_| {}).unwrap();
    assert!(!a.evaluator.net.cached && !b.evaluator.net.cached);
    let json = |r: &duet_eval::Report| serde_json::to_value(&r.methods).unwrap();
    assert_eq!(json(&a), json(&b));
    let row = &a.methods[0];
    assert!(row.diversity[0].unwrap() > 0.0, "{row:?}");
    // Every keypose lands on its frame (51 generated frames for a keypose due at 51), exactly.
    assert_eq!(row.keypose_frames, Some(51.0), "{row:?}");
    assert!(row.keypose_worst_m.unwrap() < 1e-3, "{row:?}");
    // A third run reuses the cache and still agrees.
    let c = evaluate(&inputs(&f), &methods, &config(cache_a.clone()), &mut |_| {}).unwrap();
    assert!(c.evaluator.net.cached && c.autoencoder.net.cached);
    assert_eq!(json(&a), json(&c));
    for dir in [cache_a, cache_b] {
        let _ = std::fs::remove_dir_all(dir);
    }
}

/// A learned baseline's summed joint error on the 30-frame conditions of `takes`, and
/// interpolation's; asserts that it lands on every keypose exactly.
fn learned_and_interpolation_error(
    takes: &[PairMotion],
    linear: &duet_eval::linear::LinearBaseline,
) -> (f64, f64) {
    use duet_eval::conditions;
    use duet_eval::methods::{generate, truth};
    let conds = conditions::short(takes, 20, 30, 10);
    assert!(!conds.is_empty());
    let (mut lin_err, mut interp_err) = (0f64, 0f64);
    for cond in &conds {
        let motion = &takes[cond.take];
        let t = truth(motion, cond);
        let l = generate(Method::Linear(linear), motion, cond, 20, None).unwrap();
        let i = generate(Method::Interpolation, motion, cond, 20, None).unwrap();
        for c in 0..2 {
            for ((a, b), g) in l[c].iter().zip(&i[c]).zip(&t[c]) {
                lin_err += f64::from(duet_nn::infer::mean_distance(a, g));
                interp_err += f64::from(duet_nn::infer::mean_distance(b, g));
            }
            // The keypose is the frame after the horizon: generate one more to see it land.
            let longer = conditions::Condition {
                horizon: cond.horizon + 1,
                ..cond.clone()
            };
            let l = generate(Method::Linear(linear), motion, &longer, 20, None).unwrap();
            let key = &motion.frames[c][cond.take_frame(cond.keys[0])];
            let off = duet_nn::infer::mean_distance(&l[c][cond.keys[0]], key);
            assert!(off < 1e-4, "{off} m off the keypose");
        }
    }
    (lin_err, interp_err)
}

/// The ridge regression on the fixture's training bouts, fitted once for every test here (a
/// fit on the fixture's 52 joints takes about a minute).
fn ridge(f: &Fixture) -> &'static duet_eval::linear::LinearBaseline {
    static RIDGE: std::sync::OnceLock<duet_eval::linear::LinearBaseline> =
        std::sync::OnceLock::new();
    RIDGE.get_or_init(|| duet_eval::linear::LinearBaseline::fit(&f.train, &f.map.body, 3).unwrap())
}

#[test]
fn the_linear_baseline_lands_on_every_keypose_and_beats_the_straight_line() {
    let f = fixture();
    let linear = ridge(&f);
    assert!(linear.segments > 100, "{}", linear.segments);
    let (lin_err, interp_err) = learned_and_interpolation_error(&f.test, linear);
    println!("linear {lin_err:.2} vs interpolation {interp_err:.2} (summed joint error)");
    assert!(
        lin_err < 0.95 * interp_err,
        "linear {lin_err} vs interpolation {interp_err}"
    );
}

/// Two segments that need the same moves (each joint as far from its keypose, at the same
/// speed) toward different keyposes are in-betweened differently: the fit reads the keypose
/// itself, not only how far each joint has to go.
#[test]
fn the_linear_baseline_reads_the_keypose_not_only_the_distance_to_it() {
    let f = fixture();
    let linear = ridge(&f);
    let frames = &f.test[0].frames[0];
    let (before, last, key) = (&frames[98], &frames[99], &frames[129]);
    // Moves one joint outside the body's root joints (the root frame stays where it was) by
    // the same amount in all three frames: the offsets and velocities are unchanged.
    let body = f.map.body;
    let moved = (0..key.len())
        .find(|j| {
            ![
                body.hips,
                body.left_hip,
                body.right_hip,
                body.left_shoulder,
                body.right_shoulder,
            ]
            .contains(j)
        })
        .unwrap();
    let shift = |frame: &Vec<duet_motion::features::JointFeature>| {
        let mut frame = frame.clone();
        frame[moved].position += glam::Vec3::new(0.0, 0.3, 0.0);
        frame
    };
    let plain = linear.segment(before, last, key, 30).unwrap();
    let shifted = linear
        .segment(&shift(before), &shift(last), &shift(key), 30)
        .unwrap();
    // Away from the moved joint, the in-between changes.
    let others = |frame: &[duet_motion::features::JointFeature]| -> Vec<glam::Vec3> {
        frame
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != moved)
            .map(|(_, f)| f.position)
            .collect()
    };
    let change = others(&plain[15])
        .iter()
        .zip(others(&shifted[15]))
        .map(|(a, b)| a.distance(b))
        .fold(0f32, f32::max);
    assert!(change > 1e-3, "the other joints moved {change} m");
    let landed = duet_nn::infer::mean_distance(&shifted[29], &shift(key));
    assert!(landed < 1e-5, "{landed} m off the moved keypose");
}

#[test]
fn the_mlp_baseline_lands_on_every_keypose_and_improves_on_the_ridge_where_it_learned() {
    use duet_eval::linear::{LinearBaseline, MlpSettings};
    let f = fixture();
    let settings = MlpSettings {
        hidden: 32,
        epochs: 4,
        ..MlpSettings::default()
    };
    let mlp = LinearBaseline::fit_mlp(&f.train, &f.map.body, 3, &settings).unwrap();
    let ridge = ridge(&f);
    assert!(mlp.has_mlp() && !ridge.has_mlp());
    assert_eq!(mlp.ridge, ridge.ridge);
    // On two bouts it cannot be expected to generalise (`duet eval --mlp` reports how far it
    // does); it must land on unseen keyposes and correct the ridge on what it was fitted on.
    // Its epoch is chosen on held-out blocks of those bouts, where the ridge, which reads the
    // keypose, leaves little: the correction is small (351.06 against 351.45) but not zero.
    learned_and_interpolation_error(&f.test, &mlp);
    let (mlp_err, _) = learned_and_interpolation_error(&f.train[..1], &mlp);
    let (ridge_err, _) = learned_and_interpolation_error(&f.train[..1], ridge);
    println!("mlp {mlp_err:.2} vs ridge {ridge_err:.2} on a training bout");
    assert!(
        mlp_err < ridge_err - 0.1,
        "mlp {mlp_err} vs ridge {ridge_err} on a training bout"
    );
}
