//! The duet application: the command line's subcommands and the keypose editor, as a library so
//! that the editor's tests can drive the real user interface.

pub mod commands;
pub mod editor;

use std::path::PathBuf;

/// Shared BVH loading flags.
#[derive(Debug, clap::Args)]
pub struct UnitArgs {
    /// Length factor from file units to metres, or `auto` to guess from the skeleton's height.
    #[arg(long, default_value = "1")]
    scale: commands::ScaleArg,
    /// The file's up axis.
    #[arg(long, value_enum, default_value = "y")]
    up: commands::UpArg,
}

/// A path argument that must exist.
pub type InputPath = PathBuf;
