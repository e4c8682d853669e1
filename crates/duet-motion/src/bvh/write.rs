//! The BVH writer: the skeleton's own channel layout where it can express the pose, Z-X-Y
//! rotations where it cannot, six decimals (a micrometre, a micro-degree).

use std::fmt::Write as _;
use std::path::Path;

use glam::Vec3;

use super::BvhError;
use super::euler::{decompose, euler_order};
use crate::pose::Clip;
use crate::skeleton::{Channel, Joint, Skeleton};

/// The channels a joint is written with: its own when its rotation channels are a full X/Y/Z
/// permutation, else its position channels followed by `Zrotation Xrotation Yrotation`.
fn written_channels(joint: &Joint) -> Vec<Channel> {
    let rotations: Vec<Channel> = joint
        .channels
        .iter()
        .copied()
        .filter(|c| c.is_rotation())
        .collect();
    if euler_order(&rotations).is_some() {
        return joint.channels.clone();
    }
    let mut channels: Vec<Channel> = joint
        .channels
        .iter()
        .copied()
        .filter(|c| !c.is_rotation())
        .collect();
    channels.extend([Channel::Zrotation, Channel::Xrotation, Channel::Yrotation]);
    channels
}

/// Depth-first joint order, children in index order: the order joints appear in the file.
fn depth_first(skeleton: &Skeleton) -> Vec<usize> {
    let n = skeleton.len();
    let mut children = vec![Vec::new(); n];
    for j in 1..n {
        if let Some(p) = skeleton.parent(j) {
            children[p].push(j);
        }
    }
    let mut order = Vec::with_capacity(n);
    let mut stack = vec![0];
    while let Some(j) = stack.pop() {
        order.push(j);
        stack.extend(children[j].iter().rev());
    }
    order
}

fn write_vec3(out: &mut String, v: Vec3) {
    let _ = write!(out, "{:.6} {:.6} {:.6}", v.x, v.y, v.z);
}

/// Serialises a clip as BVH text.
pub fn write(clip: &Clip) -> String {
    let skeleton = &clip.skeleton;
    let layout: Vec<Vec<Channel>> = skeleton.joints().iter().map(written_channels).collect();
    let order = depth_first(skeleton);
    let depth = |mut j: usize| {
        let mut d = 0;
        while let Some(p) = skeleton.parent(j) {
            d += 1;
            j = p;
        }
        d
    };

    let mut out = String::from("HIERARCHY\n");
    // Close each joint's brace once the walk leaves its subtree.
    let mut open: Vec<usize> = Vec::new();
    for &j in &order {
        let joint = skeleton.joint(j);
        while open.last().is_some_and(|&o| Some(o) != joint.parent) {
            open.pop();
            let _ = writeln!(out, "{}}}", "\t".repeat(open.len()));
        }
        let indent = "\t".repeat(depth(j));
        let keyword = if joint.parent.is_none() {
            "ROOT"
        } else {
            "JOINT"
        };
        let _ = writeln!(out, "{indent}{keyword} {}\n{indent}{{", joint.name);
        let _ = write!(out, "{indent}\tOFFSET ");
        write_vec3(&mut out, joint.offset);
        out.push('\n');
        let names: Vec<&str> = layout[j].iter().map(|c| c.name()).collect();
        let _ = writeln!(
            out,
            "{indent}\tCHANNELS {} {}",
            names.len(),
            names.join(" ")
        );
        if let Some(end) = joint.end_site {
            let _ = write!(out, "{indent}\tEnd Site\n{indent}\t{{\n{indent}\t\tOFFSET ");
            write_vec3(&mut out, end);
            let _ = writeln!(out, "\n{indent}\t}}");
        }
        open.push(j);
    }
    while open.pop().is_some() {
        let _ = writeln!(out, "{}}}", "\t".repeat(open.len()));
    }

    let _ = writeln!(
        out,
        "MOTION\nFrames: {}\nFrame Time: {:.8}",
        clip.poses.len(),
        1.0 / clip.fps as f64
    );
    for pose in &clip.poses {
        let mut first = true;
        for &j in &order {
            let channels = &layout[j];
            let rotations: Vec<Channel> = channels
                .iter()
                .copied()
                .filter(|c| c.is_rotation())
                .collect();
            let mut angles = euler_order(&rotations)
                .map(|order| decompose(pose.rotations[j], order))
                .unwrap_or_default()
                .into_iter();
            for c in channels {
                let value = if c.is_rotation() {
                    angles.next().unwrap_or(0.0)
                } else {
                    pose.translations[j][c.axis_index()] as f64
                };
                if !first {
                    out.push(' ');
                }
                first = false;
                let _ = write!(out, "{value:.6}");
            }
        }
        out.push('\n');
    }
    out
}

/// Writes a clip to a BVH file, through a temporary file and a rename so that a crash or a
/// full disk never leaves half a file under the target name, nor a temporary file beside it.
pub fn write_file(path: impl AsRef<Path>, clip: &Clip) -> Result<(), BvhError> {
    let path = path.as_ref();
    crate::output::write_atomic(path, write(clip).as_bytes()).map_err(|source| BvhError::Write {
        path: path.to_owned(),
        source,
    })
}
