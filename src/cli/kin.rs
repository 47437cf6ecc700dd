//! `clf kin`: forward kinematics, Jacobians and inverse kinematics as JSON.

use anyhow::{Context, Result};
use clap::{Args, Subcommand, ValueEnum};
use serde_json::json;

use clf_core::robot::{RobotModel, UrGeometry};
use clf_core::se3::{pose_from_row_major, to_rows};

use super::print_json;

#[derive(Args)]
pub struct KinArgs {
    #[command(subcommand)]
    pub command: KinCommand,
}

#[derive(Subcommand)]
pub enum KinCommand {
    /// Forward kinematics: {"joints": [six 4x4], "flange": 4x4, "tool": 4x4}.
    Fk {
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        theta: Vec<f64>,
    },
    /// Velocity Jacobian of the tool frame {H}, rows (Ω, V): {"jacobian": 6x6}.
    Jacobian {
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        theta: Vec<f64>,
        #[arg(long, value_enum, default_value_t = JacobianFrame::Body)]
        frame: JacobianFrame,
    },
    /// Analytic inverse kinematics: {"solutions": [[6 angles], ...]} within joint limits.
    Ik {
        /// 16 comma-separated numbers: the target pose as a row-major 4x4 matrix.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        pose: Vec<f64>,
        #[arg(long, value_enum, default_value_t = IkFrame::Tool)]
        frame: IkFrame,
    },
}

#[derive(Clone, Copy, ValueEnum)]
pub enum JacobianFrame {
    /// J(θ) of the paper: twist of X_H expressed in {H}.
    Body,
    /// Angular velocity and tool-origin velocity in the base frame.
    Base,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum IkFrame {
    /// The pose is the tool frame {H}.
    Tool,
    /// The pose is UR's flange (tool0).
    Flange,
}

pub fn run(model: &RobotModel, args: KinArgs) -> Result<()> {
    let chain = &model.chain;
    match args.command {
        KinCommand::Fk { theta } => {
            let theta = super::joint_angles(chain, &theta, "--theta")?;
            let f = chain.forward_kinematics(&theta);
            let joints: Vec<_> = f.joints_in_base.iter().map(to_rows).collect();
            print_json(&json!({
                "joints": joints,
                "flange": to_rows(&f.flange_in_base),
                "tool": to_rows(&f.tool_in_base),
            }));
        }
        KinCommand::Jacobian { theta, frame } => {
            let theta = super::joint_angles(chain, &theta, "--theta")?;
            let j = match frame {
                JacobianFrame::Body => chain.jacobian_body(&theta),
                JacobianFrame::Base => chain.jacobian_base(&theta),
            };
            let rows: Vec<Vec<f64>> = j.row_iter().map(|r| r.iter().copied().collect()).collect();
            print_json(&json!({ "jacobian": rows }));
        }
        KinCommand::Ik { pose, frame } => {
            let pose = pose_from_row_major(&pose).context("--pose")?;
            let ur = UrGeometry::from_chain(chain)?;
            let sols = match frame {
                IkFrame::Tool => ur.solve_tool(&pose),
                IkFrame::Flange => ur.solve_flange(&pose),
            };
            let sols: Vec<Vec<f64>> = sols.iter().map(|q| q.iter().copied().collect()).collect();
            print_json(&json!({ "solutions": sols }));
        }
    }
    Ok(())
}
