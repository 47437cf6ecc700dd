//! Weight averaging ("model soup", Wortsman et al. 2022): the uniform mean of the weights of
//! checkpoints fine-tuned from one initialisation. Fine-tunes of one network at a small
//! learning rate stay in one basin of the loss, so their mean is itself a good network, and it
//! averages away part of each member's own error at the inference cost of one. Not in the
//! paper; its method (eq. 8, the outputs V̂ and ∂V̂) is unchanged.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use tch::{Kind, Tensor};

use crate::checkpoint::{read_named, write_named_checkpoint, CheckpointMeta};
use crate::{Error, Result};

/// Averages the weights of `members` (at least two checkpoints of one architecture, view,
/// input size, method and value target, all fine-tunes of the same `init_from`, or all with
/// none) into `dst`, floats as f16 when `half`. Integer tensors (batch-norm step counters) are
/// the first member's. Returns the bytes of the weights file.
pub fn average_checkpoints(members: &[PathBuf], dst: &Path, half: bool) -> Result<u64> {
    let [first, rest @ ..] = members else {
        return Err(too_few(dst, 0));
    };
    if rest.is_empty() {
        return Err(too_few(first, 1));
    }
    let mut meta = CheckpointMeta::for_weights(first)?;
    let mut sums: HashMap<String, Tensor> = read_named(first)?
        .into_iter()
        .map(|(n, t)| (n, as_sum(t)))
        .collect();
    for path in rest {
        check_compatible(&meta, &CheckpointMeta::for_weights(path)?, path)?;
        let tensors = read_named(path)?;
        if tensors.len() != sums.len() {
            return Err(mismatch(
                path,
                "tensors",
                format!(
                    "{} tensors, the first member {} has {}",
                    tensors.len(),
                    first.display(),
                    sums.len()
                ),
            ));
        }
        for (name, t) in tensors {
            let sum = sums
                .get_mut(&name)
                .ok_or_else(|| mismatch(path, &name, "not in the first member".into()))?;
            if sum.size() != t.size() {
                return Err(mismatch(
                    path,
                    &name,
                    format!("shape {:?}, the first member's {:?}", t.size(), sum.size()),
                ));
            }
            if sum.is_floating_point() {
                *sum += t.to_kind(Kind::Double);
            }
        }
    }
    let n = members.len() as f64;
    let mean: HashMap<String, Tensor> = sums
        .into_iter()
        .map(|(name, s)| {
            let t = if s.is_floating_point() {
                (s / n).to_kind(Kind::Float)
            } else {
                s
            };
            (name, t)
        })
        .collect();
    meta.averaged_from = members.iter().map(|p| p.display().to_string()).collect();
    meta.metrics = None;
    write_named_checkpoint(mean, &meta, dst, half)
}

/// A member's tensor as the running sum's start: floats in f64 (members may be f16 exports).
fn as_sum(t: Tensor) -> Tensor {
    if t.is_floating_point() {
        t.to_kind(Kind::Double)
    } else {
        t
    }
}

/// Members must be one network's fine-tunes: the same architecture and what it was trained to
/// output, and the same starting point.
fn check_compatible(first: &CheckpointMeta, m: &CheckpointMeta, path: &Path) -> Result<()> {
    let model = |c: &CheckpointMeta| serde_json::to_string(&c.model).expect("model serialises");
    let fields = [
        ("model", model(first), model(m)),
        (
            "input_size",
            first.input_size.to_string(),
            m.input_size.to_string(),
        ),
        ("view", format!("{:?}", first.view), format!("{:?}", m.view)),
        (
            "global_view",
            format!("{:?}", first.global_view),
            format!("{:?}", m.global_view),
        ),
        ("siamese", first.siamese.to_string(), m.siamese.to_string()),
        (
            "value_target",
            format!("{:?}", first.value_target),
            format!("{:?}", m.value_target),
        ),
        (
            "init_from",
            format!("{:?}", first.init_from),
            format!("{:?}", m.init_from),
        ),
    ];
    match fields.into_iter().find(|(_, a, b)| a != b) {
        Some((field, a, b)) => Err(mismatch(
            path,
            field,
            format!("{b}, the first member's is {a}"),
        )),
        None => Ok(()),
    }
}

fn too_few(path: &Path, given: usize) -> Error {
    Error::InvalidFile {
        path: path.to_path_buf(),
        field: "members".into(),
        message: format!("weight averaging needs at least two checkpoints, {given} given"),
    }
}

fn mismatch(path: &Path, field: &str, message: String) -> Error {
    Error::InvalidFile {
        path: path.to_path_buf(),
        field: field.into(),
        message: format!("cannot average with the other members: {message}"),
    }
}
