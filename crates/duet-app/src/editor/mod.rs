//! The keypose editor: a window with the 3D viewport (both characters' in-between at the
//! playhead, their keyposes as ghosts, a gizmo to move and turn a keypose), a side panel
//! (keyposes, numeric fields, model, playback, files, record and export), a timeline and plots.
//!
//! Every edit goes through the engine's [`duet_engine::document::Document`] (one undo step per
//! edit or drag) and becomes a new request to the inference worker; its chunks stream back and
//! appear as they arrive.

mod app;
mod contacts;
mod dataset;
mod frame_clock;
pub mod gizmo;
pub mod headless;
mod panels;
mod playback;
mod plots;
mod posing;
mod record;
mod rig;
mod timeline;
pub mod viewport;

use std::path::PathBuf;

use anyhow::{Context, Result};
use duet_engine::scene::SceneDoc;
use duet_engine::storage::Recovery;

pub use app::{Answer, EditorApp, Pending, QualityChoice, Selection};
pub use viewport::SurfaceInfo;

/// `duet edit [--scene F] [--checkpoint F] [--data DIR]`.
#[derive(Clone, Debug, Default, clap::Args)]
pub struct Args {
    /// A scene (.json) to open; when the file does not exist yet, the default scene is opened
    /// and Save writes it there.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// A model checkpoint (.safetensors) instead of the shipped sparring model.
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// A data set folder to take keyposes from and to search with Suggest partner (any folder
    /// `duet data stats` reads; without it, Suggest partner searches the sparring bouts).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Print to stderr, as the window measures them, each request's first chunk on screen (ms
    /// from the request to the frame after the one that drew it) and the frames per second.
    #[arg(long)]
    pub frame_log: bool,
}

/// What the editor opens with, resolved from the command line before the window exists, so that
/// a scene or data folder that cannot be read is reported on the terminal.
#[derive(Debug)]
pub struct Startup {
    pub scene: SceneDoc,
    /// Where "Save" writes; `None` until the user names a file.
    pub scene_path: Option<PathBuf>,
    pub checkpoint: Option<PathBuf>,
    pub dataset: Option<dataset::DatasetSource>,
    /// A message for the status line (e.g. a recovered autosave).
    pub notice: Option<String>,
    /// `scene` is an autosave recovered in place of what is on disk: it opens as unsaved.
    pub recovered: bool,
    /// Autosave the scene while it has unsaved changes (beside its file, or in the user's state
    /// folder while it has none).
    pub autosave: bool,
}

/// The status line's word on an autosave that did not load.
fn corrupt_notice(kept: &std::path::Path, error: &str) -> String {
    format!(
        "the autosave does not load ({error}); it was kept as {} and the scene opened without it",
        kept.display()
    )
}

impl Startup {
    pub fn from_args(args: &Args) -> Result<Self> {
        let mut notice = None;
        let mut recovered_scene = false;
        let scene = match &args.scene {
            Some(path) if path.exists() => {
                let saved = duet_engine::storage::load(path)
                    .with_context(|| format!("cannot open the scene {}", path.display()))?;
                match duet_engine::storage::Autosave::recover(Some(path)) {
                    Recovery::Scene(recovered) if recovered != saved => {
                        recovered_scene = true;
                        notice = Some(format!(
                            "recovered unsaved changes of {} from its autosave",
                            path.display()
                        ));
                        recovered
                    }
                    Recovery::Corrupt { kept, error } => {
                        notice = Some(corrupt_notice(&kept, &error));
                        saved
                    }
                    Recovery::Scene(_) | Recovery::Nothing => saved,
                }
            }
            Some(path) => {
                notice = Some(format!(
                    "{} does not exist yet: opened the default scene, Save writes it there",
                    path.display()
                ));
                duet_engine::defaults::default_scene()
            }
            None => match duet_engine::storage::Autosave::recover(None) {
                Recovery::Scene(recovered) => {
                    recovered_scene = true;
                    notice = Some(
                        "recovered the unsaved scene of the last session from its autosave"
                            .to_owned(),
                    );
                    recovered
                }
                Recovery::Corrupt { kept, error } => {
                    notice = Some(corrupt_notice(&kept, &error));
                    duet_engine::defaults::default_scene()
                }
                Recovery::Nothing => duet_engine::defaults::default_scene(),
            },
        };
        let dataset = match &args.data {
            Some(dir) => Some(
                dataset::DatasetSource::open(dir)
                    .with_context(|| format!("cannot open the data set {}", dir.display()))?,
            ),
            None => None,
        };
        Ok(Self {
            scene,
            scene_path: args.scene.clone(),
            checkpoint: args.checkpoint.clone(),
            dataset,
            notice,
            recovered: recovered_scene,
            autosave: true,
        })
    }

    /// The default scene on the embedded model, without autosave or a data set: what the
    /// editor's tests open.
    pub fn default_scene() -> Self {
        Self {
            scene: duet_engine::defaults::default_scene(),
            scene_path: None,
            checkpoint: None,
            dataset: None,
            notice: None,
            recovered: false,
            autosave: false,
        }
    }
}

/// Opens the editor window and runs until it is closed.
pub fn run(args: &Args) -> Result<()> {
    let startup = Startup::from_args(args)?;
    let frame_log = args.frame_log;
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("duet")
            .with_inner_size([1400.0, 860.0])
            .with_min_inner_size([800.0, 500.0]),
        renderer: eframe::Renderer::Wgpu,
        ..Default::default()
    };
    eframe::run_native(
        "duet",
        options,
        Box::new(move |cc| {
            let mut app = EditorApp::new(cc, startup);
            app.set_frame_log(frame_log);
            Ok(Box::new(app))
        }),
    )
    .map_err(|e| anyhow::anyhow!("the editor window failed: {e}"))
}
