//! One module per subcommand.

pub mod bench;
pub mod bench_editor;
pub mod bench_network;
pub mod bench_render;
pub mod bench_separation;
pub mod bench_train;
pub mod blend;
pub mod characters;
pub mod convert;
pub mod data;
pub mod drawing;
pub mod eval;
pub mod inbetween;
pub mod inspect;
pub mod mannequin;
pub mod render;
pub mod scene;
pub mod synth;
pub mod train;

use std::str::FromStr;

use duet_motion::UpAxis;
use duet_motion::bvh::{LoadOptions, UnitScale};

use crate::UnitArgs;

/// `--scale 0.01` or `--scale auto`.
#[derive(Clone, Copy, Debug)]
pub struct ScaleArg(pub UnitScale);

impl FromStr for ScaleArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if s.eq_ignore_ascii_case("auto") {
            return Ok(Self(UnitScale::Auto));
        }
        match s.parse::<f32>() {
            Ok(f) if (1e-6..=1e6).contains(&f) => Ok(Self(UnitScale::Factor(f))),
            _ => Err(format!(
                "'{s}' is not a number from 0.000001 to 1000000, or 'auto'"
            )),
        }
    }
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum UpArg {
    Y,
    Z,
}

impl UnitArgs {
    pub fn load_options(&self, fps: Option<f32>) -> LoadOptions {
        LoadOptions {
            scale: self.scale.0,
            up: match self.up {
                UpArg::Y => UpAxis::Y,
                UpArg::Z => UpAxis::Z,
            },
            fps,
        }
    }
}

/// A trained checkpoint, the data set it was trained on and its split by take: the arguments
/// of the commands that work on a trained model's own takes (`blend`, `drawing`).
#[derive(Debug, clap::Args)]
pub struct TrainedArgs {
    /// The trained checkpoint.
    #[arg(long)]
    pub checkpoint: std::path::PathBuf,
    /// The data set it was trained on.
    #[arg(long)]
    pub data: std::path::PathBuf,
    /// The split by take (default: the checkpoint's, next to it).
    #[arg(long)]
    pub split: Option<std::path::PathBuf>,
}

impl TrainedArgs {
    /// The split file: `--split`, else the one next to the checkpoint.
    pub fn split_path(&self) -> std::path::PathBuf {
        self.split
            .clone()
            .unwrap_or_else(|| self.checkpoint.with_extension("split.json"))
    }

    /// Opens the data set and reads the split against its takes.
    pub fn open(&self) -> anyhow::Result<(duet_data::PairDataset, duet_data::split::Split)> {
        use anyhow::Context;
        let dataset = duet_data::PairDataset::open(&self.data)
            .with_context(|| format!("cannot open the data set {}", self.data.display()))?;
        let path = self.split_path();
        let split = duet_data::split::Split::read(&path, &dataset.take_ids())
            .with_context(|| format!("cannot read the split {}", path.display()))?;
        Ok((dataset, split))
    }
}

/// Refuses a command-line number outside `lo..=hi`, naming the flag and the range.
/// Refuses a `flag` that names an existing file where the command writes a folder, before any
/// work (the folder is created when the outputs are written).
pub fn check_folder(flag: &str, path: &std::path::Path) -> anyhow::Result<()> {
    if path.exists() && !path.is_dir() {
        anyhow::bail!(
            "{flag} {} is a file; it must be a folder (new or existing) to write into",
            path.display()
        );
    }
    Ok(())
}

pub fn check_flag<T>(flag: &str, value: T, lo: T, hi: T) -> anyhow::Result<()>
where
    T: PartialOrd + std::fmt::Display,
{
    if value >= lo && value <= hi {
        Ok(())
    } else {
        anyhow::bail!("{flag} is {value}; it must be from {lo} to {hi}")
    }
}

/// Refuses an image size the renderer cannot read back: each side at most
/// [`duet_motion::budget::MAX_IMAGE_EDGE`], both together at most
/// [`duet_motion::budget::MAX_IMAGE_PIXELS`].
pub fn check_image_size(width: u32, height: u32) -> anyhow::Result<()> {
    use duet_motion::budget::{MAX_IMAGE_EDGE, MAX_IMAGE_PIXELS};
    check_flag("--width", width, 16, MAX_IMAGE_EDGE)?;
    check_flag("--height", height, 16, MAX_IMAGE_EDGE)?;
    let pixels = u64::from(width) * u64::from(height);
    if pixels > MAX_IMAGE_PIXELS {
        anyhow::bail!(
            "{width} x {height} is {pixels} pixels; at most {MAX_IMAGE_PIXELS} are allowed"
        );
    }
    Ok(())
}
