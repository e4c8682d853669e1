//! One module per subcommand.

pub mod bench;
pub mod bench_editor;
pub mod bench_network;
pub mod bench_render;
pub mod bench_train;
pub mod characters;
pub mod convert;
pub mod data;
pub mod eval;
pub mod inbetween;
pub mod inspect;
pub mod mannequin;
pub mod render;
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
            Ok(f) if f.is_finite() && f > 0.0 => Ok(Self(UnitScale::Factor(f))),
            _ => Err(format!("'{s}' is not a positive number or 'auto'")),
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
