//! `duet bench`: performance figures, each against a baseline measured in the same run.
//! `--checkpoint F` times the network, `--render` the offscreen renderer.

use anyhow::{Result, bail};

use super::{bench_network, bench_render};

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    network: bench_network::NetworkArgs,
    #[command(flatten)]
    render: bench_render::RenderArgs,
}

pub fn run(args: &Args) -> Result<()> {
    match (&args.network.checkpoint, args.render.render) {
        (Some(checkpoint), false) => bench_network::run(&args.network, checkpoint),
        (None, true) => bench_render::run(&args.render),
        (Some(_), true) => bail!("measure one thing at a time: --checkpoint F or --render"),
        (None, false) => {
            bail!("say what to measure: --checkpoint F (the network) or --render (the renderer)")
        }
    }
}
