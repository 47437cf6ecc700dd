//! `clf label`: the cLf label (V, ∂V, nearest goal) of a scene at θ.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

use clf_core::clf::{ClfParams, LabelJson, Labeller};
use clf_core::robot::RobotModel;
use clf_core::scene::WorldConfig;

use super::{clf_params, print_json};

#[derive(Args)]
pub struct LabelArgs {
    /// Scene file (TOML) with [[cubes]].
    #[arg(long)]
    pub scene: PathBuf,
    /// Joint angles, 6 comma-separated radians.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub theta: Vec<f64>,
    /// η of the metric M = diag(1, η) (eq. 4).
    #[arg(long, default_value_t = ClfParams::DEFAULT_ETA)]
    pub eta: f64,
    /// Use one grasp frame per cube instead of its four yaw-symmetric frames.
    #[arg(long)]
    pub no_symmetry: bool,
}

pub fn run(model: &RobotModel, args: LabelArgs) -> Result<()> {
    let chain = &model.chain;
    let LabelArgs {
        scene,
        theta,
        eta,
        no_symmetry,
    } = args;
    let theta = super::joint_angles(chain, &theta, "--theta")?;
    let params = clf_params(eta)?;
    let spec = WorldConfig::default().load_scene(&scene)?;
    let labeller = Labeller::new(chain.clone(), params, !no_symmetry);
    let label = labeller
        .label(&spec.cubes(), &theta)
        .with_context(|| format!("{}", scene.display()))?;
    print_json(&serde_json::to_value(LabelJson::from(&label))?);
    Ok(())
}
