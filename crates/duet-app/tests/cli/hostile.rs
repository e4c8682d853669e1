//! Hostile input to every subcommand, one case per class of `docs/RELIABILITY.md`: each ends in
//! exit code 1 with a message that names the limit or the file, and no file a user owns is
//! changed. (Exit code 2 is clap's own refusal of a malformed flag.)

use std::path::{Path, PathBuf};

use super::duet;

struct Dir(PathBuf);

impl Dir {
    fn new(name: &str) -> Self {
        let d = std::env::temp_dir().join(format!("duet-hostile-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        Self(d)
    }

    fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }

    fn s(&self, name: &str) -> String {
        self.path(name).to_str().unwrap().to_owned()
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Runs duet and expects a refusal (exit code 1) whose message contains `needle` once.
fn refused(args: &[&str], needle: &str) -> String {
    let out = capped(args);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
    assert!(stderr.starts_with("error: "), "{args:?}: {stderr}");
    assert_eq!(
        stderr.matches(needle).count(),
        1,
        "{args:?}: expected '{needle}' once in {stderr}"
    );
    assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    stderr
}

/// The address space a refused command may use (what `tests/hostile_inputs.rs` gives its
/// properties, with room for the binary's threads): an input that makes duet allocate what it
/// declares (a 10 GB label, 300 times a take's frames) dies here instead of being refused.
const ADDRESS_SPACE_CAP: u64 = 3 << 30;

/// `duet args` under [`ADDRESS_SPACE_CAP`] by `prlimit`; the commands that open a graphics
/// adapter (render, bench, edit: the driver maps more than the cap) and machines without
/// `prlimit` (outside CI) run uncapped.
fn capped(args: &[&str]) -> std::process::Output {
    let graphics = matches!(args.first(), Some(&("render" | "bench" | "edit")));
    let prlimit = std::process::Command::new("prlimit")
        .arg("--version")
        .output()
        .is_ok();
    if graphics || !prlimit {
        assert!(
            graphics || !duet_tests::under_ci(),
            "prlimit is required under CI"
        );
        return duet(args);
    }
    std::process::Command::new("prlimit")
        .arg(format!("--as={ADDRESS_SPACE_CAP}"))
        .arg("--")
        .arg(env!("CARGO_BIN_EXE_duet"))
        .args(args)
        .env("MALLOC_ARENA_MAX", "2")
        .env("RAYON_NUM_THREADS", "1")
        .output()
        .expect("prlimit runs duet")
}

/// Writes a sparring set of `seconds` in bouts of `bout_seconds` into `dir` with `duet synth`.
fn synth(dir: &Path, seconds: u32, bout_seconds: u32) {
    let out = duet(&[
        "synth",
        "--out",
        dir.to_str().unwrap(),
        "--seconds",
        &seconds.to_string(),
        "--bout-seconds",
        &bout_seconds.to_string(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn bvh_fixture() -> PathBuf {
    duet_tests::repo_root().join("assets/fixtures/two_bones.bvh")
}

fn checkpoint() -> String {
    duet_tests::repo_root()
        .join("models/salsa.safetensors")
        .to_str()
        .unwrap()
        .to_owned()
}

fn bytes(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap()
}

/// The names in a folder, sorted, hidden ones (a temporary file left behind) included.
fn entries(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn readers_refuse_devices_and_sizes_past_the_budget() {
    refused(&["inspect", "/dev/zero"], "/dev/zero is not a regular file");
    let d = Dir::new("readers");
    refused(
        &["convert", "/dev/urandom", &d.s("never.bvh")],
        "not a regular file",
    );
    let written = entries(&d.0);
    assert!(written.is_empty(), "convert wrote {written:?}");
    refused(&["bench", "--editor", "--width", "0"], "--width is 0");
    refused(
        &[
            "bench",
            "--checkpoint",
            &checkpoint(),
            "--chunks",
            "1000000000000",
        ],
        "--chunks is 1000000000000; it must be from 1 to 1000000",
    );
    refused(
        &[
            "render", "--motion", "a.bvh", "b.bvh", "--out", "x.gif", "--width", "8192",
            "--height", "8192",
        ],
        "at most 33554432 are allowed",
    );
    refused(
        &[
            "eval",
            "--data",
            &d.s("none"),
            "--checkpoint",
            &checkpoint(),
            "--stride",
            "0",
        ],
        "--stride is 0",
    );
    // Accepted in silence before: no condition for diversity printed a diversity of nothing.
    refused(
        &[
            "eval",
            "--data",
            &d.s("none"),
            "--checkpoint",
            &checkpoint(),
            "--diversity-conditions",
            "0",
        ],
        "--diversity-conditions is 0; it must be from 1 to 10000",
    );
    // A reach threshold that is not a distance: NaN and infinity reached nothing or
    // everything, 0 and below nothing.
    for threshold in ["NaN", "inf", "-1", "0"] {
        refused(
            &[
                "inbetween",
                "--scene",
                &d.s("scene.json"),
                "--out",
                &d.s("out"),
                &format!("--threshold={threshold}"),
            ],
            &format!("--threshold is {threshold}; it must be from 0.0001 to 10"),
        );
    }
    assert!(!d.path("out").exists());
    // A file where a folder is written: told so before any work, not "File exists" after it.
    let file = d.path("a-file");
    std::fs::write(&file, b"keep").unwrap();
    refused(
        &[
            "inbetween",
            "--scene",
            &d.s("scene.json"),
            "--out",
            file.to_str().unwrap(),
        ],
        "a-file is a file; it must be a folder (new or existing) to write into",
    );
    for flag in ["--plot", "--cache"] {
        refused(
            &[
                "eval",
                "--data",
                &d.s("none"),
                "--checkpoint",
                &checkpoint(),
                flag,
                file.to_str().unwrap(),
            ],
            &format!("{flag} {} is a file; it must be a folder", file.display()),
        );
    }
    assert_eq!(bytes(&file), b"keep");
}

/// `duet blend` refuses a share, rank or penalty out of range before it reads anything: a NaN
/// penalty used to fit a map of NaNs and write it as a model.
#[test]
fn blend_refuses_flags_out_of_range() {
    let d = Dir::new("blend-flags");
    let out = d.s("blended.safetensors");
    let data = d.s("none");
    let ckpt = checkpoint();
    let blend = |extra: &[&str], needle: &str| {
        let mut args = vec![
            "blend",
            "--checkpoint",
            &ckpt,
            "--data",
            &data,
            "--out",
            &out,
        ];
        args.extend_from_slice(extra);
        refused(&args, needle);
    };
    blend(&["--weight", "0"], "--weight 0 is not in (0, 1]");
    blend(&["--weight", "NaN"], "--weight NaN is not in (0, 1]");
    blend(&["--rank", "0"], "--rank is 0; it must be from 1 to 512");
    blend(
        &["--rank", "1024"],
        "--rank is 1024; it must be from 1 to 512",
    );
    blend(
        &["--penalty", "NaN"],
        "--penalty is NaN; it must be from 0 to 1000000",
    );
    blend(
        &["--penalty", "inf"],
        "--penalty is inf; it must be from 0 to 1000000",
    );
    blend(
        &["--penalty=-1"],
        "--penalty is -1; it must be from 0 to 1000000",
    );
    assert!(!d.path("blended.safetensors").exists());
}

#[test]
fn nothing_a_user_owns_is_overwritten() {
    let d = Dir::new("owned");
    let input = d.path("walk.bvh");
    std::fs::copy(bvh_fixture(), &input).unwrap();
    let before = bytes(&input);
    let input_s = input.to_str().unwrap();

    // convert X X
    refused(&["convert", input_s, input_s], "is also an input");
    assert_eq!(bytes(&input), before);
    // An output that exists and is of another kind: a checkpoint named .bvh, a BVH named .csv.
    let model = d.path("model.bvh");
    std::fs::copy(
        duet_tests::repo_root().join("models/salsa.safetensors"),
        &model,
    )
    .unwrap();
    let model_bytes = bytes(&model);
    refused(
        &["convert", input_s, model.to_str().unwrap()],
        "is not a BVH file",
    );
    assert_eq!(bytes(&model), model_bytes);
    // A trained checkpoint is not started over without --resume or --force.
    let trained = d.path("trained.safetensors");
    std::fs::copy(
        duet_tests::repo_root().join("models/salsa.safetensors"),
        &trained,
    )
    .unwrap();
    refused(
        &[
            "train",
            "--data",
            &d.s("none"),
            "--out",
            trained.to_str().unwrap(),
        ],
        "pass --resume to continue its run or --force",
    );
    assert_eq!(bytes(&trained), model_bytes);
    // A BVH given as the training log: refused before anything is written, the checkpoint,
    // its split and any temporary file included (in a folder of its own, to see that).
    let csv = Dir::new("csv");
    let log = csv.path("walk.bvh");
    std::fs::copy(bvh_fixture(), &log).unwrap();
    refused(
        &[
            "train",
            "--data",
            &csv.s("none"),
            "--out",
            &csv.s("new.safetensors"),
            "--csv",
            log.to_str().unwrap(),
        ],
        "is not a CSV file",
    );
    assert_eq!(bytes(&log), before);
    assert!(
        !csv.path("new.safetensors").exists(),
        "a checkpoint was written"
    );
    assert_eq!(entries(&csv.0), ["walk.bvh"], "train wrote something");
    // render onto its own input; mannequin onto a BVH.
    refused(
        &["render", "--motion", input_s, input_s, "--out", input_s],
        "PNG frames go to a folder",
    );
    assert_eq!(bytes(&input), before);
    let gif = d.path("walk.gif");
    std::fs::copy(&input, &gif).unwrap();
    refused(
        &[
            "render",
            "--motion",
            input_s,
            input_s,
            "--out",
            gif.to_str().unwrap(),
        ],
        "is not a GIF",
    );
    assert_eq!(bytes(&gif), before);
    let glb = d.path("walk.glb");
    std::fs::copy(&input, &glb).unwrap();
    refused(
        &[
            "mannequin",
            "--skeleton",
            "mixamo",
            "--out",
            glb.to_str().unwrap(),
        ],
        "is not a glTF binary",
    );
    assert_eq!(bytes(&glb), before);
    // A still that cannot be written (its folder does not exist) used to leave the GLB behind
    // after exit 1: now neither is written.
    let fresh = d.path("fresh.glb");
    refused(
        &[
            "mannequin",
            "--skeleton",
            "mixamo",
            "--out",
            fresh.to_str().unwrap(),
            "--still",
            d.path("no-such-folder/still.png").to_str().unwrap(),
        ],
        "still.png",
    );
    assert!(!fresh.exists(), "the GLB was left behind");
    // synth into a folder that holds another data set: no manifest is added.
    let data = Dir::new("dataset");
    std::fs::copy(bvh_fixture(), data.path("60_01.bvh")).unwrap();
    refused(
        &["synth", "--out", data.0.to_str().unwrap(), "--seconds", "2"],
        "is not an earlier sparring set",
    );
    assert!(!data.path("manifest.json").exists());
    let names: Vec<_> = std::fs::read_dir(&data.0).unwrap().collect();
    assert_eq!(names.len(), 1);
}

#[test]
fn nonsense_is_refused_not_run() {
    let d = Dir::new("nonsense");
    let data = d.path("bouts");
    synth(&data, 20, 4);
    let data_s = data.to_str().unwrap();
    let out_s = d.s("m.safetensors");
    refused(
        &["train", "--data", data_s, "--out", &out_s, "--steps", "0"],
        "steps is 0",
    );
    // An empty --skeleton was told "cannot load : cannot read :".
    refused(
        &["mannequin", "--skeleton", "", "--out", &d.s("m.glb")],
        "--skeleton is empty: give `mixamo` or a BVH file",
    );
    for (config, needle) in [
        (r#"{"trian": {"steps": 3}}"#, "unknown field `trian`"),
        (
            r#"{"train": {"batch": 100000}}"#,
            "batch is 100000; it must be from 1 to 1024",
        ),
        (r#"{"model": {"context": 0}}"#, "context is 0"),
        // Checked before anything is sized from them: these aborted on a 160 GB allocation
        // and were blamed on the random-number generator.
        (
            r#"{"model": {"hidden": 200000}}"#,
            "config.json is out of range: hidden is 200000; it must be from 1 to 2048",
        ),
        (
            r#"{"model": {"hidden": 0}}"#,
            "config.json is out of range: hidden is 0; it must be from 1 to 2048",
        ),
        (r#"{"model": {"latent": 0}}"#, "latent is 0"),
        (r#"{"model": {"hiden": 8}}"#, "no field 'hiden'"),
        (r#"{"train": {"learning_rate": -1}}"#, "learning_rate is -1"),
    ] {
        let path = d.path("config.json");
        std::fs::write(&path, config).unwrap();
        refused(
            &[
                "train",
                "--data",
                data_s,
                "--out",
                &out_s,
                "--config",
                path.to_str().unwrap(),
            ],
            needle,
        );
    }
    assert!(!d.path("m.safetensors").exists(), "nothing was trained");
    // --resume with no run to resume started afresh in silence.
    refused(
        &[
            "train", "--data", data_s, "--out", &out_s, "--resume", "--steps", "1",
        ],
        "--resume: there is no run to resume",
    );
    assert!(!d.path("m.safetensors").exists() && !d.path("m.split.json").exists());
    // A length past the budget was told "must be a positive, finite number (got 1000000)".
    refused(
        &["synth", "--out", &d.s("never"), "--seconds", "1e6"],
        "seconds is 1000000 s; it must be from 1 to 33333 s (a bout is at least 1 s; the budget allows 1000000 frames at 30 fps)",
    );
    assert!(!d.path("never").exists());
    let input = bvh_fixture();
    refused(
        &[
            "convert",
            input.to_str().unwrap(),
            &d.s("o.bvh"),
            "--fps",
            "1e-30",
        ],
        "frame rate",
    );
    assert!(!d.path("o.bvh").exists());
}

#[test]
fn each_cause_is_said_once() {
    let d = Dir::new("messages");
    let missing = d.s("missing.bvh");
    let stderr = refused(
        &["convert", &missing, &d.s("o.bvh")],
        "No such file or directory",
    );
    assert_eq!(
        stderr.matches("No such file or directory").count(),
        1,
        "{stderr}"
    );
    // A BVH that cannot be written was told "cannot write X: cannot read X".
    let out = d.path("no-such-folder").join("o.bvh");
    let stderr = refused(
        &[
            "convert",
            bvh_fixture().to_str().unwrap(),
            out.to_str().unwrap(),
        ],
        &format!("cannot write {}: No such file or directory", out.display()),
    );
    assert!(!stderr.contains("cannot read"), "{stderr}");
    // A checkpoint that cannot be written is a write failure, said before training starts.
    let out = d.path("no-such-folder").join("m.safetensors");
    let stderr = refused(
        &[
            "train",
            "--data",
            &d.s("none"),
            "--out",
            out.to_str().unwrap(),
        ],
        "cannot write",
    );
    assert!(stderr.contains("m.safetensors"), "{stderr}");
}

/// A BVH whose frame time says 10 s is refused before it is resampled, by the data set (it made
/// `duet train` pass 6 GB in 14 s: 300 frames of every frame at 30 fps) and by convert.
#[test]
fn a_frame_time_that_would_multiply_the_frames_is_refused_before_resampling() {
    let d = Dir::new("frame-time");
    let data = d.path("slow");
    synth(&data, 8, 4);
    let slow = |path: &Path| {
        let text = std::fs::read_to_string(path).unwrap();
        let text: Vec<String> = text
            .lines()
            .map(|l| {
                if l.starts_with("Frame Time:") {
                    "Frame Time: 10".to_owned()
                } else {
                    l.to_owned()
                }
            })
            .collect();
        std::fs::write(path, text.join("\n") + "\n").unwrap();
    };
    for entry in std::fs::read_dir(&data).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "bvh") {
            slow(&path);
        }
    }
    let model = d.s("m.safetensors");
    refused(
        &[
            "train",
            "--data",
            data.to_str().unwrap(),
            "--out",
            &model,
            "--steps",
            "1",
        ],
        "000_a.bvh: resampling 0.1 fps to 30 fps: the frames made of each source frame is 298, at most 16 is allowed",
    );
    assert!(!d.path("m.safetensors").exists());
    assert!(!d.path("m.split.json").exists());
    let bvh = d.path("slow.bvh");
    std::fs::copy(bvh_fixture(), &bvh).unwrap();
    slow(&bvh);
    refused(
        &[
            "convert",
            bvh.to_str().unwrap(),
            &d.s("o.bvh"),
            "--fps",
            "30",
        ],
        "at most 16 is allowed",
    );
    assert!(!d.path("o.bvh").exists());
}

/// A training run that fails after it made its split (takes too short for a window) leaves no
/// split behind; a split the user gave stays as it was.
#[test]
fn a_failing_train_leaves_no_split_behind() {
    let d = Dir::new("failing-train");
    let data = d.path("short");
    synth(&data, 3, 1);
    let data_s = data.to_str().unwrap();
    let model = d.s("m.safetensors");
    refused(
        &["train", "--data", data_s, "--out", &model, "--steps", "1"],
        "too short for a 50-frame window",
    );
    assert_eq!(entries(&d.0), ["short"], "the failed run left files behind");
    // A split the user keeps is not theirs to lose.
    let own = d.path("own.split.json");
    std::fs::write(
        &own,
        "{\"seed\": 1, \"train\": [], \"validation\": [], \"test\": []}",
    )
    .unwrap();
    let before = bytes(&own);
    let out = duet(&[
        "train",
        "--data",
        data_s,
        "--out",
        &model,
        "--steps",
        "1",
        "--split",
        own.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert_eq!(bytes(&own), before, "the user's split changed");
}

/// Scenes with finite but absurd values, and fields no format version has, are refused by the
/// real binary with the limit named, and nothing is written.
#[test]
fn absurd_scenes_are_refused_with_the_limit_named() {
    use serde_json::json;
    let d = Dir::new("absurd-scenes");
    let scene = serde_json::to_value(duet_engine::defaults::default_scene()).unwrap();
    let head = |v: &mut serde_json::Value| {
        let y = v["keyposes"][1]["poses"][0][5][1].as_f64().unwrap();
        v["keyposes"][1]["poses"][0][5][1] = json!(y + 50.0);
    };
    type Change = Box<dyn Fn(&mut serde_json::Value)>;
    let cases: [(Change, &str); 4] = [
        (
            Box::new(|v| v["keyposes"][0]["edits"][0]["yaw_degrees"] = json!(1e30)),
            "the yaw of keypose 0, character 0 is 1000000000000000000000000000000 degrees; at most 1000000 either way is allowed",
        ),
        (Box::new(head), "keypose 1 of character 0 has joint 5"),
        (
            Box::new(|v| v["keyposes"][0]["label"] = json!("x".repeat(2000))),
            "the label of keypose 0 has 2000 characters; at most 1000 are allowed",
        ),
        (
            Box::new(|v| v["keyposes"][0]["tempo"] = json!(1)),
            "unknown field `tempo`",
        ),
    ];
    for (i, (change, needle)) in cases.iter().enumerate() {
        let mut value = scene.clone();
        change(&mut value);
        let path = d.path(&format!("scene{i}.json"));
        std::fs::write(&path, value.to_string()).unwrap();
        refused(
            &[
                "inbetween",
                "--scene",
                path.to_str().unwrap(),
                "--out",
                &d.s("out"),
            ],
            needle,
        );
    }
    assert!(!d.path("out").exists());
}

/// `duet render` of bout 000 of the bouts in `data` to `out` at `size`, on the Vulkan backend.
fn render_command(
    data: &Path,
    out: &Path,
    [width, height]: [u32; 2],
    extra: &[&str],
) -> std::process::Command {
    let mut command = std::process::Command::new(env!("CARGO_BIN_EXE_duet"));
    command
        .arg("render")
        .arg("--motion")
        .arg(data.join("000_a.bvh"))
        .arg(data.join("000_b.bvh"))
        .arg("--out")
        .arg(out)
        .args([
            "--width",
            &width.to_string(),
            "--height",
            &height.to_string(),
        ])
        .args(extra)
        .env("WGPU_BACKEND", "vulkan");
    command
}

/// Ctrl-C during a render: a real SIGINT to a real `duet render` writing a GIF, and an MP4
/// through ffmpeg, over an older one. The process runs no destructors on a signal, so the hidden
/// temporary file the video was being written to stayed beside the old output (602 KB for a
/// GIF; for an MP4 only the temporary file); now the old file is all that is left, unchanged.
#[test]
fn ctrl_c_during_a_render_leaves_no_temporary_file() {
    // An older output of each kind, as the output check recognises them.
    ctrl_c_during_a_render("old.gif", b"GIF89a an older render");
    let ffmpeg = std::process::Command::new("ffmpeg")
        .arg("-version")
        .output()
        .is_ok_and(|o| o.status.success());
    if ffmpeg {
        ctrl_c_during_a_render("old.mp4", b"\0\0\0\x18ftypisom an older render");
    } else {
        assert!(!duet_tests::under_ci(), "ffmpeg is required under CI");
        eprintln!("SKIPPED: the MP4 case needs ffmpeg");
    }
}

fn ctrl_c_during_a_render(name: &str, old: &[u8]) {
    use std::process::{Command, Stdio};
    use std::time::{Duration, Instant};
    let d = Dir::new("ctrl-c");
    let data = d.path("bouts");
    // 1800 frames: long enough to be stopped midway on a fast GPU too.
    synth(&data, 60, 60);
    let out = d.path(name);
    std::fs::write(&out, old).unwrap();
    let mut child = render_command(&data, &out, [160, 120], &[])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until the render is writing its temporary file (or has stopped on its own).
    let temporary = |d: &Dir| {
        entries(&d.0)
            .iter()
            .any(|n| duet_motion::output::is_temp_file(n))
    };
    let started = Instant::now();
    while !temporary(&d) && child.try_wait().unwrap().is_none() {
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "no temporary file"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    if let Some(status) = child.try_wait().unwrap() {
        let stderr = std::io::read_to_string(child.stderr.take().unwrap()).unwrap();
        let no_adapter = stderr.contains("no graphics adapter");
        assert!(no_adapter && !duet_tests::under_ci(), "{status}: {stderr}");
        eprintln!("SKIPPED: {stderr}");
        return;
    }
    // A few frames into the video, then Ctrl-C.
    std::thread::sleep(Duration::from_millis(200));
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let output = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(130), "{name}: {stderr}");
    assert!(
        stderr.contains("error: interrupted (Int): ")
            && stderr.contains(&format!("{name} was not written")),
        "{stderr}"
    );
    assert_eq!(entries(&d.0), ["bouts", name], "{stderr}");
    assert_eq!(bytes(&out), old, "{name}");
}

/// The shipped sparring checkpoint with its tensor bytes changed by `change` (each weight's four
/// bytes, in the file's order), written to `path`.
fn forged_checkpoint(path: &Path, mut change: impl FnMut(&mut [u8])) {
    let mut bytes = bytes(&duet_tests::repo_root().join("models/sparring.safetensors"));
    let header = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    change(&mut bytes[8 + header..]);
    std::fs::write(path, bytes).unwrap();
}

/// Checkpoints whose weights are finite but absurd, all at 1e30 or with a few thousand bits
/// flipped, were timed by bench, in-betweened to BVH and scored by eval: the loader refuses
/// them, naming the tensor and the limit (`checkpoint::MAX_WEIGHT`).
#[test]
fn checkpoints_with_absurd_weights_are_refused_naming_the_tensor() {
    let d = Dir::new("absurd-weights");
    let huge = d.path("huge.safetensors");
    forged_checkpoint(&huge, |data| {
        for w in data.chunks_exact_mut(4) {
            w.copy_from_slice(&1e30f32.to_le_bytes());
        }
    });
    let flipped = d.path("flipped.safetensors");
    forged_checkpoint(&flipped, |data| {
        let mut rng = duet_tests::SplitMix64::new(37);
        for _ in 0..3000 {
            let bit = rng.below(data.len() * 8);
            data[bit / 8] ^= 1 << (bit % 8);
        }
    });
    let limit = "every weight must be finite and at most 1000000 either way";
    let stderr = refused(
        &[
            "bench",
            "--checkpoint",
            huge.to_str().unwrap(),
            "--chunks",
            "1",
        ],
        limit,
    );
    assert!(
        stderr.contains("huge.safetensors holds a weight no training makes: tensor '")
            && stderr.contains("' has 1e30 at element 0"),
        "{stderr}"
    );
    let scene = d.path("scene.json");
    std::fs::write(
        &scene,
        serde_json::to_string(&duet_engine::defaults::default_scene()).unwrap(),
    )
    .unwrap();
    for model in [&huge, &flipped] {
        let stderr = refused(
            &[
                "inbetween",
                "--scene",
                scene.to_str().unwrap(),
                "--checkpoint",
                model.to_str().unwrap(),
                "--out",
                &d.s("out"),
            ],
            limit,
        );
        assert!(stderr.contains(model.to_str().unwrap()), "{stderr}");
    }
    assert!(!d.path("out").exists(), "inbetween wrote its folder");
}

/// Data sets that hold no motion were summarised in silence: bouts of one frame (synth made
/// them), takes cut to one frame, a manifest naming one file for both characters.
#[test]
fn data_sets_without_motion_are_refused_naming_the_file() {
    let d = Dir::new("no-motion");
    refused(
        &[
            "synth",
            "--out",
            &d.s("blink"),
            "--seconds",
            "2",
            "--bout-seconds",
            "0.03",
        ],
        "bout length is 0.03 s; it must be from 1 to 33333 s",
    );
    assert!(!d.path("blink").exists());
    let data = d.path("bouts");
    synth(&data, 4, 2);
    let stats = |needle: &str| refused(&["data", "stats", data.to_str().unwrap()], needle);
    // One file for both characters of take 001.
    let manifest = data.join("manifest.json");
    let original = std::fs::read_to_string(&manifest).unwrap();
    std::fs::write(&manifest, original.replace("001_b.bvh", "001_a.bvh")).unwrap();
    stats(
        "manifest.json: take '001': a (001_a.bvh) and b (001_a.bvh) are one file; each character of a take needs its own",
    );
    std::fs::write(&manifest, &original).unwrap();
    // A Frame Time that says 60 fps where the take is 30: blamed on the frame counts before.
    let follow = data.join("001_b.bvh");
    let text = std::fs::read_to_string(&follow).unwrap();
    let frame_time = text.lines().find(|l| l.starts_with("Frame Time:")).unwrap();
    std::fs::write(&follow, text.replace(frame_time, "Frame Time: 0.0166667")).unwrap();
    stats("is 2.00 s at 30 fps but");
    stats(
        "001_b.bvh is 1.00 s at 60 fps (the files' Frame Time); the two characters of a take must cover the same time: is one Frame Time wrong?",
    );
    std::fs::write(&follow, text).unwrap();
    // Take 000 cut to its first frame, both characters.
    for name in ["000_a.bvh", "000_b.bvh"] {
        let path = data.join(name);
        let text = std::fs::read_to_string(&path).unwrap();
        let (hierarchy, motion) = text.split_once("MOTION\n").unwrap();
        let mut lines = motion.lines().skip(1);
        let frame_time = lines.next().unwrap();
        let first = lines.next().unwrap();
        std::fs::write(
            &path,
            format!("{hierarchy}MOTION\nFrames: 1\n{frame_time}\n{first}\n"),
        )
        .unwrap();
    }
    stats(
        "000_a.bvh: the clip has 1 frame at 30 fps; a take needs at least 2 (motion, not a single pose)",
    );
    refused(
        &[
            "train",
            "--data",
            data.to_str().unwrap(),
            "--out",
            &d.s("m.safetensors"),
            "--steps",
            "1",
        ],
        "a take needs at least 2",
    );
    assert_eq!(entries(&d.0), ["bouts"], "train wrote something");
}

/// A binary glTF of `json` and `bin`, each chunk padded to four bytes as the format asks.
fn glb(json: &serde_json::Value, bin: &[u8]) -> Vec<u8> {
    let mut json = serde_json::to_vec(json).unwrap();
    json.resize(json.len().next_multiple_of(4), b' ');
    let mut bin = bin.to_vec();
    bin.resize(bin.len().next_multiple_of(4), 0);
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let mut out = b"glTF".to_vec();
    for word in [2, total, json.len()] {
        out.extend_from_slice(&(word as u32).to_le_bytes());
    }
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    out
}

/// One triangle, a mesh on a node, and no skin.
fn unskinned_glb() -> Vec<u8> {
    let positions: Vec<u8> = [0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let json = serde_json::json!({
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": positions.len()}],
        "bufferViews": [{"buffer": 0, "byteLength": positions.len()}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                       "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "nodes": [{"mesh": 0}],
        "scenes": [{"nodes": [0]}],
    });
    glb(&json, &positions)
}

/// `--character` files that are no character: each refusal names the file, says what is wrong
/// with it and what a character is, and no render is written. (They named the mesh, not the
/// file: "the character 'odd' does not fit the motion", "glTF: not a valid glTF file: could not
/// completely read the object"; a GLB header declaring fewer than 12 bytes panicked in the
/// `gltf` crate.)
#[test]
fn user_characters_are_refused_naming_the_file() {
    let d = Dir::new("characters");
    let data = d.path("bouts");
    synth(&data, 2, 2);
    let motion = |name: &str| data.join(name).to_str().unwrap().to_owned();
    let render = |character: &Path, needle: &str| {
        let out = d.path("out.gif");
        let stderr = refused(
            &[
                "render",
                "--motion",
                &motion("000_a.bvh"),
                &motion("000_b.bvh"),
                "--character",
                character.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--width",
                "64",
                "--height",
                "48",
            ],
            needle,
        );
        let named = format!("{}", character.display());
        assert_eq!(stderr.matches(&named).count(), 1, "{stderr}");
        assert!(!out.exists(), "{stderr}");
        stderr
    };
    let accepted = duet_render::gltf_io::CHARACTER_ACCEPTED;
    let write = |name: &str, bytes: &[u8]| {
        let path = d.path(name);
        std::fs::write(&path, bytes).unwrap();
        path
    };

    // A text file renamed .glb, and an empty one.
    let stderr = render(
        &write("notes.glb", b"my character, to do\n"),
        "notes.glb: it is neither binary glTF (which starts with the bytes 'glTF') nor glTF JSON",
    );
    assert!(stderr.contains(accepted), "{stderr}");
    let stderr = render(&write("empty.glb", b""), "empty.glb: the file is empty");
    assert!(stderr.contains(accepted), "{stderr}");

    // A real character cut short, and a header that declares fewer bytes than itself.
    let body = d.path("body.glb");
    let out = duet(&[
        "mannequin",
        "--skeleton",
        &motion("000_a.bvh"),
        "--out",
        body.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{out:?}");
    let whole = bytes(&body);
    let half = &whole[..whole.len() / 2];
    let stderr = render(
        &write("half.glb", half),
        &format!(
            "half.glb: its binary glTF header declares {} bytes but the file has {}: it is cut \
             short",
            whole.len(),
            half.len()
        ),
    );
    assert!(stderr.contains(accepted), "{stderr}");
    let mut short = whole[..20].to_vec();
    short[8..12].copy_from_slice(&4u32.to_le_bytes());
    render(
        &write("short.glb", &short),
        "short.glb: its binary glTF header declares 4 bytes, too few",
    );

    // A mesh without a skin.
    let stderr = render(
        &write("statue.glb", &unskinned_glb()),
        "statue.glb: it has no skinned mesh (1 meshes, 0 skins,",
    );
    assert!(stderr.contains(accepted), "{stderr}");

    // A skin whose joints are none of the motion's.
    let bvh = std::fs::read_to_string(bvh_fixture())
        .unwrap()
        .replace("Hips", "Alpha")
        .replace("LeftUpLeg", "Beta")
        .replace("LeftLeg", "Gamma")
        .replace("RightUpLeg", "Delta")
        .replace("RightLeg", "Epsilon");
    let odd = write("odd.bvh", bvh.as_bytes());
    let robot = d.path("robot.glb");
    let out = duet(&[
        "mannequin",
        "--skeleton",
        odd.to_str().unwrap(),
        "--out",
        robot.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{out:?}");
    let stderr = render(
        &robot,
        "robot.glb does not fit the motion's skeleton: only 0 of the character's joints match \
         the skeleton by name, 5 are needed (character joints: Alpha, Beta",
    );
    assert!(stderr.contains("skeleton joints: Hips"), "{stderr}");

    // Past the size limit (a sparse file: nothing is written to the disk, nor read).
    let huge = d.path("huge.glb");
    let file = std::fs::File::create(&huge).unwrap();
    file.set_len(duet_motion::budget::MAX_BINARY_BYTES + 1)
        .unwrap();
    drop(file);
    render(
        &huge,
        &format!(
            "huge.glb: it is {} bytes; a character file may be at most {} bytes",
            duet_motion::budget::MAX_BINARY_BYTES + 1,
            duet_motion::budget::MAX_BINARY_BYTES
        ),
    );

    // Missing: said once, as a read failure (it was "cannot read or write").
    let stderr = render(
        &d.path("missing.glb"),
        "missing.glb: cannot read it: No such file or directory",
    );
    assert!(!stderr.contains("write"), "{stderr}");
}

/// A render that succeeds says nothing on stderr where no Wayland display can be reached: the
/// Vulkan loader's device-select layer probes Wayland anyway, and libwayland printed "error:
/// XDG_RUNTIME_DIR is invalid or not set in the environment." twice (unset and relative alike).
#[test]
fn a_render_without_xdg_runtime_dir_prints_no_error() {
    let d = Dir::new("xdg");
    let data = d.path("bouts");
    synth(&data, 2, 2);
    for runtime_dir in [None, Some("relative/dir")] {
        let out = d.path("out.gif");
        let mut command = render_command(&data, &out, [64, 48], &["--seconds", "0.1"]);
        command
            .env_remove("WAYLAND_DISPLAY")
            .env_remove("WAYLAND_SOCKET");
        match runtime_dir {
            Some(dir) => command.env("XDG_RUNTIME_DIR", dir),
            None => command.env_remove("XDG_RUNTIME_DIR"),
        };
        let output = command.output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        if stderr.contains("no graphics adapter") && !duet_tests::under_ci() {
            eprintln!("SKIPPED: {stderr}");
            return;
        }
        assert!(output.status.success(), "{runtime_dir:?}: {stderr}");
        assert!(out.exists(), "{runtime_dir:?}: {stderr}");
        assert!(
            !stderr.contains("XDG_RUNTIME_DIR"),
            "{runtime_dir:?}: {stderr}"
        );
        std::fs::remove_file(&out).unwrap();
    }
}

/// `duet inspect F | head -1` once `head` has gone: the command ends quietly (status 141, as
/// a process ended by SIGPIPE), not with a panic about printing to stdout.
#[test]
fn a_closed_stdout_ends_a_command_quietly() {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let fixture = duet_tests::repo_root().join("assets/fixtures/two_bones.bvh");
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_duet"))
        .arg("inspect")
        .arg(&fixture)
        .stdout(writer)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(141), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}
