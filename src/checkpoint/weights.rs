//! Reading, loading and writing a checkpoint's weights.

use std::collections::HashMap;
use std::path::Path;

use tch::{nn, Tensor};

use super::{meta_path, CheckpointMeta};
use crate::{Error, Result};

/// Reads named tensors from a safetensors (or libtorch `.ot`) file.
pub fn read_named(path: &Path) -> Result<HashMap<String, Tensor>> {
    let tensors = if path.extension().is_some_and(|e| e == "ot") {
        Tensor::load_multi(path)
    } else {
        Tensor::read_safetensors(path)
    }
    .map_err(|e| Error::Torch(format!("{}: {e}", path.display())))?;
    Ok(tensors.into_iter().collect())
}

/// Copies the file's tensors into the var store's variables whose names pass `wanted`;
/// a missing name or another shape is an error naming the parameter. Returns the count.
fn copy_named(
    vs: &mut nn::VarStore,
    path: &Path,
    wanted: impl Fn(&str) -> bool,
    missing: &str,
    shape_hint: &str,
) -> Result<usize> {
    copy_tensors(vs, &read_named(path)?, path, wanted, missing, shape_hint)
}

/// [`copy_named`] from tensors already read from `path`.
fn copy_tensors(
    vs: &mut nn::VarStore,
    file: &HashMap<String, Tensor>,
    path: &Path,
    wanted: impl Fn(&str) -> bool,
    missing: &str,
    shape_hint: &str,
) -> Result<usize> {
    let mut copied = 0;
    for (name, mut var) in vs.variables() {
        if !wanted(&name) {
            continue;
        }
        let src = file.get(&name).ok_or_else(|| Error::InvalidFile {
            path: path.into(),
            field: name.clone(),
            message: missing.to_string(),
        })?;
        if src.size() != var.size() {
            return Err(Error::InvalidFile {
                path: path.into(),
                field: name.clone(),
                message: format!(
                    "shape {:?}, the model has {:?} ({shape_hint})",
                    src.size(),
                    var.size()
                ),
            });
        }
        tch::no_grad(|| var.copy_(&src.to_device(var.device()).to_kind(var.kind())));
        copied += 1;
    }
    Ok(copied)
}

/// Loads weights into a var store, naming any parameter that is missing or has another shape.
pub fn load_weights(vs: &mut nn::VarStore, path: &Path) -> Result<()> {
    copy_named(
        vs,
        path,
        |_| true,
        "missing: the checkpoint is of another architecture",
        "another architecture",
    )
    .map(|_| ())
}

/// Loads the weights of a one-hypothesis checkpoint into a network of `slots` hypotheses
/// ([`crate::net::ModelConfig::slots`]): FC3's rows repeated once per hypothesis, every
/// other tensor as [`load_weights`] loads it. The hypotheses then start equal; the
/// multiple-choice loss parts them (the first of equal hypotheses takes a sample's error).
pub fn load_weights_tiling_head(vs: &mut nn::VarStore, path: &Path, slots: i64) -> Result<()> {
    load_adapted(vs, path, &format!("FC3 repeated {slots} times"), |file| {
        for name in ["head.fc3.weight", "head.fc3.bias"] {
            if let Some(t) = file.get_mut(name) {
                let reps: Vec<i64> = (0..t.dim())
                    .map(|d| if d == 0 { slots } else { 1 })
                    .collect();
                *t = t.repeat(reps.as_slice());
            }
        }
    })
}

/// [`load_weights`] of a checkpoint without [`crate::net::ModelConfig::coord_channels`] into
/// a network with them: `conv1`'s weights gain the two coordinate channels at zero (after
/// the image's three, as the trunk appends them), so the network computes the checkpoint's
/// function until training moves them.
pub fn load_weights_adding_coordinates(vs: &mut nn::VarStore, path: &Path) -> Result<()> {
    load_adapted(vs, path, "conv1 given two coordinate channels", |file| {
        if let Some(t) = file.get_mut("conv1.weight") {
            let mut shape = t.size();
            shape[1] = 2;
            let zeros = Tensor::zeros(&shape, (t.kind(), t.device()));
            *t = Tensor::cat(&[t.shallow_clone(), zeros], 1);
        }
    })
}

/// A fine-tune's `--init` weights into `vs`, adapted by the architecture change the config
/// makes to the checkpoint's, if any ([`crate::net::ModelConfig::init_change`]).
pub fn load_init_weights(
    vs: &mut nn::VarStore,
    path: &Path,
    change: Option<crate::net::InitChange>,
    slots: i64,
) -> Result<()> {
    use crate::net::InitChange;
    match change {
        Some(InitChange::SplitHypothesis) => load_weights_tiling_head(vs, path, slots),
        Some(InitChange::AddCoordinates) => load_weights_adding_coordinates(vs, path),
        Some(InitChange::AddAttentionPool) => load_weights_adding_attention_pool(vs, path),
        None => load_weights(vs, path),
    }
}

/// [`load_weights`] of a checkpoint without attention pooling into a network with it: the
/// pooling's 1 × 1 convolution (`attn_pool`, [`crate::net::ModelConfig::attention_pool`])
/// starts at zero, uniform weights, so the network begins as the checkpoint's.
pub fn load_weights_adding_attention_pool(vs: &mut nn::VarStore, path: &Path) -> Result<()> {
    let channels = vs
        .variables()
        .get("attn_pool.weight")
        .map(|w| w.size()[1])
        .unwrap_or(0);
    load_adapted(vs, path, "attention pooling added", |file| {
        let opts = (tch::Kind::Float, tch::Device::Cpu);
        file.insert(
            "attn_pool.weight".into(),
            Tensor::zeros([1, channels, 1, 1], opts),
        );
        file.insert("attn_pool.bias".into(), Tensor::zeros([1], opts));
    })
}

/// A checkpoint's tensors, changed by `adapt` (described as `change` in a shape error), copied
/// into `vs` as [`load_weights`] copies them.
fn load_adapted(
    vs: &mut nn::VarStore,
    path: &Path,
    change: &str,
    adapt: impl FnOnce(&mut HashMap<String, Tensor>),
) -> Result<()> {
    let mut file = read_named(path)?;
    adapt(&mut file);
    copy_tensors(
        vs,
        &file,
        path,
        |_| true,
        "missing: the checkpoint is of another architecture",
        &format!("{change}; another architecture"),
    )
    .map(|_| ())
}

/// Loads torchvision-named trunk weights (e.g. ImageNet ResNet18 converted to safetensors or
/// .ot); the regressor keeps its initialisation. Returns how many tensors were loaded.
pub fn load_pretrained_trunk(vs: &mut nn::VarStore, path: &Path) -> Result<usize> {
    copy_named(
        vs,
        path,
        |n| !n.starts_with("head."),
        "missing from the pretrained weights",
        "width must be 1 for ImageNet weights",
    )
}

/// The commit of the source tree this binary was built from, when git can tell.
pub fn git_commit() -> Option<String> {
    let out = std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// Copies a checkpoint (weights + JSON) to `dst` for shipping, with the weights stored as
/// f16 when `half` (half the size; loading converts back to f32). Returns the bytes written.
pub fn export_checkpoint(src: &Path, dst: &Path, half: bool) -> Result<u64> {
    let meta = CheckpointMeta::for_weights(src)?;
    write_named_checkpoint(read_named(src)?, &meta, dst, half)
}

/// Writes named tensors (sorted by name, floats as f16 when `half`) and their JSON to `dst`,
/// each atomically. Returns the bytes of the weights file.
pub fn write_named_checkpoint(
    tensors: HashMap<String, Tensor>,
    meta: &CheckpointMeta,
    dst: &Path,
    half: bool,
) -> Result<u64> {
    let mut named: Vec<(String, Tensor)> = tensors
        .into_iter()
        .map(|(n, t)| {
            let t = if half && t.is_floating_point() {
                t.to_kind(tch::Kind::Half)
            } else {
                t
            };
            (n, t)
        })
        .collect();
    named.sort_by(|a, b| a.0.cmp(&b.0));
    // The training run's file hashes are not this file's.
    let meta = &CheckpointMeta {
        files: None,
        ..meta.clone()
    };
    if let Some(dir) = dst.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let tmp = dst.with_file_name(format!(
        "tmp-{}",
        dst.file_name().and_then(|n| n.to_str()).unwrap_or("export")
    ));
    Tensor::write_safetensors(&named, &tmp).map_err(|e| Error::Torch(e.to_string()))?;
    std::fs::rename(&tmp, dst).map_err(|e| Error::io(dst, e))?;
    let json = serde_json::to_string_pretty(meta).expect("checkpoint meta serialises");
    crate::io::write_atomic(&meta_path(dst), json.as_bytes())?;
    std::fs::metadata(dst)
        .map(|m| m.len())
        .map_err(|e| Error::io(dst, e))
}
