//! `clf scene`: scene files (sample a random scene of the paper's kind).

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Subcommand};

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
            match out {
                Some(p) => clf::io::write_atomic(&p, text.as_bytes())?,
                None => print!("{text}"),
            }
        }
    }
    Ok(())
}
