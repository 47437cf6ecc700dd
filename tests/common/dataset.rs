//! The dataset tests' fixtures: the tiny config, its refusals, a generation's options, and
//! the shards of a folder by hash.

use std::path::Path;

use clf::dataset::{DatasetConfig, GenerateOptions};
use clf::render::ViewKind;

pub const TINY: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/tiny.toml");

/// configs/tiny.toml.
pub fn tiny() -> DatasetConfig {
    DatasetConfig::from_file(TINY).unwrap()
}

/// The error of the tiny config with `edit` applied, read back from TOML as `d.toml`.
pub fn refused_tiny(edit: &dyn Fn(&mut DatasetConfig)) -> String {
    let mut bad = tiny();
    edit(&mut bad);
    DatasetConfig::from_toml_str(&toml::to_string(&bad).unwrap(), Path::new("d.toml"))
        .unwrap_err()
        .to_string()
}

/// Options of a fresh run of one view into `out`, no progress bar.
pub fn opts(view: ViewKind, out: &Path) -> GenerateOptions {
    GenerateOptions {
        view,
        out: out.to_path_buf(),
        resume: false,
        slice: None,
        progress: false,
        max_new_shards: None,
    }
}

/// (file name, SHA-256) of every shard in a folder.
pub fn files(dir: &Path) -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "safetensors"))
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                clf::io::sha256_hex(&std::fs::read(&p).unwrap()),
            )
        })
        .collect();
    v.sort();
    v
}
