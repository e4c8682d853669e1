//! `duet render` of 10 s of salsa, headless, to a GIF and (when ffmpeg is installed) an MP4, with
//! keyposes, ghosts and trajectories; a bad keys file is a clear error.

use std::process::{Command, Output};

use super::duet;

use duet_tests::{salsa_files, under_ci};

/// True when the render failed only because no adapter exists (skip locally, fail under CI).
fn no_adapter(out: &Output) -> bool {
    let stderr = String::from_utf8_lossy(&out.stderr);
    let missing = stderr.contains("no graphics adapter");
    assert!(
        !(missing && under_ci()),
        "no GPU adapter under CI: {stderr}"
    );
    if missing {
        eprintln!("SKIPPED: {stderr}");
    }
    missing
}

#[test]
fn ten_seconds_of_salsa_render_to_gif_and_mp4() {
    let Some(files) = salsa_files() else { return };
    let (a, b) = (files[0].to_str().unwrap(), files[12].to_str().unwrap());
    let dir = std::env::temp_dir().join(format!("duet-render-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let keys = dir.join("keys.json");
    std::fs::write(&keys, r#"{"keys":[0,150,299]}"#).unwrap();
    let gif = dir.join("salsa.gif");
    let common = [
        "--seconds",
        "10",
        "--width",
        "160",
        "--height",
        "96",
        "--fps",
        "30",
    ];
    let mut args = vec![
        "render",
        "--motion",
        a,
        b,
        "--keys",
        keys.to_str().unwrap(),
        "--ghost",
        b,
        a,
        "--trajectories",
    ];
    args.extend(["--out", gif.to_str().unwrap()]);
    args.extend(common);
    let out = duet(&args);
    if no_adapter(&out) {
        return;
    }
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("300 frames"), "{stdout}");
    let decoder = image::codecs::gif::GifDecoder::new(std::io::BufReader::new(
        std::fs::File::open(&gif).unwrap(),
    ))
    .unwrap();
    let frames = image::AnimationDecoder::into_frames(decoder).count();
    assert_eq!(frames, 300);

    let mp4 = dir.join("salsa.mp4");
    let mut args = vec!["render", "--motion", a, b, "--out", mp4.to_str().unwrap()];
    args.extend(common);
    let out = duet(&args);
    let ffmpeg = Command::new("ffmpeg")
        .arg("-version")
        .output()
        .is_ok_and(|o| o.status.success());
    if ffmpeg {
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(std::fs::metadata(&mp4).unwrap().len() > 1000);
    } else {
        assert!(!under_ci(), "ffmpeg is required under CI");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains("ffmpeg"),
            "a clear message without ffmpeg"
        );
    }

    std::fs::write(&keys, r#"{"frames":[1]}"#).unwrap();
    let out = duet(&[
        "render",
        "--motion",
        a,
        b,
        "--keys",
        keys.to_str().unwrap(),
        "--out",
        gif.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("keys"));
    let _ = std::fs::remove_dir_all(&dir);
}
