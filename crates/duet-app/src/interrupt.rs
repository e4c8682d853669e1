//! Ctrl-C (and, on Unix, SIGTERM and SIGHUP) during a command: a process killed by a signal runs
//! no destructors, so the temporary file an output was being written to would stay behind, hidden
//! beside the old output. A watcher thread waits for the signal, removes every temporary file
//! still being written ([`duet_motion::output::abandon_all`]) and exits as the signal would have
//! (status 128 + its number). Outputs already there are left as they were.

use async_signal::{Signal, Signals};
use futures_lite::StreamExt;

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
            std::process::exit(128 + signal as i32);
        });
    if let Err(e) = watcher {
        eprintln!("warning: Ctrl-C will not clean up unfinished outputs: {e}");
    }
}
