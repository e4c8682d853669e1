//! `duet eval --data DIR --checkpoint F [--checkpoint G ...] [--baselines] --out report.md`:
//! the paper's table for every checkpoint and baseline on the same test conditions, each
//! checkpoint as the editor streams it and beside it without separating the two bodies
//! (`NAME, no separation`).

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use duet_data::PairDataset;
use duet_data::split::{Part, Split};
use duet_eval::harness::{self, Inputs};
use duet_eval::methods::Method;
use duet_eval::motion::PairMotion;
use duet_eval::plot::{self, JointPair};
use duet_eval::{EvalConfig, Progress};
use duet_nn::ModelConfig;
use duet_nn::infer::Inbetweener;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The data set the checkpoints were trained on; its test takes (by the split) are scored.
    #[arg(long)]
    data: PathBuf,
    /// A checkpoint to evaluate; repeat for several (the full model and its ablations). Each
    /// is scored twice: as the editor streams it, the two bodies separated, and beside it as
    /// `NAME, no separation`.
    #[arg(long, required = true)]
    checkpoint: Vec<PathBuf>,
    /// Also score the zero-velocity, interpolation and `linear` (ridge regression of the
    /// offsets from interpolation, fitted on the training takes) baselines and the ground truth.
    #[arg(long)]
    baselines: bool,
    /// Also score a row labelled `mlp`: the `linear` row's ridge regression corrected by an MLP
    /// on the same inputs (two hidden ReLU layers of 512, stopped early on held-out blocks of
    /// training segments), a non-linear floor. A few minutes in a release build.
    #[arg(long)]
    mlp: bool,
    /// The train/test split by take (default: the first checkpoint's, next to it).
    #[arg(long)]
    split: Option<PathBuf>,
    /// Samples per condition for diversity.
    #[arg(long, default_value_t = 10)]
    samples: usize,
    /// At most this many conditions per horizon for diversity.
    #[arg(long, default_value_t = 8)]
    diversity_conditions: usize,
    /// Frames between consecutive conditions.
    #[arg(long, default_value_t = 10)]
    stride: usize,
    /// Seeds the long conditions' keyposes, the latent samples and the metric networks.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Training steps of the interaction evaluator and the motion autoencoder (part of their
    /// cache key).
    #[arg(long, default_value_t = 1500)]
    net_steps: usize,
    /// Score the network's own joint positions instead of the motion re-posed through the
    /// skeleton (what the editor draws and BVH export writes).
    #[arg(long)]
    network_positions: bool,
    /// Also score each checkpoint with its motion refiner switched off (a row labelled
    /// `NAME without refiner`): what the refiner adds at inference, on the same weights.
    #[arg(long)]
    without_refiner: bool,
    /// Where the interaction evaluator and motion autoencoder are cached (default:
    /// $DUET_CACHE, else ~/.cache/duet/eval).
    #[arg(long)]
    cache: Option<PathBuf>,
    /// Write the Markdown report to this file (without it, the report is printed).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Also write the report as JSON to this file.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Write PNG plots into this folder.
    #[arg(long)]
    plot: Option<PathBuf>,
}

fn label(path: &Path) -> String {
    path.file_stem().map_or_else(
        || path.display().to_string(),
        |s| s.to_string_lossy().into_owned(),
    )
}

fn progress_printer() -> impl FnMut(Progress<'_>) {
    let terminal = std::io::stderr().is_terminal();
    let mut last = (String::new(), "");
    move |p: Progress<'_>| {
        let mut err = std::io::stderr();
        if terminal {
            let width = 30;
            let filled = width * p.done / p.total.max(1);
            let _ = write!(
                err,
                "\r{:<24} {:<15} [{}{}] {}/{}   ",
                p.method,
                p.stage,
                "#".repeat(filled),
                " ".repeat(width - filled),
                p.done,
                p.total
            );
            if p.done == p.total {
                let _ = writeln!(err);
            }
        } else if last.0 != p.method || last.1 != p.stage {
            let _ = writeln!(err, "{} {} ({} steps)", p.method, p.stage, p.total);
            last = (p.method.to_owned(), p.stage);
        }
    }
}

fn write(path: &Path, text: &str) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    duet_motion::output::write_atomic(path, text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}

/// Numbers in range and outputs that destroy nothing, checked before minutes of evaluation.
fn check_args(args: &Args) -> Result<()> {
    use duet_motion::output::{Kind, check};
    super::check_flag("--stride", args.stride, 1, 10_000)?;
    for (flag, dir) in [("--plot", &args.plot), ("--cache", &args.cache)] {
        if let Some(dir) = dir {
            super::check_folder(flag, dir)?;
        }
    }
    super::check_flag("--samples", args.samples, 1, 1000)?;
    super::check_flag(
        "--diversity-conditions",
        args.diversity_conditions,
        1,
        10_000,
    )?;
    super::check_flag("--net-steps", args.net_steps, 1, 1_000_000)?;
    let inputs: Vec<&Path> = args
        .checkpoint
        .iter()
        .chain(&args.split)
        .map(PathBuf::as_path)
        .collect();
    if let Some(out) = &args.out {
        check(out, Kind::Text, &inputs)?;
    }
    if let Some(json) = &args.json {
        check(json, Kind::Json, &inputs)?;
    }
    Ok(())
}

pub fn run(args: &Args) -> Result<()> {
    check_args(args)?;
    let dataset = PairDataset::open(&args.data)
        .with_context(|| format!("cannot open {}", args.data.display()))?;
    let mut models = Vec::with_capacity(args.checkpoint.len());
    for path in &args.checkpoint {
        let model =
            Inbetweener::load(path).with_context(|| format!("cannot load {}", path.display()))?;
        duet_nn::checkpoint::check_skeleton(path, model.meta(), &dataset.joint_map.names)?;
        let refined = model.use_refiner;
        models.push((label(path), model));
        if args.without_refiner && refined {
            let mut bare = Inbetweener::load(path)
                .with_context(|| format!("cannot load {}", path.display()))?;
            bare.use_refiner = false;
            models.push((format!("{} without refiner", label(path)), bare));
        }
    }
    let split_path = args
        .split
        .clone()
        .unwrap_or_else(|| args.checkpoint[0].with_extension("split.json"));
    let split = Split::read(&split_path, &dataset.take_ids())
        .with_context(|| format!("cannot read the split {}", split_path.display()))?;
    let motions = |part: Part| PairMotion::of_part(&dataset, &split, part);
    let (train, test) = (motions(Part::Train), motions(Part::Test));
    if test.is_empty() {
        bail!(
            "the split {} names no test take of this data set",
            split_path.display()
        );
    }
    let key_joints = ModelConfig::for_joint_map(&dataset.joint_map).key_joints;
    let inputs = Inputs {
        dataset: &dataset.name,
        train: &train,
        test: &test,
        joint_map: &dataset.joint_map,
        key_joints: &key_joints,
    };
    let mut config = EvalConfig {
        samples: args.samples,
        diversity_conditions: args.diversity_conditions,
        stride: args.stride,
        seed: args.seed,
        net_steps: args.net_steps,
        reposed: !args.network_positions,
        ..EvalConfig::default()
    };
    if let Some(cache) = &args.cache {
        config.cache_dir = cache.clone();
    }
    // The MLP's fit holds the ridge regression under it: with both rows asked for, the ridge
    // is fitted once.
    let mlp = if args.mlp {
        eprintln!("fitting the MLP baseline on the training takes");
        let started = std::time::Instant::now();
        let mlp = duet_eval::linear::LinearBaseline::fit_mlp(
            &train,
            &dataset.joint_map.body,
            args.seed,
            &duet_eval::linear::MlpSettings::default(),
        )?;
        eprintln!(
            "fitted the MLP baseline on {} segments in {:.0} s (ridge penalty {})",
            mlp.segments,
            started.elapsed().as_secs_f64(),
            mlp.ridge
        );
        Some(mlp)
    } else {
        None
    };
    let linear = match (&mlp, args.baselines) {
        (_, false) => None,
        (Some(mlp), true) => Some(mlp.ridge_only()),
        (None, true) => {
            eprintln!("fitting the linear baseline on the training takes");
            let started = std::time::Instant::now();
            let linear =
                duet_eval::linear::LinearBaseline::fit(&train, &dataset.joint_map.body, args.seed)?;
            eprintln!(
                "fitted the linear baseline on {} segments in {:.0} s (ridge penalty {})",
                linear.segments,
                started.elapsed().as_secs_f64(),
                linear.ridge
            );
            Some(linear)
        }
    };
    // Every model twice, side by side: as the editor streams it (the two bodies separated on
    // every frame away from a keypose) and as the network makes it.
    let mut methods: Vec<(String, Method<'_>)> = models
        .iter()
        .flat_map(|(name, model)| {
            [
                (name.clone(), Method::Model(model)),
                (
                    duet_eval::report::unseparated_label(name),
                    Method::Unseparated(model),
                ),
            ]
        })
        .collect();
    if args.baselines {
        methods.push(("zero velocity".into(), Method::ZeroVelocity));
        methods.push(("interpolation".into(), Method::Interpolation));
        if let Some(linear) = &linear {
            methods.push(("linear".into(), Method::Linear(linear)));
        }
        methods.push(("ground truth".into(), Method::GroundTruth));
    }
    if let Some(mlp) = &mlp {
        methods.push(("mlp".into(), Method::Linear(mlp)));
    }
    let report = duet_eval::evaluate(&inputs, &methods, &config, &mut progress_printer())?;
    let markdown = report.to_markdown();
    match &args.out {
        Some(path) => {
            write(path, &markdown)?;
            println!("wrote {}", path.display());
        }
        None => println!("{markdown}"),
    }
    if let Some(path) = &args.json {
        write(path, &serde_json::to_string_pretty(&report)?)?;
        println!("wrote {}", path.display());
    }
    if let Some(dir) = &args.plot {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let curve = dir.join("error_against_horizon.png");
        plot::error_against_horizon(&report, &curve)?;
        let map = &dataset.joint_map;
        let pairs = joint_pairs(map);
        let (name, model) = &models[0];
        let (truth, generated) = harness::example(&inputs, Method::Model(model), &config)?;
        let pjd = dir.join("pair_distances.png");
        plot::pair_distances(
            &format!("{name}: pairwise joint distances, generated vs true"),
            &truth,
            &generated,
            &pairs,
            &pjd,
        )?;
        println!("wrote {} and {}", curve.display(), pjd.display());
    }
    Ok(())
}

/// Fists to heads and hand to hand, where the rig's roles are known; else hips to hips.
fn joint_pairs(map: &duet_data::JointMap) -> Vec<JointPair> {
    let parts = &map.parts;
    let mut pairs = Vec::new();
    if let Some(&head) = parts.head.first() {
        for &hand in parts.hands.iter().take(2) {
            let name = &map.names[hand];
            pairs.push(JointPair {
                label: format!("a {name} - b head"),
                a: hand,
                b: head,
            });
        }
        if let Some(&hand) = parts.hands.first() {
            pairs.push(JointPair {
                label: format!("b {} - a head", map.names[hand]),
                a: head,
                b: hand,
            });
        }
    }
    if let (Some(&l), Some(&r)) = (parts.hands.first(), parts.hands.get(1)) {
        pairs.push(JointPair {
            label: format!("a {} - b {}", map.names[l], map.names[r]),
            a: l,
            b: r,
        });
    }
    if pairs.is_empty() {
        pairs.push(JointPair {
            label: "hips - hips".into(),
            a: map.body.hips,
            b: map.body.hips,
        });
    }
    pairs
}
