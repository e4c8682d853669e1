//! Checkpoints: one `.safetensors` file is one model. The tensors of all four parts, and in the
//! metadata (JSON strings): the model config, the joint map, the full skeleton (for export), the
//! normalisation statistics and the training state. A file that does not fit the model it claims
//! to be (missing or extra tensor, wrong shape, another skeleton) is refused with a message naming
//! what differs.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use candle_core::{Device, Tensor};
use duet_data::JointMap;
use duet_motion::Skeleton;
use serde::{Deserialize, Serialize};

use crate::config::{ModelConfig, TrainConfig};
use crate::model::{Model, PARTS};
use crate::normalise::NormalisationStats;

const FORMAT: &str = "duet-checkpoint/1";

/// The largest weight magnitude a checkpoint may hold. Trained weights stay within a few units
/// (every shipped model's largest is about 2); a weight past this is a corrupt or forged file
/// (flipped bits, weights set to 1e30), whose motion would be nonsense or overflow.
pub const MAX_WEIGHT: f32 = 1e6;

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} is not a safetensors file: {message}")]
    Format { path: PathBuf, message: String },
    #[error("{path} is not a duet checkpoint: {message}")]
    NotDuet { path: PathBuf, message: String },
    #[error("{path} does not fit the model it describes: {message}")]
    Mismatch { path: PathBuf, message: String },
    #[error("{path} was trained for another skeleton: {message}")]
    Skeleton { path: PathBuf, message: String },
    #[error(
        "{path} holds a weight no training makes: tensor '{tensor}' has {value:e} at element \
         {index}; every weight must be finite and at most {MAX_WEIGHT} either way"
    )]
    Weight {
        path: PathBuf,
        tensor: String,
        index: usize,
        value: f32,
    },
    #[error("model error: {0}")]
    Candle(#[from] candle_core::Error),
    #[error(transparent)]
    Budget(#[from] duet_motion::budget::BudgetError),
}

/// What training knew when it wrote the checkpoint.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrainState {
    pub step: usize,
    pub dataset: String,
    pub train: TrainConfig,
    /// Validation chunk MSE (normalised features) of this checkpoint.
    pub validation_loss: Option<f32>,
    /// Validation error as drawn of this checkpoint (L2P's form on the data's offset scales).
    pub validation_drawn: Option<f32>,
    /// The best validation score of the run so far (what checkpoints are chosen by) and the
    /// step that reached it: the weights of the run's `--out` file.
    pub best_score: Option<f32>,
    pub best_step: Option<usize>,
    pub wall_seconds: f32,
    /// The learning rate of the last step, where a resumed run picks up its schedule.
    pub learning_rate: Option<f64>,
}

/// Everything in a checkpoint besides the tensors.
#[derive(Clone, Debug, PartialEq)]
pub struct CheckpointMeta {
    pub config: ModelConfig,
    pub joint_map: JointMap,
    pub skeleton: Skeleton,
    pub stats: NormalisationStats,
    pub state: TrainState,
}

impl CheckpointMeta {
    /// The metadata a fresh training run starts from: the model's sizes, the data set's joints
    /// and skeleton, and normalisation statistics of its training windows as `config`'s prior
    /// needs them.
    pub fn for_training(
        config: &ModelConfig,
        joint_map: &JointMap,
        skeleton: &Skeleton,
        windows: &duet_data::windows::Windows,
        dataset: &str,
    ) -> Self {
        Self {
            config: config.clone(),
            joint_map: joint_map.clone(),
            skeleton: skeleton.clone(),
            stats: NormalisationStats::from_windows(windows, &config.key_joints)
                .for_prior(config.prior),
            state: TrainState {
                dataset: dataset.to_owned(),
                ..TrainState::default()
            },
        }
    }
}

/// Writes the model and its metadata, through a temporary file and a rename, so that a reader
/// (the editor watching a training run) never sees half a file.
pub fn save(path: &Path, model: &Model, meta: &CheckpointMeta) -> Result<(), CheckpointError> {
    let io = |source| CheckpointError::Write {
        path: path.to_owned(),
        source,
    };
    let mut tensors: Vec<(String, Tensor)> = Vec::new();
    for vars in &model.vars {
        let data = vars.data().lock().map_err(|_| CheckpointError::Mismatch {
            path: path.to_owned(),
            message: "a variable map is poisoned".into(),
        })?;
        for (name, var) in data.iter() {
            tensors.push((name.clone(), var.as_tensor().clone()));
        }
    }
    tensors.sort_by(|a, b| a.0.cmp(&b.0));
    let json = |v: &dyn erased::Json| v.json();
    let metadata: HashMap<String, String> = [
        ("format", FORMAT.to_owned()),
        ("config", json(&meta.config)),
        ("joint_map", json(&meta.joint_map)),
        ("skeleton", json(&meta.skeleton)),
        ("stats", json(&meta.stats)),
        ("train", json(&meta.state)),
    ]
    .into_iter()
    .map(|(k, v)| (format!("duet.{k}"), v))
    .collect();
    let bytes = safetensors::tensor::serialize(
        tensors.iter().map(|(n, t)| (n.as_str(), t)),
        Some(metadata),
    )
    .map_err(|e| CheckpointError::Format {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    // Whole or not at all: a full disk leaves the previous checkpoint and no temporary file.
    duet_motion::output::write_atomic(path, &bytes).map_err(io)
}

/// Reads the metadata and tensors of a checkpoint without building a model.
pub fn read(path: &Path) -> Result<(CheckpointMeta, HashMap<String, Tensor>), CheckpointError> {
    let bytes = duet_motion::budget::read_file(path, duet_motion::budget::MAX_CHECKPOINT_BYTES)?;
    read_bytes(&bytes, path)
}

/// Reads the metadata and tensors of a checkpoint held in memory (an embedded model, or a file
/// read elsewhere). `path` only names it in errors.
pub fn read_bytes(
    bytes: &[u8],
    path: &Path,
) -> Result<(CheckpointMeta, HashMap<String, Tensor>), CheckpointError> {
    let format = |message: String| CheckpointError::Format {
        path: path.to_owned(),
        message,
    };
    let (_, header) =
        safetensors::SafeTensors::read_metadata(bytes).map_err(|e| format(e.to_string()))?;
    let info = header.metadata().clone().unwrap_or_default();
    let not_duet = |message: String| CheckpointError::NotDuet {
        path: path.to_owned(),
        message,
    };
    match info.get("duet.format") {
        Some(f) if f == FORMAT => {}
        Some(f) => return Err(not_duet(format!("format '{f}', expected '{FORMAT}'"))),
        None => return Err(not_duet("no duet metadata".into())),
    }
    fn field<T: for<'de> Deserialize<'de>>(
        info: &HashMap<String, String>,
        key: &str,
    ) -> Result<T, String> {
        let text = info
            .get(&format!("duet.{key}"))
            .ok_or_else(|| format!("no '{key}' entry"))?;
        serde_json::from_str(text).map_err(|e| format!("'{key}' entry: {e}"))
    }
    let meta = (|| -> Result<CheckpointMeta, String> {
        Ok(CheckpointMeta {
            config: field(&info, "config")?,
            joint_map: field(&info, "joint_map")?,
            skeleton: field(&info, "skeleton")?,
            stats: field(&info, "stats")?,
            state: field(&info, "train").unwrap_or_default(),
        })
    })()
    .map_err(not_duet)?;
    let tensors = candle_core::safetensors::load_buffer(bytes, &Device::Cpu)
        .map_err(|e| format(e.to_string()))?;
    Ok((meta, tensors))
}

/// Loads a checkpoint into a fresh model built from its own config, checking every tensor.
pub fn load(path: &Path) -> Result<(Model, CheckpointMeta), CheckpointError> {
    let (meta, tensors) = read(path)?;
    build(path, meta, tensors)
}

/// Loads a checkpoint held in memory, as [`load`] does a file. `path` only names it in errors.
pub fn load_bytes(bytes: &[u8], path: &Path) -> Result<(Model, CheckpointMeta), CheckpointError> {
    let (meta, tensors) = read_bytes(bytes, path)?;
    build(path, meta, tensors)
}

fn build(
    path: &Path,
    meta: CheckpointMeta,
    mut tensors: HashMap<String, Tensor>,
) -> Result<(Model, CheckpointMeta), CheckpointError> {
    let mismatch = |message: String| CheckpointError::Mismatch {
        path: path.to_owned(),
        message,
    };
    // Sizes before anything is built from them: a forged `hidden: 200000` would allocate
    // hundreds of gigabytes.
    meta.config
        .validate()
        .map_err(|e| mismatch(format!("its model configuration: {e}")))?;
    meta.joint_map
        .check_against(&meta.skeleton)
        .map_err(|e| mismatch(format!("its joint map: {e}")))?;
    if meta.config.joints != meta.joint_map.len() || meta.config.parents != meta.joint_map.parents {
        return Err(mismatch(format!(
            "its config has {} joints, its joint map {}",
            meta.config.joints,
            meta.joint_map.len()
        )));
    }
    let joints = meta.config.joints * crate::encoder::C;
    for (name, v) in [
        ("offset", &meta.stats.offset_mean),
        ("keypose", &meta.stats.keypose_mean),
        ("relative", &meta.stats.relative_mean),
    ] {
        if v.len() != joints {
            return Err(mismatch(format!(
                "{name} statistics have {} values, the model needs {joints}",
                v.len()
            )));
        }
    }
    let model = Model::new(&meta.config, &Device::Cpu)?;
    for vars in &model.vars {
        let data = vars
            .data()
            .lock()
            .map_err(|_| mismatch("a variable map is poisoned".into()))?;
        for (name, var) in data.iter() {
            let tensor = tensors
                .remove(name)
                .ok_or_else(|| mismatch(format!("tensor '{name}' is missing")))?;
            if tensor.dims() != var.dims() {
                return Err(mismatch(format!(
                    "tensor '{name}' has shape {:?}, the model needs {:?}",
                    tensor.dims(),
                    var.dims()
                )));
            }
            check_weights(path, name, &tensor)?;
            var.set(&tensor)?;
        }
    }
    if let Some(extra) = tensors.keys().min() {
        return Err(mismatch(format!(
            "tensor '{extra}' is not part of the model ({} extra in all)",
            tensors.len()
        )));
    }
    debug_assert!(PARTS.len() == model.vars.len());
    Ok((model, meta))
}

/// Refuses a tensor holding a weight that is not finite or is past [`MAX_WEIGHT`], naming it.
fn check_weights(path: &Path, name: &str, tensor: &Tensor) -> Result<(), CheckpointError> {
    let values = tensor
        .flatten_all()?
        .to_dtype(candle_core::DType::F32)?
        .to_vec1::<f32>()?;
    match values
        .iter()
        .position(|v| !(v.is_finite() && v.abs() <= MAX_WEIGHT))
    {
        None => Ok(()),
        Some(index) => Err(CheckpointError::Weight {
            path: path.to_owned(),
            tensor: name.to_owned(),
            index,
            value: values[index],
        }),
    }
}

/// Refuses a checkpoint whose joints are not these.
pub fn check_skeleton(
    path: &Path,
    meta: &CheckpointMeta,
    names: &[String],
) -> Result<(), CheckpointError> {
    check_joint_names(path, &meta.joint_map.names, names)
}

/// Refuses a model whose joint names (`model`) are not the scene's (`names`), naming the first
/// difference. `path` names the model in the message.
pub fn check_joint_names(
    path: &Path,
    model: &[String],
    names: &[String],
) -> Result<(), CheckpointError> {
    if model == names {
        return Ok(());
    }
    let first_difference = model
        .iter()
        .zip(names)
        .position(|(a, b)| a != b)
        .map_or_else(
            || format!("it has {} joints, the scene {}", model.len(), names.len()),
            |i| {
                format!(
                    "joint {i} is '{}' in the checkpoint and '{}' in the scene",
                    model[i], names[i]
                )
            },
        );
    Err(CheckpointError::Skeleton {
        path: path.to_owned(),
        message: first_difference,
    })
}

mod erased {
    /// Serialises any metadata entry to JSON; these types always serialise.
    pub trait Json {
        fn json(&self) -> String;
    }

    impl<T: serde::Serialize> Json for T {
        fn json(&self) -> String {
            serde_json::to_string(self).unwrap_or_default()
        }
    }
}
