//! Inference for the editor and the command line: from both characters' recent frames and their
//! keyposes to the next 10-frame chunk of both, and on until the keyposes are reached.

use std::ops::ControlFlow;
use std::path::Path;

use candle_core::{Device, Tensor};
use duet_data::JointMap;
use duet_data::rng::SplitMix64;
use duet_motion::Transform;
use duet_motion::features::{Frame, JointFeature, change_frame};
use duet_motion::root::character_root;
use duet_motion::separation::{Bodies, Contact};

use crate::checkpoint::{self, CheckpointError, CheckpointMeta};
use crate::config::Ablation;
use crate::encoder::C;
use crate::inbetween::StepInput;
use crate::model::Model;
use crate::normalise::Normaliser;
use crate::space::{Rigid, rigid_rows};

#[derive(Debug, thiserror::Error)]
pub enum InferenceError {
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error(transparent)]
    Candle(#[from] candle_core::Error),
    #[error("character {character} needs {needed} frames of history, got {got}")]
    ShortHistory {
        character: usize,
        needed: usize,
        got: usize,
    },
    #[error("a pose has {got} joints, the model has {expected}")]
    JointCount { expected: usize, got: usize },
    #[error("the input holds a non-finite value (character {0})")]
    NonFiniteInput(usize),
    #[error("the network produced a non-finite value; the chunk is discarded")]
    NonFiniteOutput,
}

/// A loaded model ready to in-between.
#[derive(Debug)]
pub struct Inbetweener {
    model: Model,
    meta: CheckpointMeta,
    norm: Normaliser,
    device: Device,
    /// Pass every chunk through the motion refiner (off in the no-refiner ablation).
    pub use_refiner: bool,
    /// A blended model's share of its linear prior in every frame ([`Self::set_prior_share`]);
    /// the checkpoint's `prior_blend` until changed.
    prior_share: f32,
    /// Both characters' bodies, for separation and contacts.
    bodies: Bodies,
    /// The model's reduced skeleton and the limbs it draws reaching, made once for
    /// [`Self::drawn`] (which runs on every settled frame).
    drawing: (duet_motion::Skeleton, Vec<duet_motion::reach::Limb>),
}

/// A segment's plan by the model's linear prior ([`Inbetweener::plan`]): its bend over the
/// segment, made once from the history at the segment's start.
#[derive(Clone, Debug)]
pub struct SegmentPlan {
    /// (2, 1 + frames, J, C): see [`crate::inbetween::CrossSpaceInbetweener::plan`].
    bend: Tensor,
    /// History frames at the segment's start.
    start: usize,
}

/// One step's input with the keypose roots that turn its output back into world frames.
struct Prepared {
    input: StepInput,
    roots: [Transform; 2],
}

/// How far to go towards each keypose, and what to do to each frame on the way.
#[derive(Clone, Debug, PartialEq)]
pub struct ReachOptions {
    /// A keypose is reached when each character's mean joint distance to it is below this (m).
    pub threshold_m: f32,
    /// At most this many chunks past a keypose's frame while it is not reached.
    pub max_chunks: usize,
    /// Take the overlap between the two bodies out of every generated frame
    /// ([`duet_motion::separation`]); keypose frames are never changed.
    pub separate: bool,
    /// Contacts held on the frames of their ranges (after separation).
    pub contacts: Vec<Contact>,
}

impl Default for ReachOptions {
    fn default() -> Self {
        Self {
            threshold_m: 0.08,
            max_chunks: 3,
            separate: true,
            contacts: Vec::new(),
        }
    }
}

impl ReachOptions {
    /// The network's frames as they are: no separation, no contacts.
    pub fn raw() -> Self {
        Self {
            separate: false,
            ..Self::default()
        }
    }
}

/// Frames over which separation and contacts ease in from a frame that must not move (a
/// keypose, the last history frame): the frame next to it moves a fifth as much as it would.
pub const SETTLE_RAMP_FRAMES: usize = 5;
/// The share of a frame's separation on the ground carried on to the next frame.
pub const CARRY_FADE: f32 = 0.9;

/// Generated motion of both characters, and where each keypose was reached.
#[derive(Clone, Debug, Default)]
pub struct Generated {
    pub frames: [Vec<Frame>; 2],
    /// For each keypose: the generated frame (count) at which it was reached or given up, and the
    /// mean joint distance of both characters to it there.
    pub reached: Vec<(usize, [f32; 2])>,
}

/// How the interaction latent z is chosen for each chunk.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Noise {
    /// z is its predicted mean: the same input always gives the same motion.
    #[default]
    Mean,
    /// z is sampled around its mean with standard normal noise drawn from this seed, a fresh
    /// draw per chunk: another seed gives another, equally plausible, interaction.
    Seeded(u64),
}

impl Noise {
    /// `Some(seed)` samples, `None` uses the mean.
    pub fn from_seed(seed: Option<u64>) -> Self {
        seed.map_or(Noise::Mean, Noise::Seeded)
    }
}

/// One chunk as [`Inbetweener::stream`] hands it out.
#[derive(Debug)]
pub struct StreamChunk<'a> {
    /// Index of the chunk's first frame after the history.
    pub start: usize,
    /// The chunk's frames of each character (fewer than a full chunk where a keypose's frame
    /// falls inside it).
    pub frames: [&'a [Frame]; 2],
    /// The keypose (index into the keyposes) the chunk heads for.
    pub keypose: usize,
    /// Set when this chunk ends that keypose's segment: the generated frame count there, and
    /// each character's mean joint distance to the keypose.
    pub reached: Option<(usize, [f32; 2])>,
}

/// Standard normal samples (Box-Muller) from a deterministic stream.
fn normal_samples(rng: &mut SplitMix64, n: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(n + 1);
    while out.len() < n {
        // 1 - unit() lies in (0, 1]: the logarithm stays finite.
        let u1 = 1.0 - rng.unit();
        let u2 = rng.unit();
        let r = (-2.0 * u1.ln()).sqrt();
        let a = std::f32::consts::TAU * u2;
        out.push(r * a.cos());
        out.push(r * a.sin());
    }
    out.truncate(n);
    out
}

/// Mean joint distance between two frames of one character (m).
pub fn mean_distance(a: &[JointFeature], b: &[JointFeature]) -> f32 {
    let n = a.len().min(b.len()).max(1);
    a.iter()
        .zip(b)
        .map(|(x, y)| x.position.distance(y.position))
        .sum::<f32>()
        / n as f32
}

impl Inbetweener {
    pub fn load(path: &Path) -> Result<Self, CheckpointError> {
        let (model, meta) = checkpoint::load(path)?;
        Self::new(model, meta)
    }

    /// Loads a checkpoint held in memory (the embedded default model). `name` only labels it
    /// in errors.
    pub fn from_bytes(bytes: &[u8], name: &Path) -> Result<Self, CheckpointError> {
        let (model, meta) = checkpoint::load_bytes(bytes, name)?;
        Self::new(model, meta)
    }

    pub fn new(model: Model, meta: CheckpointMeta) -> Result<Self, CheckpointError> {
        let device = Device::Cpu;
        let norm = Normaliser::new(&meta.stats, model.config.joints, &device)?;
        let use_refiner = model.config.ablation != Ablation::NoRefiner;
        let prior_share = model.config.prior_blend;
        let bodies = Bodies::new(&meta.skeleton, &meta.joint_map.indices);
        let drawing = (
            meta.joint_map.reduced_skeleton(&meta.skeleton),
            if model.config.reach_limbs {
                meta.joint_map.limbs(&meta.skeleton)
            } else {
                Vec::new()
            },
        );
        Ok(Self {
            model,
            meta,
            norm,
            device,
            use_refiner,
            prior_share,
            bodies,
            drawing,
        })
    }

    /// The linear prior's share of every frame a blended model puts out (the network's the
    /// rest); `None` for a model that is not a blend.
    pub fn prior_share(&self) -> Option<f32> {
        (self.model.config.prior_blend > 0.0).then_some(self.prior_share)
    }

    /// Sets a blended model's prior share, clamped to 0 (the network alone) to 1 (the prior
    /// alone); a NaN leaves it as it is, and a model that is not a blend has none to set.
    /// Returns the share in effect.
    pub fn set_prior_share(&mut self, share: f32) -> Option<f32> {
        if self.model.config.prior_blend > 0.0 && !share.is_nan() {
            self.prior_share = share.clamp(0.0, 1.0);
        }
        self.prior_share()
    }

    pub fn meta(&self) -> &CheckpointMeta {
        &self.meta
    }

    pub fn joint_map(&self) -> &JointMap {
        &self.meta.joint_map
    }

    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Both characters' bodies as separation and contacts see them.
    pub fn bodies(&self) -> &Bodies {
        &self.bodies
    }

    /// Each keypose's deepest overlap between its two characters (m, 0 where they are apart):
    /// separation never changes a keypose, so one that overlaps is the user's to fix.
    pub fn keypose_overlaps(&self, keyposes: &[([Frame; 2], usize)]) -> Vec<f32> {
        keyposes
            .iter()
            .map(|(key, _)| self.bodies.penetration([&key[0], &key[1]]))
            .collect()
    }

    /// A frame as it is drawn and exported: re-posed through the skeleton (rotations from the
    /// hips down, limbs reaching where the model says so), back as features. A network's
    /// positions and rotations do not agree exactly, so a joint is drawn a few centimetres from
    /// its predicted position.
    fn drawn(&self, frame: &[JointFeature]) -> Frame {
        let meta = &self.meta;
        let (reduced, limbs) = &self.drawing;
        let pose = meta
            .joint_map
            .full_pose_on(&meta.skeleton, reduced, limbs, frame);
        let world = meta.skeleton.world_transforms(&pose);
        meta.joint_map
            .indices
            .iter()
            .filter_map(|&i| world.get(i).map(JointFeature::from_transform))
            .collect()
    }

    /// Holds a contact where it is seen: `blend` of the way from where the held joint is drawn
    /// to the partner's point as drawn, correcting the IK's target by how far the joint is drawn
    /// from its feature position (three rounds: the correction changes as the chain turns).
    fn hold_drawn(
        &self,
        mover: &mut Frame,
        partner: &[JointFeature],
        contact: &duet_motion::separation::HeldContact,
        blend: f32,
    ) {
        let drawn_partner = self.drawn(partner);
        let Some(target) = self.bodies.contact_target(contact, &drawn_partner) else {
            return;
        };
        let joint = contact.joint;
        let Some(start) = self.drawn(mover).get(joint).map(|f| f.position) else {
            return;
        };
        let goal = start.lerp(target, blend.clamp(0.0, 1.0));
        for _ in 0..3 {
            let (Some(seen), Some(feature)) = (
                self.drawn(mover).get(joint).map(|f| f.position),
                mover.get(joint).map(|f| f.position),
            ) else {
                return;
            };
            if seen.distance(goal) < 0.002 {
                return;
            }
            self.bodies
                .hold(mover, contact, goal - (seen - feature), 1.0);
        }
    }

    /// Separation and contacts on frames `range` of `all` (indices into the whole motion,
    /// history included; generated frames start at `start`), easing to nothing towards the
    /// frames in `fixed`, which are left as they are.
    ///
    /// `carry` holds each character's separation on the ground from the frame before: it is
    /// applied again (fading by [`CARRY_FADE`] a frame) before the frame's own, so that a body
    /// once pushed aside stays aside instead of snapping back and being pushed again, and
    /// where the two were pushed past each other, they do not flip sides. It starts at zero in
    /// each chunk: a chunk is made from the settled frames before it, so the network's new
    /// frames already stand about where those were pushed to, and adding the push again
    /// jumped a body by it (1.7 m in one frame over a 3000-frame gap).
    fn settle(
        &self,
        all: &mut [Vec<Frame>; 2],
        range: std::ops::Range<usize>,
        start: usize,
        fixed: &[usize],
        options: &ReachOptions,
        carry: &mut [glam::Vec3; 2],
    ) {
        if !options.separate && options.contacts.is_empty() {
            return;
        }
        *carry = [glam::Vec3::ZERO; 2];
        for i in range {
            let near = fixed
                .iter()
                .map(|&f| f.abs_diff(i))
                .min()
                .unwrap_or(usize::MAX);
            let ease = (near as f32 / SETTLE_RAMP_FRAMES as f32).min(1.0);
            if ease <= 0.0 {
                *carry = [glam::Vec3::ZERO; 2];
                continue;
            }
            // Keypose numbering: 1 is the first generated frame.
            let frame = i + 1 - start;
            let held: Vec<(Contact, f32)> = options
                .contacts
                .iter()
                .map(|c| (*c, c.blend_at(frame) * ease))
                .filter(|(_, b)| *b > 0.0)
                .collect();
            let [a, b] = all;
            let (Some(fa), Some(fb)) = (a.get_mut(i), b.get_mut(i)) else {
                return;
            };
            if options.separate {
                let raw = [fa.first(), fb.first()].map(|f| f.map(|j| j.position));
                self.bodies.shift(fa, carry[0] * ease);
                self.bodies.shift(fb, carry[1] * ease);
                // What is seen is the frame as drawn, whose joints sit a few centimetres from
                // the network's own positions: where the drawn bodies overlap, the frame
                // becomes its drawn self (positions and turns that agree, which every chain
                // keeps agreeing) and is separated as such.
                let (da, db) = (self.drawn(fa), self.drawn(fb));
                if da.len() == fa.len()
                    && db.len() == fb.len()
                    && self.bodies.penetration([&da, &db]) > duet_motion::separation::SLACK_M
                {
                    *fa = da;
                    *fb = db;
                }
                let mut exempt: [Vec<usize>; 2] = [Vec::new(), Vec::new()];
                for (c, _) in &held {
                    let mover = c.held.character.min(1);
                    exempt[mover].push(c.held.joint);
                    exempt[1 - mover].push(c.held.partner_joint);
                }
                self.bodies
                    .separate([fa, fb], ease, [&exempt[0], &exempt[1]]);
                let now = [fa.first(), fb.first()].map(|f| f.map(|j| j.position));
                for c in 0..2 {
                    carry[c] = match (raw[c], now[c]) {
                        (Some(r), Some(n)) if (n - r).is_finite() => {
                            let d = n - r;
                            glam::Vec3::new(d.x, 0.0, d.z) * CARRY_FADE
                        }
                        _ => glam::Vec3::ZERO,
                    };
                }
            }
            for (c, blend) in &held {
                let (mover, partner) = if c.held.character == 0 {
                    (&mut *fa, &*fb)
                } else {
                    (&mut *fb, &*fa)
                };
                self.hold_drawn(mover, partner, &c.held, *blend);
            }
        }
    }

    fn keypose_root(&self, keypose: &[JointFeature]) -> Transform {
        let positions: Vec<glam::Vec3> = keypose.iter().map(|f| f.position).collect();
        character_root(&positions, &self.meta.joint_map.body)
    }

    /// The network's input for one step (see [`Self::step`]), checked.
    fn prepare(
        &self,
        history: [&[Frame]; 2],
        keypose: [&[JointFeature]; 2],
        frames_to_key: usize,
    ) -> Result<Prepared, InferenceError> {
        let config = &self.model.config;
        let j = config.joints;
        // Sizes first: the roots index into the keyposes' joints.
        if let Some(k) = keypose.iter().find(|k| k.len() != j) {
            return Err(InferenceError::JointCount {
                expected: j,
                got: k.len(),
            });
        }
        let roots = [self.keypose_root(keypose[0]), self.keypose_root(keypose[1])];
        let (mut ctx, mut keys) = (
            Vec::with_capacity(2 * config.context * j * C),
            Vec::with_capacity(2 * j * C),
        );
        let (mut rot, mut trans) = (Vec::new(), Vec::new());
        for c in 0..2 {
            if history[c].len() < config.context {
                return Err(InferenceError::ShortHistory {
                    character: c,
                    needed: config.context,
                    got: history[c].len(),
                });
            }
            if keypose[c].len() != j {
                return Err(InferenceError::JointCount {
                    expected: j,
                    got: keypose[c].len(),
                });
            }
            let own_key = change_frame(keypose[c], &Transform::IDENTITY, &roots[c]);
            for frame in &history[c][history[c].len() - config.context..] {
                if frame.len() != j {
                    return Err(InferenceError::JointCount {
                        expected: j,
                        got: frame.len(),
                    });
                }
                let own = change_frame(frame, &Transform::IDENTITY, &roots[c]);
                for (f, k) in own.iter().zip(&own_key) {
                    let (f, k) = (f.to_array(), k.to_array());
                    ctx.extend(f.iter().zip(k).map(|(a, b)| a - b));
                }
            }
            keys.extend(own_key.iter().flat_map(|k| k.to_array()));
            let (r, t) = rigid_rows(&(roots[1 - c].inverse() * roots[c]));
            rot.extend(r);
            trans.extend(t);
            if ctx.iter().chain(&keys).any(|v| !v.is_finite()) {
                return Err(InferenceError::NonFiniteInput(c));
            }
        }
        let keypose_raw = Tensor::from_vec(keys, (2, j, C), &self.device)?;
        let input = StepInput {
            context: self.norm.normalise_offsets(&Tensor::from_vec(
                ctx,
                (2, config.context, j, C),
                &self.device,
            )?)?,
            keypose: self.norm.normalise_keypose(&keypose_raw)?,
            keypose_raw,
            to_partner: Rigid::new(rot, trans, &self.device)?,
            frames_to_key: vec![frames_to_key as f32; 2],
            truth: None,
            mean_latent: None,
            plan: None,
        };
        Ok(Prepared { input, roots })
    }

    /// The next chunk of both characters. `history[c]` holds at least `context` frames (the last
    /// ones are used); `keypose[c]` is the target pose in world space, to be reached
    /// `frames_to_key` frames after the last history frame. `noise` (2, latent)
    /// samples the interaction latent for diversity; `None` uses its mean. A model with a
    /// linear prior plans the segment from this history, as if it started here; a segment of
    /// several chunks plans once ([`Self::plan`]) and steps with [`Self::step_planned`].
    pub fn step(
        &self,
        history: [&[Frame]; 2],
        keypose: [&[JointFeature]; 2],
        frames_to_key: usize,
        noise: Option<&Tensor>,
    ) -> Result<[Vec<Frame>; 2], InferenceError> {
        self.step_planned(history, keypose, frames_to_key, None, noise)
    }

    /// The linear prior's plan for the segment that starts after `history` towards `keypose`,
    /// due `frames_to_key` frames after the last history frame (arguments as for
    /// [`Self::step`]); `None` for a model without a linear prior.
    pub fn plan(
        &self,
        history: [&[Frame]; 2],
        keypose: [&[JointFeature]; 2],
        frames_to_key: usize,
    ) -> Result<Option<SegmentPlan>, InferenceError> {
        if self.model.config.linear_prior == 0 {
            return Ok(None);
        }
        let prepared = self.prepare(history, keypose, frames_to_key)?;
        let bend = self.model.generator.plan(
            &prepared.input.context,
            &prepared.input.keypose_raw,
            &self.norm,
            &prepared.input.frames_to_key,
            frames_to_key.saturating_add(1),
        )?;
        Ok(bend.map(|bend| SegmentPlan {
            bend,
            start: history[0].len(),
        }))
    }

    /// [`Self::step`] within a planned segment: `plan`, from [`Self::plan`] with the history
    /// as it was at the segment's start and the same keypose, or `None` to plan from this
    /// history.
    pub fn step_planned(
        &self,
        history: [&[Frame]; 2],
        keypose: [&[JointFeature]; 2],
        frames_to_key: usize,
        plan: Option<&SegmentPlan>,
        noise: Option<&Tensor>,
    ) -> Result<[Vec<Frame>; 2], InferenceError> {
        let config = &self.model.config;
        let j = config.joints;
        let Prepared { mut input, roots } = self.prepare(history, keypose, frames_to_key)?;
        if let Some(plan) = plan {
            let elapsed = history[0].len().saturating_sub(plan.start);
            input.plan = Some(crate::inbetween::plan_window(
                &plan.bend,
                elapsed,
                config.chunk,
            )?);
        }
        let run = |noise: Option<&Tensor>| -> candle_core::Result<(Tensor, Option<Tensor>)> {
            let out = self
                .model
                .generator
                .step(&input, &self.norm, noise, false)?;
            let chunk = if self.use_refiner {
                self.model
                    .refiner
                    .forward(&out.chunk, Some(&out.weight), false)?
            } else {
                out.chunk
            };
            Ok((chunk, out.floor))
        };
        let (chunk, floor) = run(noise)?;
        // Blended with the linear prior's own in-between, in keypose offsets (a frame on the
        // keypose stays on it; forward and up vectors are normalised when drawn). The blend
        // moves the network's mean in-between, (1 - w) mean + w prior; a sampled latent's
        // departure from that mean is kept whole, so sampling varies the motion as much as the
        // network alone does.
        let chunk = match floor {
            Some(floor) => {
                let w = f64::from(self.prior_share);
                let mean = match noise {
                    Some(_) => run(None)?.0,
                    None => chunk.clone(),
                };
                (chunk + ((floor - mean)? * w)?)?
            }
            None => chunk,
        };
        let absolute = self.norm.offsets_to_absolute(&chunk, &input.keypose_raw)?;
        let values: Vec<f32> = absolute.flatten_all()?.to_vec1()?;
        if values.iter().any(|v| !v.is_finite()) {
            return Err(InferenceError::NonFiniteOutput);
        }
        let per_character = config.chunk * j * C;
        let frames = [0, 1].map(|c| {
            values[c * per_character..(c + 1) * per_character]
                .chunks_exact(j * C)
                .map(|frame| {
                    let own: Vec<JointFeature> = frame
                        .chunks_exact(C)
                        .map(|f| {
                            let mut a = [0f32; C];
                            a.copy_from_slice(f);
                            JointFeature::from_slice(&a)
                        })
                        .collect();
                    change_frame(&own, &roots[c], &Transform::IDENTITY)
                })
                .collect::<Vec<Frame>>()
        });
        Ok(frames)
    }

    /// In-betweens towards each keypose in turn. Each keypose comes with the number of frames
    /// after the previous one (or after the history) at which it should be reached: chunks are
    /// generated up to that frame, then, while either character is still further than the
    /// threshold from it, up to `max_chunks` more with no time left, before moving on.
    pub fn inbetween(
        &self,
        history: [Vec<Frame>; 2],
        keyposes: &[([Frame; 2], usize)],
        options: &ReachOptions,
    ) -> Result<Generated, InferenceError> {
        self.stream(history, keyposes, options, Noise::Mean, |_| {
            ControlFlow::Continue(())
        })
    }

    /// [`Self::inbetween`], handing each chunk to `on_chunk` as soon as it is made. When
    /// `on_chunk` breaks, generation stops there and what was made so far is returned (its
    /// `reached` lists only the keyposes whose segments were completed).
    pub fn stream<F>(
        &self,
        history: [Vec<Frame>; 2],
        keyposes: &[([Frame; 2], usize)],
        options: &ReachOptions,
        noise: Noise,
        on_chunk: F,
    ) -> Result<Generated, InferenceError>
    where
        F: FnMut(&StreamChunk<'_>) -> ControlFlow<()>,
    {
        let latent = self.model.config.latent;
        let mut rng = match noise {
            Noise::Mean => None,
            Noise::Seeded(seed) => Some(SplitMix64::new(seed)),
        };
        let draw = || match rng.as_mut() {
            Some(rng) => Ok(Some(Tensor::from_vec(
                normal_samples(rng, 2 * latent),
                (2, latent),
                &self.device,
            )?)),
            None => Ok(None),
        };
        self.stream_drawing(history, keyposes, options, draw, on_chunk)
    }

    /// [`Self::stream`] with one sample of the interaction latent held for every chunk: `eps`
    /// is its standard normal noise, shape (2, latent), one row per character; `None` uses the
    /// mean. `duet eval` scores a sample's whole in-between this way.
    pub fn stream_with_latent<F>(
        &self,
        history: [Vec<Frame>; 2],
        keyposes: &[([Frame; 2], usize)],
        options: &ReachOptions,
        eps: Option<&Tensor>,
        on_chunk: F,
    ) -> Result<Generated, InferenceError>
    where
        F: FnMut(&StreamChunk<'_>) -> ControlFlow<()>,
    {
        let draw = || Ok(eps.cloned());
        self.stream_drawing(history, keyposes, options, draw, on_chunk)
    }

    /// The stream itself, with `draw` giving each chunk's latent noise in turn.
    fn stream_drawing<D, F>(
        &self,
        history: [Vec<Frame>; 2],
        keyposes: &[([Frame; 2], usize)],
        options: &ReachOptions,
        mut draw: D,
        mut on_chunk: F,
    ) -> Result<Generated, InferenceError>
    where
        D: FnMut() -> Result<Option<Tensor>, InferenceError>,
        F: FnMut(&StreamChunk<'_>) -> ControlFlow<()>,
    {
        let chunk = self.model.config.chunk.max(1);
        let mut all = history;
        let start = [all[0].len(), all[1].len()];
        let mut reached = Vec::with_capacity(keyposes.len());
        let mut due = start[0];
        // Frames separation and contacts leave alone: the last history frame, and each
        // keypose's frame once its segment is known.
        let mut fixed: Vec<usize> = vec![start[0].saturating_sub(1)];
        let mut carry = [glam::Vec3::ZERO; 2];
        let finish = |mut all: [Vec<Frame>; 2], reached| {
            let frames = [all[0].split_off(start[0]), all[1].split_off(start[1])];
            Generated { frames, reached }
        };
        for (index, (key, frames)) in keyposes.iter().enumerate() {
            due += frames;
            fixed.push(due.saturating_sub(1));
            let mut extra = 0;
            let plan = self.plan(
                [&all[0], &all[1]],
                [&key[0], &key[1]],
                due.saturating_sub(all[0].len()).saturating_sub(1),
            )?;
            loop {
                let now = all[0].len();
                let left = due.saturating_sub(now);
                let eps = draw()?;
                let chunk_frames = self.step_planned(
                    [&all[0], &all[1]],
                    [&key[0], &key[1]],
                    left.saturating_sub(1),
                    plan.as_ref(),
                    eps.as_ref(),
                )?;
                // Stop at the keypose's frame when it falls inside this chunk.
                let keep = if left > 0 { left.min(chunk) } else { chunk };
                for (c, frames) in chunk_frames.into_iter().enumerate() {
                    all[c].extend(frames.into_iter().take(keep));
                }
                let made = all[0].len().min(all[1].len());
                self.settle(
                    &mut all,
                    made - keep..made,
                    start[0],
                    &fixed,
                    options,
                    &mut carry,
                );
                let distances = [0, 1].map(|c| {
                    all[c]
                        .last()
                        .map_or(f32::INFINITY, |f| mean_distance(f, &key[c]))
                });
                let done = all[0].len() >= due
                    && (distances.iter().all(|d| *d < options.threshold_m)
                        || extra >= options.max_chunks);
                if all[0].len() >= due && !done {
                    extra += 1;
                }
                let generated = all[0].len() - start[0];
                let first = [all[0].len() - keep, all[1].len() - keep];
                let flow = on_chunk(&StreamChunk {
                    start: generated - keep,
                    frames: [&all[0][first[0]..], &all[1][first[1]..]],
                    keypose: index,
                    reached: done.then_some((generated, distances)),
                });
                if done {
                    reached.push((generated, distances));
                }
                if flow.is_break() {
                    return Ok(finish(all, reached));
                }
                if done {
                    break;
                }
            }
            due = due.max(all[0].len());
        }
        Ok(finish(all, reached))
    }
}
