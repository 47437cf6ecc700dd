//! `clf export`: copy a checkpoint for shipping, optionally as f16, or average the weights of
//! several fine-tunes of one network into one (a model soup).

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use serde_json::json;

use super::print_json;

#[derive(Args)]
pub struct ExportArgs {
    /// The checkpoint's weights (e.g. runs/cpu/global-siamese/best.safetensors). Given more
    /// than once, the uniform mean of their weights is written: they must be fine-tunes of one
    /// checkpoint (`clf train --init`) with one architecture, view and method.
    #[arg(long, required = true)]
    pub checkpoint: Vec<PathBuf>,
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
    let bytes = match checkpoint.as_slice() {
        [one] => clf::train::export_checkpoint(one, &out, half)?,
        many => clf::train::average_checkpoints(many, &out, half)?,
    };
    print_json(&json!({"out": out, "bytes": bytes, "half": half, "members": checkpoint}));
    Ok(())
}
