//! `clf train`: train one cLf regressor on libtorch.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use serde_json::json;

use super::print_json;

#[derive(Args)]
pub struct TrainArgs {
    /// Training config (configs/train_cpu.toml, configs/train_paper.toml, ...).
    #[arg(long)]
    pub config: PathBuf,
    /// Dataset folder (from `clf gen-dataset`).
    #[arg(long)]
    pub data: PathBuf,
    /// Output folder: last/best checkpoints, metrics.jsonl, loss.png.
    #[arg(long)]
    pub out: PathBuf,
    /// Siamese regression: L = ℓ_D + γ ℓ_C (eq. 10); without it γ = 0 (vanilla).
    #[arg(long)]
    pub siamese: bool,
    /// Continue the run in --out exactly where it stopped.
    #[arg(long)]
    pub resume: bool,
    /// Torchvision-named ResNet18 weights (safetensors or .ot) for the trunk.
    #[arg(long)]
    pub pretrained: Option<PathBuf>,
    /// Fine-tune: start from this checkpoint's weights (`best.safetensors` of a run of the
    /// same architecture and view) with a fresh optimizer and learning-rate schedule.
    #[arg(long, conflicts_with = "pretrained")]
    pub init: Option<PathBuf>,
    /// Override the config's maximum number of epochs (at least 1).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub epochs: Option<u64>,
    /// Override a config value: `--set model.coord_channels=true --set train.lr=5e-4`
    /// (dotted key, TOML value; repeatable). Recorded in the checkpoint's config.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
}

pub fn run(args: TrainArgs) -> Result<()> {
    let TrainArgs {
        config,
        data,
        out,
        siamese,
        resume,
        pretrained,
        init,
        epochs,
        overrides,
    } = args;
    let cfg = clf::checkpoint::TrainConfig::from_file_with(&config, &overrides)?;
    let opts = clf::train::TrainOptions {
        data,
        out: out.clone(),
        siamese,
        resume,
        pretrained,
        init,
        epochs: epochs.map(|e| e as usize),
        progress: true,
    };
    let r = clf::train::train(&cfg, &opts)?;
    print_json(&json!({
        "out": out.display().to_string(),
        "epochs": r.state.epoch,
        "best_epoch": r.state.best_epoch,
        "best_eval_loss": r.state.best_eval_loss,
        "stopped_early": r.state.stopped_early,
        "best": r.best.display().to_string(),
        "last_epoch": r.history.last(),
    }));
    Ok(())
}
