//! The scene: two characters, each with a start history and a sequence of keyposes, and the
//! user's edits of the keyposes' roots. Plain data, saved as JSON.
//!
//! Every pose is stored as captured, in world space, as the network's joint features
//! ([`JointFeature::to_array`] per joint). The user's edit of a keypose is kept apart from the
//! captured pose: a rotation about the vertical through the keypose's ground point, then a
//! translation on the ground.
//!
//! A keypose *as shown* (drawn, posed, sent to the network) is its stored pose moved by
//! [`Keypose::placement`]: one rigid motion per keypose and character, about one ground point
//! (under the root joint of the pose as first captured), so that posing a joint, even the hips,
//! never moves the point the edit turns about. [`SceneDoc::keypose_world`] gives a keypose as
//! shown and [`SceneEdit::SetPose`] takes one back; nothing else converts between the two.

use duet_motion::Transform;
use duet_motion::features::{Frame, JointFeature};
use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};

/// The scene file format this version writes and reads.
pub const FORMAT: u32 = 1;
/// Frames of start history each character needs (the network's context).
pub const MIN_HISTORY: usize = 20;
/// A keypose's root may be at most this far (metres, on the ground) from where its character
/// ends the history: further is surely a mistake (a typo in a numeric field).
pub const MAX_DISTANCE_M: f32 = 20.0;
/// At most this many frames (100 s at 30 fps) from one keypose to the next.
pub const MAX_GAP_FRAMES: usize = 3000;
/// At most this many frames to the last keypose (20 minutes at 30 fps): the in-between of
/// both characters is held in memory several times over (the stream, the track, the
/// interpolation fallback), about 4 KB a frame for the 52-joint sparring skeleton.
pub const MAX_SCENE_FRAMES: usize = 36_000;
/// The frame rates a scene may have: those a BVH file that duet reads can carry (a frame time
/// from 10 s down to 10 microseconds), so that every scene exports.
pub const FPS_RANGE: std::ops::RangeInclusive<f32> = 0.1..=100_000.0;
/// The joint whose ground projection is a keypose's ground point (where its root edit turns
/// and where its distance is measured): the network's first joint, the skeleton root (a
/// `JointMap` always starts with it).
pub const ROOT_JOINT: usize = 0;

/// At most this many keyposes in a scene (one every 2 s of the longest scene is 600; the window
/// draws each as a ghost, and 1000 kept it black for 40 s in 3 GB).
pub const MAX_KEYPOSES: usize = 500;
/// At most this many characters in a keypose's label.
pub const MAX_LABEL_CHARS: usize = 1000;
/// A root edit's yaw may be at most this many degrees either way (2777 turns): past it the
/// turn is a number, not an angle (1e30 degrees has no meaningful sine in single precision).
pub const MAX_YAW_DEGREES: f32 = 1e6;
/// Every joint of a stored pose lies within this distance (m) of the pose's root joint: a
/// person spans 2 to 3 m at most.
pub const MAX_SPREAD_M: f32 = 5.0;

/// One frame of one character: per network joint, [`JointFeature::to_array`].
pub type FrameData = Vec<[f32; 9]>;

/// The document the editor edits and saves.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneDoc {
    /// [`FORMAT`].
    pub format: u32,
    /// The network's joint names; a model must have exactly these.
    pub joints: Vec<String>,
    /// Frames per second of the history and of the generated motion.
    pub fps: f32,
    /// At least [`MIN_HISTORY`] frames per character, world space.
    pub history: [Vec<FrameData>; 2],
    /// Strictly increasing `frame`.
    pub keyposes: Vec<Keypose>,
    /// Contacts the in-between holds (absent in scenes written before contacts existed).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub contacts: Vec<SceneContact>,
}

/// One character's hand, foot or head held to a point on the other over a span of frames.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneContact {
    /// The character whose joint is held: 0 (A) or 1 (B).
    pub character: usize,
    /// The held joint (a hand, foot or head), by name.
    pub joint: String,
    /// The partner's joint the point is on, by name.
    pub partner_joint: String,
    /// The point, in the partner joint's own axes (m).
    pub offset: [f32; 3],
    /// The first and last frame held, counted as keyposes are (both included).
    pub first: usize,
    pub last: usize,
}

impl SceneContact {
    /// "A's RightHand to B's LeftHand", for messages.
    pub fn describe(&self) -> String {
        let name = |c: usize| if c == 0 { "A" } else { "B" };
        format!(
            "{}'s {} to {}'s {}",
            name(self.character),
            self.joint,
            name(1 - self.character.min(1)),
            self.partner_joint
        )
    }
}

/// A contact's offset may be at most this far (m) from its partner joint: it is a point on the
/// partner's body.
pub const MAX_CONTACT_OFFSET_M: f32 = 0.5;
/// At most this many contacts in a scene.
pub const MAX_CONTACTS: usize = 100;

/// A target pose for both characters at one frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Keypose {
    /// Frames after the last history frame (at least 1).
    pub frame: usize,
    /// Both characters' poses as captured, world space.
    pub poses: [FrameData; 2],
    /// The user's edit on top of each captured pose.
    #[serde(default)]
    pub edits: [RootEdit; 2],
    /// Where the pose came from ("sparring frame 412", "in-between frame 57").
    #[serde(default)]
    pub label: String,
    /// The poses as first captured, kept once a joint is posed (`poses` then holds the posed
    /// ones), so the keypose can be reset. Absent in scenes whose keyposes were never posed,
    /// and in every scene written before posing existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub captured: Option<[FrameData; 2]>,
}

impl Keypose {
    /// The poses as captured: the originals when a joint has been posed, else the poses.
    pub fn captured_poses(&self) -> &[FrameData; 2] {
        self.captured.as_ref().unwrap_or(&self.poses)
    }

    /// The ground point character `character`'s root edit turns about: under the root joint
    /// of the pose as captured, so posing never moves it.
    pub fn ground_point(&self, character: usize) -> Vec3 {
        self.captured_poses()
            .get(character)
            .map_or(Vec3::ZERO, |p| root_origin(p, ROOT_JOINT))
    }

    /// From character `character`'s stored pose to the pose as shown: its root edit about
    /// [`Self::ground_point`]. The identity for a character that is not 0 or 1.
    pub fn placement(&self, character: usize) -> Transform {
        match self.edits.get(character) {
            Some(edit) => edit.transform(self.ground_point(character)),
            None => Transform::IDENTITY,
        }
    }

    /// Where character `character`'s root joint stands on the ground as shown.
    pub fn shown_root(&self, character: usize) -> Vec3 {
        let stored = self
            .poses
            .get(character)
            .map_or(Vec3::ZERO, |p| root_origin(p, ROOT_JOINT));
        self.placement(character).transform_point(stored)
    }
}

/// An edit of a keypose's root: turn about the vertical through the root, then move on the
/// ground.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RootEdit {
    /// x and z, metres.
    pub translation: [f32; 2],
    /// About +Y, degrees.
    pub yaw_degrees: f32,
}

/// Which character an edit moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Who {
    A,
    B,
    /// Both together; a rotation turns them about the midpoint of their two roots (one
    /// character alone turns about its own root).
    Both,
}

impl Who {
    fn characters(self) -> &'static [usize] {
        match self {
            Who::A => &[0],
            Who::B => &[1],
            Who::Both => &[0, 1],
        }
    }
}

/// One change to a scene.
#[derive(Clone, Debug, PartialEq)]
pub enum SceneEdit {
    /// Moves the keypose's root(s) by `delta` (x, z metres) on the ground.
    Translate {
        key: usize,
        who: Who,
        delta: [f32; 2],
    },
    /// Turns the keypose's root(s) by `degrees` about +Y.
    Rotate {
        key: usize,
        who: Who,
        degrees: f32,
    },
    /// Sets one character's edit outright (a numeric field).
    SetEdit {
        key: usize,
        character: usize,
        edit: RootEdit,
    },
    /// Moves a keypose in time; it must stay between its neighbours.
    SetFrame {
        key: usize,
        frame: usize,
    },
    /// Replaces one character's pose with `pose` as shown (world space, the keypose's root
    /// edit applied): a posed joint, a mirror, a copied pose. The scene stores it before the
    /// edit ([`Keypose::placement`] undone). The first such edit keeps the captured poses for a
    /// reset.
    SetPose {
        key: usize,
        character: usize,
        pose: Frame,
    },
    /// Gives a keypose back the poses it was captured with.
    ResetPoses {
        key: usize,
    },
    /// Adds a keypose, kept sorted by frame; its frame must not be taken.
    Insert(Keypose),
    /// Removes a keypose; contacts that ran past the new last keypose end there (and one that
    /// began after it goes).
    Remove {
        key: usize,
    },
    /// Adds a contact.
    AddContact(SceneContact),
    RemoveContact {
        index: usize,
    },
    /// Moves a contact's first and last frames.
    RetimeContact {
        index: usize,
        first: usize,
        last: usize,
    },
}

/// Why a scene or an edit is refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SceneError {
    #[error("scene format {found} is not supported (this version reads format {FORMAT})")]
    Format { found: u32 },
    #[error("the scene names no joints")]
    NoJoints,
    #[error("frames per second must be a number from 0.1 to 100000, not {0}")]
    Fps(f32),
    #[error(
        "the last keypose is at frame {frames}; a scene may run to at most {MAX_SCENE_FRAMES} frames"
    )]
    TooLong { frames: usize },
    #[error("character {character} has {got} history frames, at least {MIN_HISTORY} are needed")]
    ShortHistory { character: usize, got: usize },
    #[error("{place} has {got} joints, the scene has {expected}")]
    JointCount {
        place: String,
        expected: usize,
        got: usize,
    },
    #[error("{0} holds a value that is not a finite number")]
    NonFinite(String),
    #[error("keypose {key} is at frame 0; keyposes start at frame 1 after the history")]
    FrameZero { key: usize },
    #[error("keypose {key} is at frame {frame}, not after the previous keypose's frame {previous}")]
    Order {
        key: usize,
        frame: usize,
        previous: usize,
    },
    #[error(
        "keypose {key} is {gap} frames after the previous one; at most {MAX_GAP_FRAMES} are allowed"
    )]
    Gap { key: usize, gap: usize },
    #[error(
        "keypose {key} puts character {character} {distance:.1} m from where its history ends; at most {MAX_DISTANCE_M} m is allowed"
    )]
    TooFar {
        key: usize,
        character: usize,
        distance: f32,
    },
    #[error("the scene has {0} keyposes; at most {MAX_KEYPOSES} are allowed")]
    TooManyKeyposes(usize),
    #[error(
        "the label of keypose {key} has {chars} characters; at most {MAX_LABEL_CHARS} are allowed"
    )]
    LabelTooLong { key: usize, chars: usize },
    #[error(
        "the yaw of keypose {key}, character {character} is {degrees} degrees; at most {MAX_YAW_DEGREES} either way is allowed"
    )]
    Yaw {
        key: usize,
        character: usize,
        degrees: f32,
    },
    #[error(
        "{place} has joint {joint} {distance:.1} m from its root joint; at most {MAX_SPREAD_M} m is allowed"
    )]
    Spread {
        place: String,
        joint: usize,
        distance: f32,
    },
    #[error("there is no keypose {key} (the scene has {count})")]
    NoKeypose { key: usize, count: usize },
    #[error("there is no character {0} (0 or 1)")]
    NoCharacter(usize),
    #[error("a keypose is already at frame {0}")]
    FrameTaken(usize),
    #[error("contact {index} ({what}): {why}")]
    Contact {
        index: usize,
        what: String,
        why: String,
    },
    #[error("there is no contact {index} (the scene has {count})")]
    NoContact { index: usize, count: usize },
    #[error("the scene has {0} contacts; at most {MAX_CONTACTS} are allowed")]
    TooManyContacts(usize),
}

/// A stored frame as network features.
pub fn to_frame(data: &[[f32; 9]]) -> Frame {
    data.iter().map(JointFeature::from_slice).collect()
}

/// Network features as a stored frame.
pub fn from_frame(frame: &[JointFeature]) -> FrameData {
    frame.iter().map(JointFeature::to_array).collect()
}

/// The ground point under a stored frame's root joint.
fn root_origin(data: &[[f32; 9]], root_joint: usize) -> Vec3 {
    data.get(root_joint)
        .map_or(Vec3::ZERO, |j| Vec3::new(j[0], 0.0, j[2]))
}

impl RootEdit {
    /// The rigid motion this edit applies to a pose whose root is at `origin` (on the ground).
    pub fn transform(&self, origin: Vec3) -> Transform {
        let turn = Transform::new(
            Quat::from_rotation_y(self.yaw_degrees.to_radians()),
            Vec3::ZERO,
        );
        let to_origin = Transform::new(Quat::IDENTITY, -origin);
        let back = Transform::new(
            Quat::IDENTITY,
            origin + Vec3::new(self.translation[0], 0.0, self.translation[1]),
        );
        back * turn * to_origin
    }

    pub fn is_finite(&self) -> bool {
        self.translation.iter().all(|v| v.is_finite()) && self.yaw_degrees.is_finite()
    }
}

impl SceneDoc {
    /// Checks counts, finiteness, ordering and distances, naming the first problem found.
    pub fn validate(&self) -> Result<(), SceneError> {
        if self.format != FORMAT {
            return Err(SceneError::Format { found: self.format });
        }
        let joints = self.joints.len();
        if joints == 0 {
            return Err(SceneError::NoJoints);
        }
        if !FPS_RANGE.contains(&self.fps) {
            return Err(SceneError::Fps(self.fps));
        }
        let check_frame = |place: &dyn Fn() -> String, frame: &FrameData| {
            if frame.len() != joints {
                return Err(SceneError::JointCount {
                    place: place(),
                    expected: joints,
                    got: frame.len(),
                });
            }
            if frame.iter().flatten().any(|v| !v.is_finite()) {
                return Err(SceneError::NonFinite(place()));
            }
            let root = Vec3::from_slice(&frame[ROOT_JOINT][..3]);
            for (j, joint) in frame.iter().enumerate() {
                let distance = Vec3::from_slice(&joint[..3]).distance(root);
                if distance > MAX_SPREAD_M {
                    return Err(SceneError::Spread {
                        place: place(),
                        joint: j,
                        distance,
                    });
                }
            }
            Ok(())
        };
        if self.keyposes.len() > MAX_KEYPOSES {
            return Err(SceneError::TooManyKeyposes(self.keyposes.len()));
        }
        for (c, history) in self.history.iter().enumerate() {
            if history.len() < MIN_HISTORY {
                return Err(SceneError::ShortHistory {
                    character: c,
                    got: history.len(),
                });
            }
            for (f, frame) in history.iter().enumerate() {
                check_frame(&|| format!("history frame {f} of character {c}"), frame)?;
            }
        }
        let mut previous = 0;
        for (k, key) in self.keyposes.iter().enumerate() {
            if key.frame == 0 {
                return Err(SceneError::FrameZero { key: k });
            }
            if k > 0 && key.frame <= previous {
                return Err(SceneError::Order {
                    key: k,
                    frame: key.frame,
                    previous,
                });
            }
            if key.frame - previous > MAX_GAP_FRAMES {
                return Err(SceneError::Gap {
                    key: k,
                    gap: key.frame - previous,
                });
            }
            if key.frame > MAX_SCENE_FRAMES {
                return Err(SceneError::TooLong { frames: key.frame });
            }
            previous = key.frame;
            let chars = key.label.chars().count();
            if chars > MAX_LABEL_CHARS {
                return Err(SceneError::LabelTooLong { key: k, chars });
            }
            for c in 0..2 {
                check_frame(&|| format!("keypose {k} of character {c}"), &key.poses[c])?;
                if let Some(captured) = &key.captured {
                    check_frame(
                        &|| format!("the captured keypose {k} of character {c}"),
                        &captured[c],
                    )?;
                }
                if !key.edits[c].is_finite() {
                    return Err(SceneError::NonFinite(format!(
                        "the edit of keypose {k}, character {c}"
                    )));
                }
                let degrees = key.edits[c].yaw_degrees;
                if degrees.abs() > MAX_YAW_DEGREES {
                    return Err(SceneError::Yaw {
                        key: k,
                        character: c,
                        degrees,
                    });
                }
                let end = self.history[c]
                    .last()
                    .map_or(Vec3::ZERO, |f| root_origin(f, ROOT_JOINT));
                let root = key.shown_root(c);
                let distance = root.distance(end);
                if !distance.is_finite() || distance > MAX_DISTANCE_M {
                    return Err(SceneError::TooFar {
                        key: k,
                        character: c,
                        distance,
                    });
                }
            }
        }
        self.validate_contacts()
    }

    /// Checks every contact: its characters and joints exist, the held joint is a hand, foot
    /// or head, its offset is a point near the partner joint, and its frames lie within the
    /// scene (1 to the last keypose's frame, first before last).
    fn validate_contacts(&self) -> Result<(), SceneError> {
        use duet_motion::body::{BodyPart, classify};
        if self.contacts.len() > MAX_CONTACTS {
            return Err(SceneError::TooManyContacts(self.contacts.len()));
        }
        let end = self.keyposes.last().map_or(0, |k| k.frame);
        for (index, contact) in self.contacts.iter().enumerate() {
            let refuse = |why: String| SceneError::Contact {
                index,
                what: contact.describe(),
                why,
            };
            if contact.character > 1 {
                return Err(refuse(format!(
                    "there is no character {} (0 or 1)",
                    contact.character
                )));
            }
            for name in [&contact.joint, &contact.partner_joint] {
                if !self.joints.iter().any(|j| j == name) {
                    return Err(refuse(format!("the scene has no joint named '{name}'")));
                }
            }
            if !matches!(
                classify(&contact.joint),
                BodyPart::Hand | BodyPart::Foot | BodyPart::Head
            ) {
                return Err(refuse(format!(
                    "'{}' is not a hand, foot or head, which is what a contact holds",
                    contact.joint
                )));
            }
            let offset = Vec3::from(contact.offset);
            if !offset.is_finite() || offset.length() > MAX_CONTACT_OFFSET_M {
                return Err(refuse(format!(
                    "its point is {} m from the partner joint; at most {MAX_CONTACT_OFFSET_M} m is allowed",
                    offset.length()
                )));
            }
            if contact.first == 0 || contact.first > contact.last || contact.last > end {
                return Err(refuse(format!(
                    "frames {} to {} are not within the scene (1 to the last keypose's frame, {end}, first not after last)",
                    contact.first, contact.last
                )));
            }
        }
        Ok(())
    }

    /// The contacts as the in-between holds them, joints by index. Contacts naming joints the
    /// scene does not have are left out ([`Self::validate`] refuses them).
    pub fn held_contacts(&self) -> Vec<duet_motion::separation::Contact> {
        use duet_motion::separation::{Contact, HeldContact};
        let index = |name: &str| self.joints.iter().position(|j| j == name);
        self.contacts
            .iter()
            .filter_map(|c| {
                Some(Contact {
                    held: HeldContact {
                        character: c.character.min(1),
                        joint: index(&c.joint)?,
                        partner_joint: index(&c.partner_joint)?,
                        offset: Vec3::from(c.offset),
                    },
                    first: c.first,
                    last: c.last,
                })
            })
            .collect()
    }

    /// The keypose of one character as shown, drawn and sent to the network: the stored pose
    /// moved by [`Keypose::placement`]. An index out of range gives an empty frame.
    pub fn keypose_world(&self, key: usize, character: usize) -> Frame {
        self.shown(key, character, |k| &k.poses)
    }

    /// The keypose of one character as captured (before any posing), placed where the
    /// keypose is shown: what Reset pose would show. An index out of range gives an empty
    /// frame.
    pub fn captured_world(&self, key: usize, character: usize) -> Frame {
        self.shown(key, character, Keypose::captured_poses)
    }

    fn shown(
        &self,
        key: usize,
        character: usize,
        poses: impl Fn(&Keypose) -> &[FrameData; 2],
    ) -> Frame {
        let Some(keypose) = self.keyposes.get(key) else {
            return Frame::new();
        };
        let Some(data) = poses(keypose).get(character) else {
            return Frame::new();
        };
        let t = keypose.placement(character);
        data.iter()
            .map(|j| JointFeature::from_slice(j).transformed(&t))
            .collect()
    }

    /// Both characters' start histories as network features.
    pub fn history_frames(&self) -> [Vec<Frame>; 2] {
        [0, 1].map(|c| self.history[c].iter().map(|f| to_frame(f)).collect())
    }

    /// The keyposes as [`duet_nn::infer::Inbetweener::inbetween`] takes them: both
    /// characters' edited poses, and the frames since the previous keypose (or the history).
    pub fn keys(&self) -> Vec<([Frame; 2], usize)> {
        let mut previous = 0;
        self.keyposes
            .iter()
            .enumerate()
            .map(|(k, key)| {
                let frames = key.frame.saturating_sub(previous);
                previous = key.frame;
                ([self.keypose_world(k, 0), self.keypose_world(k, 1)], frames)
            })
            .collect()
    }

    /// The index a keypose at `frame` takes, or the error when the frame is taken.
    fn slot_for(&self, frame: usize) -> Result<usize, SceneError> {
        match self.keyposes.binary_search_by_key(&frame, |k| k.frame) {
            Ok(_) => Err(SceneError::FrameTaken(frame)),
            Err(i) => Ok(i),
        }
    }

    fn key_mut(&mut self, key: usize) -> Result<&mut Keypose, SceneError> {
        let count = self.keyposes.len();
        self.keyposes
            .get_mut(key)
            .ok_or(SceneError::NoKeypose { key, count })
    }

    /// Applies an edit in place. The result may still be invalid (too far, say): callers that
    /// must not keep an invalid scene apply to a copy and [`Self::validate`] it, as
    /// [`crate::document::Document::apply`] does.
    pub fn apply_edit(&mut self, edit: SceneEdit) -> Result<(), SceneError> {
        match edit {
            SceneEdit::Translate { key, who, delta } => {
                let keypose = self.key_mut(key)?;
                for &c in who.characters() {
                    keypose.edits[c].translation[0] += delta[0];
                    keypose.edits[c].translation[1] += delta[1];
                }
            }
            SceneEdit::Rotate { key, who, degrees } => {
                let keypose = self.key_mut(key)?;
                let roots = [keypose.shown_root(0), keypose.shown_root(1)];
                let characters = who.characters();
                // One character turns where it stands, both about the midpoint of their roots.
                let centre =
                    characters.iter().map(|&c| roots[c]).sum::<Vec3>() / characters.len() as f32;
                let turn = Quat::from_rotation_y(degrees.to_radians());
                for &c in characters {
                    let wanted = centre + turn * (roots[c] - centre);
                    keypose.edits[c].yaw_degrees += degrees;
                    // The turn is about the keypose's ground point, which posing may have left
                    // away from the root: move the root on to where it should stand.
                    let shift = wanted - keypose.shown_root(c);
                    keypose.edits[c].translation[0] += shift.x;
                    keypose.edits[c].translation[1] += shift.z;
                }
            }
            SceneEdit::SetEdit {
                key,
                character,
                edit,
            } => {
                if character > 1 {
                    return Err(SceneError::NoCharacter(character));
                }
                self.key_mut(key)?.edits[character] = edit;
            }
            SceneEdit::SetFrame { key, frame } => {
                let count = self.keyposes.len();
                if key >= count {
                    return Err(SceneError::NoKeypose { key, count });
                }
                let previous = if key == 0 {
                    0
                } else {
                    self.keyposes[key - 1].frame
                };
                if frame == 0 {
                    return Err(SceneError::FrameZero { key });
                }
                if key > 0 && frame <= previous {
                    return Err(SceneError::Order {
                        key,
                        frame,
                        previous,
                    });
                }
                if let Some(next) = self.keyposes.get(key + 1)
                    && frame >= next.frame
                {
                    return Err(SceneError::Order {
                        key: key + 1,
                        frame: next.frame,
                        previous: frame,
                    });
                }
                self.keyposes[key].frame = frame;
            }
            SceneEdit::SetPose {
                key,
                character,
                pose,
            } => {
                if character > 1 {
                    return Err(SceneError::NoCharacter(character));
                }
                let keypose = self.key_mut(key)?;
                let to_stored = keypose.placement(character).inverse();
                let stored: Frame = pose.iter().map(|f| f.transformed(&to_stored)).collect();
                if keypose.captured.is_none() {
                    keypose.captured = Some(keypose.poses.clone());
                }
                keypose.poses[character] = from_frame(&stored);
            }
            SceneEdit::ResetPoses { key } => {
                let keypose = self.key_mut(key)?;
                if let Some(captured) = keypose.captured.take() {
                    keypose.poses = captured;
                }
            }
            SceneEdit::Insert(keypose) => {
                if keypose.frame == 0 {
                    return Err(SceneError::FrameZero {
                        key: self.keyposes.len(),
                    });
                }
                let at = self.slot_for(keypose.frame)?;
                self.keyposes.insert(at, keypose);
            }
            SceneEdit::Remove { key } => {
                let count = self.keyposes.len();
                if key >= count {
                    return Err(SceneError::NoKeypose { key, count });
                }
                self.keyposes.remove(key);
                let end = self.keyposes.last().map_or(0, |k| k.frame);
                self.contacts.retain(|c| c.first <= end);
                for contact in &mut self.contacts {
                    contact.last = contact.last.min(end);
                }
            }
            SceneEdit::AddContact(contact) => self.contacts.push(contact),
            SceneEdit::RemoveContact { index } => {
                self.contact_mut(index)?;
                self.contacts.remove(index);
            }
            SceneEdit::RetimeContact { index, first, last } => {
                let contact = self.contact_mut(index)?;
                contact.first = first;
                contact.last = last;
            }
        }
        Ok(())
    }

    fn contact_mut(&mut self, index: usize) -> Result<&mut SceneContact, SceneError> {
        let count = self.contacts.len();
        self.contacts
            .get_mut(index)
            .ok_or(SceneError::NoContact { index, count })
    }

    /// Where a new keypose at `frame` would go in the list (for the caller's selection).
    pub fn insertion_index(&self, frame: usize) -> usize {
        self.keyposes.partition_point(|k| k.frame < frame)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    fn frame_at(x: f32, z: f32) -> FrameData {
        let joints = [
            [0.0, 1.0, 0.0],
            [0.1, 0.9, 0.0],
            [-0.1, 0.9, 0.0],
            [0.2, 1.4, 0.0],
            [-0.2, 1.4, 0.0],
        ];
        joints
            .iter()
            .map(|p| [p[0] + x, p[1], p[2] + z, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0])
            .collect()
    }

    pub(crate) fn scene() -> SceneDoc {
        SceneDoc {
            format: FORMAT,
            joints: ["Hips", "L", "R", "LS", "RS"].map(String::from).to_vec(),
            fps: 30.0,
            history: [vec![frame_at(-0.5, 0.0); 20], vec![frame_at(0.5, 0.0); 20]],
            keyposes: vec![
                Keypose {
                    frame: 30,
                    poses: [frame_at(-0.4, 0.5), frame_at(0.6, 0.5)],
                    edits: Default::default(),
                    label: "one".into(),
                    captured: None,
                },
                Keypose {
                    frame: 60,
                    poses: [frame_at(-0.3, 1.0), frame_at(0.7, 1.0)],
                    edits: Default::default(),
                    label: "two".into(),
                    captured: None,
                },
            ],
            contacts: Vec::new(),
        }
    }

    #[test]
    fn a_good_scene_validates() {
        scene().validate().unwrap();
    }

    #[test]
    fn a_posed_keypose_keeps_its_capture_round_trips_and_resets() {
        let mut s = scene();
        let original = s.keyposes[0].clone();
        let mut posed = original.poses[0].clone();
        posed[3][1] += 0.1;
        s.apply_edit(SceneEdit::SetPose {
            key: 0,
            character: 0,
            pose: to_frame(&posed),
        })
        .unwrap();
        assert_eq!(s.keyposes[0].poses[0], posed);
        assert_eq!(s.keyposes[0].captured.as_ref(), Some(&original.poses));
        // A second pose keeps the first capture, not the posed one.
        let mut again = posed.clone();
        again[4][1] += 0.1;
        s.apply_edit(SceneEdit::SetPose {
            key: 0,
            character: 0,
            pose: to_frame(&again),
        })
        .unwrap();
        assert_eq!(s.keyposes[0].captured_poses(), &original.poses);
        s.validate().unwrap();
        let json = serde_json::to_string(&s).unwrap();
        let back: SceneDoc = serde_json::from_str(&json).unwrap();
        assert_eq!(back, s);
        // A scene written before posing (no `captured`) reads as never posed.
        let old = serde_json::to_string(&scene()).unwrap();
        assert!(!old.contains("captured"));
        let read: SceneDoc = serde_json::from_str(&old).unwrap();
        assert!(read.keyposes.iter().all(|k| k.captured.is_none()));
        s.apply_edit(SceneEdit::ResetPoses { key: 0 }).unwrap();
        assert_eq!(s.keyposes[0], original);
        assert_eq!(
            s.apply_edit(SceneEdit::SetPose {
                key: 0,
                character: 2,
                pose: to_frame(&posed),
            }),
            Err(SceneError::NoCharacter(2))
        );
    }

    #[test]
    fn bad_scenes_get_clear_errors() {
        let mut s = scene();
        s.format = 2;
        assert_eq!(s.validate(), Err(SceneError::Format { found: 2 }));
        let mut s = scene();
        s.history[1].truncate(5);
        assert_eq!(
            s.validate(),
            Err(SceneError::ShortHistory {
                character: 1,
                got: 5
            })
        );
        let mut s = scene();
        s.keyposes[1].poses[0][3][4] = f32::NAN;
        let err = s.validate().unwrap_err();
        assert!(
            err.to_string().contains("keypose 1 of character 0"),
            "{err}"
        );
        let mut s = scene();
        s.keyposes[0].poses[1].pop();
        assert!(matches!(s.validate(), Err(SceneError::JointCount { .. })));
        let mut s = scene();
        s.keyposes[1].frame = 30;
        assert!(matches!(s.validate(), Err(SceneError::Order { .. })));
        let mut s = scene();
        s.keyposes[0].edits[1].translation = [25.0, 0.0];
        let err = s.validate().unwrap_err();
        assert!(
            matches!(err, SceneError::TooFar { character: 1, .. }),
            "{err}"
        );
        assert!(err.to_string().contains("20 m"), "{err}");
        let mut s = scene();
        s.keyposes[0].edits[0].yaw_degrees = f32::INFINITY;
        assert!(matches!(s.validate(), Err(SceneError::NonFinite(_))));
        // Finite but absurd: a yaw past a million degrees, a head 50 m above its root, a label
        // of 10 MB, more keyposes than the window can draw.
        let mut s = scene();
        s.keyposes[1].edits[1].yaw_degrees = 1e30;
        let err = s.validate().unwrap_err();
        assert!(
            matches!(
                err,
                SceneError::Yaw {
                    key: 1,
                    character: 1,
                    ..
                }
            ),
            "{err}"
        );
        s.keyposes[1].edits[1].yaw_degrees = -720.0;
        s.validate().unwrap();
        let mut s = scene();
        s.history[1][3][4][1] += 50.0;
        let err = s.validate().unwrap_err();
        assert!(
            err.to_string().starts_with(
                "history frame 3 of character 1 has joint 4 50.4 m from its root joint"
            ),
            "{err}"
        );
        let mut s = scene();
        s.keyposes[0].poses[0][2][0] += 4.0;
        s.validate().unwrap();
        let mut s = scene();
        s.keyposes[0].label = "x".repeat(MAX_LABEL_CHARS + 1);
        assert!(matches!(
            s.validate(),
            Err(SceneError::LabelTooLong { key: 0, .. })
        ));
        let mut s = scene();
        let key = s.keyposes[0].clone();
        s.keyposes = (1..=MAX_KEYPOSES + 1)
            .map(|f| Keypose {
                frame: f,
                ..key.clone()
            })
            .collect();
        assert_eq!(
            s.validate(),
            Err(SceneError::TooManyKeyposes(MAX_KEYPOSES + 1))
        );
        s.keyposes.pop();
        s.validate().unwrap();
        // A field no version of the format has is refused, not dropped.
        let mut value = serde_json::to_value(scene()).unwrap();
        value["keyposes"][0]["speed"] = serde_json::json!(2.0);
        let err = serde_json::from_value::<SceneDoc>(value).unwrap_err();
        assert!(err.to_string().contains("unknown field `speed`"), "{err}");
        // Frame rates a BVH cannot carry.
        for fps in [0.0, 0.05, 2e5, f32::NAN] {
            let mut s = scene();
            s.fps = fps;
            assert!(matches!(s.validate(), Err(SceneError::Fps(_))), "{fps}");
        }
        // Keyposes each within the gap limit, but a scene too long to hold: refused at the
        // first keypose past the limit.
        let mut s = scene();
        let last = s.keyposes[1].clone();
        let gap = MAX_GAP_FRAMES;
        s.keyposes.truncate(1);
        while s
            .keyposes
            .last()
            .is_some_and(|k| k.frame <= MAX_SCENE_FRAMES)
        {
            let mut key = last.clone();
            key.frame = s.keyposes.last().map_or(0, |k| k.frame) + gap;
            s.keyposes.push(key);
        }
        let k = s.keyposes.len() - 1;
        assert_eq!(
            s.validate(),
            Err(SceneError::TooLong {
                frames: s.keyposes[k].frame
            })
        );
        s.keyposes.pop();
        assert_eq!(s.validate(), Ok(()));
    }

    #[test]
    fn edits_rotate_about_the_root_then_translate() {
        let mut s = scene();
        s.apply_edit(SceneEdit::Rotate {
            key: 0,
            who: Who::A,
            degrees: 90.0,
        })
        .unwrap();
        s.apply_edit(SceneEdit::Translate {
            key: 0,
            who: Who::A,
            delta: [1.0, 0.0],
        })
        .unwrap();
        let out = s.keypose_world(0, 0);
        // The root (hips) moves by the translation only.
        assert!(out[0].position.distance(Vec3::new(0.6, 1.0, 0.5)) < 1e-5);
        // The left hip, 0.1 m to +X of the hips, turns 90 degrees about +Y to -Z.
        assert!(
            out[1].position.distance(Vec3::new(0.6, 0.9, 0.4)) < 1e-5,
            "{:?}",
            out[1].position
        );
        // Forward (+Z) turns to +X.
        assert!(out[0].forward.distance(Vec3::X) < 1e-5);
        // Character B is untouched.
        assert_eq!(
            s.keypose_world(0, 1),
            to_frame(&scene().keyposes[0].poses[1])
        );
        assert!(s.keypose_world(5, 0).is_empty());
    }

    /// A pose as shown, changed and handed back, is what is shown afterwards: on a keypose that
    /// was moved and turned, a new root position (the hips handle) moves only the root, and
    /// every other joint stays where it was shown. (With the turn about the current root, every
    /// joint moved by (I - R) times the root's move.)
    #[test]
    fn a_pose_set_as_shown_is_shown_as_set_on_a_moved_and_turned_keypose() {
        for (yaw, t) in [
            (0.0, [0.0, 0.0]),
            (90.0, [0.0, 0.0]),
            (180.0, [0.0, 0.0]),
            (45.0, [0.6, -0.8]),
        ] {
            let mut s = scene();
            s.keyposes[0].edits[0] = RootEdit {
                translation: t,
                yaw_degrees: yaw,
            };
            let shown = s.keypose_world(0, 0);
            let mut moved = shown.clone();
            moved[0].position += Vec3::new(0.18, -0.05, 0.07);
            s.apply_edit(SceneEdit::SetPose {
                key: 0,
                character: 0,
                pose: moved.clone(),
            })
            .unwrap();
            let again = s.keypose_world(0, 0);
            for (j, (a, b)) in again.iter().zip(&moved).enumerate() {
                assert!(
                    a.position.distance(b.position) < 1e-5,
                    "yaw {yaw}, moved {t:?}: joint {j} shown at {} not {}",
                    a.position,
                    b.position
                );
            }
            // A turn of the one character is about where its root stands now.
            let root = s.keyposes[0].shown_root(0);
            s.apply_edit(SceneEdit::Rotate {
                key: 0,
                who: Who::A,
                degrees: 30.0,
            })
            .unwrap();
            let turned = s.keyposes[0].shown_root(0);
            assert!(turned.distance(root) < 1e-5, "{turned} vs {root}");
            s.validate().unwrap();
        }
    }

    #[test]
    fn both_rotate_about_their_midpoint() {
        let mut s = scene();
        s.apply_edit(SceneEdit::Rotate {
            key: 0,
            who: Who::Both,
            degrees: 180.0,
        })
        .unwrap();
        let a = s.keypose_world(0, 0);
        let b = s.keypose_world(0, 1);
        // A at x -0.4 and B at 0.6 swap places about x = 0.1.
        assert!(
            a[0].position.distance(Vec3::new(0.6, 1.0, 0.5)) < 1e-5,
            "{a:?}"
        );
        assert!(
            b[0].position.distance(Vec3::new(-0.4, 1.0, 0.5)) < 1e-5,
            "{b:?}"
        );
        assert!(a[0].forward.distance(-Vec3::Z) < 1e-5);
    }

    #[test]
    fn insert_keeps_order_and_frames_stay_between_neighbours() {
        let mut s = scene();
        let mut k = s.keyposes[0].clone();
        k.frame = 45;
        s.apply_edit(SceneEdit::Insert(k.clone())).unwrap();
        assert_eq!(
            s.keyposes.iter().map(|k| k.frame).collect::<Vec<_>>(),
            [30, 45, 60]
        );
        assert_eq!(
            s.apply_edit(SceneEdit::Insert(k)),
            Err(SceneError::FrameTaken(45))
        );
        assert!(matches!(
            s.apply_edit(SceneEdit::SetFrame { key: 1, frame: 60 }),
            Err(SceneError::Order { .. })
        ));
        s.apply_edit(SceneEdit::SetFrame { key: 1, frame: 59 })
            .unwrap();
        s.apply_edit(SceneEdit::Remove { key: 0 }).unwrap();
        assert_eq!(s.keyposes[0].frame, 59);
        assert!(matches!(
            s.apply_edit(SceneEdit::Remove { key: 9 }),
            Err(SceneError::NoKeypose { key: 9, count: 2 })
        ));
        s.validate().unwrap();
    }

    #[test]
    fn keys_count_frames_between_keyposes() {
        let s = scene();
        let keys = s.keys();
        assert_eq!(keys.iter().map(|k| k.1).collect::<Vec<_>>(), [30, 30]);
        assert_eq!(keys[0].0[0].len(), 5);
        assert_eq!(s.history_frames()[1].len(), 20);
    }

    fn hand_contact() -> SceneContact {
        SceneContact {
            character: 0,
            joint: "RightHand".into(),
            partner_joint: "LeftHand".into(),
            offset: [0.0, 0.0, 0.05],
            first: 10,
            last: 40,
        }
    }

    /// The test scene with joints named as a rig names them, so that hands are hands.
    fn scene_with_hands() -> SceneDoc {
        let mut s = scene();
        s.joints = ["Hips", "LeftUpLeg", "RightUpLeg", "LeftHand", "RightHand"]
            .map(String::from)
            .to_vec();
        s
    }

    #[test]
    fn contacts_validate_round_trip_and_older_scenes_load_without_them() {
        let mut s = scene_with_hands();
        s.contacts.push(hand_contact());
        s.validate().unwrap();
        let json = serde_json::to_string(&s).unwrap();
        let back: SceneDoc = serde_json::from_str(&json).unwrap();
        assert_eq!(back, s);
        // A scene written before contacts existed has no such field, and loads with none.
        let old = serde_json::to_string(&scene()).unwrap();
        assert!(!old.contains("contacts"));
        let loaded: SceneDoc = serde_json::from_str(&old).unwrap();
        assert!(loaded.contacts.is_empty());
        loaded.validate().unwrap();
        let held = s.held_contacts();
        assert_eq!(held.len(), 1);
        assert_eq!((held[0].held.joint, held[0].held.partner_joint), (4, 3));
        assert_eq!((held[0].first, held[0].last), (10, 40));
    }

    #[test]
    fn bad_contacts_are_refused_naming_them() {
        type Break = Box<dyn Fn(&mut SceneContact)>;
        let cases: Vec<(Break, &str)> = vec![
            (
                Box::new(|c| c.joint = "RightPaw".into()),
                "no joint named 'RightPaw'",
            ),
            (
                Box::new(|c| c.partner_joint = "Tail".into()),
                "no joint named 'Tail'",
            ),
            (
                Box::new(|c| c.joint = "LeftUpLeg".into()),
                "not a hand, foot or head",
            ),
            (Box::new(|c| c.last = 61), "not within the scene"),
            (Box::new(|c| c.first = 0), "not within the scene"),
            (Box::new(|c| c.first = 50), "not within the scene"),
            (
                Box::new(|c| c.offset = [f32::NAN, 0.0, 0.0]),
                "m from the partner joint",
            ),
            (
                Box::new(|c| c.offset = [2.0, 0.0, 0.0]),
                "m from the partner joint",
            ),
            (Box::new(|c| c.character = 2), "no character 2"),
        ];
        for (break_it, says) in cases {
            let mut s = scene_with_hands();
            let mut contact = hand_contact();
            break_it(&mut contact);
            s.contacts.push(contact);
            let err = s.validate().unwrap_err().to_string();
            assert!(err.contains("contact 0") && err.contains(says), "{err}");
        }
    }

    #[test]
    fn contact_edits_add_retime_remove_and_follow_a_removed_keypose() {
        let mut s = scene_with_hands();
        s.apply_edit(SceneEdit::AddContact(hand_contact())).unwrap();
        s.apply_edit(SceneEdit::RetimeContact {
            index: 0,
            first: 20,
            last: 55,
        })
        .unwrap();
        assert_eq!((s.contacts[0].first, s.contacts[0].last), (20, 55));
        assert!(matches!(
            s.apply_edit(SceneEdit::RemoveContact { index: 3 }),
            Err(SceneError::NoContact { index: 3, count: 1 })
        ));
        // Removing the last keypose (frame 60) ends the contact at the new last (frame 30).
        s.apply_edit(SceneEdit::Remove { key: 1 }).unwrap();
        assert_eq!((s.contacts[0].first, s.contacts[0].last), (20, 30));
        s.validate().unwrap();
        s.apply_edit(SceneEdit::RemoveContact { index: 0 }).unwrap();
        assert!(s.contacts.is_empty());
    }
}
