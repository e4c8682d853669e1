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
    // Old Mac line ends, CR alone, too.
    let cr = bvh::parse(&text.replace('\n', "\r")).expect("CR parses");
    assert_eq!(lf, cr);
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

/// The kind of a parse's outcome, for counting what a fuzzer reached.
fn outcome(text: &str) -> String {
    match bvh::parse(text) {
        Ok(_) => "ok".into(),
        Err(BvhError::Syntax { kind, .. }) => format!("{kind:?}")
            .split([' ', '(', '{'])
            .next()
            .unwrap_or_default()
            .to_owned(),
        Err(e) => format!("{e}").chars().take(20).collect(),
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

const CHANNELS: [&str; 7] = [
    "Xposition",
    "Yposition",
    "Zposition",
    "Xrotation",
    "Yrotation",
    "Zrotation",
    "Wrotation",
];

/// A random number, now and then one a reader must refuse or survive.
fn number(rng: &mut SplitMix64) -> String {
    match rng.below(400) {
        0 => "nan".into(),
        1 => "-1e39".into(),
        2 => "x".into(),
        3 => "1e308".into(),
        _ => format!("{:.3}", (rng.unit() - 0.5) * 200.0),
    }
}

/// One joint and its children: mostly well formed, each part sometimes wrong.
fn random_joint(rng: &mut SplitMix64, depth: usize, out: &mut String, channels: &mut usize) {
    out.push_str(&format!(
        "{{\nOFFSET {} {} {}\n",
        number(rng),
        number(rng),
        number(rng)
    ));
    let n = rng.below(7);
    let declared = if rng.below(40) == 0 { n + 1 } else { n };
    let list: Vec<&str> = (0..n)
        .map(|i| {
            if rng.below(60) == 0 {
                CHANNELS[rng.below(7)]
            } else {
                CHANNELS[(i + 3) % 6]
            }
        })
        .collect();
    out.push_str(&format!("CHANNELS {declared} {}\n", list.join(" ")));
    *channels += n;
    let children = if depth < 6 { rng.below(3) } else { 0 };
    for _ in 0..children {
        // Now and then a name twice (a skeleton the reader must refuse).
        let name = if rng.below(100) == 0 {
            0
        } else {
            rng.next_u64()
        };
        out.push_str(&format!("JOINT j{name}\n"));
        random_joint(rng, depth + 1, out, channels);
    }
    if children == 0 || rng.below(8) == 0 {
        out.push_str("End Site\n{\nOFFSET 0 1 0\n}\n");
    }
    if rng.below(100) != 0 {
        out.push_str("}\n");
    }
}

/// A BVH file from the grammar, each part now and then malformed: the parser is exercised past
/// the header, in the hierarchy, the channels, the frame header and the motion lines.
fn random_bvh(rng: &mut SplitMix64) -> String {
    let mut out = String::from("HIERARCHY\nROOT Hips\n");
    let mut channels = 0;
    random_joint(rng, 0, &mut out, &mut channels);
    let frames = 1 + rng.below(4);
    let declared = if rng.below(10) == 0 {
        frames + 1
    } else {
        frames
    };
    let time = match rng.below(12) {
        0 => "0",
        1 => "-1",
        2 => "nan",
        _ => "0.0333333",
    };
    out.push_str(&format!("MOTION\nFrames: {declared}\nFrame Time: {time}\n"));
    for _ in 0..frames {
        let values = match rng.below(12) {
            0 => channels + 1,
            1 => channels.saturating_sub(1),
            _ => channels,
        };
        let line: Vec<String> = (0..values).map(|_| number(rng)).collect();
        out.push_str(&line.join(" "));
        out.push('\n');
    }
    out
}

/// Grammar-built files reach every stage of the reader: a share of them parse, and the rest
/// fail in many different ways, none by a panic.
#[test]
fn random_files_from_the_grammar_never_panic_and_reach_every_stage() {
    const CASES: usize = 3000;
    let mut rng = SplitMix64::new(11);
    let mut seen = std::collections::BTreeMap::<String, usize>::new();
    for _ in 0..CASES {
        let text = random_bvh(&mut rng);
        must_not_panic(&text);
        *seen.entry(outcome(&text)).or_default() += 1;
    }
    println!("{CASES} grammar-built files: {seen:?}");
    let parsed = seen.get("ok").copied().unwrap_or(0);
    assert!(
        parsed > CASES / 10,
        "only {parsed} of {CASES} parse: {seen:?}"
    );
    for kind in [
        "UnknownChannel",
        "RepeatedChannel",
        "ChannelCount",
        "NotANumber",
        "NonFinite",
        "ValueCount",
        "FrameCount",
        "BadFrameTime",
    ] {
        assert!(seen.contains_key(kind), "no case reached {kind}: {seen:?}");
    }
}

/// Edits by line and by token (swap, drop, duplicate, replace with an extreme value), the
/// structure-aware mutations a broken exporter or a hand edit makes.
fn mutate_structure(text: &str, rng: &mut SplitMix64) -> String {
    const EXTREMES: [&str; 6] = ["1e39", "-0", "nan", "inf", "99999999999999999999", "{"];
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    for _ in 0..1 + rng.below(3) {
        if lines.is_empty() {
            break;
        }
        let i = rng.below(lines.len());
        match rng.below(7) {
            0 => {
                let j = rng.below(lines.len());
                lines.swap(i, j);
            }
            1 => {
                lines.remove(i);
            }
            2 => {
                let line = lines[i].clone();
                lines.insert(rng.below(lines.len() + 1), line);
            }
            op => {
                let mut tokens: Vec<String> =
                    lines[i].split_whitespace().map(str::to_owned).collect();
                if tokens.is_empty() {
                    continue;
                }
                let t = rng.below(tokens.len());
                match op {
                    3 => {
                        let u = rng.below(tokens.len());
                        tokens.swap(t, u);
                    }
                    4 => {
                        tokens.remove(t);
                    }
                    5 => tokens.insert(t, tokens[t].clone()),
                    _ => tokens[t] = EXTREMES[rng.below(EXTREMES.len())].to_owned(),
                }
                lines[i] = tokens.join(" ");
            }
        }
    }
    lines.join("\n")
}

#[test]
fn random_mutations_of_real_files_never_panic() {
    let mut rng = SplitMix64::new(2024);
    let fixture = fixture();
    for _ in 0..3000 {
        must_not_panic(&mutate(&fixture, &mut rng));
    }
    // A real salsa take (43 joints), cut to its first 40 frames to keep each parse quick.
    const REAL_CASES: usize = 1500;
    let Some(files) = salsa_files() else { return };
    let text = std::fs::read_to_string(&files[0]).unwrap();
    let whole = bvh::parse(&text).unwrap();
    assert_eq!(whole.skeleton.len(), 43);
    let header_lines = text
        .lines()
        .position(|l| l.starts_with("Frame Time"))
        .unwrap()
        + 1;
    let short: String = text
        .lines()
        .take(header_lines + 40)
        .map(|l| {
            if l.starts_with("Frames:") {
                "Frames: 40"
            } else {
                l
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    assert_eq!(bvh::parse(&short).unwrap().frames, 40);
    let mut seen = std::collections::BTreeMap::<String, usize>::new();
    for _ in 0..REAL_CASES {
        let text = mutate_structure(&short, &mut rng);
        must_not_panic(&text);
        *seen.entry(outcome(&text)).or_default() += 1;
    }
    println!("{REAL_CASES} mutations of a 43-joint take: {seen:?}");
    // Both kinds of mutant occur: ones the reader must accept and ones it must refuse.
    assert!(
        seen.get("ok").copied().unwrap_or(0) > REAL_CASES / 20,
        "{seen:?}"
    );
    assert!(seen.len() >= 6, "{seen:?}");
}

/// A value past the BVH limit (1e30 offsets drew frames of one colour) is refused on its line,
/// and UTF-16 text is told as such rather than shown as a syntax error on mojibake.
#[test]
fn absurd_values_and_utf16_are_refused_by_name() {
    let text = fixture();
    let line = line_of(&text, "OFFSET");
    let first = text.lines().nth(line - 1).unwrap().to_owned();
    let huge = text.replacen(&first, "  OFFSET 1e30 0 0", 1);
    assert_syntax(
        &huge,
        line,
        |k| matches!(k, SyntaxError::TooLarge(v) if v == "1e30"),
    );
    assert!(error(&huge).to_string().contains("10000000"));
    let dir = std::env::temp_dir().join(format!("duet-bvh-utf16-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (name, bom) in [("bom.bvh", true), ("bare.bvh", false)] {
        let mut bytes: Vec<u8> = if bom { vec![0xFF, 0xFE] } else { Vec::new() };
        bytes.extend(text.encode_utf16().flat_map(u16::to_le_bytes));
        let path = dir.join(name);
        std::fs::write(&path, &bytes).unwrap();
        let err = bvh::read_file(&path, &LoadOptions::default()).unwrap_err();
        assert!(matches!(err, BvhError::Utf16 { .. }), "{name}: {err}");
        assert!(err.to_string().contains("UTF-16") && err.to_string().contains(name));
    }
    let _ = std::fs::remove_dir_all(&dir);
}
