//! `clf scene`: scene files (sample a random scene of the paper's kind, or write one trial of
//! Table II's protocol).

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Subcommand};

use super::eval::StartsArg;
use super::{load_sim, LightingArg};

#[derive(Args)]
pub struct SceneArgs {
    #[command(subcommand)]
    pub command: SceneCommand,
}

#[derive(Subcommand)]
pub enum SceneCommand {
    /// Sample a random scene as in the paper (cubes present with p = 0.7, uniform
    /// positions and yaws, no overlap) and write it as TOML.
    Sample {
        #[arg(long)]
        seed: u64,
        /// Output file (default: stdout).
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long, value_enum, default_value_t = LightingArg::Day)]
        lighting: LightingArg,
        #[arg(long)]
        sim: Option<PathBuf>,
    },
    /// Write trial INDEX of `clf eval --table2 --seed SEED --trials TRIALS [--starts ...]` as
    /// a scene file with its start pose: its cubes and start, to run on its own (`clf servo
    /// --scene`), on the fake controller or on a real arm.
    Trial {
        #[arg(long)]
        seed: u64,
        /// The trial's index, 0 ≤ INDEX < TRIALS.
        #[arg(long)]
        index: usize,
        /// Trials per lighting of the protocol (the cube count follows the index: thirds).
        #[arg(long, default_value_t = 60)]
        trials: usize,
        #[arg(long, value_enum, default_value_t = StartsArg::Paper)]
        starts: StartsArg,
        #[arg(long, value_enum, default_value_t = LightingArg::Day)]
        lighting: LightingArg,
        #[arg(long)]
        sim: Option<PathBuf>,
        /// Output file (default: stdout).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

pub fn run(args: SceneArgs) -> Result<()> {
    match args.command {
        SceneCommand::Sample {
            seed,
            out,
            lighting,
            sim,
        } => {
            let cfg = load_sim(&sim)?;
            let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(seed);
            let spec = cfg.world.sample_scene(&mut rng, lighting.into());
            let text = format!(
                "# clf scene sample --seed {seed}\n{}",
                spec.to_toml_string()
            );
            write_or_print(out, &text)?;
        }
        SceneCommand::Trial {
            seed,
            index,
            trials,
            starts,
            lighting,
            sim,
            out,
        } => {
            anyhow::ensure!(
                index < trials,
                "--index: {index} must be below --trials {trials} (trials are numbered from 0)"
            );
            let cfg = load_sim(&sim)?;
            let model = clf::robot::RobotModel::ur5();
            let trial =
                clf::eval::trial_setup_with(&model, &cfg, seed, index, trials, starts.into())?;
            let mut spec = trial.scene;
            spec.lighting = Some(lighting.into());
            let text = format!(
                "# clf scene trial --seed {seed} --index {index} --trials {trials} --starts {}\n{}",
                clap::ValueEnum::to_possible_value(&starts)
                    .map_or(String::new(), |v| v.get_name().to_string()),
                spec.to_toml_string()
            );
            write_or_print(out, &text)?;
        }
    }
    Ok(())
}

/// Writes `text` to `out` (atomically), or to stdout.
fn write_or_print(out: Option<PathBuf>, text: &str) -> Result<()> {
    match out {
        Some(p) => clf::io::write_atomic(&p, text.as_bytes())?,
        None => print!("{text}"),
    }
    Ok(())
}
