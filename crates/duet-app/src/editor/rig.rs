//! The model's characters: the full skeleton and joint map the worker reported, a mannequin per
//! character, and how network frames become skinning palettes and viewport scenes.

use std::sync::Arc;

use anyhow::Result;
use duet_data::JointMap;
use duet_motion::features::JointFeature;
use duet_motion::separation::Bodies;
use duet_motion::{Pose, Skeleton};
use duet_render::{Character, DrawCharacter, OrbitCamera, Polyline, Scene, colors};
use glam::{Mat4, Vec3};

use super::viewport::MeshSet;
use crate::commands::characters;
use duet_render::mannequin::Detail;

/// Alpha of the keypose ghosts; the selected keypose is drawn more solid.
const GHOST_ALPHA: f32 = 0.28;
const SELECTED_GHOST_ALPHA: f32 = 0.6;

/// Everything needed to draw the current model's motion.
#[derive(Debug)]
pub struct ModelRig {
    pub label: String,
    pub map: JointMap,
    pub skeleton: Skeleton,
    /// The skeleton the mannequins are built and skinned on: `skeleton`'s moving joints
    /// (salsa's fingers and eyes left out).
    pub body: Skeleton,
    /// Arms and legs drawn onto the frames' own hand and foot positions (the model's choice).
    pub reach_limbs: bool,
    pub characters: [Character; 2],
    pub meshes: Arc<MeshSet>,
    /// Both characters' bodies as the inference separates them and holds contacts on them
    /// (capsules of `skeleton` for frames of the joint map's joints).
    pub bodies: Bodies,
}

impl ModelRig {
    /// Mannequins for `skeleton` (blue and red); `generation` tells the viewport the meshes
    /// changed.
    pub fn new(
        label: String,
        (map, skeleton, reach_limbs): (JointMap, Skeleton, bool),
        generation: u64,
    ) -> Result<Self> {
        let body = characters::mannequin_skeleton(&skeleton)?;
        let characters = [
            characters::load(&skeleton, None, 0)?,
            characters::load(&skeleton, None, 1)?,
        ];
        let light = (0..2)
            .map(|c| characters::mannequin_mesh(&skeleton, c, Detail::Light))
            .collect::<Result<_>>()?;
        let meshes = Arc::new(MeshSet {
            generation,
            meshes: characters.iter().map(|c| c.mesh.clone()).collect(),
            light,
        });
        let bodies = Bodies::new(&skeleton, &map.indices);
        Ok(Self {
            bodies,
            label,
            map,
            skeleton,
            body,
            reach_limbs,
            characters,
            meshes,
        })
    }

    /// The full-skeleton pose of a network frame (fingers and eyes at rest).
    pub fn pose(&self, frame: &[JointFeature]) -> Pose {
        self.map.full_pose(&self.skeleton, frame, self.reach_limbs)
    }

    /// The skinning palette of character `c` in a network frame; `None` for a frame that does not
    /// fit (wrong joint count, non-finite values).
    pub fn palette(&self, c: usize, frame: &[JointFeature]) -> Option<Vec<Mat4>> {
        if frame.len() != self.map.len() {
            return None;
        }
        self.characters[c % 2]
            .joint_matrices(&self.skeleton, &self.pose(frame))
            .ok()
    }
}

/// What one viewport frame shows, in network frames.
#[derive(Debug, Default)]
pub struct FrameContent<'a> {
    /// The two in-between characters at the playhead.
    pub current: Option<[&'a [JointFeature]; 2]>,
    /// Each keypose's two (edited) poses, and whether it is the selected one.
    pub keyposes: Vec<([Vec<JointFeature>; 2], bool)>,
    /// Root paths on the ground, history and generated.
    pub trajectories: [Vec<Vec3>; 2],
    /// Draw the current pose in the solid keypose colours (the playhead sits on a keypose).
    pub at_keypose: bool,
    /// A suggested partner pose (character, frame), drawn as a grey ghost.
    pub suggestion: Option<(usize, Vec<JointFeature>)>,
}

/// Builds the renderer's scene: ghosts of the keyposes in the paper's keypose colours, the
/// in-between characters in the in-between colours, root trajectories.
pub fn build_scene(rig: &ModelRig, camera: OrbitCamera, content: &FrameContent<'_>) -> Scene {
    let mut scene = Scene::new(camera);
    if let Some(current) = content.current {
        for (c, frame) in current.iter().enumerate() {
            if let Some(joint_matrices) = rig.palette(c, frame) {
                scene.characters.push(DrawCharacter {
                    character: c,
                    joint_matrices,
                    color: colors::character(c, content.at_keypose),
                });
            }
        }
    }
    for (poses, selected) in &content.keyposes {
        for (c, frame) in poses.iter().enumerate() {
            if let Some(joint_matrices) = rig.palette(c, frame) {
                let mut color = colors::character(c, true);
                color[3] = if *selected {
                    SELECTED_GHOST_ALPHA
                } else {
                    GHOST_ALPHA
                };
                scene.characters.push(DrawCharacter {
                    character: c,
                    joint_matrices,
                    color,
                });
            }
        }
    }
    if let Some((c, frame)) = &content.suggestion
        && let Some(joint_matrices) = rig.palette(*c, frame)
    {
        scene.characters.push(DrawCharacter {
            character: *c,
            joint_matrices,
            color: colors::GHOST,
        });
    }
    for (c, points) in content.trajectories.iter().enumerate() {
        if points.len() > 1 {
            scene.lines.push(Polyline {
                points: points.clone(),
                color: if c == 0 {
                    colors::TRAJECTORY_A
                } else {
                    colors::TRAJECTORY_B
                },
            });
        }
    }
    scene
}

/// The root joint's ground point of a network frame.
pub fn ground_root(frame: &[JointFeature]) -> Option<Vec3> {
    frame
        .first()
        .map(|j| Vec3::new(j.position.x, 0.0, j.position.z))
        .filter(|p| p.is_finite())
}

/// An sRGB paper colour as an egui colour.
pub fn egui_color(c: [f32; 4]) -> egui::Color32 {
    let byte = |x: f32| (x.clamp(0.0, 1.0) * 255.0).round() as u8;
    egui::Color32::from_rgba_unmultiplied(byte(c[0]), byte(c[1]), byte(c[2]), byte(c[3]))
}
