//! `duet`: real-time keypose editing for two densely interacting characters.

use std::process::ExitCode;

use duet_app::{commands, editor};

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "duet",
    version,
    about = "Keypose editing and motion in-betweening for two interacting characters"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Open the keypose editor (what `duet` alone does, on the shipped sparring model and the
    /// default scene).
    Edit(editor::Args),
    /// Summarise a BVH file: joints, frames, frame rate, duration, height, root travel.
    Inspect(commands::inspect::Args),
    /// Convert a BVH file (resample, rescale, change the up axis), or a pair of BVH files into
    /// one glTF with both characters skinned and animated.
    Convert(commands::convert::Args),
    /// Two-person data sets: `duet data stats DIRS...` summarises one or more data set folders.
    Data(commands::data::Args),
    /// Generate the embedded two-person sparring data set as BVH pairs.
    Synth(commands::synth::Args),
    /// Train the in-betweening networks on a data set; writes a .safetensors checkpoint.
    Train(commands::train::Args),
    /// In-between a take of a data set from its context to its keyposes, or an editor scene
    /// (`--scene`), and write the two characters' motion as BVH.
    Inbetween(commands::inbetween::Args),
    /// Make an editor scene from a take of a data set, on its joints (for a model trained on it).
    Scene(commands::scene::Args),
    /// Score a model's in-betweens on the test takes (30 to 200 frames), against the baselines
    /// with `--baselines`.
    Eval(commands::eval::Args),
    /// Whether a model's arms and legs are better drawn onto its own hands and feet, on the
    /// validation takes; `--write` stores the choice in the checkpoint.
    Drawing(commands::drawing::Args),
    /// Attach a linear prior, fitted on the training takes, to a trained model and blend its
    /// frames with the network's.
    Blend(commands::blend::Args),
    /// Write the skinned mannequin of a skeleton as a .glb.
    Mannequin(commands::mannequin::Args),
    /// Render two characters' motion headless to a GIF, an MP4 or PNG frames.
    Render(commands::render::Args),
    /// Measure performance, one thing per run: the network (`--checkpoint`, ms per 10-frame
    /// chunk), offscreen rendering (`--render`), the editor (`--editor`), training (`--train`)
    /// or separating the two bodies (`--separation`).
    Bench(commands::bench::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // The editor's window handles its own quitting; a command's outputs are cleaned up here.
    if cli
        .command
        .as_ref()
        .is_some_and(|c| !matches!(c, Command::Edit(_)))
    {
        duet_app::interrupt::install();
        duet_app::interrupt::quiet_broken_pipe();
    }
    let result = match cli.command {
        None => editor::run(&editor::Args::default()),
        Some(Command::Edit(args)) => editor::run(&args),
        Some(Command::Inspect(args)) => commands::inspect::run(&args),
        Some(Command::Convert(args)) => commands::convert::run(&args),
        Some(Command::Data(args)) => commands::data::run(&args),
        Some(Command::Synth(args)) => commands::synth::run(&args),
        Some(Command::Train(args)) => commands::train::run(&args),
        Some(Command::Inbetween(args)) => commands::inbetween::run(&args),
        Some(Command::Scene(args)) => commands::scene::run(&args),
        Some(Command::Eval(args)) => commands::eval::run(&args),
        Some(Command::Drawing(args)) => commands::drawing::run(&args),
        Some(Command::Blend(args)) => commands::blend::run(&args),
        Some(Command::Mannequin(args)) => commands::mannequin::run(&args),
        Some(Command::Render(args)) => commands::render::run(&args),
        Some(Command::Bench(args)) => commands::bench::run(&args),
    };
    if let Some(code) = duet_app::interrupt::exit_code() {
        // Stopped by a signal: the watcher has said so and removed what was being written.
        return ExitCode::from(code);
    }
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {}", duet_app::error_report(&err));
            ExitCode::FAILURE
        }
    }
}
