//! Prints the edit-to-first-chunk latency of the editor's engine on the embedded model, the
//! network on one thread: `cargo run -p duet-engine --example edit_latency -- [EDITS] [--json]`.

use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let json = args.iter().any(|a| a == "--json");
    let iterations = args
        .iter()
        .find_map(|a| a.parse::<usize>().ok())
        .unwrap_or(30);
    match duet_engine::bench::edit_latency(iterations) {
        Ok(report) if json => match serde_json::to_string_pretty(&report) {
            Ok(text) => {
                println!("{text}");
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("{e}");
                ExitCode::FAILURE
            }
        },
        Ok(report) => {
            print!("{report}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("edit latency: {e}");
            ExitCode::FAILURE
        }
    }
}
