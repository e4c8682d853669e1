//! The `duet` binary, run as a user runs it. One test binary for every subcommand: each test
//! binary links the whole stack (wgpu, candle), so one link instead of five saves CI minutes.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a test fails loudly by design

mod basics;
mod convert_glb;
mod data_stats;
mod help;
mod hostile;
mod network;
mod render;

use std::path::PathBuf;
use std::process::{Command, Output};

/// A folder for one test's files, `duet-cli-NAME-PID` under the system's temporary folder.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("duet-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs `duet` with these arguments (on the Vulkan backend, as the rendering tests need).
pub fn duet(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_duet"))
        .args(args)
        .env("WGPU_BACKEND", "vulkan")
        .output()
        .expect("the duet binary runs")
}
