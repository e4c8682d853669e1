//! `duet train`, `duet inbetween`, `duet eval` and `duet bench` as a user runs them.

use std::path::Path;
use std::process::Output;

use super::{duet, scratch};

use duet_tests::{dataset, repo_root};

fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Generated sparring bouts of 4 s, `seconds` in all, into `data`.
fn synth(data: &Path, seconds: u32, seed: u64) {
    let (seconds, seed) = (seconds.to_string(), seed.to_string());
    ok(&duet(&[
        "synth",
        "--seconds",
        &seconds,
        "--bout-seconds",
        "4",
        "--seed",
        &seed,
        "--out",
        s(data),
    ]));
}

#[test]
fn train_writes_a_checkpoint_that_resumes_and_loads() {
    let dir = std::env::temp_dir().join(format!("duet-cli-train-{}", std::process::id()));
    let data = dir.join("data");
    synth(&data, 12, 2);
    let config = dir.join("tiny.json");
    std::fs::write(
        &config,
        r#"{"model": {"hidden": 8, "conv_channels": 4, "latent": 4, "gcn_blocks": 1,
                      "linear_prior": 4},
            "train": {"steps": 2, "batch": 2, "pae_steps": 2, "checkpoint_every": 1},
            "windows": {"stride": 40, "mirror": false}}"#,
    )
    .unwrap();
    let out = dir.join("tiny.safetensors");
    let text = ok(&duet(&[
        "train",
        "--data",
        s(&data),
        "--config",
        s(&config),
        "--out",
        s(&out),
    ]));
    assert!(text.contains("trained to step 2"), "{text}");
    // The linear prior is fitted before the first step; it is not trained, and a resumed run
    // keeps it as it was fitted.
    let prior = || -> Vec<(String, Vec<f32>)> {
        let (_, tensors) = duet_nn::checkpoint::read(&out).unwrap();
        let mut prior: Vec<_> = tensors
            .into_iter()
            .filter(|(name, _)| name.starts_with("gen.linear_prior."))
            .map(|(name, t)| (name, t.flatten_all().unwrap().to_vec1().unwrap()))
            .collect();
        prior.sort_by(|a, b| a.0.cmp(&b.0));
        prior
    };
    let fitted = prior();
    assert_eq!(
        fitted.len(),
        4,
        "{:?}",
        fitted.iter().map(|p| &p.0).collect::<Vec<_>>()
    );
    assert!(
        fitted
            .iter()
            .all(|(_, v)| v.iter().any(|x| *x != 0.0 && *x != 1.0)),
        "the prior was not fitted"
    );
    let csv = std::fs::read_to_string(out.with_extension("csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "a header and two steps:\n{csv}");
    assert!(out.with_extension("split.json").exists());
    let text = ok(&duet(&[
        "train",
        "--data",
        s(&data),
        "--config",
        s(&config),
        "--out",
        s(&out),
        "--resume",
        "--steps",
        "2",
    ]));
    assert!(text.contains("trained to step 4"), "{text}");
    assert!(prior() == fitted, "the linear prior changed in training");
    // Resuming continues the decayed learning rate instead of jumping back up the schedule.
    let csv = std::fs::read_to_string(out.with_extension("csv")).unwrap();
    let rates: Vec<f64> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(8).unwrap().parse().unwrap())
        .collect();
    assert_eq!(rates.len(), 4, "{csv}");
    assert!(rates.windows(2).all(|w| w[1] <= w[0] * 1.0001), "{rates:?}");
    // A checkpoint of any step benchmarks (and so loads for inference).
    let bench = ok(&duet(&[
        "bench",
        "--checkpoint",
        s(&out),
        "--chunks",
        "3",
        "--json",
    ]));
    let report: serde_json::Value = serde_json::from_str(&bench).unwrap();
    assert!(report["ms_per_chunk_single_thread"].as_f64().unwrap() > 0.0);
    assert!(
        report["ratio_to_real_time_single_thread"]
            .as_f64()
            .is_some()
    );
    // The model has a linear prior: its plan, made once per keypose, is timed on its own.
    assert!(
        report["ms_plan_per_keypose_single_thread"]
            .as_f64()
            .unwrap()
            > 0.0
    );
    // Another file is refused, clearly.
    let junk = dir.join("junk.safetensors");
    std::fs::write(&junk, b"nope").unwrap();
    let out = duet(&["bench", "--checkpoint", s(&junk)]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("junk.safetensors"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `duet blend` attaches a fitted linear prior to a trained model, which then loads and runs
/// with its frames blended; it refuses a model that has a prior already, a share outside
/// (0, 1], and a training configuration that asks for a blend.
#[test]
fn blend_attaches_a_fitted_prior_to_a_trained_model() {
    let dir = scratch("blend");
    let data = dir.join("data");
    synth(&data, 12, 4);
    let config = dir.join("tiny.json");
    std::fs::write(
        &config,
        r#"{"model": {"hidden": 8, "conv_channels": 4, "latent": 4, "gcn_blocks": 1},
            "train": {"steps": 1, "batch": 2, "pae_steps": 1, "checkpoint_every": 1},
            "windows": {"stride": 40, "mirror": false}}"#,
    )
    .unwrap();
    let trained = dir.join("tiny.safetensors");
    let train = |config: &Path, out: &Path| {
        duet(&[
            "train",
            "--data",
            s(&data),
            "--config",
            s(config),
            "--out",
            s(out),
        ])
    };
    ok(&train(&config, &trained));
    let blended = dir.join("blended.safetensors");
    let blend = |from: &Path, weight: &str, out: &Path| {
        duet(&[
            "blend",
            "--checkpoint",
            s(from),
            "--data",
            s(&data),
            "--weight",
            weight,
            "--rank",
            "8",
            "--out",
            s(out),
        ])
    };
    let text = ok(&blend(&trained, "0.5", &blended));
    assert!(text.contains("rank-8 linear prior at 0.5"), "{text}");
    let (model, meta) = duet_nn::checkpoint::load(&blended).unwrap();
    assert_eq!(
        (model.config.linear_prior, meta.config.prior_blend),
        (8, 0.5)
    );
    assert!(blended.with_extension("split.json").exists());
    ok(&duet(&[
        "bench",
        "--checkpoint",
        s(&blended),
        "--chunks",
        "2",
    ]));
    // Without a prior there is no plan to time.
    let plain = ok(&duet(&[
        "bench",
        "--checkpoint",
        s(&trained),
        "--chunks",
        "2",
        "--json",
    ]));
    let plain: serde_json::Value = serde_json::from_str(&plain).unwrap();
    assert!(
        plain["ms_plan_per_keypose_single_thread"].is_null(),
        "{plain}"
    );
    for (from, weight, says) in [
        (&blended, "0.5", "already has a linear prior"),
        (&trained, "1.5", "is not in (0, 1]"),
    ] {
        let out = blend(from, weight, &dir.join("again.safetensors"));
        assert_eq!(out.status.code(), Some(1));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(says), "{err}");
    }
    let asks = dir.join("asks.json");
    std::fs::write(
        &asks,
        r#"{"model": {"hidden": 8, "conv_channels": 4, "latent": 4, "gcn_blocks": 1,
                      "linear_prior": 4, "prior_blend": 0.5}}"#,
    )
    .unwrap();
    let out = train(&asks, &dir.join("asks.safetensors"));
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("duet blend"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `duet bench --train` times the first models' network, today's on candle's compositions and
/// today's on the fused kernels, and prints a rate for each.
#[test]
fn bench_train_times_three_configurations() {
    let dir = std::env::temp_dir().join(format!("duet-cli-bench-train-{}", std::process::id()));
    let data = dir.join("data");
    synth(&data, 8, 3);
    let out = ok(&duet(&[
        "bench",
        "--train",
        "--data",
        s(&data),
        "--train-steps",
        "4",
        "--rounds",
        "1",
    ]));
    let rates: Vec<f64> = out
        .lines()
        .filter_map(|l| {
            l.split_once("samples/s")?
                .0
                .rsplit(' ')
                .nth(1)?
                .parse()
                .ok()
        })
        .collect();
    assert_eq!(rates.len(), 3, "{out}");
    assert!(rates.iter().all(|&r| r > 0.0), "{out}");
    assert!(
        out.contains("composed layers") && out.contains("fused kernels"),
        "{out}"
    );
    let refused = duet(&["bench", "--train", "--data", s(&data), "--rounds", "0"]);
    assert_eq!(refused.status.code(), Some(1));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn inbetween_and_eval_on_a_salsa_take() {
    let Some(salsa) = dataset("cmu-salsa") else {
        return;
    };
    let model = repo_root().join("models/salsa.safetensors");
    let dir = std::env::temp_dir().join(format!("duet-cli-inbetween-{}", std::process::id()));
    let text = ok(&duet(&[
        "inbetween",
        "--checkpoint",
        s(&model),
        "--data",
        s(&salsa),
        "--take",
        "04",
        "--start",
        "40",
        "--keys",
        "70,100",
        "--out",
        s(&dir),
    ]));
    assert!(text.contains("keypose at take frame 70"), "{text}");
    for name in ["a", "b", "truth_a", "truth_b"] {
        let clip =
            duet_motion::bvh::read_file(dir.join(format!("{name}.bvh")), &Default::default())
                .unwrap();
        assert_eq!(clip.skeleton.len(), 43, "{name}: the full skeleton");
        assert_eq!(clip.fps, 30.0);
        // 20 context frames and at least the 61 generated up to the last key.
        assert!(
            clip.frame_count() >= 20 + 61,
            "{name}: {}",
            clip.frame_count()
        );
    }
    let refused = duet(&[
        "inbetween",
        "--checkpoint",
        s(&model),
        "--data",
        s(&salsa),
        "--take",
        "99",
        "--start",
        "40",
        "--keys",
        "70",
        "--out",
        s(&dir),
    ]);
    assert!(String::from_utf8_lossy(&refused.stderr).contains("no take '99'"));
    let md = dir.join("report.md");
    let json = dir.join("report.json");
    let plots = dir.join("plots");
    let cache = dir.join("cache");
    let text = ok(&duet(&[
        "eval",
        "--data",
        s(&salsa),
        "--checkpoint",
        s(&model),
        "--baselines",
        "--samples",
        "2",
        "--diversity-conditions",
        "2",
        "--stride",
        "40",
        "--net-steps",
        "200",
        "--cache",
        s(&cache),
        "--out",
        s(&md),
        "--json",
        s(&json),
        "--plot",
        s(&plots),
    ]));
    assert!(text.contains("wrote"), "{text}");
    let table = std::fs::read_to_string(&md).unwrap();
    for row in [
        "| salsa ",
        "| salsa, no separation ",
        "| zero velocity ",
        "| interpolation ",
        "| linear ",
        "| ground truth ",
    ] {
        assert!(table.contains(row), "{row} missing from\n{table}");
    }
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let row = |label: &str| {
        report["methods"]
            .as_array()
            .unwrap()
            .iter()
            .find(|m| m["label"] == label)
            .unwrap()
            .clone()
    };
    let l2p = |label: &str| row(label)["l2p"][0].as_f64().unwrap();
    assert!(l2p("salsa") < l2p("zero velocity"), "{report}");
    // The truth is re-posed like every row: round-off only.
    assert!(l2p("ground truth").abs() < 1e-3, "{report}");
    // The learned linear floor turns the joints closer to the truth than the straight line.
    let l2q = |label: &str| row(label)["l2q"][1].as_f64().unwrap();
    assert!(l2q("linear") < l2q("interpolation"), "{report}");
    assert!(row("salsa")["diversity"][0].as_f64().unwrap() > 0.0);
    // Every row has its penetration, the truth none beyond itself.
    let beyond = |label: &str| row(label)["penetration"]["beyond_truth_over_pct"].as_f64();
    for label in ["salsa", "salsa, no separation", "interpolation"] {
        assert!(beyond(label).is_some(), "{label}: {report}");
    }
    assert_eq!(beyond("ground truth"), Some(0.0), "{report}");
    // Each plot draws one line per series in the plot palette's colours, in order: the error
    // curves of the five rows other than the truth (the model with and without separation,
    // three baselines), and four joint pairs (each hand of A to B's head, B's hand to A's
    // head, hand to hand); the sixth colour is in neither.
    const PALETTE: [[u8; 3]; 6] = [
        [0xd9, 0x4f, 0x3d],
        [0x2f, 0x6f, 0xb5],
        [0x3a, 0x9e, 0x5b],
        [0x8e, 0x5a, 0xb3],
        [0xe0, 0x9a, 0x2b],
        [0x55, 0x55, 0x55],
    ];
    for (png, series) in [("error_against_horizon.png", 5), ("pair_distances.png", 4)] {
        let image = image::open(plots.join(png)).unwrap().to_rgb8();
        assert!(image.width() >= 600, "{png}");
        for (i, colour) in PALETTE.iter().enumerate() {
            let n = image.pixels().filter(|p| p.0 == *colour).count();
            if i < series {
                assert!(n > 300, "{png}: series {i} has {n} pixels");
            } else {
                assert!(n < 50, "{png}: {n} pixels of a series that is not there");
            }
        }
    }
    // The same weights with the refiner switched off: a second row, its own figures.
    let bare_json = dir.join("bare.json");
    ok(&duet(&[
        "eval",
        "--data",
        s(&salsa),
        "--checkpoint",
        s(&model),
        "--without-refiner",
        "--samples",
        "1",
        "--diversity-conditions",
        "1",
        "--stride",
        "80",
        "--net-steps",
        "200",
        "--cache",
        s(&cache),
        "--json",
        s(&bare_json),
    ]));
    let bare: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&bare_json).unwrap()).unwrap();
    let labels: Vec<&str> = bare["methods"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|m| m["label"].as_str())
        .collect();
    assert_eq!(
        labels,
        [
            "salsa",
            "salsa, no separation",
            "salsa without refiner",
            "salsa without refiner, no separation"
        ],
        "{bare}"
    );
    let (with, without) = (&bare["methods"][0]["l2p"], &bare["methods"][2]["l2p"]);
    assert_ne!(
        with, without,
        "the refiner changed nothing: L2P {with} and {without}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn inbetween_a_scene_lands_every_keypose_in_the_bvh() {
    use duet_engine::defaults::default_scene;
    let dir = scratch("scene");
    // The default scene with its second keypose edited: moved and turned.
    let mut scene = default_scene();
    scene.keyposes[1].edits[0] = duet_engine::RootEdit {
        translation: [0.4, -0.3],
        yaw_degrees: 35.0,
    };
    let path = dir.join("scene.json");
    duet_engine::storage::save_atomic(&path, &scene).unwrap();
    let out = dir.join("out");
    let text = ok(&duet(&["inbetween", "--scene", s(&path), "--out", s(&out)]));
    assert!(text.contains("keypose 2"), "{text}");
    let model = duet_nn::infer::Inbetweener::from_bytes(
        duet_engine::defaults::EMBEDDED_MODEL,
        Path::new("embedded"),
    )
    .unwrap();
    let (map, skeleton) = (model.joint_map(), &model.meta().skeleton);
    let h = scene.history[0].len();
    let last = scene.keyposes.last().unwrap().frame;
    let lands = |out: &Path| {
        for (c, name) in ["a", "b"].iter().enumerate() {
            let clip =
                duet_motion::bvh::read_file(out.join(format!("{name}.bvh")), &Default::default())
                    .unwrap();
            assert_eq!(
                clip.skeleton.len(),
                skeleton.len(),
                "{name}: the full skeleton"
            );
            assert_eq!(
                clip.frame_count(),
                h + last,
                "{name}: history and in-between"
            );
            for k in 0..scene.keyposes.len() {
                let frame = h - 1 + scene.keyposes[k].frame;
                let drawn = map.select(&clip.world_positions(frame));
                let key = scene.keypose_world(k, c);
                let wanted =
                    map.select(&skeleton.world_positions(&map.full_pose(skeleton, &key, false)));
                let worst = drawn
                    .iter()
                    .zip(&wanted)
                    .map(|(a, b)| a.distance(*b))
                    .fold(0f32, f32::max);
                assert!(
                    worst < 0.01,
                    "{name} keypose {k} at BVH frame {frame}: {worst} m off"
                );
            }
        }
    };
    lands(&out);
    // The editor's Prior share, as a flag: the network alone lands too, on other frames between.
    let alone = dir.join("alone");
    ok(&duet(&[
        "inbetween",
        "--scene",
        s(&path),
        "--prior-share",
        "0",
        "--out",
        s(&alone),
    ]));
    lands(&alone);
    let read = |p: std::path::PathBuf| std::fs::read_to_string(p).unwrap();
    assert_ne!(read(out.join("a.bvh")), read(alone.join("a.bvh")));
    let none = dir.join("none");
    for (extra, says) in [
        (vec!["--prior-share", "1.5"], "--prior-share is 1.5"),
        (
            vec![
                "--prior-share",
                "0.5",
                "--checkpoint",
                s(&repo_root().join("models/experiments/sparring-network.safetensors")),
            ],
            "is not blended with a linear prior",
        ),
    ] {
        let mut args = vec!["inbetween", "--scene", s(&path), "--out", s(&none)];
        args.extend(extra);
        let refused = duet(&args);
        assert_eq!(refused.status.code(), Some(1));
        let err = String::from_utf8_lossy(&refused.stderr);
        assert!(err.contains(says), "{err}");
    }
    // A scene for another skeleton is refused before anything is written.
    let mut other = scene.clone();
    other.joints[0] = "NotHips".into();
    let err = refused_scene(&dir, &other);
    assert!(err.contains("another skeleton"), "{err}");
    assert!(!dir.join("none").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `duet drawing` scores a checkpoint's validation in-betweens drawn from rotations and with
/// reaching limbs, and `--write` stores the better one (the salsa model's positions are better
/// than its rotations: reaching wins there).
#[test]
fn drawing_is_chosen_on_the_validation_takes_and_stored() {
    let Some(salsa) = dataset("cmu-salsa") else {
        return;
    };
    let dir = scratch("drawing");
    let copy = dir.join("salsa.safetensors");
    let (model, mut meta) =
        duet_nn::checkpoint::load(&repo_root().join("models/salsa.safetensors")).unwrap();
    meta.config.reach_limbs = false;
    duet_nn::checkpoint::save(&copy, &model, &meta).unwrap();
    std::fs::copy(
        repo_root().join("models/salsa.split.json"),
        dir.join("salsa.split.json"),
    )
    .unwrap();
    let reaches = |path: &Path| {
        duet_nn::checkpoint::load(path)
            .unwrap()
            .1
            .config
            .reach_limbs
    };
    let args = ["drawing", "--checkpoint", s(&copy), "--data", s(&salsa)];
    let text = ok(&duet(&args));
    assert!(text.contains("validation takes 01"), "{text}");
    let l2p = |label: &str| -> f64 {
        let line = text
            .lines()
            .find(|l| l.starts_with(&format!("L2P 30 / 50 {label}:")))
            .unwrap_or_else(|| panic!("no {label} line in {text}"));
        line.rsplit(':')
            .next()
            .unwrap()
            .split('/')
            .map(|v| v.trim().parse::<f64>().unwrap())
            .sum()
    };
    assert!(l2p("reaching limbs") < l2p("from rotations"), "{text}");
    assert!(text.contains("better: reaching limbs"), "{text}");
    assert!(!reaches(&copy), "written without --write");
    let written = ok(&duet(&[&args[..], &["--write"]].concat()));
    assert!(written.contains("wrote"), "{written}");
    assert!(reaches(&copy));
    // The weights are untouched.
    let tensors = |p: &Path| duet_nn::checkpoint::read(p).unwrap().1;
    let (before, after) = (
        tensors(&repo_root().join("models/salsa.safetensors")),
        tensors(&copy),
    );
    assert_eq!(before.len(), after.len());
    for (name, t) in &before {
        let diff = (t - &after[name])
            .unwrap()
            .abs()
            .unwrap()
            .max_all()
            .unwrap();
        assert_eq!(diff.to_scalar::<f32>().unwrap(), 0.0, "{name}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `duet scene` makes a scene from a salsa take on the salsa joints, which the salsa model
/// (refused by the default sparring scene) in-betweens through `duet inbetween --scene`; a take
/// it does not have or a start without history is refused with a message.
#[test]
fn a_scene_from_a_salsa_take_runs_the_salsa_model() {
    let Some(salsa) = dataset("cmu-salsa") else {
        return;
    };
    let dir = scratch("take-scene");
    let path = dir.join("salsa.json");
    let text = ok(&duet(&[
        "scene",
        "--data",
        s(&salsa),
        "--take",
        "04",
        "--start",
        "100",
        "--keys",
        "30,60",
        "--out",
        s(&path),
    ]));
    assert!(text.contains("2 keyposes from take 04"), "{text}");
    let scene = duet_engine::storage::load(&path).unwrap();
    let checkpoint = repo_root().join("models/salsa.safetensors");
    let model = duet_nn::infer::Inbetweener::load(&checkpoint).unwrap();
    assert_eq!(scene.joints, model.joint_map().names);
    assert_eq!(scene.history[0].len(), duet_engine::scene::MIN_HISTORY);
    let frames: Vec<usize> = scene.keyposes.iter().map(|k| k.frame).collect();
    assert_eq!(frames, [30, 60]);
    assert_eq!(scene.keyposes[1].label, "take 04 frame 159");
    let out = dir.join("out");
    ok(&duet(&[
        "inbetween",
        "--scene",
        s(&path),
        "--checkpoint",
        s(&checkpoint),
        "--out",
        s(&out),
    ]));
    let clip = duet_motion::bvh::read_file(out.join("a.bvh"), &Default::default()).unwrap();
    assert_eq!(clip.frame_count(), duet_engine::scene::MIN_HISTORY + 60);
    for (args, says) in [
        (["--take", "99", "--start", "100"], "no take '99'"),
        (
            ["--take", "04", "--start", "5"],
            "--start must be at least 20",
        ),
        (["--take", "04", "--keys", "60,30"], "in increasing frames"),
    ] {
        let mut all = vec!["scene", "--data", s(&salsa), "--out"];
        let refused_path = dir.join("refused.json");
        all.push(s(&refused_path));
        all.extend(args);
        let refused = duet(&all);
        let stderr = String::from_utf8_lossy(&refused.stderr).into_owned();
        assert!(
            !refused.status.success() && stderr.contains(says),
            "{stderr}"
        );
        assert!(!refused_path.exists());
    }
    let _ = std::fs::remove_dir_all(dir);
}

/// The hips handle on a turned keypose, as the editor applies it (the engine's posing on the
/// keypose as shown, handed back through `SceneEdit::SetPose`): `duet inbetween --scene` on the
/// scene before and after the drag puts both feet within a centimetre of each other at the
/// keypose's frame, and the hips where they were dragged.
#[test]
fn inbetween_a_scene_whose_turned_keypose_had_its_hips_dragged_keeps_the_feet() {
    use duet_engine::defaults::default_scene;
    use duet_engine::posing::{Chain, move_hips_with_feet_pinned};
    use duet_engine::scene::SceneEdit;
    let dir = scratch("hips-scene");
    let model = duet_nn::infer::Inbetweener::from_bytes(
        duet_engine::defaults::EMBEDDED_MODEL,
        Path::new("embedded"),
    )
    .unwrap();
    let map = model.joint_map();
    let mut scene = default_scene();
    scene.keyposes[1].edits[0] = duet_engine::RootEdit {
        translation: [0.0, 0.0],
        yaw_degrees: 90.0,
    };
    let turned = dir.join("turned.json");
    duet_engine::storage::save_atomic(&turned, &scene).unwrap();
    // The ankles: feet joints whose parent is not a foot joint.
    let legs: Vec<Chain> = map
        .parts
        .feet
        .iter()
        .copied()
        .filter(|&f| map.parents[f].is_none_or(|p| !map.parts.feet.contains(&p)))
        .map(|f| Chain::ending_at(&map.parents, f).unwrap())
        .collect();
    assert_eq!(legs.len(), 2);
    let shown = scene.keypose_world(1, 0);
    let delta = glam::Vec3::new(0.12, -0.04, 0.05);
    let posed = move_hips_with_feet_pinned(&shown, &map.parents, &legs, delta);
    scene
        .apply_edit(SceneEdit::SetPose {
            key: 1,
            character: 0,
            pose: posed,
        })
        .unwrap();
    let dragged = dir.join("dragged.json");
    duet_engine::storage::save_atomic(&dragged, &scene).unwrap();
    let positions = |path: &Path, name: &str| {
        let out = dir.join(name);
        ok(&duet(&["inbetween", "--scene", s(path), "--out", s(&out)]));
        let clip = duet_motion::bvh::read_file(out.join("a.bvh"), &Default::default()).unwrap();
        let frame = scene.history[0].len() - 1 + scene.keyposes[1].frame;
        (clip.world_positions(frame), clip.skeleton)
    };
    let (before, skeleton) = positions(&turned, "turned");
    let (after, _) = positions(&dragged, "dragged");
    let at = |name: &str| skeleton.find(name).unwrap();
    let hips = after[at("Hips")] - before[at("Hips")];
    assert!(
        hips.distance(delta) < 0.01,
        "the hips moved {hips}, {delta} was dragged"
    );
    for foot in ["LeftFoot", "RightFoot", "LeftToeBase", "RightToeBase"] {
        let d = after[at(foot)].distance(before[at(foot)]);
        assert!(d < 0.01, "{foot} moved {d} m at the keypose's frame");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A hand-to-hand contact over 60 frames, held in the exported BVH on every frame of its range
/// to within 1 cm; `--no-contacts` (the contact IK off) leaves the hands apart.
#[test]
fn inbetween_a_scene_holds_its_contact_in_the_bvh() {
    use duet_engine::defaults::default_scene;
    use duet_engine::scene::{SceneContact, SceneEdit};
    let dir = scratch("contact");
    let mut scene = default_scene();
    // One long segment, so that the contact's 60 frames keep clear of keyposes.
    scene.apply_edit(SceneEdit::Remove { key: 1 }).unwrap();
    let (first, last) = (60, 119);
    scene.contacts.push(SceneContact {
        character: 0,
        joint: "RightHand".into(),
        partner_joint: "LeftHand".into(),
        offset: [0.0, 0.0, 0.0],
        first,
        last,
    });
    scene.validate().unwrap();
    let path = dir.join("scene.json");
    duet_engine::storage::save_atomic(&path, &scene).unwrap();
    let h = scene.history[0].len();
    let apart = |out: &Path| -> Vec<f32> {
        let read = |name: &str| {
            duet_motion::bvh::read_file(out.join(format!("{name}.bvh")), &Default::default())
                .unwrap()
        };
        let (a, b) = (read("a"), read("b"));
        let hand = a.skeleton.find("RightHand").unwrap();
        let partner = b.skeleton.find("LeftHand").unwrap();
        (first..=last)
            .map(|f| {
                let frame = h - 1 + f;
                a.world_positions(frame)[hand].distance(b.world_positions(frame)[partner])
            })
            .collect()
    };
    let held = dir.join("held");
    ok(&duet(&[
        "inbetween",
        "--scene",
        s(&path),
        "--out",
        s(&held),
    ]));
    let distances = apart(&held);
    let worst = distances.iter().copied().fold(0f32, f32::max);
    assert!(
        worst < 0.01,
        "the hands part by {worst} m within the contact"
    );
    let free = dir.join("free");
    ok(&duet(&[
        "inbetween",
        "--scene",
        s(&path),
        "--no-contacts",
        "--out",
        s(&free),
    ]));
    let worst = apart(&free).into_iter().fold(0f32, f32::max);
    assert!(
        worst > 0.05,
        "without the contact IK the hands should be apart: {worst} m"
    );
    // A contact on a joint the scene does not have is refused, naming it.
    let mut bad = scene.clone();
    bad.contacts[0].partner_joint = "LeftPaw".into();
    let err = refused_scene(&dir, &bad);
    assert!(
        err.contains("contact 0") && err.contains("LeftPaw"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `duet inbetween --scene` on `scene` written (unchecked) into `dir`: it must fail, writing
/// nothing; its error message.
fn refused_scene(dir: &Path, scene: &duet_engine::SceneDoc) -> String {
    let path = dir.join("refused.json");
    std::fs::write(&path, serde_json::to_string(scene).unwrap()).unwrap();
    let none = dir.join("none");
    let out = duet(&["inbetween", "--scene", s(&path), "--out", s(&none)]);
    assert!(!out.status.success());
    assert!(!none.exists());
    String::from_utf8_lossy(&out.stderr).into_owned()
}
