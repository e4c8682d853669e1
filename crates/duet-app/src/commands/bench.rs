//! `duet bench`: performance figures, each against a baseline measured in the same run.
//! `--checkpoint F` times the network, `--render` the offscreen renderer, `--editor` the editor,
//! `--train --data DIR` training throughput, `--separation` what separating the two bodies adds
//! to a chunk.

use anyhow::{Result, bail};

use super::{bench_editor, bench_network, bench_render, bench_separation, bench_train};

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    network: bench_network::NetworkArgs,
    #[command(flatten)]
    render: bench_render::RenderArgs,
    #[command(flatten)]
    editor: bench_editor::EditorArgs,
    #[command(flatten)]
    train: bench_train::TrainArgs,
    #[command(flatten)]
    separation: bench_separation::SeparationArgs,
}

pub fn run(args: &Args) -> Result<()> {
    super::check_image_size(args.render.width, args.render.height)?;
    super::check_flag("--frames", args.render.frames, 1, 100_000)?;
    super::check_flag("--edits", args.editor.edits, 1, 100_000)?;
    super::check_flag("--train-steps", args.train.train_steps, 1, 100_000)?;
    super::check_flag("--rounds", args.train.rounds, 1, 1000)?;
    args.network.check()?;
    if args.separation.separation {
        if args.network.checkpoint.is_some()
            || args.render.render
            || args.editor.editor
            || args.train.train
        {
            bail!(
                "measure one thing at a time: --checkpoint F, --render, --editor, --train or \
                 --separation"
            );
        }
        return bench_separation::run(&args.separation, args.network.json);
    }
    if args.train.train {
        if args.network.checkpoint.is_some() || args.render.render || args.editor.editor {
            bail!("measure one thing at a time: --checkpoint F, --render, --editor or --train");
        }
        return bench_train::run(&args.train);
    }
    if args.editor.editor {
        if args.network.checkpoint.is_some() || args.render.render {
            bail!("measure one thing at a time: --checkpoint F, --render or --editor");
        }
        let r = &args.render;
        return bench_editor::run(&args.editor, r.width, r.height, r.frames);
    }
    match (&args.network.checkpoint, args.render.render) {
        (Some(checkpoint), false) => bench_network::run(&args.network, checkpoint),
        (None, true) => bench_render::run(&args.render),
        (Some(_), true) => bail!("measure one thing at a time: --checkpoint F or --render"),
        (None, false) => {
            bail!(
                "say what to measure: --checkpoint F (the network), --render (the renderer), \
                 --editor (edit latency and editor frames per second), --train --data DIR \
                 (training samples per second) or --separation (what separating the two \
                 bodies adds to a chunk)"
            )
        }
    }
}
