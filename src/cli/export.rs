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
    #[arg(long, conflicts_with = "onnx")]
    pub half: bool,
    /// Write the network as an ONNX graph (opset 17, f32, batch norms folded) to --out instead,
    /// for ONNX Runtime, OpenVINO or TensorRT: inputs `image` [1, 3, N, N] (normalised as
    /// `ClfNet::prepare_images`) and `joints` [1, J] (the normalised joint descriptor), output
    /// `out` [1, 7] (V̂ then ∂V̂ on the checkpoint's value target). docs/speed.md says more.
    #[arg(long)]
    pub onnx: bool,
    /// Replace an existing --out (never one of the input checkpoints).
    #[arg(long)]
    pub force: bool,
}

/// The file a path names, resolved through links (its folder's, when it does not exist).
fn resolved(p: &std::path::Path) -> PathBuf {
    p.canonicalize().unwrap_or_else(|_| {
        let dir = p
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(std::path::Path::new("."));
        dir.canonicalize()
            .map(|d| d.join(p.file_name().unwrap_or_default()))
            .unwrap_or_else(|_| p.to_path_buf())
    })
}

pub fn run(args: ExportArgs) -> Result<()> {
    let ExportArgs {
        checkpoint,
        out,
        half,
        onnx,
        force,
    } = args;
    if onnx {
        return export_onnx(&checkpoint, &out, force);
    }
    let json = |p: &std::path::Path| p.with_extension("json");
    for input in &checkpoint {
        for (o, i) in [(&out, input), (&json(&out), &json(input))] {
            anyhow::ensure!(
                resolved(o) != resolved(i),
                "--out {}: is the input checkpoint {} (or its JSON); export to another file",
                out.display(),
                input.display()
            );
        }
    }
    for o in [out.clone(), json(&out)] {
        anyhow::ensure!(
            force || !o.exists(),
            "--out {}: {} exists; pass --force to replace it, or choose another file",
            out.display(),
            o.display()
        );
    }
    let bytes = match checkpoint.as_slice() {
        [one] => clf::checkpoint::export_checkpoint(one, &out, half)?,
        many => clf::train::average_checkpoints(many, &out, half)?,
    };
    print_json(&json!({"out": out, "bytes": bytes, "half": half, "members": checkpoint}));
    Ok(())
}

/// `--onnx`: one checkpoint's network as an ONNX graph at `out`.
fn export_onnx(checkpoint: &[PathBuf], out: &std::path::Path, force: bool) -> Result<()> {
    let [input] = checkpoint else {
        anyhow::bail!(
            "--onnx: exports one --checkpoint (got {})",
            checkpoint.len()
        );
    };
    anyhow::ensure!(
        resolved(out) != resolved(input),
        "--out {}: is the input checkpoint; export to another file",
        out.display()
    );
    anyhow::ensure!(
        force || !out.exists(),
        "--out {}: exists; pass --force to replace it, or choose another file",
        out.display()
    );
    let meta = clf::checkpoint::CheckpointMeta::for_weights(input)?;
    let mut vs = tch::nn::VarStore::new(tch::Device::Cpu);
    let _net = clf::net::ClfNet::new(&vs.root(), &meta.model);
    clf::checkpoint::load_weights(&mut vs, input)?;
    let bytes = clf::net::onnx::export(&vs.variables(), &meta.model, meta.input_size)?;
    clf::io::write_atomic(out, &bytes)?;
    let joints = meta.model.joint_features_len();
    print_json(&json!({
        "out": out,
        "bytes": bytes.len(),
        "inputs": {"image": [1, 3, meta.input_size, meta.input_size], "joints": [1, joints]},
        "output": {"out": [1, 7]},
        "value_target": meta.train_config.loss.value_target,
    }));
    Ok(())
}
