//! A scene saved, the saving process killed mid-write, and the scene reloaded: no keypose is
//! lost. A child process (this test binary, run again) saves a large version of the scene over
//! and over; it is killed with SIGKILL while a write is under way, and the file must still
//! load, whole, with every keypose.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a test fails loudly by design

use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

use duet_engine::defaults::default_scene;
use duet_engine::scene::SceneDoc;
use duet_engine::storage::{self, is_temp_file};

const CHILD_ENV: &str = "DUET_ENGINE_KILL_TEST_TARGET";

/// The default scene with a long history: a file of several megabytes, so that a write takes
/// long enough to be caught in the middle.
fn big_scene() -> SceneDoc {
    let mut scene = default_scene();
    for history in &mut scene.history {
        let first = history[0].clone();
        let mut long = vec![first; 4000];
        long.append(history);
        *history = long;
    }
    scene
}

fn others(dir: &Path, target: &Path) -> Vec<(String, u64)> {
    std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.path() != target)
        .map(|e| {
            let len = e.metadata().map_or(0, |m| m.len());
            (e.file_name().to_string_lossy().into_owned(), len)
        })
        .collect()
}

/// Run by the child: saves the big scene over the target until killed.
#[test]
#[ignore = "the writer process of saving_survives_a_kill_mid_write"]
fn kill_test_writer() {
    let Some(target) = std::env::var_os(CHILD_ENV) else {
        return;
    };
    let target = PathBuf::from(target);
    let scene = big_scene();
    // Killed long before; the limit only keeps an orphan from writing forever.
    let until = Instant::now() + Duration::from_secs(120);
    while Instant::now() < until {
        storage::save_atomic(&target, &scene).unwrap();
    }
}

/// Kills the writer however the test ends.
struct Writer(Child);

impl Drop for Writer {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn saving_survives_a_kill_mid_write() {
    let dir = std::env::temp_dir().join(format!("duet-engine-kill-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let target = dir.join("scene.json");
    let scene = big_scene();
    storage::save_atomic(&target, &scene).unwrap();
    let full = std::fs::metadata(&target).unwrap().len();
    assert!(
        full > 2_000_000,
        "{full} bytes is too small to catch a write"
    );

    let mut caught = 0;
    for round in 0..3 {
        let mut writer = Writer(
            Command::new(std::env::current_exe().unwrap())
                .args(["--ignored", "--exact", "kill_test_writer", "--nocapture"])
                .env(CHILD_ENV, &target)
                .spawn()
                .unwrap(),
        );
        let child = &mut writer.0;
        // Kill it while a write is under way: a partial file beside the target (an atomic
        // save), or a target shorter than the whole scene (a save in place).
        let deadline = Instant::now() + Duration::from_secs(60);
        let mut mid_write = false;
        while Instant::now() < deadline {
            let partial = others(&dir, &target).iter().any(|(_, len)| *len > 0);
            let short = !std::fs::metadata(&target).is_ok_and(|m| m.len() >= full);
            if partial || short {
                mid_write = true;
                break;
            }
            if let Ok(Some(status)) = child.try_wait() {
                panic!("the writer exited early: {status}");
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        // SIGKILL: no destructor, no flush, nothing runs in the writer after this.
        child.kill().unwrap();
        child.wait().unwrap();
        drop(writer);
        assert!(mid_write, "round {round}: never saw a write in progress");

        let leftovers = others(&dir, &target);
        if leftovers.iter().any(|(_, len)| *len < full) {
            caught += 1;
        }
        // Whatever was left behind, the scene loads whole.
        let loaded = storage::load(&target)
            .unwrap_or_else(|e| panic!("round {round}: the saved scene was lost: {e}"));
        assert_eq!(loaded.keyposes, scene.keyposes);
        assert_eq!(loaded, scene);
        // What the crash left is only temporary files, which a load never looks at.
        for (name, _) in &leftovers {
            assert!(is_temp_file(name), "{name}");
            std::fs::remove_file(dir.join(name)).unwrap();
        }
    }
    // At least one kill landed inside a write (the partial file shows it).
    assert!(caught > 0, "no kill caught a write half-done");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A crash of an earlier process that had this process's id (ids repeat after a restart, and
/// in containers they are small and predictable) leaves half-written temporary files under the
/// very names this process's saves would pick: the saves go through all the same, the
/// leftovers are neither read, reused nor removed, and the scene loads.
#[test]
fn half_written_temporary_files_under_our_own_names_do_not_block_a_save() {
    let dir = std::env::temp_dir().join(format!("duet-engine-half-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let target = dir.join("scene.json");
    let mut scene = default_scene();
    storage::save_atomic(&target, &scene).unwrap();
    let json = serde_json::to_string(&scene).unwrap();
    let half = &json[..json.len() / 2];
    let pid = std::process::id();
    // More names than this test binary's other saves can have used so far.
    let leftovers: Vec<PathBuf> = (0..200)
        .map(|n| dir.join(format!(".scene.json.{pid}-{n}.tmp")))
        .filter(|p| !p.exists())
        .collect();
    for path in &leftovers {
        std::fs::write(path, half).unwrap();
    }
    for round in 0..3 {
        scene.keyposes[0].frame += 1;
        storage::save_atomic(&target, &scene)
            .unwrap_or_else(|e| panic!("round {round}: the save was refused: {e}"));
        assert_eq!(storage::load(&target).unwrap(), scene);
    }
    for path in &leftovers {
        assert_eq!(std::fs::read_to_string(path).unwrap(), half);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
