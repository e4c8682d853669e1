//! The duet application: the command line's subcommands and the keypose editor, as a library so
//! that the editor's tests can drive the real user interface.

pub mod commands;
pub mod editor;
pub mod interrupt;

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

/// An error and its causes on one line, each said once: a cause whose text an outer message
/// already carries ("cannot write X: disk full" wrapping "disk full") is not repeated.
pub fn error_report(err: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in err.chain() {
        let text = cause.to_string();
        if text.is_empty() || out.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cause_is_said_once() {
        let io = std::io::Error::other("Read-only file system (os error 30)");
        let inner = duet_motion::bvh::BvhError::Io {
            path: "a.bvh".into(),
            source: io,
        };
        let err = anyhow::Error::new(inner).context("cannot convert a.bvh");
        assert_eq!(
            error_report(&err),
            "cannot convert a.bvh: cannot read a.bvh: Read-only file system (os error 30)"
        );
        // Causes that add something are all kept, in order.
        let err = anyhow::anyhow!("disk full")
            .context("cannot write out.gif")
            .context("render failed");
        assert_eq!(
            error_report(&err),
            "render failed: cannot write out.gif: disk full"
        );
    }
}
