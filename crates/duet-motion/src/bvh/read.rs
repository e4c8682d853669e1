//! The BVH reader: a token cursor over the hierarchy, then one frame per line of motion.

use glam::Vec3;

use super::euler::compose;
use super::{BvhError, SyntaxError};
use crate::pose::{Clip, Pose};
use crate::skeleton::{Channel, Joint, Skeleton};

/// A parsed BVH file, before any conversion: the skeleton with its channel layout, the frame time
/// and the raw channel values (`frames x channel_count`, angles in degrees).
#[derive(Clone, Debug, PartialEq)]
pub struct BvhFile {
    pub skeleton: Skeleton,
    pub frame_time: f64,
    pub frames: usize,
    pub values: Vec<f32>,
}

impl BvhFile {
    /// The file's frame rate. A rate within 0.02% of a whole number is snapped to it, since BVH
    /// writers print the frame time with few digits (`0.008333` for 120 fps); 29.97 stays 29.97.
    pub fn fps(&self) -> f32 {
        let fps = 1.0 / self.frame_time;
        let whole = fps.round();
        if whole > 0.0 && ((fps - whole) / whole).abs() < 2e-4 {
            whole as f32
        } else {
            fps as f32
        }
    }

    /// Converts channel values into local joint transforms.
    pub fn to_clip(&self) -> Clip {
        let channels = self.skeleton.channel_count();
        let poses = (0..self.frames)
            .map(|f| {
                // The parser guarantees `frames * channels` values; a hand-built file that breaks
                // that gets rest-pose frames rather than a panic.
                let row = self
                    .values
                    .get(f * channels..(f + 1) * channels)
                    .unwrap_or(&[]);
                let mut cursor = 0;
                let mut pose = self.skeleton.rest_pose();
                for (j, joint) in self.skeleton.joints().iter().enumerate() {
                    let listed: Vec<(Channel, f64)> = joint
                        .channels
                        .iter()
                        .zip(
                            row.get(cursor..cursor + joint.channels.len())
                                .unwrap_or(&[]),
                        )
                        .map(|(c, v)| (*c, *v as f64))
                        .collect();
                    cursor += joint.channels.len();
                    for (c, v) in &listed {
                        if !c.is_rotation() {
                            pose.translations[j][c.axis_index()] = *v as f32;
                        }
                    }
                    pose.rotations[j] = compose(&listed);
                }
                pose
            })
            .collect::<Vec<Pose>>();
        Clip::new(self.skeleton.clone(), self.fps(), poses)
    }
}

#[derive(Clone, Copy)]
struct Token<'a> {
    line: usize,
    text: &'a str,
}

struct Cursor<'a> {
    tokens: Vec<Token<'a>>,
    at: usize,
    last_line: usize,
}

impl<'a> Cursor<'a> {
    fn next(&mut self, inside: &'static str) -> Result<Token<'a>, BvhError> {
        let token =
            self.tokens.get(self.at).copied().ok_or_else(|| {
                BvhError::syntax(self.last_line, SyntaxError::UnexpectedEnd(inside))
            })?;
        self.at += 1;
        Ok(token)
    }

    fn peek(&self) -> Option<Token<'a>> {
        self.tokens.get(self.at).copied()
    }

    fn expect(&mut self, word: &'static str, inside: &'static str) -> Result<Token<'a>, BvhError> {
        let token = self.next(inside)?;
        if token.text.eq_ignore_ascii_case(word) {
            Ok(token)
        } else {
            Err(expected(token, word))
        }
    }

    fn number(&mut self, inside: &'static str) -> Result<f32, BvhError> {
        let token = self.next(inside)?;
        parse_number(token.text).map_err(|kind| BvhError::syntax(token.line, kind))
    }

    fn vec3(&mut self, inside: &'static str) -> Result<Vec3, BvhError> {
        Ok(Vec3::new(
            self.number(inside)?,
            self.number(inside)?,
            self.number(inside)?,
        ))
    }

    /// The rest of the current token's line, joined by single spaces (joint names may hold spaces).
    fn rest_of_line(&mut self, after: Token<'a>) -> Result<String, BvhError> {
        let mut words = Vec::new();
        while let Some(t) = self.peek() {
            if t.line != after.line || t.text == "{" {
                break;
            }
            words.push(t.text);
            self.at += 1;
        }
        if words.is_empty() {
            let found = self.peek().map_or("end of file", |t| t.text).to_owned();
            return Err(BvhError::syntax(
                after.line,
                SyntaxError::Expected {
                    expected: "a joint name",
                    found,
                },
            ));
        }
        Ok(words.join(" "))
    }
}

fn expected(token: Token<'_>, expected: &'static str) -> BvhError {
    BvhError::syntax(
        token.line,
        SyntaxError::Expected {
            expected,
            found: token.text.to_owned(),
        },
    )
}

fn parse_number(text: &str) -> Result<f32, SyntaxError> {
    let value: f32 = text
        .parse()
        .map_err(|_| SyntaxError::NotANumber(text.to_owned()))?;
    if !value.is_finite() {
        Err(SyntaxError::NonFinite(text.to_owned()))
    } else if value.abs() > MAX_VALUE {
        Err(SyntaxError::TooLarge(text.to_owned()))
    } else {
        Ok(value)
    }
}

/// The largest magnitude of any number in a BVH file: 10 km in millimetres, 27 000 turns in
/// degrees. Past it, a value is a corrupt file, not a motion (1e30 offsets drew frames of one
/// colour and measured hips 'inf m' apart).
pub const MAX_VALUE: f32 = 1e7;

/// Parses BVH text. Every error carries the 1-based line it was found on.
pub fn parse(text: &str) -> Result<BvhFile, BvhError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    // Old Mac line ends (CR alone) are line ends too.
    let unix;
    let text = if text.contains('\r') && !text.contains('\n') {
        unix = text.replace('\r', "\n");
        unix.as_str()
    } else {
        text
    };
    let lines: Vec<&str> = text.lines().collect();
    if lines.iter().all(|l| l.trim().is_empty()) {
        return Err(BvhError::syntax(1, SyntaxError::Empty));
    }
    // The hierarchy is token-based; it ends at the MOTION keyword.
    let mut tokens = Vec::new();
    let mut motion_line = None;
    'lines: for (i, line) in lines.iter().enumerate() {
        for word in line.split_whitespace() {
            if word.eq_ignore_ascii_case("MOTION") {
                motion_line = Some(i);
                break 'lines;
            }
            tokens.push(Token {
                line: i + 1,
                text: word,
            });
        }
    }
    let last_line = motion_line.map_or(lines.len(), |m| m + 1);
    let mut cursor = Cursor {
        tokens,
        at: 0,
        last_line,
    };
    cursor.expect("HIERARCHY", "the header")?;
    let root = cursor.expect("ROOT", "the hierarchy")?;
    let mut joints = Vec::new();
    parse_joint(&mut cursor, root, None, 1, &mut joints)?;
    if let Some(extra) = cursor.peek() {
        if extra.text.eq_ignore_ascii_case("ROOT") {
            return Err(BvhError::syntax(extra.line, SyntaxError::SecondRoot));
        }
        return Err(expected(extra, "MOTION"));
    }
    let motion_line = motion_line.ok_or_else(|| {
        BvhError::syntax(
            last_line,
            SyntaxError::UnexpectedEnd("the file: no MOTION section"),
        )
    })?;
    let skeleton = Skeleton::new(joints)?;
    parse_motion(&lines, motion_line, skeleton)
}

fn parse_joint<'a>(
    cursor: &mut Cursor<'a>,
    keyword: Token<'a>,
    parent: Option<usize>,
    depth: usize,
    joints: &mut Vec<Joint>,
) -> Result<(), BvhError> {
    // Checked before recursing deeper: a skeleton nested thousands deep would overflow the stack.
    let limit = |what, value, limit| {
        crate::budget::check_count(what, value, limit)
            .map_err(|e| BvhError::syntax(keyword.line, SyntaxError::Limit(e.to_string())))
    };
    limit(
        "the nesting depth of joints",
        depth,
        crate::budget::MAX_DEPTH,
    )?;
    limit(
        "the joint count",
        joints.len() + 1,
        crate::budget::MAX_JOINTS,
    )?;
    let name = cursor.rest_of_line(keyword)?;
    cursor.expect("{", "a joint")?;
    cursor.expect("OFFSET", "a joint")?;
    let offset = cursor.vec3("an OFFSET")?;
    let index = joints.len();
    joints.push(Joint {
        name,
        parent,
        offset,
        channels: Vec::new(),
        end_site: None,
    });
    if cursor
        .peek()
        .is_some_and(|t| t.text.eq_ignore_ascii_case("CHANNELS"))
    {
        let token = cursor.next("a joint")?;
        joints[index].channels = parse_channels(cursor, token)?;
    }
    loop {
        let token = cursor.next("a joint")?;
        match token.text {
            "}" => return Ok(()),
            t if t.eq_ignore_ascii_case("JOINT") => {
                parse_joint(cursor, token, Some(index), depth + 1, joints)?
            }
            t if t.eq_ignore_ascii_case("End") => {
                cursor.expect("Site", "an End Site")?;
                cursor.expect("{", "an End Site")?;
                cursor.expect("OFFSET", "an End Site")?;
                let end = cursor.vec3("an End Site")?;
                cursor.expect("}", "an End Site")?;
                if joints[index].end_site.replace(end).is_some() {
                    return Err(BvhError::syntax(token.line, SyntaxError::TwoEndSites));
                }
            }
            _ => return Err(expected(token, "JOINT, End Site or }")),
        }
    }
}

fn parse_channels<'a>(
    cursor: &mut Cursor<'a>,
    keyword: Token<'a>,
) -> Result<Vec<Channel>, BvhError> {
    let count_token = cursor.next("CHANNELS")?;
    let declared: usize = count_token
        .text
        .parse()
        .map_err(|_| expected(count_token, "a channel count"))?;
    let mut channels = Vec::with_capacity(declared.min(6));
    // Channel names are on the CHANNELS line; a writer that wraps them is still accepted as long
    // as every following token is a channel name.
    while channels.len() < declared {
        let Some(token) = cursor.peek() else { break };
        let channel = Channel::parse(token.text);
        match channel {
            Some(c) => {
                if channels.contains(&c) {
                    return Err(BvhError::syntax(
                        token.line,
                        SyntaxError::RepeatedChannel(token.text.to_owned()),
                    ));
                }
                channels.push(c);
                cursor.at += 1;
            }
            None if token.line == keyword.line => {
                return Err(BvhError::syntax(
                    token.line,
                    SyntaxError::UnknownChannel(token.text.to_owned()),
                ));
            }
            None => break,
        }
    }
    // More names on the line than declared is a count error too.
    let mut extra = 0;
    while cursor.peek().is_some_and(|t| t.line == keyword.line) {
        let token = cursor.next("CHANNELS")?;
        if Channel::parse(token.text).is_none() {
            return Err(BvhError::syntax(
                token.line,
                SyntaxError::UnknownChannel(token.text.to_owned()),
            ));
        }
        extra += 1;
    }
    if channels.len() != declared || extra > 0 {
        return Err(BvhError::syntax(
            keyword.line,
            SyntaxError::ChannelCount {
                declared,
                found: channels.len() + extra,
            },
        ));
    }
    Ok(channels)
}

fn parse_motion(
    lines: &[&str],
    motion_line: usize,
    skeleton: Skeleton,
) -> Result<BvhFile, BvhError> {
    let mut rest = lines
        .iter()
        .enumerate()
        .skip(motion_line + 1)
        .filter(|(_, l)| !l.trim().is_empty());
    let last = lines.len();

    let (i, line) = rest.next().ok_or_else(|| {
        BvhError::syntax(last, SyntaxError::UnexpectedEnd("MOTION: no Frames line"))
    })?;
    let declared = header_value(line, "Frames:")
        .and_then(|v| v.parse::<usize>().ok())
        .ok_or_else(|| {
            BvhError::syntax(
                i + 1,
                SyntaxError::Expected {
                    expected: "Frames: <count>",
                    found: line.trim().to_owned(),
                },
            )
        })?;
    if declared == 0 {
        return Err(BvhError::syntax(i + 1, SyntaxError::NoFrames));
    }

    let (i, line) = rest.next().ok_or_else(|| {
        BvhError::syntax(
            last,
            SyntaxError::UnexpectedEnd("MOTION: no Frame Time line"),
        )
    })?;
    let frame_time = header_value(line, "Frame Time:").ok_or_else(|| {
        BvhError::syntax(
            i + 1,
            SyntaxError::Expected {
                expected: "Frame Time: <seconds>",
                found: line.trim().to_owned(),
            },
        )
    })?;
    let frame_time: f64 = frame_time
        .parse()
        .map_err(|_| BvhError::syntax(i + 1, SyntaxError::NotANumber(frame_time.to_owned())))?;
    // Between 100 kHz and one frame per 10 s: anything else is a broken header, and resampling
    // it would allocate without bound.
    if !(frame_time.is_finite() && (1e-5..=10.0).contains(&frame_time)) {
        return Err(BvhError::syntax(
            i + 1,
            SyntaxError::BadFrameTime(frame_time),
        ));
    }

    let channels = skeleton.channel_count();
    // Reserve from what the text can hold, not from the header: a forged "Frames: 10^12" must
    // not allocate before it is found out.
    let mut values = Vec::with_capacity(channels.saturating_mul(declared.min(lines.len())));
    let mut found = 0;
    for (i, line) in rest {
        found += 1;
        let limit = |what, value, limit| {
            crate::budget::check_count(what, value, limit)
                .map_err(|e| BvhError::syntax(i + 1, SyntaxError::Limit(e.to_string())))
        };
        limit("the frame count", found, crate::budget::MAX_FRAMES)?;
        limit(
            "frames times joints",
            found.saturating_mul(skeleton.len()),
            crate::budget::MAX_JOINT_FRAMES,
        )?;
        if found > declared {
            return Err(BvhError::syntax(
                i + 1,
                SyntaxError::FrameCount {
                    declared,
                    found: found_total(lines, i, found),
                },
            ));
        }
        let before = values.len();
        for word in line.split_whitespace() {
            values.push(parse_number(word).map_err(|kind| BvhError::syntax(i + 1, kind))?);
        }
        let count = values.len() - before;
        if count != channels {
            return Err(BvhError::syntax(
                i + 1,
                SyntaxError::ValueCount {
                    frame: found,
                    expected: channels,
                    found: count,
                },
            ));
        }
    }
    if found < declared {
        return Err(BvhError::syntax(
            last.max(1),
            SyntaxError::FrameCount { declared, found },
        ));
    }
    Ok(BvhFile {
        skeleton,
        frame_time,
        frames: declared,
        values,
    })
}

/// Counts every non-empty line from `from` on, for the message about surplus frames.
fn found_total(lines: &[&str], from: usize, found_so_far: usize) -> usize {
    found_so_far - 1
        + lines[from..]
            .iter()
            .filter(|l| !l.trim().is_empty())
            .count()
}

/// `Frames: 12` → `"12"`, matching the label without regard to case or spacing.
fn header_value<'a>(line: &'a str, label: &str) -> Option<&'a str> {
    let line = line.trim();
    let words: Vec<&str> = label.split_whitespace().collect();
    let mut rest = line;
    for (k, word) in words.iter().enumerate() {
        let word_bare = word.trim_end_matches(':');
        let head = rest.get(..word_bare.len())?;
        if !head.eq_ignore_ascii_case(word_bare) {
            return None;
        }
        rest = rest[word_bare.len()..].trim_start();
        if k == words.len() - 1 {
            rest = rest.strip_prefix(':')?.trim_start();
        }
    }
    (!rest.is_empty()).then_some(rest)
}
