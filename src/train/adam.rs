//! Adam (Kingma & Ba) over a VarStore's trainable tensors, with its state in plain tensors
//! so a checkpoint can hold it and `--resume` continues exactly.

use std::collections::HashMap;
use std::path::Path;

use tch::{nn, Kind, Tensor};

use crate::{Error, Result};

/// Adam with the paper's defaults (β1 = 0.9, β2 = 0.999, ε = 1e-8).
pub struct Adam {
    pub lr: f64,
    beta1: f64,
    beta2: f64,
    eps: f64,
    pub step: i64,
    names: Vec<String>,
    params: Vec<Tensor>,
    m: Vec<Tensor>,
    v: Vec<Tensor>,
}

impl Adam {
    /// Adam over every trainable variable of `vs`, in name order.
    pub fn new(vs: &nn::VarStore, lr: f64) -> Self {
        let trainable: Vec<Tensor> = vs.trainable_variables();
        let mut named: Vec<(String, Tensor)> = vs
            .variables()
            .into_iter()
            .filter(|(_, t)| trainable.iter().any(|p| p.data_ptr() == t.data_ptr()))
            .collect();
        named.sort_by(|a, b| a.0.cmp(&b.0));
        let m = named.iter().map(|(_, t)| t.zeros_like()).collect();
        let v = named.iter().map(|(_, t)| t.zeros_like()).collect();
        let (names, params) = named.into_iter().unzip();
        Adam {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            step: 0,
            names,
            params,
            m,
            v,
        }
    }

    pub fn zero_grad(&mut self) {
        for p in &mut self.params {
            let mut g = p.grad();
            if g.defined() {
                let _ = g.zero_();
            }
        }
    }

    /// One update with the current gradients (which it overwrites: they are zeroed before
    /// the next backward pass anyway). In-place, fused ops, one temporary per tensor:
    /// m ← lerp(m, g, 1 − β1); v ← β2 v + (1 − β2) g²; p ← p − lr/c1 · m / (√(v/c2) + ε).
    pub fn step(&mut self) {
        self.step += 1;
        let (b1, b2) = (self.beta1, self.beta2);
        let c1 = 1.0 - b1.powi(self.step as i32);
        let c2 = 1.0 - b2.powi(self.step as i32);
        let step_size = self.lr / c1;
        // denom·(−1/step_size) = √v · k1 + k2, so that p += m / denom' is the update.
        let k1 = -1.0 / (step_size * c2.sqrt());
        let k2 = -self.eps / step_size;
        let sqrt_one_minus_b2 = (1.0 - b2).sqrt();
        tch::no_grad(|| {
            for ((p, m), v) in self.params.iter_mut().zip(&mut self.m).zip(&mut self.v) {
                let mut g = p.grad();
                if !g.defined() {
                    continue;
                }
                let _ = m.lerp_(&g, 1.0 - b1);
                let _ = g.g_mul_scalar_(sqrt_one_minus_b2);
                let _ = v.g_mul_scalar_(b2);
                let _ = v.addcmul_(&g, &g);
                let mut denom = v.sqrt();
                let _ = denom.g_mul_scalar_(k1);
                let _ = denom.g_add_scalar_(k2);
                let _ = p.addcdiv_(m, &denom);
            }
        });
    }

    /// Saves m and v (safetensors, named `m.<param>` and `v.<param>`).
    pub fn save(&self, path: &Path) -> Result<()> {
        let mut named: Vec<(String, &Tensor)> = Vec::new();
        for ((n, m), v) in self.names.iter().zip(&self.m).zip(&self.v) {
            named.push((format!("m.{n}"), m));
            named.push((format!("v.{n}"), v));
        }
        Tensor::write_safetensors(&named, path)
            .map_err(|e| Error::Torch(format!("{}: {e}", path.display())))
    }

    /// Restores m and v saved by [`Adam::save`]; `step` comes from the checkpoint's JSON.
    pub fn load(&mut self, path: &Path, step: i64) -> Result<()> {
        let tensors: HashMap<String, Tensor> = Tensor::read_safetensors(path)
            .map_err(|e| Error::Torch(format!("{}: {e}", path.display())))?
            .into_iter()
            .collect();
        for ((n, m), v) in self.names.iter().zip(&mut self.m).zip(&mut self.v) {
            for (prefix, dst) in [("m", &mut *m), ("v", &mut *v)] {
                let src =
                    tensors
                        .get(&format!("{prefix}.{n}"))
                        .ok_or_else(|| Error::InvalidFile {
                            path: path.to_path_buf(),
                            field: format!("{prefix}.{n}"),
                            message: "missing from the optimizer state".into(),
                        })?;
                if src.size() != dst.size() {
                    return Err(Error::InvalidFile {
                        path: path.to_path_buf(),
                        field: format!("{prefix}.{n}"),
                        message: format!("shape {:?}, model has {:?}", src.size(), dst.size()),
                    });
                }
                tch::no_grad(|| dst.copy_(&src.to_kind(Kind::Float).to_device(dst.device())));
            }
        }
        self.step = step;
        Ok(())
    }
}
