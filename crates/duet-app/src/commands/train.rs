//! `duet train --data DIR --out FILE.safetensors [--config FILE] [--ablation ...] [--resume]`.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};

use duet_motion::output::{self, Kind};

use anyhow::{Context, Result, bail};
use duet_data::PairDataset;
use duet_data::split::{Part, Split};
use duet_data::windows::{self, WindowConfig, WindowSource};
use duet_nn::checkpoint::{self, CheckpointMeta};
use duet_nn::train::{StepReport, TrainRun, train};
use duet_nn::{Ablation, Model, ModelConfig, TrainConfig};
use serde::Deserialize;

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum AblationArg {
    /// The full model.
    None,
    /// No cross-space transform and no FiLM: each character is in-betweened alone.
    NoInteraction,
    /// No interaction discriminator (no adversarial loss).
    NoGan,
    /// No motion refiner.
    NoRefiner,
}

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A data set folder (CMU salsa, a manifest of BVH pairs, InterHuman, ReMoCap).
    #[arg(long)]
    data: PathBuf,
    /// Where to write the best checkpoint on validation; the latest is written every
    /// `checkpoint_every` steps beside it, as NAME.last.safetensors.
    #[arg(long)]
    out: PathBuf,
    /// A training configuration (JSON) with optional "model" and "train" sections; a field left
    /// out keeps its default, an unknown one is refused (docs/FORMATS.md lists them).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Train the full model (`none`) or one with a part taken out, for comparison: no
    /// interaction between the characters, no adversarial loss, or no motion refiner.
    #[arg(long, value_enum, default_value = "none")]
    ablation: AblationArg,
    /// Overrides the config's step count.
    #[arg(long)]
    steps: Option<usize>,
    /// Continue the run of --out from its latest checkpoint (NAME.last.safetensors, or --out
    /// itself): its weights, step count, learning rate and best validation score.
    #[arg(long)]
    resume: bool,
    /// Start afresh over an existing --out checkpoint (without it, an existing one is refused
    /// unless --resume continues it).
    #[arg(long)]
    force: bool,
    /// Losses per step as CSV (default: next to the checkpoint).
    #[arg(long)]
    csv: Option<PathBuf>,
    /// The train/validation/test split by take (default: next to the checkpoint); created if
    /// absent, reused if present, so evaluation always sees the same test takes.
    #[arg(long)]
    split: Option<PathBuf>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
struct ConfigFile {
    model: Option<serde_json::Value>,
    train: Option<TrainConfig>,
    windows: Option<WindowConfig>,
}

/// Refuses outputs that would destroy something: a checkpoint trained before (unless
/// `--resume` or `--force`), an input, or a file of another kind.
fn check_outputs(args: &Args, csv: &Path) -> Result<()> {
    if args.out.exists() && !args.resume && !args.force {
        bail!(
            "{} exists: pass --resume to continue its run or --force to train afresh over it",
            args.out.display()
        );
    }
    let latest = duet_nn::train::last_checkpoint(&args.out);
    if args.resume && !args.out.exists() && !latest.exists() {
        bail!(
            "--resume: there is no run to resume, neither {} nor {}; leave --resume out to train afresh",
            args.out.display(),
            latest.display()
        );
    }
    let inputs: Vec<&Path> = args
        .config
        .iter()
        .chain(&args.split)
        .map(PathBuf::as_path)
        .collect();
    output::check(&args.out, Kind::Checkpoint, &inputs)?;
    if output::same_file(csv, &args.out) || csv == args.out {
        bail!("--csv and --out are the same file");
    }
    let mut with_out = inputs.clone();
    with_out.push(&args.out);
    output::check(csv, Kind::Csv, &with_out)?;
    // A folder that cannot take the checkpoint is found out now, not after the whole run.
    for path in [&args.out, csv] {
        output::AtomicFile::create(path)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// Fits the model's linear prior on the training takes (a fresh model's; a resumed one keeps
/// the prior it was fitted with), with its ridge penalty at least `least_penalty`.
pub(crate) fn fit_linear_prior(
    model: &Model,
    dataset: &PairDataset,
    split: &Split,
    seed: u64,
    least_penalty: f64,
) -> Result<()> {
    let started = std::time::Instant::now();
    let takes = duet_eval::motion::PairMotion::of_part(dataset, split, Part::Train);
    let rank = model.config.linear_prior;
    let (fitted, weights) = duet_eval::linear::LinearBaseline::fit_prior(
        &takes,
        &dataset.joint_map.body,
        seed,
        rank,
        least_penalty,
    )
    .context("cannot fit the linear prior")?;
    model
        .set_linear_prior(&weights)
        .context("cannot set the linear prior")?;
    eprintln!(
        "linear prior: rank {rank}, fitted on {} segments (penalty {}) in {:.0} s",
        fitted.segments,
        fitted.ridge,
        started.elapsed().as_secs_f32()
    );
    Ok(())
}

/// Where the run's split is kept: `--split`, else beside the checkpoint.
fn split_path(args: &Args) -> PathBuf {
    args.split
        .clone()
        .unwrap_or_else(|| args.out.with_extension("split.json"))
}

/// Where the run's log goes: `--csv`, else beside the checkpoint.
fn csv_path(args: &Args) -> PathBuf {
    args.csv
        .clone()
        .unwrap_or_else(|| args.out.with_extension("csv"))
}

/// Trains; a run that fails removes the split and the log it created (a file that was there
/// before, the user's or an earlier run's, stays).
pub fn run(args: &Args) -> Result<()> {
    let created: Vec<PathBuf> = [split_path(args), csv_path(args)]
        .into_iter()
        .filter(|p| !p.exists())
        .collect();
    let result = run_training(args);
    if result.is_err() {
        for path in &created {
            let _ = std::fs::remove_file(path);
        }
    }
    result
}

fn run_training(args: &Args) -> Result<()> {
    let csv = csv_path(args);
    check_outputs(args, &csv)?;
    let dataset = PairDataset::open(&args.data)
        .with_context(|| format!("cannot open the data set {}", args.data.display()))?;
    let file: ConfigFile = match &args.config {
        Some(path) => serde_json::from_str(&duet_motion::budget::read_text(
            path,
            duet_motion::budget::MAX_JSON_BYTES,
        )?)
        .with_context(|| format!("{} is not a valid training config", path.display()))?,
        None => ConfigFile::default(),
    };
    let mut model_config = ModelConfig::for_joint_map(&dataset.joint_map);
    if let Some(overrides) = file.model {
        // Sizes from the file; joints and graph always from the data.
        let mut merged = serde_json::to_value(&model_config)?;
        if let (Some(base), Some(extra)) = (merged.as_object_mut(), overrides.as_object()) {
            for (k, v) in extra {
                if !base.contains_key(k) {
                    bail!("the model section has no field '{k}'");
                }
                if k != "joints" && k != "parents" {
                    base.insert(k.clone(), v.clone());
                }
            }
        }
        model_config =
            serde_json::from_value(merged).context("the model section does not fit ModelConfig")?;
    }
    // Checked as a checkpoint's configuration is, before anything is sized from it: the
    // ablations' budget matching builds a model.
    if let Some(path) = &args.config {
        model_config
            .validate()
            .with_context(|| format!("the model section of {} is out of range", path.display()))?;
    }
    model_config.ablation = match args.ablation {
        AblationArg::None => Ablation::None,
        AblationArg::NoInteraction => Ablation::NoInteraction,
        AblationArg::NoGan => Ablation::NoGan,
        AblationArg::NoRefiner => Ablation::NoRefiner,
    };
    // An ablation runs as many parameters at inference as the full model (a wider generator).
    let model_config = Model::budget_matched(&model_config)?;
    let mut train_config = file.train.unwrap_or_default();
    if let Some(steps) = args.steps {
        train_config.steps = steps;
    }
    model_config
        .validate()
        .context("the model configuration is out of range")?;
    if model_config.prior_blend > 0.0 {
        bail!(
            "prior_blend is not trained: train without it, then attach the prior with `duet blend`"
        );
    }
    train_config
        .validate()
        .context("the training configuration is out of range")?;
    let window_config = WindowConfig {
        seed: train_config.seed,
        ..file.windows.unwrap_or_default()
    };

    let split_path = split_path(args);
    let split = Split::load_or_create(&split_path, &dataset.take_ids(), train_config.seed)
        .context("cannot set up the split")?;
    let train_windows = windows::sample(&dataset, split.part(Part::Train), &window_config)
        .context("cannot sample training windows")?;
    let mut validation_windows = windows::sample(
        &dataset,
        split.part(Part::Validation),
        &WindowConfig {
            mirror: false,
            ..window_config.clone()
        },
    )
    .context("cannot sample validation windows")?;
    if validation_windows.is_empty() {
        validation_windows = train_windows.clone();
    }
    if train_windows.is_empty() {
        bail!(
            "the training takes are too short for a {}-frame window",
            window_config.frames()
        );
    }

    let source = window_config
        .redraw
        .then(|| WindowSource::new(&dataset, split.part(Part::Train), &window_config))
        .transpose()
        .context("cannot set up the training windows")?;

    // A run resumes from its latest checkpoint (`NAME.last.safetensors`), else from `--out`.
    let latest = duet_nn::train::last_checkpoint(&args.out);
    let resume_from = if latest.exists() { &latest } else { &args.out };
    let (model, meta, start) = if args.resume && resume_from.exists() {
        let (model, meta) = checkpoint::load(resume_from)
            .with_context(|| format!("cannot resume from {}", resume_from.display()))?;
        checkpoint::check_skeleton(resume_from, &meta, &dataset.joint_map.names)?;
        let step = meta.state.step;
        (model, meta, step)
    } else {
        let meta = CheckpointMeta::for_training(
            &model_config,
            &dataset.joint_map,
            &dataset.takes[0].a.skeleton,
            &train_windows,
            &dataset.name,
        );
        let model = Model::new(&model_config, &candle_core::Device::Cpu)?;
        if model_config.linear_prior > 0 {
            fit_linear_prior(
                &model,
                &dataset,
                &split,
                train_config.seed,
                train_config.linear_prior_penalty,
            )?;
        }
        (model, meta, 0)
    };
    let drawn = source.as_ref().map_or(String::new(), |s| {
        format!(
            ", drawn afresh from {} starts with a new keyframe each time",
            s.len()
        )
    });
    eprintln!(
        "training on {} ({} training windows{drawn} from {} takes, {} validation windows); {} parameters ({} at inference); {} steps from step {start}",
        dataset.name,
        train_windows.len(),
        split.part(Part::Train).len(),
        validation_windows.len(),
        model.parameters(),
        model.inference_parameters(),
        train_config.steps
    );
    let mut run = TrainRun {
        train: &train_windows,
        source: source.as_ref(),
        validation: &validation_windows,
        config: &train_config,
        meta,
        out: &args.out,
        csv: Some(&csv),
    };
    let terminal = std::io::stderr().is_terminal();
    let started = std::time::Instant::now();
    // The baseline is the prior the residuals are added to, with the linear prior if any.
    let prior_name = if model.config.linear_prior > 0 {
        "the prior (interpolation and the linear prior)"
    } else {
        "interpolation"
    };
    let mut report = |r: &StepReport| {
        if r.baseline {
            eprintln!(
                "{prior_name} on the validation windows: chunk MSE {:.4}{}",
                r.validation.unwrap_or(f32::NAN),
                r.validation_drawn
                    .map_or(String::new(), |d| format!(", as drawn {d:.4}"))
            );
            return;
        }
        let done = r.step - start;
        let rate = done as f32 / started.elapsed().as_secs_f32().max(1e-3);
        let eta = (r.total_steps - r.step) as f32 / rate.max(1e-6);
        let line = format!(
            "step {}/{} loss {:.4} (mse {:.4} coarse {:.4} drawn {:.4} foot {:.4} contact {:.4} kl {:.3} adv {:.3} disc {:.3} refiner {:.4}) {:.0} samples/s ETA {:.0} s{}",
            r.step,
            r.total_steps,
            r.loss,
            r.mse,
            r.coarse,
            r.drawn,
            r.foot,
            r.contact,
            r.kl,
            r.adversarial,
            r.discriminator,
            r.refiner,
            r.samples_per_second,
            eta,
            r.validation.map_or(String::new(), |v| format!(
                " | validation {v:.4}{}",
                r.validation_drawn
                    .map_or(String::new(), |d| format!(", as drawn {d:.4}"))
            ))
        );
        if terminal {
            eprint!("\r\x1b[2K{line}");
            if r.validation.is_some() {
                eprintln!();
            }
            let _ = std::io::stderr().flush();
        } else if r.step.is_multiple_of(25) || r.validation.is_some() {
            eprintln!("{line}");
        }
    };
    let state = train(&model, &mut run, start, &mut report)?;
    eprintln!();
    let best = checkpoint::read(&args.out)
        .map(|(meta, _)| meta.state)
        .unwrap_or_else(|_| state.clone());
    println!(
        "trained to step {} in {:.0} s; {} holds the best on validation, step {} (chunk MSE {}, {} as drawn); losses in {}",
        state.step,
        state.wall_seconds,
        args.out.display(),
        best.best_step.unwrap_or(best.step),
        best.validation_loss
            .map_or("n/a".to_owned(), |v| format!("{v:.4}")),
        best.validation_drawn
            .map_or("n/a".to_owned(), |v| format!("{v:.4}")),
        csv.display()
    );
    // How its output is drawn is chosen on the validation takes too. The weights are the
    // run's result either way: a split without long enough validation takes keeps the drawing
    // from rotations, and says so.
    if let Err(e) = super::drawing::choose(&args.out, &dataset, &split, 10, true) {
        eprintln!(
            "{} keeps drawing from rotations: {}",
            args.out.display(),
            crate::error_report(&e)
        );
    }
    Ok(())
}
