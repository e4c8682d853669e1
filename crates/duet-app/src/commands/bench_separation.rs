//! `duet bench --separation [--runs 20] [--json]`: what separating the two bodies adds to a
//! chunk. The embedded model streams the default scene on one thread with the resolver and
//! without it, interleaved, timed per chunk; `Bodies::separate` is also timed alone on the
//! frames of the stream without it (`duet_engine::bench::separation_cost`).

use anyhow::Result;

#[derive(Debug, clap::Args)]
pub struct SeparationArgs {
    /// Measure the resolver: chunk time with the two bodies separated against without.
    #[arg(long)]
    pub separation: bool,
    /// Streams of the default scene timed each way.
    #[arg(long, default_value_t = 20)]
    pub runs: usize,
}

pub fn run(args: &SeparationArgs, json: bool) -> Result<()> {
    super::check_flag("--runs", args.runs, 1, 10_000)?;
    let report = duet_engine::bench::separation_cost(args.runs)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{report}");
    }
    Ok(())
}
