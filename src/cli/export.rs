//! `clf export`: copy a checkpoint for shipping, optionally as f16.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use serde_json::json;

use super::print_json;

#[derive(Args)]
pub struct ExportArgs {
    /// The checkpoint's weights (e.g. runs/cpu/global-siamese/best.safetensors).
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// Destination weights file; the JSON goes beside it.
    #[arg(long)]
    pub out: PathBuf,
    /// Store the weights as f16 (half the size; loaded back as f32).
    #[arg(long)]
    pub half: bool,
}

pub fn run(args: ExportArgs) -> Result<()> {
    let ExportArgs {
        checkpoint,
        out,
        half,
    } = args;
    let bytes = clf::train::export_checkpoint(&checkpoint, &out, half)?;
    print_json(&json!({"out": out, "bytes": bytes, "half": half}));
    Ok(())
}
