//! What both binaries share: the global flags, the helpers of the commands that need no
//! network, and those commands themselves (`kin`, `label`, `render`), which the `clf` front
//! binary runs without loading libtorch (src/front.rs).

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Subcommand, ValueEnum};

use clf_core::choices::{BackendChoice, DeviceChoice};
use clf_core::clf::ClfParams;
use clf_core::robot::RobotModel;

/// The one-line description both binaries print as `clf`.
pub const ABOUT: &str =
    "Learned control Lyapunov functions for visual reaching (Zhuang, Leitner, Mahony)";

/// The flags of every command.
#[derive(Args)]
pub struct Globals {
    /// Robot URDF (default: the shipped models/ur5.urdf, embedded in the binary).
    #[arg(long, global = true)]
    pub urdf: Option<PathBuf>,
    /// Where networks run (training, evaluation, the servo, benchmarks): auto (CUDA when
    /// libtorch sees it, else the CPU), cpu, cuda or cuda:N.
    #[arg(long, global = true, default_value = "auto")]
    pub device: DeviceChoice,
    /// What runs trained networks: auto (ONNX Runtime for networks on the CPU when its library
    /// loads, else libtorch), torch or onnxruntime. Training always runs on libtorch.
    #[arg(long, global = true, default_value = "auto")]
    pub backend: BackendChoice,
}

impl Globals {
    /// The robot of `--urdf`, or the shipped UR5.
    pub fn model(&self) -> Result<RobotModel> {
        Ok(match &self.urdf {
            Some(p) => RobotModel::from_urdf_file(p)?,
            None => RobotModel::ur5(),
        })
    }
}

/// The commands that need no network.
#[derive(Subcommand)]
pub enum CoreCommand {
    /// Kinematics of the arm, printed as JSON (metres, radians, row-major 4x4 matrices).
    Kin(super::kin::KinArgs),
    /// cLf label (V, dV, nearest goal) of a scene at a joint configuration, as JSON.
    Label(super::label::LabelArgs),
    /// Render a scene from the paper's camera: raw.png, global.png, local.png.
    Render(super::render::RenderArgs),
}

impl CoreCommand {
    pub fn run(self, model: RobotModel) -> Result<()> {
        match self {
            CoreCommand::Kin(a) => super::kin::run(&model, a),
            CoreCommand::Label(a) => super::label::run(&model, a),
            CoreCommand::Render(a) => super::render::run(model, a),
        }
    }
}

/// Prints one JSON value on a line.
pub fn print_json(v: &serde_json::Value) {
    println!(
        "{}",
        serde_json::to_string(v).expect("JSON values serialise")
    );
}

pub fn load_sim(sim: &Option<PathBuf>) -> Result<clf_core::render::SimConfig> {
    Ok(match sim {
        Some(p) => clf_core::render::SimConfig::from_file(p)?,
        None => clf_core::render::SimConfig::default(),
    })
}

/// Joint angles from a flag: six finite values inside the URDF's joint limits (as
/// `clf servo` holds a start to them), the flag named in the error.
pub fn joint_angles(
    chain: &clf_core::robot::Chain,
    values: &[f64],
    flag: &str,
) -> Result<clf_core::robot::JointAngles> {
    let theta = clf_core::robot::check_joint_angles(values, flag)?;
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

impl From<LightingArg> for clf_core::scene::Lighting {
    fn from(l: LightingArg) -> Self {
        match l {
            LightingArg::Day => clf_core::scene::Lighting::Day,
            LightingArg::Night => clf_core::scene::Lighting::Night,
        }
    }
}
