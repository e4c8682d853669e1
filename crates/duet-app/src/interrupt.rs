//! Ctrl-C (and, on Unix, SIGTERM and SIGHUP) during a command: a process killed by a signal runs
//! no destructors, so the temporary file an output was being written to would stay behind, hidden
//! beside the old output. A watcher thread waits for the signal, removes every temporary file
//! still being written ([`duet_motion::output::abandon_all`]), and the process ends as the
//! signal would have ended it (status 128 + its number). Outputs already there are left as they
//! were.
//!
//! The command's own thread leaves first where it can: a render stops at its next frame (its
//! frame sink refuses frames once the outputs are abandoned) and `main` returns
//! [`exit_code`]. Only a command that does not come to a stop within [`GRACE`] is ended by the
//! watcher itself: leaving while the software rasteriser is compiling or drawing ran its LLVM's
//! exit handlers under it and crashed the process (a segfault instead of status 130).

use std::sync::atomic::{AtomicU8, Ordering};
use std::time::Duration;

use async_signal::{Signal, Signals};
use futures_lite::StreamExt;

/// How long the command's own thread has to come to a stop after the signal.
pub const GRACE: Duration = Duration::from_secs(10);

/// The status the process ends with, once a signal came (0 before).
static EXIT_CODE: AtomicU8 = AtomicU8::new(0);

/// When a signal interrupted the command, the status to end with (128 + its number), once the
/// watcher has cleaned up and said so (waiting a moment for it); `None` when no signal came.
pub fn exit_code() -> Option<u8> {
    if !duet_motion::output::interrupted() {
        return None;
    }
    for _ in 0..400 {
        match EXIT_CODE.load(Ordering::SeqCst) {
            0 => std::thread::sleep(Duration::from_millis(5)),
            code => return Some(code),
        }
    }
    Some(130)
}

/// The signals watched.
#[cfg(unix)]
const SIGNALS: [Signal; 3] = [Signal::Int, Signal::Term, Signal::Hup];
#[cfg(not(unix))]
const SIGNALS: [Signal; 1] = [Signal::Int];

/// Starts the watcher. Without it (the signals cannot be watched), a signal still stops the
/// process, only without the cleanup; that is said on stderr and the command goes on.
pub fn install() {
    let mut signals = match Signals::new(SIGNALS) {
        Ok(signals) => signals,
        Err(e) => {
            eprintln!("warning: Ctrl-C will not clean up unfinished outputs: {e}");
            return;
        }
    };
    let watcher = std::thread::Builder::new()
        .name("duet-interrupt".into())
        .spawn(move || {
            let Some(Ok(signal)) = futures_lite::future::block_on(signals.next()) else {
                return;
            };
            let removed = duet_motion::output::abandon_all();
            let what = match removed.as_slice() {
                [] => String::new(),
                [one] => format!(
                    ": {} was not written; a file there before is unchanged",
                    one.display()
                ),
                many => format!(
                    ": {} outputs were not written ({} ...); files there before are unchanged",
                    many.len(),
                    many[0].display()
                ),
            };
            eprintln!("error: interrupted ({signal:?}){what}");
            let code = 128 + signal as i32;
            EXIT_CODE.store(u8::try_from(code).unwrap_or(u8::MAX), Ordering::SeqCst);
            std::thread::sleep(GRACE);
            std::process::exit(code);
        });
    if let Err(e) = watcher {
        eprintln!("warning: Ctrl-C will not clean up unfinished outputs: {e}");
    }
}

/// Makes a closed standard output (`duet inspect F | head -3`) end the command quietly, as it
/// ends `cat` or `grep`: Rust's `println!` panics when the reader has gone ("failed printing to
/// stdout: Broken pipe"), and a panic message is not what such a pipe deserves. Any other panic
/// is reported as before. Ends with status 141, the shell's for a process ended by SIGPIPE.
pub fn quiet_broken_pipe() {
    let report = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let message = info.payload_as_str().unwrap_or_default();
        if message.starts_with("failed printing to stdout") && message.contains("Broken pipe") {
            std::process::exit(141);
        }
        report(info);
    }));
}
