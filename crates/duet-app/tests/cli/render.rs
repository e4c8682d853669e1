//! `duet render` of 10 s of salsa, headless, to a GIF and (when ffmpeg is installed) an MP4, with
//! keyposes, ghosts and trajectories, each looked at in the frames; a bad keys file is a clear
//! error.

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

/// The frames of a GIF.
fn gif_frames(path: &std::path::Path) -> Vec<image::RgbaImage> {
    let decoder = image::codecs::gif::GifDecoder::new(std::io::BufReader::new(
        std::fs::File::open(path).unwrap(),
    ))
    .unwrap();
    image::AnimationDecoder::into_frames(decoder)
        .map(|f| f.unwrap().into_buffer())
        .collect()
}

/// The first character's (bluish) pixels: how many, and their mean brightness. Drawn solid
/// (keypose blue) it is darker than drawn light (in-between blue): about 110 against 145 here.
fn blue_pixels(image: &image::RgbaImage) -> (usize, f32) {
    let (mut n, mut sum) = (0, 0.0);
    for p in image.pixels() {
        let [r, g, b, _] = p.0.map(f32::from);
        if b >= r + 40.0 && b >= g + 20.0 {
            n += 1;
            sum += (r + g + b) / 3.0;
        }
    }
    (n, sum / n.max(1) as f32)
}

/// Pixels that differ by more than 24 in some channel.
fn changed(a: &image::RgbaImage, b: &image::RgbaImage) -> usize {
    a.pixels()
        .zip(b.pixels())
        .filter(|(p, q)| (0..3).any(|c| p.0[c].abs_diff(q.0[c]) > 24))
        .count()
}

/// Decodes a video with ffmpeg into RGB frames of `w` x `h`.
fn video_frames(path: &std::path::Path, w: usize, h: usize) -> Vec<Vec<u8>> {
    let out = Command::new("ffmpeg")
        .args(["-v", "error", "-i"])
        .arg(path)
        .args(["-f", "rawvideo", "-pix_fmt", "rgb24", "-"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(out.stdout.len() % (w * h * 3), 0);
    out.stdout.chunks(w * h * 3).map(<[u8]>::to_vec).collect()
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
    let common = |seconds| {
        [
            "--seconds",
            seconds,
            "--width",
            "160",
            "--height",
            "96",
            "--fps",
            "30",
        ]
    };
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
    args.extend(common("10"));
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
    let frames = gif_frames(&gif);
    assert_eq!(frames.len(), 300);
    // The dancers move.
    assert!(changed(&frames[0], &frames[150]) > 200);

    // Ghosts and trajectories each add to the frame, against a plain render of the same length:
    // ghosts on one second, trajectories on five (one second of salsa barely leaves the spot).
    let short = |extra: &[&str], name: &str, seconds: &'static str| {
        let out_path = dir.join(name);
        let mut args = vec![
            "render",
            "--motion",
            a,
            b,
            "--out",
            out_path.to_str().unwrap(),
        ];
        args.extend(extra);
        args.extend(common(seconds));
        let out = duet(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        gif_frames(&out_path)
    };
    let plain = short(&[], "plain.gif", "1");
    let ghosts = short(&["--ghost", b, a], "ghost.gif", "1");
    let plain_five = short(&[], "plain5.gif", "5");
    let lines = short(&["--trajectories"], "lines.gif", "5");
    std::fs::write(&keys, r#"{"keys":[0,29]}"#).unwrap();
    let keyed = short(&["--keys", keys.to_str().unwrap()], "keyed.gif", "1");
    assert_eq!(plain.len(), 30);
    let (by_ghosts, by_lines) = (
        changed(&plain[15], &ghosts[15]),
        changed(&plain_five[15], &lines[15]),
    );
    println!("ghosts change {by_ghosts} pixels, trajectories {by_lines}");
    assert!(by_ghosts > 100, "ghosts changed {by_ghosts} pixels");
    assert!(by_lines > 20, "trajectories changed {by_lines} pixels");
    // Without keys every frame is drawn solid; with keys 0 and 29 those two stay solid and the
    // frames between are drawn light: the same pose, brighter.
    assert_eq!(changed(&plain[0], &keyed[0]), 0);
    assert_eq!(changed(&plain[29], &keyed[29]), 0);
    for f in [10, 20] {
        let ((n, solid), (m, light)) = (blue_pixels(&plain[f]), blue_pixels(&keyed[f]));
        println!("frame {f}: solid {solid:.1} ({n} px), light {light:.1} ({m} px)");
        assert!(n > 100 && m > 100, "frame {f}: {n} and {m} blue pixels");
        assert!(
            solid + 15.0 < light,
            "frame {f}: solid {solid} vs light {light}"
        );
    }

    let mp4 = dir.join("salsa.mp4");
    let mut args = vec!["render", "--motion", a, b, "--out", mp4.to_str().unwrap()];
    args.extend(common("10"));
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
        // 300 frames, each showing the dancers (solid: no keys given), and they move.
        let video = video_frames(&mp4, 160, 96);
        assert_eq!(video.len(), 300);
        for f in [0, 150, 299] {
            let blue = video[f]
                .chunks(3)
                .filter(|p| p[2] >= p[0].saturating_add(40) && p[2] >= p[1].saturating_add(20))
                .count();
            assert!(blue > 50, "video frame {f}: {blue} blue pixels");
        }
        let moved = video[0]
            .iter()
            .zip(&video[150])
            .filter(|(p, q)| p.abs_diff(**q) > 24)
            .count();
        assert!(moved > 200, "{moved}");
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
