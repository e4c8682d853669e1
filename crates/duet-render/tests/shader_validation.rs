//! Every WGSL file in `shaders/` parses and validates with naga, on the CPU (no GPU needed), and
//! the renderer compiles in exactly the files that are there.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

/// The repository root, from the package folder cargo names at run time (a path fixed at
/// compile time would be another checkout's when two share a target folder).
fn repo() -> PathBuf {
    std::env::var_os("CARGO_MANIFEST_DIR")
        .map_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")), PathBuf::from)
        .join("../..")
}

fn shader_dir() -> PathBuf {
    repo().join("shaders")
}

#[test]
fn every_wgsl_file_parses_and_validates() {
    let mut files: Vec<PathBuf> = std::fs::read_dir(shader_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "wgsl"))
        .collect();
    files.sort();
    assert!(files.len() >= 3, "{files:?}");
    for path in &files {
        let source = std::fs::read_to_string(path).unwrap();
        let module = naga::front::wgsl::parse_str(&source)
            .unwrap_or_else(|e| panic!("{}: {}", path.display(), e.emit_to_string(&source)));
        let mut validator = naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        );
        validator
            .validate(&module)
            .unwrap_or_else(|e| panic!("{}: {}", path.display(), e.emit_to_string(&source)));
        assert!(
            module
                .entry_points
                .iter()
                .any(|e| e.stage == naga::ShaderStage::Vertex),
            "{}",
            path.display()
        );
    }
    let compiled: Vec<&str> = duet_render::shaders::ALL
        .iter()
        .map(|(name, _)| *name)
        .collect();
    let on_disk: Vec<String> = files
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        compiled, on_disk,
        "shaders::ALL must list every file in shaders/"
    );
}

#[test]
fn a_broken_shader_is_rejected() {
    // The check above must be able to fail: a type error in the skinning sum.
    let broken = duet_render::shaders::CHARACTER.replace("* v.weights.x", "* v.joints.x");
    let module = naga::front::wgsl::parse_str(&broken);
    let rejected = match module {
        Err(_) => true,
        Ok(m) => naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        )
        .validate(&m)
        .is_err(),
    };
    assert!(rejected);
}
