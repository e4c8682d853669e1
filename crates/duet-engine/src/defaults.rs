//! What the editor opens with on a fresh install: the shipped sparring model, compiled in, and
//! a scene for it.
//!
//! The default scene is `assets/scenes/default.json`, compiled in as well. It is made from a
//! generated sparring bout by [`generate_default_scene`]; after a change to the generator,
//! write it again with
//! `cargo test -p duet-engine --test defaults -- --ignored regenerate_default_scene`
//! (the test `default_scene_matches_its_generator` says when it is out of date).

use std::path::Path;

use duet_data::JointMap;
use duet_data::sparring::{self, SparringConfig};

use crate::scene::{FORMAT, FrameData, Keypose, MIN_HISTORY, SceneDoc, from_frame};
use crate::storage;

/// The shipped sparring model (52 Mixamo joints).
pub const EMBEDDED_MODEL: &[u8] = include_bytes!("../../../models/sparring.safetensors");

/// The default scene as stored.
pub const DEFAULT_SCENE_JSON: &str = include_str!("../../../assets/scenes/default.json");

/// Where the default scene is stored, relative to the repository root.
pub const DEFAULT_SCENE_ASSET: &str = "assets/scenes/default.json";

/// A scene for the shipped salsa model (the 21 moving joints of the CMU salsa skeleton): take
/// 04 of the CMU couples (60_04 leads, 61_04 follows), its 20 frames before frame 100 as
/// history and its poses 45, 95 and 150 frames later as keyposes, as
/// `duet scene --data DIR --take 04` makes it. It lets the salsa model be tried without the
/// data.
pub const SALSA_SCENE_JSON: &str = include_str!("../../../assets/scenes/salsa.json");

/// Where the salsa scene is stored, relative to the repository root.
pub const SALSA_SCENE_ASSET: &str = "assets/scenes/salsa.json";

/// The shipped scene made for a model on `joints` (the default sparring scene or the salsa
/// one), with the asset it comes from; `None` when no shipped scene is on those joints.
pub fn shipped_scene_for(joints: &[String]) -> Option<(SceneDoc, &'static str)> {
    [
        (default_scene(), DEFAULT_SCENE_ASSET),
        (
            storage::parse(SALSA_SCENE_JSON, Path::new(SALSA_SCENE_ASSET)).ok()?,
            SALSA_SCENE_ASSET,
        ),
    ]
    .into_iter()
    .find(|(scene, _)| scene.joints == joints)
}

/// The bout the default scene comes from, and its frames.
const BOUT: SparringConfig = SparringConfig {
    seconds: 20.0,
    seed: 1,
    bout_seconds: 20.0,
};
/// First frame after the history, in the bout.
const START: usize = 300;
/// Keypose frames after the last history frame: 45, 50 and 55 frames apart.
const KEY_FRAMES: [usize; 3] = [45, 95, 150];

/// The default scene: two sparring fighters with a 20-frame start history and three keyposes
/// from the same bout. Read from the compiled-in asset; should that ever not parse, made anew
/// by [`generate_default_scene`] (the same scene up to rounding).
pub fn default_scene() -> SceneDoc {
    storage::parse(DEFAULT_SCENE_JSON, Path::new(DEFAULT_SCENE_ASSET))
        .or_else(|_| generate_default_scene())
        .unwrap_or_else(|_| empty_scene())
}

/// A scene with no motion at all: only reachable if both the asset and the generator failed.
fn empty_scene() -> SceneDoc {
    SceneDoc {
        format: FORMAT,
        joints: Vec::new(),
        fps: sparring::FPS,
        history: [Vec::new(), Vec::new()],
        keyposes: Vec::new(),
        contacts: Vec::new(),
    }
}

/// Rounds to 5 decimals, which keeps the asset small and is far below what anyone sees (10 um).
fn round(frame: FrameData) -> FrameData {
    frame
        .into_iter()
        .map(|j| j.map(|v| ((f64::from(v) * 1e5).round() / 1e5) as f32))
        .collect()
}

#[derive(Debug, thiserror::Error)]
pub enum DefaultSceneError {
    #[error(transparent)]
    Sparring(#[from] sparring::SparringError),
    #[error("the sparring skeleton has no joint map: {0}")]
    JointMap(#[from] duet_data::joint_map::JointMapError),
    #[error("the clips are too short for the history and keyposes asked for")]
    Short,
}

/// Makes the default scene from the generated sparring bout.
pub fn generate_default_scene() -> Result<SceneDoc, DefaultSceneError> {
    let bouts = sparring::generate(&BOUT)?;
    let bout = bouts.first().ok_or(DefaultSceneError::Short)?;
    let map = JointMap::all(&bout.a.skeleton)?;
    scene_from_clips(&map, [&bout.a, &bout.b], START, &KEY_FRAMES, "sparring")
}

/// A scene from two clips recorded together: the `MIN_HISTORY` frames before `start` as its
/// history and the clips' poses `keys` frames after the last history frame as its keyposes
/// (labelled `"{label} frame N"`), on the joints of `map`, rounded as the stored scenes are.
pub fn scene_from_clips(
    map: &JointMap,
    clips: [&duet_motion::Clip; 2],
    start: usize,
    keys: &[usize],
    label: &str,
) -> Result<SceneDoc, DefaultSceneError> {
    let last = start.checked_sub(1).ok_or(DefaultSceneError::Short)?;
    let latest = keys.iter().max().copied().unwrap_or(0);
    let frames = clips[0].frame_count().min(clips[1].frame_count());
    if start < MIN_HISTORY || last + latest >= frames {
        return Err(DefaultSceneError::Short);
    }
    let frame = |c: usize, f: usize| {
        round(from_frame(
            &map.features(&clips[c].skeleton, &clips[c].poses[f]),
        ))
    };
    let history = [0, 1].map(|c| (start - MIN_HISTORY..start).map(|f| frame(c, f)).collect());
    let keyposes = keys
        .iter()
        .map(|&k| Keypose {
            frame: k,
            poses: [frame(0, last + k), frame(1, last + k)],
            edits: Default::default(),
            label: format!("{label} frame {}", last + k),
            captured: None,
        })
        .collect();
    Ok(SceneDoc {
        format: FORMAT,
        joints: map.names.clone(),
        fps: clips[0].fps,
        history,
        keyposes,
        contacts: Vec::new(),
    })
}

/// The default scene as it is stored: compact JSON, one line.
pub fn default_scene_json() -> Result<String, DefaultSceneError> {
    let scene = generate_default_scene()?;
    Ok(serde_json::to_string(&scene).unwrap_or_default() + "\n")
}
