//! The `duet` binary, run as a user runs it. One test binary for every subcommand: each test
//! binary links the whole stack (wgpu, candle), so one link instead of five saves CI minutes.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a test fails loudly by design

mod basics;
mod convert_glb;
mod data_stats;
mod hostile;
mod network;
mod render;

use std::process::{Command, Output};

/// Runs `duet` with these arguments (on the Vulkan backend, as the rendering tests need).
pub fn duet(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_duet"))
        .args(args)
        .env("WGPU_BACKEND", "vulkan")
        .output()
        .expect("the duet binary runs")
}
