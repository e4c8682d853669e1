//! Training windows (paper Sec. 5.1, "Keyframe Sampling"): samples of 50 frames, 20 of context
//! and 30 to predict, with a keyframe drawn 50..=70 frames after the sample's first frame (so it
//! may lie after the window's end, and always lies inside the take). Each character's frames are
//! expressed in its own keypose space: the character root of its own pose at the keyframe.
//!
//! Shapes, all row-major f32 with `N` windows, `J` = the joint map's joints, `C` = 9 (position,
//! forward, up), character 0 = a, 1 = b:
//! - `context`: `N x context x 2 x J x C`;
//! - `target`: `N x target x 2 x J x C` (the frames right after the context);
//! - `keypose`: `N x 2 x J x C`, each character's keyframe pose in its own keypose space (its
//!   root at the origin facing +Z);
//! - `keypose_root`: `N x 2 x 7`, each character's keypose root in world: translation `x y z`,
//!   rotation quaternion `x y z w`;
//! - `partner_root`: `N x 2 x 7`, the other character's keypose root in this character's keypose
//!   space, what the counterpart-space transform needs.
//!
//! Windows start every `stride` frames. The keyframe of each is drawn from a SplitMix64 stream
//! seeded by the seed, the take id, the start and the mirror flag, so a window's keyframe does not
//! depend on which other takes or windows are sampled.

use duet_motion::Transform;
use duet_motion::features::{CHANNELS, JointFeature};
use duet_motion::mirror::mirror_clip;
use duet_motion::root::character_root;
use serde::{Deserialize, Serialize};

use crate::dataset::PairDataset;
use crate::error::DataError;
use crate::joint_map::JointMap;
use crate::rng::SplitMix64;
use crate::take::Take;

/// Floats per root: translation (3) and rotation quaternion (4).
pub const ROOT_CHANNELS: usize = 7;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WindowConfig {
    /// Context frames (the paper's T = 20).
    pub context: usize,
    /// Frames to predict (P x l = 3 x 10 = 30).
    pub target: usize,
    /// The keyframe's offset from the window's first frame, inclusive range.
    pub key_min: usize,
    pub key_max: usize,
    /// Frames between the starts of consecutive windows.
    pub stride: usize,
    /// Also sample the mirrored takes (both characters mirrored).
    pub mirror: bool,
    pub seed: u64,
    /// Train on windows drawn afresh for every batch ([`WindowSource`]): any start frame, a new
    /// keyframe each time, instead of the fixed windows every `stride` frames. Validation keeps
    /// fixed windows. Off in the first runs.
    pub redraw: bool,
    /// Also draw from every take played at these speeds (1.25: a quarter faster), resampled
    /// from the capture (translations lerped, rotations slerped) when windows are drawn afresh
    /// (`redraw`): the same moves at other tempi. Empty (the capture's own speed only) unless
    /// set; fixed windows ignore it.
    pub speeds: Vec<f32>,
}

impl Default for WindowConfig {
    fn default() -> Self {
        Self {
            context: 20,
            target: 30,
            key_min: 50,
            key_max: 70,
            stride: 10,
            mirror: true,
            seed: 0,
            redraw: false,
            speeds: Vec::new(),
        }
    }
}

impl WindowConfig {
    pub fn frames(&self) -> usize {
        self.context + self.target
    }

    fn check(&self) -> Result<(), DataError> {
        if self.frames() == 0 || self.stride == 0 || self.key_min > self.key_max {
            return Err(DataError::Parameter(format!(
                "window config needs context + target > 0, stride > 0 and key_min <= key_max: {self:?}"
            )));
        }
        if let Some(bad) = self
            .speeds
            .iter()
            .find(|s| !(s.is_finite() && (0.25..=4.0).contains(*s)))
        {
            return Err(DataError::Parameter(format!(
                "window speeds must lie in 0.25..=4, not {bad}"
            )));
        }
        if self.frames() > 2048 || self.key_max > 10_000 {
            return Err(DataError::Parameter(format!(
                "window config allows at most 2048 frames (context + target) and key_max 10000: {self:?}"
            )));
        }
        Ok(())
    }
}

/// Where a window comes from.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct WindowSpec {
    pub take: String,
    pub mirrored: bool,
    /// The window's first frame in the take.
    pub start: usize,
    /// The keyframe, in the take's frames.
    pub keyframe: usize,
}

/// Windows as flat arrays; see the module doc for the shapes.
#[derive(Clone, Debug, PartialEq)]
pub struct Windows {
    pub config: WindowConfig,
    pub joints: usize,
    pub specs: Vec<WindowSpec>,
    pub context: Vec<f32>,
    pub target: Vec<f32>,
    pub keypose: Vec<f32>,
    pub keypose_root: Vec<f32>,
    pub partner_root: Vec<f32>,
}

impl Windows {
    /// No windows yet, for `joints` joints cut as `config` says.
    pub fn empty(config: &WindowConfig, joints: usize) -> Self {
        Self {
            config: config.clone(),
            joints,
            specs: Vec::new(),
            context: Vec::new(),
            target: Vec::new(),
            keypose: Vec::new(),
            keypose_root: Vec::new(),
            partner_root: Vec::new(),
        }
    }

    pub fn len(&self) -> usize {
        self.specs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.specs.is_empty()
    }

    /// Floats of one character's pose.
    pub fn pose_len(&self) -> usize {
        self.joints * CHANNELS
    }

    /// Window `n`, frame `t` (context then target), character `c`: `J x C` floats.
    pub fn frame(&self, n: usize, t: usize, c: usize) -> &[f32] {
        let p = self.pose_len();
        let (data, frames, t) = if t < self.config.context {
            (&self.context, self.config.context, t)
        } else {
            (&self.target, self.config.target, t - self.config.context)
        };
        let at = ((n * frames + t) * 2 + c) * p;
        &data[at..at + p]
    }

    /// Window `n`, character `c`: its keypose, `J x C` floats.
    pub fn keypose(&self, n: usize, c: usize) -> &[f32] {
        let p = self.pose_len();
        &self.keypose[(n * 2 + c) * p..(n * 2 + c + 1) * p]
    }
}

/// The windows of the named takes of a dataset (e.g. one part of a [`crate::split::Split`]).
pub fn sample(
    dataset: &PairDataset,
    take_ids: &[String],
    config: &WindowConfig,
) -> Result<Windows, DataError> {
    config.check()?;
    let map = &dataset.joint_map;
    let mut out = Windows::empty(config, map.len());
    for id in take_ids {
        let take = find_take(dataset, id)?;
        for mirrored in mirrors(config) {
            let world = world_features(take, map, mirrored, 1.0);
            for spec in plan(take, mirrored, config) {
                push_window(&mut out, &world, map, spec);
            }
        }
    }
    Ok(out)
}

/// The windows of one take: starts every `stride` frames while the window and a keyframe at
/// `key_min` fit in the take; keyframes capped at the take's last frame.
pub fn plan(take: &Take, mirrored: bool, config: &WindowConfig) -> Vec<WindowSpec> {
    let n = take.frame_count();
    let mut specs = Vec::new();
    let mut start = 0;
    while let Some((lo, hi)) = key_range(n, start, config) {
        let mut rng = SplitMix64::new(
            config.seed ^ fnv1a(take.id.as_bytes()) ^ ((start as u64) << 1 | u64::from(mirrored)),
        );
        // Two draws so that nearby seeds decorrelate before the one that counts.
        rng.next_u64();
        let keyframe = draw_keyframe(&mut rng, (lo, hi));
        specs.push(WindowSpec {
            take: take.id.clone(),
            mirrored,
            start,
            keyframe,
        });
        start += config.stride;
    }
    specs
}

fn find_take<'a>(dataset: &'a PairDataset, id: &str) -> Result<&'a Take, DataError> {
    dataset.take(id).ok_or_else(|| {
        DataError::Parameter(format!(
            "dataset {} has no take '{id}'",
            dataset.dir.display()
        ))
    })
}

/// The takes as recorded, then mirrored when the config asks for it.
fn mirrors(config: &WindowConfig) -> impl Iterator<Item = bool> {
    [false, true]
        .into_iter()
        .take(1 + usize::from(config.mirror))
}

/// The keyframes a window starting at `start` of an `n`-frame take may have (inclusive), or
/// `None` when the window or a keyframe at `key_min` does not fit in the take.
fn key_range(n: usize, start: usize, config: &WindowConfig) -> Option<(usize, usize)> {
    (start + config.frames() <= n && start + config.key_min < n).then(|| {
        (
            start + config.key_min,
            start + config.key_max.min(n - 1 - start),
        )
    })
}

/// A keyframe drawn uniformly from the inclusive range `lo..=hi`.
fn draw_keyframe(rng: &mut SplitMix64, (lo, hi): (usize, usize)) -> usize {
    lo + (rng.next_u64() % (hi - lo + 1) as u64) as usize
}

/// One take (or its mirror image) a [`WindowSource`] draws from: its joints in world.
#[derive(Clone, Debug)]
struct SourceTake {
    id: String,
    mirrored: bool,
    world: [Vec<Vec<JointFeature>>; 2],
}

/// Training windows drawn afresh: every frame of every take (and its mirror) a window fits at
/// may start one, and each draw picks a new keyframe in `key_min..=key_max`, so the network
/// sees each stretch of motion aimed at many keyposes rather than one per `stride` frames.
/// Holds the takes' joints in world, not the windows, so it is small.
#[derive(Clone, Debug)]
pub struct WindowSource {
    config: WindowConfig,
    map: JointMap,
    takes: Vec<SourceTake>,
    /// (take, start frame, its keyframe range) of every window that fits.
    starts: Vec<(usize, usize, (usize, usize))>,
}

impl WindowSource {
    pub fn new(
        dataset: &PairDataset,
        take_ids: &[String],
        config: &WindowConfig,
    ) -> Result<Self, DataError> {
        config.check()?;
        let map = dataset.joint_map.clone();
        let mut takes = Vec::new();
        let mut starts = Vec::new();
        let speeds: Vec<f32> = std::iter::once(1.0)
            .chain(config.speeds.iter().copied())
            .collect();
        for id in take_ids {
            let take = find_take(dataset, id)?;
            for mirrored in mirrors(config) {
                for &speed in &speeds {
                    let world = world_features(take, &map, mirrored, speed);
                    let n = world[0].len().min(world[1].len());
                    let index = takes.len();
                    starts.extend(
                        (0..n).map_while(|s| key_range(n, s, config).map(|r| (index, s, r))),
                    );
                    takes.push(SourceTake {
                        id: id.clone(),
                        mirrored,
                        world,
                    });
                }
            }
        }
        Ok(Self {
            config: config.clone(),
            map,
            takes,
            starts,
        })
    }

    /// Start frames a window may be drawn at, over all takes.
    pub fn len(&self) -> usize {
        self.starts.len()
    }

    pub fn is_empty(&self) -> bool {
        self.starts.is_empty()
    }

    /// `count` windows, each at a start drawn uniformly and aimed at a keyframe drawn uniformly
    /// from those its start allows; empty when no window fits.
    pub fn draw(&self, rng: &mut SplitMix64, count: usize) -> Windows {
        let mut out = Windows::empty(&self.config, self.map.len());
        if self.starts.is_empty() {
            return out;
        }
        for _ in 0..count {
            let (t, start, range) =
                self.starts[(rng.next_u64() % self.starts.len() as u64) as usize];
            let take = &self.takes[t];
            let keyframe = draw_keyframe(rng, range);
            let spec = WindowSpec {
                take: take.id.clone(),
                mirrored: take.mirrored,
                start,
                keyframe,
            };
            push_window(&mut out, &take.world, &self.map, spec);
        }
        out
    }
}

/// FNV-1a, to turn a take id into seed bits that do not depend on the take's position.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Per character, per frame, the map's joints in world. Computed once per take, since windows
/// overlap; equal to `pose_features(skeleton, pose, &IDENTITY)` restricted to the map.
///
/// At `speed` other than 1 the clips are resampled first, so that the motion plays `speed`
/// times as fast at the capture's frame rate.
fn world_features(
    take: &Take,
    map: &JointMap,
    mirrored: bool,
    speed: f32,
) -> [Vec<Vec<JointFeature>>; 2] {
    take.clips().map(|clip| {
        let clip = if mirrored {
            mirror_clip(clip)
        } else {
            clip.clone()
        };
        let clip = if speed == 1.0 {
            clip
        } else {
            clip.resampled(clip.fps / speed)
        };
        clip.poses
            .iter()
            .map(|pose| {
                let world = clip.skeleton.world_transforms(pose);
                map.indices
                    .iter()
                    .map(|&i| JointFeature::from_transform(&world[i]))
                    .collect()
            })
            .collect()
    })
}

fn push_root(out: &mut Vec<f32>, t: &Transform) {
    out.extend(t.translation.to_array());
    out.extend(t.rotation.to_array());
}

fn push_features(out: &mut Vec<f32>, features: &[JointFeature], to_frame: &Transform) {
    for f in features {
        out.extend(f.transformed(to_frame).to_array());
    }
}

fn push_window(
    out: &mut Windows,
    world: &[Vec<Vec<JointFeature>>; 2],
    map: &JointMap,
    spec: WindowSpec,
) {
    let roots = world.each_ref().map(|frames| {
        let positions: Vec<_> = frames[spec.keyframe].iter().map(|f| f.position).collect();
        character_root(&positions, &map.body)
    });
    let to_key = roots.map(|r| r.inverse());
    for t in 0..out.config.frames() {
        let frame = spec.start + t;
        let data = if t < out.config.context {
            &mut out.context
        } else {
            &mut out.target
        };
        for c in 0..2 {
            push_features(data, &world[c][frame], &to_key[c]);
        }
    }
    for c in 0..2 {
        push_features(&mut out.keypose, &world[c][spec.keyframe], &to_key[c]);
        push_root(&mut out.keypose_root, &roots[c]);
        push_root(&mut out.partner_root, &(to_key[c] * roots[1 - c]));
    }
    out.specs.push(spec);
}
