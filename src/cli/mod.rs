//! The `clf` command line, one module per subcommand family: each holds its clap arguments
//! and one function that turns them into library calls and output.

pub mod bench;
pub mod calibrate;
pub mod common;
pub mod dataset;
pub mod demo;
pub mod eval;
pub mod export;
pub mod info;
pub mod kin;
pub mod label;
pub mod render;
pub mod scene;
pub mod servo;
pub mod train;
pub mod ur;

use std::path::PathBuf;

use anyhow::{Context, Result};

pub use common::{clf_params, joint_angles, load_sim, print_json, LightingArg};

/// `--thresholds auto|config|FILE`.
pub fn threshold_choice(arg: &str) -> clf::servo::ThresholdChoice {
    match arg {
        "auto" => clf::servo::ThresholdChoice::Auto,
        "config" => clf::servo::ThresholdChoice::Config,
        file => clf::servo::ThresholdChoice::File(PathBuf::from(file)),
    }
}

/// The files of a servo run in its `--out` folder: a new run into a folder that holds an
/// earlier one needs `--force`, and then replaces all of them (a folder never mixes runs).
pub const SERVO_RUN_FILES: [&str; 7] = [
    "summary.json",
    "fake.json",
    "trace.jsonl",
    "scene.toml",
    "clf.png",
    "final.png",
    "servo.gif",
];

/// Refuses to write over an earlier run in `out` without `force` (naming the file found);
/// with it, removes the earlier run's files first.
pub fn claim_run_folder(out: &std::path::Path, files: &[&str], force: bool) -> Result<()> {
    let found: Vec<PathBuf> = files
        .iter()
        .map(|f| out.join(f))
        .filter(|p| p.exists())
        .collect();
    if found.is_empty() {
        return Ok(());
    }
    anyhow::ensure!(
        force,
        "--out {}: holds an earlier run ({} exists); pass --force to replace it, or choose another folder",
        out.display(),
        found[0].display()
    );
    for p in found {
        std::fs::remove_file(&p).with_context(|| format!("removing {}", p.display()))?;
    }
    Ok(())
}

/// Whether a `--sim-config` file binds the networks' view sizes: only when it states
/// `views.size` or `views.global_size` itself (a file that moves the camera or changes the
/// world leaves the views to the checkpoints).
pub fn views_binding(sim: &Option<PathBuf>) -> Result<bool> {
    match sim {
        Some(p) => Ok(clf::render::SimConfig::states_view_sizes(p)?),
        None => Ok(false),
    }
}

/// A servo config value out of range (`ServoConfig::check`'s field and message): named as
/// the flag that set it when one did, else as the field of the `--config` file (the built-in
/// config is valid).
pub fn servo_config_error(
    flag: Option<&str>,
    config: &Option<PathBuf>,
    field: &str,
    message: String,
) -> clf::Error {
    match (flag, config) {
        (Some(flag), _) => clf::Error::InvalidArgument {
            flag: flag.into(),
            field: field.into(),
            message,
        },
        (None, Some(p)) => clf::Error::InvalidFile {
            path: p.clone(),
            field: field.into(),
            message,
        },
        (None, None) => unreachable!("the built-in servo config is valid"),
    }
}
