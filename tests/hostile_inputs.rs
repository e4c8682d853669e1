//! Property tests of the loaders against hostile input: random and mutated checkpoints (their
//! header JSON, their metadata values, their tensor bytes) and scenes are fed to their loaders
//! and, where they load, to one in-betweening step; BVH files nested thousands deep or declaring
//! huge sizes go to the BVH reader. Nothing may panic, abort or allocate past a stated cap.
//!
//! The cap is enforced by the kernel: each property runs in a child process (this test binary
//! again) whose address space `prlimit` limits to [`ADDRESS_SPACE_CAP`], so an allocation that
//! a forged size asks for fails there and the child dies, which fails the test. Cases are drawn
//! from a fixed seed with the project's generator, so a failure replays exactly; each property
//! states its number of cases.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a test fails loudly by design

use std::path::Path;
use std::process::Command;

use duet_motion::bvh;
use duet_nn::checkpoint;
use duet_nn::infer::Inbetweener;
use duet_tests::{SplitMix64, repo_root, under_ci};
use serde_json::Value;

/// The address space a property's process may use: the test binary and its threads need a few
/// hundred megabytes; a forged checkpoint that declares `hidden: 200000` would ask for 160 GB.
const ADDRESS_SPACE_CAP: u64 = 3 << 30;
const CHILD: &str = "DUET_HOSTILE_CHILD";

/// Runs `property` in a child process under the address-space cap (or, where `prlimit` is
/// missing outside CI, in this process without it).
fn capped(name: &str, property: impl FnOnce()) {
    if std::env::var_os(CHILD).is_some() {
        property();
        return;
    }
    let prlimit = Command::new("prlimit").arg("--version").output();
    if prlimit.is_err() {
        assert!(!under_ci(), "prlimit (util-linux) is required under CI");
        eprintln!("prlimit is missing: running {name} without the address-space cap");
        property();
        return;
    }
    let out = Command::new("prlimit")
        .arg(format!("--as={ADDRESS_SPACE_CAP}"))
        .arg("--")
        .arg(std::env::current_exe().unwrap())
        .args(["--exact", name, "--nocapture", "--test-threads=1"])
        .env(CHILD, "1")
        .env("MALLOC_ARENA_MAX", "2")
        .env("RAYON_NUM_THREADS", "1")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    println!("{stdout}");
    assert!(
        out.status.success() && stdout.contains("1 passed"),
        "{name} failed under a {ADDRESS_SPACE_CAP}-byte address space ({}):\n{stdout}\n{stderr}",
        out.status
    );
}

fn sparring_bytes() -> Vec<u8> {
    std::fs::read(repo_root().join("models/sparring.safetensors")).unwrap()
}

/// A safetensors file's header JSON and the offset its data starts at.
fn split_header(bytes: &[u8]) -> (Value, usize) {
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    (serde_json::from_slice(&bytes[8..8 + n]).unwrap(), 8 + n)
}

fn join_header(header: &Value, data: &[u8]) -> Vec<u8> {
    let json = serde_json::to_vec(header).unwrap();
    let mut out = (json.len() as u64).to_le_bytes().to_vec();
    out.extend_from_slice(&json);
    out.extend_from_slice(data);
    out
}

/// A value a forged or broken file might hold where a number or a list belongs.
fn hostile_value(rng: &mut SplitMix64) -> Value {
    match rng.below(12) {
        0 => Value::from(0),
        1 => Value::from(1),
        2 => Value::from(-1),
        3 => Value::from(200_000),
        4 => Value::from(u64::MAX),
        5 => Value::from(1e30),
        6 => Value::from(2_147_483_648u64),
        7 => Value::Null,
        8 => Value::from("x"),
        9 => Value::Array(vec![]),
        10 => Value::Array(vec![Value::from(100_000); 3]),
        _ => Value::from(rng.below(100)),
    }
}

/// Replaces one value somewhere inside `v` (depth-first, at a random point).
fn mutate_json(v: &mut Value, rng: &mut SplitMix64) {
    match v {
        Value::Object(map) if !map.is_empty() => {
            let keys: Vec<String> = map.keys().cloned().collect();
            let key = &keys[rng.below(keys.len())];
            match rng.below(5) {
                0 => {
                    map.remove(key);
                }
                1 => {
                    map.insert(key.clone(), hostile_value(rng));
                }
                _ => mutate_json(map.get_mut(key).unwrap(), rng),
            }
        }
        Value::Array(items) if !items.is_empty() => {
            let i = rng.below(items.len());
            match rng.below(5) {
                0 => {
                    items.remove(i);
                }
                1 => items[i] = hostile_value(rng),
                2 => {
                    let copy = items[i].clone();
                    items.push(copy);
                }
                _ => mutate_json(&mut items[i], rng),
            }
        }
        _ => *v = hostile_value(rng),
    }
}

/// Loads a checkpoint from bytes and, when it loads, runs one step on inputs of its own size.
fn load_and_step(bytes: &[u8]) -> &'static str {
    let path = Path::new("<mutated>");
    let Ok(model) = Inbetweener::from_bytes(bytes, path) else {
        return "refused";
    };
    let joints = model.meta().joint_map.len();
    let rest = model.meta().skeleton.rest_pose();
    let all = duet_motion::features::pose_features(
        &model.meta().skeleton,
        &rest,
        &duet_motion::Transform::IDENTITY,
    );
    let frame: Vec<_> = model
        .meta()
        .joint_map
        .indices
        .iter()
        .map(|&i| all[i])
        .collect();
    assert_eq!(frame.len(), joints);
    let context = model.model().config.context;
    let history = vec![frame.clone(); context];
    match model.step([&history, &history], [&frame, &frame], 29, None) {
        Ok(_) => "stepped",
        Err(_) => "step refused",
    }
}

#[test]
fn mutated_checkpoints_never_panic_nor_allocate_past_the_cap() {
    capped(
        "mutated_checkpoints_never_panic_nor_allocate_past_the_cap",
        || {
            const CASES: usize = 300;
            let bytes = sparring_bytes();
            let (header, data_at) = split_header(&bytes);
            let mut rng = SplitMix64::new(41);
            let mut outcomes = std::collections::BTreeMap::<String, usize>::new();
            for case in 0..CASES {
                let mutated = match case % 3 {
                    // A metadata value: the model config, joint map, skeleton or statistics,
                    // each a JSON string inside the header.
                    0 => {
                        let mut header = header.clone();
                        let meta = header["__metadata__"].as_object_mut().unwrap();
                        let keys: Vec<String> = meta.keys().cloned().collect();
                        let key = keys[rng.below(keys.len())].clone();
                        let mut value: Value =
                            serde_json::from_str(meta[&key].as_str().unwrap()).unwrap_or_default();
                        for _ in 0..1 + rng.below(3) {
                            mutate_json(&mut value, &mut rng);
                        }
                        meta.insert(key, Value::from(value.to_string()));
                        join_header(&header, &bytes[data_at..])
                    }
                    // The header JSON itself: tensor shapes, dtypes, offsets.
                    1 => {
                        let mut header = header.clone();
                        for _ in 0..1 + rng.below(2) {
                            mutate_json(&mut header, &mut rng);
                        }
                        join_header(&header, &bytes[data_at..])
                    }
                    // Tensor bytes: random bytes written over the weights (NaN, infinities).
                    _ => {
                        let mut b = bytes.clone();
                        for _ in 0..1 + rng.below(64) {
                            let at = data_at + rng.below(b.len() - data_at);
                            b[at] = rng.next_u64() as u8;
                        }
                        if rng.below(4) == 0 {
                            let cut = data_at + rng.below(b.len() - data_at);
                            b.truncate(cut);
                        }
                        b
                    }
                };
                *outcomes.entry(load_and_step(&mutated).into()).or_default() += 1;
            }
            println!("{CASES} mutated checkpoints: {outcomes:?}");
            // The mutations reach both sides: some files still load and step, others are refused.
            assert!(outcomes.get("refused").copied().unwrap_or(0) > CASES / 10);
            assert!(outcomes.get("stepped").copied().unwrap_or(0) > CASES / 10);
        },
    );
}

#[test]
fn forged_checkpoint_sizes_are_refused_before_they_are_allocated() {
    capped(
        "forged_checkpoint_sizes_are_refused_before_they_are_allocated",
        || {
            let bytes = sparring_bytes();
            let (mut header, data_at) = split_header(&bytes);
            let meta = header["__metadata__"].as_object_mut().unwrap();
            let mut config: Value =
                serde_json::from_str(meta["duet.config"].as_str().unwrap()).unwrap();
            config["hidden"] = Value::from(200_000);
            meta.insert("duet.config".into(), Value::from(config.to_string()));
            let forged = join_header(&header, &bytes[data_at..]);
            let err = checkpoint::load_bytes(&forged, Path::new("forged.safetensors")).unwrap_err();
            assert!(err.to_string().contains("hidden is 200000"), "{err}");
            // A joint map indexing past its skeleton.
            let (mut header, _) = split_header(&bytes);
            let meta = header["__metadata__"].as_object_mut().unwrap();
            let mut map: Value =
                serde_json::from_str(meta["duet.joint_map"].as_str().unwrap()).unwrap();
            map["indices"][3] = Value::from(100_000);
            meta.insert("duet.joint_map".into(), Value::from(map.to_string()));
            let forged = join_header(&header, &bytes[data_at..]);
            let err = checkpoint::load_bytes(&forged, Path::new("forged.safetensors")).unwrap_err();
            assert!(err.to_string().contains("joint map"), "{err}");
        },
    );
}

#[test]
fn mutated_scenes_never_panic_and_what_loads_inbetweens() {
    capped(
        "mutated_scenes_never_panic_and_what_loads_inbetweens",
        || {
            use duet_engine::storage;
            use duet_engine::worker::Request;
            const CASES: usize = 600;
            let model = Inbetweener::from_bytes(
                duet_engine::defaults::EMBEDDED_MODEL,
                Path::new("<embedded>"),
            )
            .unwrap();
            let scene = duet_engine::defaults::default_scene();
            let original: Value = serde_json::to_value(&scene).unwrap();
            let mut rng = SplitMix64::new(43);
            let mut outcomes = std::collections::BTreeMap::<&str, usize>::new();
            for _ in 0..CASES {
                let mut value = original.clone();
                for _ in 0..1 + rng.below(3) {
                    mutate_json(&mut value, &mut rng);
                }
                let text = value.to_string();
                let outcome = match storage::parse(&text, Path::new("<mutated scene>")) {
                    Err(_) => "refused",
                    Ok(scene) => {
                        let request = Request::from_scene(&scene, 1, true, None);
                        let fits = scene.joints == model.meta().joint_map.names;
                        match request.keys.first() {
                            Some((key, gap)) if fits => {
                                let history = &request.history;
                                match model.step(
                                    [&history[0], &history[1]],
                                    [&key[0], &key[1]],
                                    gap.saturating_sub(1),
                                    None,
                                ) {
                                    Ok(_) => "stepped",
                                    Err(_) => "step refused",
                                }
                            }
                            _ => "loaded",
                        }
                    }
                };
                *outcomes.entry(outcome).or_default() += 1;
            }
            println!("{CASES} mutated scenes: {outcomes:?}");
            assert!(outcomes.get("refused").copied().unwrap_or(0) > CASES / 10);
            // Most mutations hit a field validation checks (the format, the frame rate, the
            // joint counts), so few scenes load; enough must to exercise the in-between.
            assert!(outcomes.get("stepped").copied().unwrap_or(0) >= CASES / 100);
        },
    );
}

/// A BVH skeleton of `depth` joints, each the child of the one before.
fn chain_bvh(depth: usize) -> String {
    let mut text = String::from(
        "HIERARCHY\nROOT j0\n{\nOFFSET 0 0 0\nCHANNELS 3 Xrotation Yrotation Zrotation\n",
    );
    for i in 1..depth {
        text.push_str(&format!(
            "JOINT j{i}\n{{\nOFFSET 0 1 0\nCHANNELS 3 Xrotation Yrotation Zrotation\n"
        ));
    }
    text.push_str(&"}\n".repeat(depth));
    text.push_str(&format!(
        "MOTION\nFrames: 1\nFrame Time: 0.0333\n{}\n",
        "0 ".repeat(3 * depth)
    ));
    text
}

#[test]
fn deep_and_huge_bvh_files_are_refused_not_allocated() {
    capped("deep_and_huge_bvh_files_are_refused_not_allocated", || {
        use duet_motion::budget::{MAX_DEPTH, MAX_JOINTS};
        // Within the budget a chain parses; past it (and far past it: a stack overflow before
        // the limit) it is refused with a message naming the limit.
        assert_eq!(
            bvh::parse(&chain_bvh(MAX_DEPTH)).unwrap().skeleton.len(),
            MAX_DEPTH
        );
        for depth in [MAX_DEPTH + 1, 100_000] {
            let err = bvh::parse(&chain_bvh(depth)).unwrap_err();
            assert!(err.to_string().contains("nesting depth"), "{depth}: {err}");
        }
        // Many joints side by side: the joint count limit.
        let mut flat = String::from("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 0\n");
        for i in 0..MAX_JOINTS + 5 {
            flat.push_str(&format!("JOINT j{i}\n{{\nOFFSET 0 1 0\nCHANNELS 0\n}}\n"));
        }
        flat.push_str("}\nMOTION\nFrames: 1\nFrame Time: 0.0333\n\n");
        let err = bvh::parse(&flat).unwrap_err();
        assert!(err.to_string().contains("joint count"), "{err}");
        // A forged frame count is found out against the text, not allocated.
        let huge = chain_bvh(3).replace("Frames: 1", "Frames: 18446744073709551615");
        assert!(bvh::parse(&huge).is_err());
        // A legal file whose frame time of 10 s resampled to 1000 fps would be 10^4 times
        // longer: refused before the resampled frames are allocated.
        let mut slow = chain_bvh(3).replace("Frame Time: 0.0333", "Frame Time: 10");
        slow = slow.replace("Frames: 1\n", "Frames: 200\n");
        let line = format!("{}\n", "0 ".repeat(9));
        slow.push_str(&line.repeat(199));
        let options = bvh::LoadOptions {
            fps: Some(1000.0),
            ..bvh::LoadOptions::default()
        };
        let clip = bvh::from_str(&slow, &bvh::LoadOptions::default()).unwrap();
        assert!(clip.resampled_len(1000.0) > duet_motion::budget::MAX_FRAMES);
        let err = bvh::from_str(&slow, &options).unwrap_err();
        assert!(err.to_string().contains("at most"), "{err}");
    });
}
