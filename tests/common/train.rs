//! The training tests' fixtures: the tiny dataset and training configs, a tiny dataset, and a
//! run's options.

use std::path::{Path, PathBuf};

use clf::dataset::{generate, DatasetConfig, GenerateOptions};
use clf::render::ViewKind;
use clf::train::TrainOptions;

pub const TINY_DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/tiny.toml");
pub const TINY_TRAIN: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/train_tiny.toml");

/// A tiny global dataset of `samples` samples under `dir`.
pub fn dataset(dir: &Path, samples: usize) -> PathBuf {
    dataset_of(dir, samples, ViewKind::Global)
}

/// A tiny dataset of `samples` samples of `view` under `dir`.
pub fn dataset_of(dir: &Path, samples: usize, view: ViewKind) -> PathBuf {
    let mut cfg = DatasetConfig::from_file(TINY_DATA).unwrap();
    cfg.dataset.global_samples = samples;
    cfg.dataset.local_samples = samples;
    cfg.dataset.shard_size = 64;
    let out = dir.join(format!("data-{view:?}"));
    let opts = GenerateOptions {
        view,
        out: out.clone(),
        resume: false,
        slice: None,
        progress: false,
        max_new_shards: None,
    };
    generate(&cfg, &opts).unwrap();
    out
}

/// Options of a fresh Siamese run of `epochs` epochs, no progress bar.
pub fn opts(data: &Path, out: &Path, epochs: usize) -> TrainOptions {
    TrainOptions {
        data: data.to_path_buf(),
        out: out.to_path_buf(),
        siamese: true,
        resume: false,
        pretrained: None,
        init: None,
        epochs: Some(epochs),
        progress: false,
    }
}
