//! The `clf` command line, one module per subcommand family: each holds its clap arguments
//! and one function that turns them into library calls and output.

pub mod bench;
pub mod calibrate;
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
use clap::ValueEnum;

use clf::clf::ClfParams;

/// Prints one JSON value on a line.
pub fn print_json(v: &serde_json::Value) {
    println!(
        "{}",
        serde_json::to_string(v).expect("JSON values serialise")
    );
}

/// `--thresholds auto|config|FILE`.
pub fn threshold_choice(arg: &str) -> clf::servo::ThresholdChoice {
    match arg {
        "auto" => clf::servo::ThresholdChoice::Auto,
        "config" => clf::servo::ThresholdChoice::Config,
        file => clf::servo::ThresholdChoice::File(PathBuf::from(file)),
    }
}

pub fn load_sim(sim: &Option<PathBuf>) -> Result<clf::render::SimConfig> {
    Ok(match sim {
        Some(p) => clf::render::SimConfig::from_file(p)?,
        None => clf::render::SimConfig::default(),
    })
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

/// Joint angles from a flag: six finite values inside the URDF's joint limits (as
/// `clf servo` holds a start to them), the flag named in the error.
pub fn joint_angles(
    chain: &clf::robot::Chain,
    values: &[f64],
    flag: &str,
) -> Result<clf::robot::JointAngles> {
    let theta = clf::robot::check_joint_angles(values, flag)?;
    chain
        .check_limits(&theta)
        .map_err(|e| anyhow::anyhow!("{flag}: {e}"))?;
    Ok(theta)
}

pub fn clf_params(eta: f64) -> Result<ClfParams> {
    anyhow::ensure!(
        eta.is_finite() && eta > 0.0,
        "--eta: {eta} must be a positive number"
    );
    Ok(ClfParams { eta })
}

#[derive(Clone, Copy, ValueEnum)]
pub enum LightingArg {
    Day,
    Night,
}

impl From<LightingArg> for clf::scene::Lighting {
    fn from(l: LightingArg) -> Self {
        match l {
            LightingArg::Day => clf::scene::Lighting::Day,
            LightingArg::Night => clf::scene::Lighting::Night,
        }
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
