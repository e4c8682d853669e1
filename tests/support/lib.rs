//! Shared helpers of duet's end-to-end tests: where the real data lives, and what to do when it
//! is not there (skip locally, fail under CI).

use std::path::PathBuf;

/// The repository root: the nearest folder above the running test's package that holds
/// `crates/` and `models/`. Read at run time (cargo sets `CARGO_MANIFEST_DIR` for every test
/// it runs): a target folder shared between two checkouts reuses test binaries built in the
/// other one, and a path fixed at compile time would read that checkout's files.
pub fn repo_root() -> PathBuf {
    let here = std::env::var_os("CARGO_MANIFEST_DIR")
        .map_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")), PathBuf::from);
    here.ancestors()
        .find(|dir| dir.join("crates").is_dir() && dir.join("models").is_dir())
        .map_or_else(|| here.join(".."), PathBuf::from)
}

/// The shared data folder: `$DUET_DATA_DIR`, else `../shared/data` beside the repository.
pub fn data_root() -> PathBuf {
    match std::env::var_os("DUET_DATA_DIR") {
        Some(dir) => PathBuf::from(dir),
        None => repo_root().join("..").join("shared").join("data"),
    }
}

/// True when running under CI, where missing data is a failure rather than a skip.
pub fn under_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true" || v == "1")
}

/// True when `var` asks a test to rewrite its reference (set, and not `0` or `false`).
pub fn wants_update(var: &str) -> bool {
    std::env::var(var).is_ok_and(|v| v != "0" && v != "false")
}

/// A data set folder under the data root, or `None` (with a message) when it is absent.
///
/// # Panics
/// Under CI (`CI=true`), when the folder is absent: the tests that need it must not pass by
/// skipping there.
pub fn dataset(name: &str) -> Option<PathBuf> {
    let dir = data_root().join(name);
    if dir.is_dir() {
        return Some(dir);
    }
    let message = format!(
        "data set {} not found (set DUET_DATA_DIR to the folder holding '{name}')",
        dir.display()
    );
    assert!(!under_ci(), "{message}: required under CI");
    eprintln!("SKIPPED: {message}");
    None
}

/// The 24 CMU salsa files, lead and follow of 12 takes, sorted by name.
pub fn salsa_files() -> Option<Vec<PathBuf>> {
    let dir = dataset("cmu-salsa")?;
    // The folder is there (`dataset` said so): one that cannot be listed is a failure.
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("cannot list {}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "bvh"))
        .collect();
    files.sort();
    Some(files)
}

/// The project's deterministic PRNG, for property tests, so failures replay exactly.
pub use duet_data::rng::SplitMix64;

/// A GPU device shared by every rendering test of one test binary, on the backend CI uses
/// (`WGPU_BACKEND=vulkan`, lavapipe on machines without a GPU). `None` (with a message) when no
/// adapter exists.
///
/// # Panics
/// Under CI, when no adapter can be opened: rendering tests must not pass by skipping there.
pub fn gpu() -> Option<duet_render::offscreen::Gpu> {
    static GPU: std::sync::OnceLock<Option<duet_render::offscreen::Gpu>> =
        std::sync::OnceLock::new();
    GPU.get_or_init(|| {
        // Pinned to Vulkan: reference images differ by a pixel between Vulkan and GL.
        match duet_render::offscreen::Gpu::with_backends(duet_render::wgpu::Backends::VULKAN) {
            Ok(gpu) => Some(gpu),
            Err(e) => {
                assert!(!under_ci(), "no GPU adapter under CI: {e}");
                eprintln!("SKIPPED: {e}");
                None
            }
        }
    })
    .clone()
}

/// What an independent checker script said.
#[derive(Debug)]
pub struct PythonCheck {
    pub passed: bool,
    pub stdout: String,
    pub stderr: String,
}

/// Runs a checker script from `tests/python/` with Python. The scripts exit 2 when their reader
/// library is missing: that, or a missing `python3`, is a skip (`None`, with a message)
/// locally and a failure under CI.
///
/// # Panics
/// Under CI, when Python or the script's library is missing.
pub fn run_python_check(script: &str, args: &[&std::ffi::OsStr]) -> Option<PythonCheck> {
    let path = repo_root().join("tests/python").join(script);
    let output = match std::process::Command::new("python3")
        .arg(&path)
        .args(args)
        .output()
    {
        Ok(o) => o,
        Err(e) => {
            assert!(!under_ci(), "python3 is required under CI: {e}");
            eprintln!("SKIPPED: python3 not found ({e})");
            return None;
        }
    };
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    if output.status.code() == Some(2) {
        assert!(
            !under_ci(),
            "{script} needs a library that is missing under CI: {stderr}"
        );
        eprintln!("SKIPPED: {stderr}");
        return None;
    }
    Some(PythonCheck {
        passed: output.status.success(),
        stdout,
        stderr,
    })
}
