//! The checkpoint: the contract between training, export, the servo and evaluation.
//!
//! A checkpoint is `<name>.safetensors` (the weights, f32 or f16) with `<name>.json` beside
//! it ([`CheckpointMeta`]: the architecture, the view and input size it was trained on, the
//! value target, the whole training recipe, the dataset's config hash, the trainer's state
//! and metrics). Everything that loads a network reads it through this module, so inference
//! (`policy`, `servo`) never depends on the training loop.

mod metrics;
mod recipe;
mod weights;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub use metrics::{AuxMetrics, EpochMetrics, EvalMetrics, SubsetMetrics};
pub use recipe::{
    cap_labels, AugmentConfig, LossConfig, OptimConfig, Schedule, TrainConfig, ValueTarget,
    SQRT_TARGET_FLOOR,
};
pub use weights::{
    export_checkpoint, git_commit, load_init_weights, load_pretrained_trunk, load_weights,
    load_weights_adding_attention_pool, load_weights_adding_coordinates, load_weights_tiling_head,
    read_named, write_named_checkpoint,
};

use crate::net::{LossWeights, ModelConfig};
use crate::render::ViewKind;
use crate::render::{GlobalViewSpec, ViewConfig};
use crate::scene::WorldConfig;
use crate::{Error, Result};

/// Format tag of checkpoint metadata.
pub const CHECKPOINT_FORMAT: &str = "clf-checkpoint-1";

/// The SHA-256 of the files a checkpoint's JSON belongs to (written by the trainer's
/// epoch commit, `train::commit`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct CheckpointFiles {
    pub weights_sha256: String,
    /// The optimizer state's (`last` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adam_sha256: Option<String>,
}

/// Trainer state saved with each checkpoint.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct TrainState {
    /// Epochs completed.
    pub epoch: usize,
    pub lr: f64,
    pub best_eval_loss: f64,
    pub best_epoch: usize,
    pub epochs_since_lr_change: usize,
    pub epochs_since_best: usize,
    pub adam_step: i64,
    pub stopped_early: bool,
}

/// Checkpoint metadata (`<name>.json` beside `<name>.safetensors`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CheckpointMeta {
    pub format: String,
    pub model: ModelConfig,
    pub input_size: usize,
    pub view: ViewKind,
    pub siamese: bool,
    pub weights: LossWeights,
    pub value_target: ValueTarget,
    pub train_config: TrainConfig,
    pub dataset: String,
    pub dataset_config_hash: String,
    pub state: TrainState,
    pub metrics: Option<EpochMetrics>,
    pub git_commit: Option<String>,
    pub crate_version: String,
    /// The checkpoint a fine-tune started from (`clf train --init`); `None` for a run from
    /// scratch.
    #[serde(default)]
    pub init_from: Option<String>,
    /// The checkpoints whose weights were averaged into this one (`clf export --average`);
    /// empty for a trained checkpoint.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub averaged_from: Vec<String>,
    /// A global network's view when it is not the paper's whole frame (its dataset's
    /// `views.global`, `global_bands`, with the workspace it frames); the servo cuts the same.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub global_view: Option<GlobalViewSpec>,
    /// The SHA-256 of the files this JSON was committed with (`train::commit`): how a
    /// resume finishes or refuses an interrupted checkpoint write. Absent in exports.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub files: Option<CheckpointFiles>,
}

/// The global view a dataset's images show ([`GlobalViewSpec::of`]), from its manifest's
/// config (`views`, `world`; absent keys take their defaults).
pub fn global_view_of(config: &serde_json::Value, data: &Path) -> Result<Option<GlobalViewSpec>> {
    fn section<T: serde::de::DeserializeOwned + Default>(
        config: &serde_json::Value,
        key: &str,
        data: &Path,
    ) -> Result<T> {
        match config.get(key) {
            None => Ok(T::default()),
            Some(v) => serde_json::from_value(v.clone()).map_err(|e| Error::InvalidFile {
                path: data.join("manifest.json"),
                field: format!("config.{key}"),
                message: e.to_string(),
            }),
        }
    }
    let views: ViewConfig = section(config, "views", data)?;
    let world: WorldConfig = section(config, "world", data)?;
    Ok(GlobalViewSpec::of(&views, &world))
}

impl CheckpointMeta {
    /// The metadata of the checkpoint whose weights are at `weights` (the JSON beside them,
    /// [`meta_path`]): the one way every command reads a checkpoint's metadata. A missing
    /// JSON is an error naming the checkpoint.
    pub fn for_weights(weights: &Path) -> Result<Self> {
        if !weights.is_file() {
            return Err(Error::InvalidFile {
                path: weights.to_path_buf(),
                field: "checkpoint".into(),
                message: "no such file (a checkpoint is the .safetensors weights that clf train or clf export wrote, with its .json beside it)".into(),
            });
        }
        let path = meta_path(weights);
        if !path.exists() {
            return Err(Error::InvalidFile {
                path: weights.to_path_buf(),
                field: "metadata".into(),
                message: format!(
                    "the checkpoint has no metadata: {} is missing (clf train and clf export write it beside the weights)",
                    path.display()
                ),
            });
        }
        Self::from_file(&path)
    }

    /// Reads a checkpoint's JSON.
    pub fn from_file(path: &Path) -> Result<Self> {
        crate::io::read_tagged_json(
            path,
            "checkpoint",
            CHECKPOINT_FORMAT,
            |m: &CheckpointMeta| &m.format,
        )
    }
}

/// The JSON beside a checkpoint's weights.
pub fn meta_path(weights: &Path) -> PathBuf {
    weights.with_extension("json")
}
