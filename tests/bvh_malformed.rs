//! Malformed BVH input: each defect gives an error naming its line, and random bytes or random
//! mutations of real files never panic the reader.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a test fails loudly by design

use duet_motion::bvh::{self, BvhError, LoadOptions, SyntaxError};
use duet_tests::{SplitMix64, repo_root, salsa_files};

fn fixture() -> String {
    std::fs::read_to_string(repo_root().join("assets/fixtures/two_bones.bvh")).expect("fixture")
}

fn line_of(text: &str, needle: &str) -> usize {
    text.lines()
        .position(|l| l.contains(needle))
        .expect("needle")
        + 1
}

fn error(text: &str) -> BvhError {
    match bvh::parse(text) {
        Ok(_) => panic!("malformed text was accepted:\n{text}"),
        Err(e) => e,
    }
}

fn assert_syntax(text: &str, line: usize, check: impl Fn(&SyntaxError) -> bool) {
    let err = error(text);
    match &err {
        BvhError::Syntax { line: got, kind } => {
            assert_eq!(*got, line, "wrong line for: {err}");
            assert!(check(kind), "wrong kind: {err}");
            // The message a user reads names the line.
            assert!(
                err.to_string().starts_with(&format!("line {line}:")),
                "{err}"
            );
        }
        other => panic!("expected a syntax error, got {other}"),
    }
}

#[test]
fn the_fixture_parses_with_crlf_too() {
    let text = fixture();
    let lf = bvh::parse(&text).expect("fixture parses");
    let crlf = bvh::parse(&text.replace('\n', "\r\n")).expect("CRLF parses");
    assert_eq!(lf, crlf);
    assert_eq!(lf.frames, 3);
    assert_eq!(lf.skeleton.len(), 5);
    assert_eq!(
        lf.skeleton.joint(2).end_site,
        Some(glam::Vec3::new(0.0, -0.4, 0.0))
    );
    // The writer round-trips the odd channel orders and the 6-channel non-root joint.
    let clip = bvh::from_str(&text, &LoadOptions::default()).unwrap();
    let again = bvh::from_str(&bvh::write(&clip), &LoadOptions::default()).unwrap();
    assert_eq!(again.skeleton, clip.skeleton);
    for f in 0..clip.frame_count() {
        for (a, b) in clip.world_positions(f).iter().zip(again.world_positions(f)) {
            assert!(a.distance(b) < 1e-5);
        }
    }
}

#[test]
fn truncated_motion_line() {
    let text = fixture();
    let last = text.lines().last().unwrap();
    let cut = &last[..last.len() / 2];
    let bad = text.replace(last, cut);
    let n = text.lines().count();
    assert_syntax(&bad, n, |k| {
        matches!(
            k,
            SyntaxError::ValueCount {
                frame: 3,
                expected: 21,
                ..
            }
        )
    });
}

#[test]
fn unknown_channel() {
    let text = fixture();
    let bad = text.replacen(
        "Xrotation Yrotation Zrotation",
        "Xrotation Wrotation Zrotation",
        1,
    );
    let line = line_of(&bad, "Wrotation");
    assert_syntax(&bad, line, |k| {
        *k == SyntaxError::UnknownChannel("Wrotation".into())
    });
}

#[test]
fn wrong_channel_count() {
    let text = fixture();
    let bad = text.replacen(
        "CHANNELS 3 Xrotation Yrotation Zrotation",
        "CHANNELS 4 Xrotation Yrotation Zrotation",
        1,
    );
    let line = line_of(&bad, "CHANNELS 4");
    assert_syntax(&bad, line, |k| {
        *k == SyntaxError::ChannelCount {
            declared: 4,
            found: 3,
        }
    });
    let fewer = text.replacen(
        "CHANNELS 3 Yrotation Zrotation Xrotation",
        "CHANNELS 2 Yrotation Zrotation Xrotation",
        1,
    );
    let line = line_of(&fewer, "CHANNELS 2");
    assert_syntax(&fewer, line, |k| {
        *k == SyntaxError::ChannelCount {
            declared: 2,
            found: 3,
        }
    });
}

#[test]
fn non_numeric_value() {
    let text = fixture();
    let bad = text.replacen("0.1 0.9 0.2", "0.1 zero 0.2", 1);
    let line = line_of(&bad, "zero");
    assert_syntax(&bad, line, |k| *k == SyntaxError::NotANumber("zero".into()));
    let nan = text.replacen("0.1 0.9 0.2", "0.1 NaN 0.2", 1);
    assert_syntax(&nan, line, |k| *k == SyntaxError::NonFinite("NaN".into()));
    let offset = text.replacen("OFFSET 0.0 -0.4 0.0", "OFFSET 0.0 -0.4 oops", 1);
    let line = line_of(&offset, "oops");
    assert_syntax(&offset, line, |k| {
        *k == SyntaxError::NotANumber("oops".into())
    });
}

#[test]
fn empty_file_and_zero_frames() {
    assert_syntax("", 1, |k| *k == SyntaxError::Empty);
    assert_syntax("  \n\r\n \t\n", 1, |k| *k == SyntaxError::Empty);
    let text = fixture();
    let zero = text.replace("Frames: 3", "Frames: 0");
    let line = line_of(&zero, "Frames: 0");
    assert_syntax(&zero, line, |k| *k == SyntaxError::NoFrames);
}

#[test]
fn frame_count_mismatch_and_bad_frame_time() {
    let text = fixture();
    let more = text.replace("Frames: 3", "Frames: 5");
    let n = text.lines().count();
    assert_syntax(&more, n, |k| {
        *k == SyntaxError::FrameCount {
            declared: 5,
            found: 3,
        }
    });
    let fewer = text.replace("Frames: 3", "Frames: 2");
    assert_syntax(&fewer, n, |k| {
        *k == SyntaxError::FrameCount {
            declared: 2,
            found: 3,
        }
    });
    let time = text.replace("Frame Time: 0.0333333", "Frame Time: -1");
    let line = line_of(&time, "Frame Time");
    assert_syntax(&time, line, |k| *k == SyntaxError::BadFrameTime(-1.0));
    // A forged frame count is found out, not allocated.
    let huge = text.replace("Frames: 3", "Frames: 18446744073709551615");
    assert!(matches!(
        error(&huge),
        BvhError::Syntax {
            kind: SyntaxError::FrameCount { .. },
            ..
        }
    ));
}

#[test]
fn structural_errors() {
    let text = fixture();
    let no_brace = text.replacen("{\n\tOFFSET 0.0 0.0 0.0", "\tOFFSET 0.0 0.0 0.0", 1);
    assert_syntax(&no_brace, 3, |k| {
        matches!(k, SyntaxError::Expected { expected: "{", .. })
    });
    let hierarchy_only: String = text
        .lines()
        .take_while(|l| !l.starts_with("MOTION"))
        .collect::<Vec<_>>()
        .join("\n");
    let n = hierarchy_only.lines().count();
    assert_syntax(&hierarchy_only, n, |k| {
        matches!(k, SyntaxError::UnexpectedEnd(_))
    });
    let cut_hierarchy: String = text.lines().take(10).collect::<Vec<_>>().join("\n");
    assert_syntax(&cut_hierarchy, 10, |k| {
        matches!(k, SyntaxError::UnexpectedEnd(_))
    });
    let repeated = text.replacen(
        "Xrotation Yrotation Zrotation",
        "Xrotation Xrotation Zrotation",
        1,
    );
    let line = line_of(&repeated, "Xrotation Xrotation");
    assert_syntax(&repeated, line, |k| {
        matches!(k, SyntaxError::RepeatedChannel(_))
    });
    assert_syntax("MOTION\nFrames: 1\n", 1, |k| {
        matches!(
            k,
            SyntaxError::UnexpectedEnd(_) | SyntaxError::Expected { .. }
        )
    });
}

/// Mutations a careless editor or a broken exporter produces.
fn mutate(text: &str, rng: &mut SplitMix64) -> String {
    let mut bytes = text.as_bytes().to_vec();
    let edits = 1 + rng.below(4);
    for _ in 0..edits {
        if bytes.is_empty() {
            break;
        }
        let at = rng.below(bytes.len());
        match rng.below(6) {
            0 => bytes.truncate(at),
            1 => {
                bytes.remove(at);
            }
            2 => bytes[at] = rng.next_u64() as u8,
            3 => {
                const TOKENS: [&[u8]; 9] = [
                    b"{",
                    b"}",
                    b"JOINT x",
                    b"End Site",
                    b"\n",
                    b" nan ",
                    b"-1e39",
                    b"CHANNELS 7",
                    b"MOTION",
                ];
                let token = TOKENS[rng.below(TOKENS.len())];
                bytes.splice(at..at, token.iter().copied());
            }
            4 => {
                // Duplicate a slice of lines elsewhere.
                let len = rng.below(200).min(bytes.len() - at);
                let chunk = bytes[at..at + len].to_vec();
                let to = rng.below(bytes.len());
                bytes.splice(to..to, chunk);
            }
            _ => {
                let digit = b'0' + rng.below(10) as u8;
                bytes[at] = digit;
            }
        }
    }
    String::from_utf8_lossy(&bytes).into_owned()
}

fn must_not_panic(text: &str) {
    // Parsing, converting and writing back must all be panic-free, whatever they return.
    if let Ok(clip) = bvh::from_str(text, &LoadOptions::at_30_fps()) {
        let written = bvh::write(&clip);
        bvh::parse(&written).expect("our own output always parses");
    }
}

#[test]
fn random_bytes_never_panic() {
    let mut rng = SplitMix64::new(7);
    for _ in 0..2000 {
        let len = rng.below(400);
        let bytes: Vec<u8> = (0..len).map(|_| rng.next_u64() as u8).collect();
        must_not_panic(&String::from_utf8_lossy(&bytes));
    }
}

#[test]
fn random_mutations_of_real_files_never_panic() {
    let mut rng = SplitMix64::new(2024);
    let fixture = fixture();
    for _ in 0..3000 {
        must_not_panic(&mutate(&fixture, &mut rng));
    }
    // A real file, cut to its first frames to keep the test quick.
    let Some(files) = salsa_files() else { return };
    let text = std::fs::read_to_string(&files[0]).unwrap();
    let header_lines = text
        .lines()
        .position(|l| l.starts_with("Frame Time"))
        .unwrap()
        + 1;
    let short: String = text
        .lines()
        .take(header_lines + 12)
        .collect::<Vec<_>>()
        .join("\n")
        .replace("Frames: 2242", "Frames: 12");
    bvh::parse(&short).expect("the shortened file is valid");
    for _ in 0..400 {
        must_not_panic(&mutate(&short, &mut rng));
    }
}
