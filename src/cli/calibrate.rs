//! `clf calibrate`: fit the camera extrinsics to (θ, tool pixel) pairs.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use serde_json::json;

use clf::robot::{check_joint_angles, RobotModel};

use super::print_json;

#[derive(Args)]
pub struct CalibrateArgs {
    /// CSV, one pair per line: θ1..θ6 (rad), u, v (px); '#' comments.
    #[arg(long)]
    pub pairs: PathBuf,
    /// Intrinsics (camera_matrix, dist_coeffs, image_size): clf's TOML, or OpenCV / ROS
    /// camera_info YAML (.yaml); extrinsics in it are ignored. Default: the simulated camera.
    #[arg(long)]
    pub intrinsics: Option<PathBuf>,
    /// Where to write the calibration.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(args: CalibrateArgs) -> Result<()> {
    calibrate(&args.pairs, args.intrinsics.as_deref(), &args.out)
}

/// `clf calibrate`.
fn calibrate(
    pairs: &std::path::Path,
    intrinsics: Option<&std::path::Path>,
    out: &std::path::Path,
) -> Result<()> {
    use clf::hw::calib::{fit_extrinsics, Calibration, Correspondence};
    let model = RobotModel::ur5();
    let intr = match intrinsics {
        Some(p) => Calibration::intrinsics_from_file(p)?,
        None => Calibration::pinhole(clf::render::Camera::from_config(&Default::default())),
    };
    let text = std::fs::read_to_string(pairs).with_context(|| format!("{}", pairs.display()))?;
    let mut corr = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let at = || format!("{}: line {}", pairs.display(), i + 1);
        let v: Vec<f64> = line
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .with_context(|| format!("{}: not a list of numbers", at()))?;
        anyhow::ensure!(
            v.len() == 8,
            "{}: {} values; need θ1..θ6, u, v",
            at(),
            v.len()
        );
        anyhow::ensure!(
            v.iter().all(|x| x.is_finite()),
            "{}: a value is not finite",
            at()
        );
        let theta = check_joint_angles(&v[..6], &at())?;
        let p = model.chain.tool_in_base(&theta).translation.vector;
        corr.push(Correspondence {
            point_in_base: p.into(),
            pixel: [v[6], v[7]],
        });
    }
    let fit = fit_extrinsics(&intr, &corr)?;
    fit.calibration
        .save(out, Some(fit.rms_px), Some(corr.len()))?;
    let c = fit.calibration.camera.camera_in_base;
    print_json(&json!({
        "pairs": corr.len(),
        "rms_px": fit.rms_px,
        "max_px": fit.max_px,
        "iterations": fit.iterations,
        "camera_in_base_xyz_m": [c.translation.x, c.translation.y, c.translation.z],
        "out": out,
    }));
    Ok(())
}
