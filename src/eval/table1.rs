//! The paper's Table I: learning results on the held-out 10 %, with two vision diagnostics
//! the paper does not report: the same errors with the images permuted across samples (a
//! network that ignores its camera is no worse), on the near-goal subset (a network blind
//! to what matters near the goal, such as the cube's yaw, floors there), and on the samples
//! whose goal cube has a neighbour (two cubes in one crop: the ridge of eq. 5's minimum over
//! goals, which a smooth regressor can average into a basin between them).

use std::path::{Path, PathBuf};

use serde::Serialize;
use tch::nn;

use crate::checkpoint::{load_weights, CheckpointMeta, EvalMetrics};
use crate::dataset::Dataset;
use crate::net::ClfNet;
use crate::robot::RobotModel;
use crate::train::{evaluate, EvalPass, Split};
use crate::{Error, Result};

/// One row of Table I.
#[derive(Debug, Clone, Serialize)]
pub struct Table1Row {
    pub model: String,
    /// "global" or "local".
    pub focus: String,
    /// "Siam." or "Dir." (vanilla regression).
    pub method: String,
    /// Held-out errors, with the near-goal subset.
    pub metrics: EvalMetrics,
    /// The same samples, each with the image of a sample of another scene.
    pub permuted: EvalMetrics,
    /// permuted RMSE V̂ / RMSE V̂: about 1 for a network that does not use its image.
    pub permuted_ratio_v: f64,
}

/// The diagnostics of [`table1`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Table1Options {
    /// Near-goal subset: true V_η below this (V_η scale).
    pub near_goal: f64,
    /// Neighbour subset: another cube nearer than this to the goal's cube (m, on the table).
    pub neighbour: f64,
    /// Seed of the image permutation.
    pub permute_seed: u64,
}

impl Default for Table1Options {
    /// V_η < 0.5: the region where the hot swap hands over (5 cm with 40° of yaw, or 16 cm
    /// aligned, at η = 20); a neighbour within 16 cm (with the tool between the two cubes,
    /// both lie in the 130 px local crop, ≈ 18 cm on the table); the permutation seed is
    /// fixed so reruns agree.
    fn default() -> Self {
        Table1Options {
            near_goal: 0.5,
            neighbour: 0.16,
            permute_seed: 7,
        }
    }
}

/// Evaluates checkpoints on the held-out split of a dataset, each twice: as it is and with the
/// images permuted.
pub fn table1(data: &Path, models: &[PathBuf], opts: &Table1Options) -> Result<Vec<Table1Row>> {
    let ds = Dataset::open(data)?;
    let chain = RobotModel::ur5().chain;
    let device = crate::device::device();
    let mut rows = Vec::new();
    for path in models {
        let meta = CheckpointMeta::for_weights(path)?;
        if meta.input_size != ds.manifest.image_size || meta.view != ds.manifest.view {
            return Err(Error::InvalidFile {
                path: path.clone(),
                field: "input_size/view".into(),
                message: format!(
                    "the model takes {:?} {} px images, the dataset holds {:?} {} px",
                    meta.view, meta.input_size, ds.manifest.view, ds.manifest.image_size
                ),
            });
        }
        let mut vs = nn::VarStore::new(device);
        let net = ClfNet::new(&vs.root(), &meta.model);
        load_weights(&mut vs, path)?;
        let pass = |permute_images| {
            let pass = EvalPass {
                split: Split::Eval,
                permute_images,
                near_goal: Some(opts.near_goal),
                neighbour_within: Some(opts.neighbour),
            };
            evaluate(
                &net,
                &ds,
                &chain,
                &meta.train_config,
                &meta.weights,
                device,
                pass,
            )
        };
        let metrics = pass(None)?;
        let permuted = pass(Some(opts.permute_seed))?;
        rows.push(Table1Row {
            model: path.display().to_string(),
            focus: format!("{:?}", meta.view).to_lowercase(),
            method: if meta.siamese {
                "Siam.".into()
            } else {
                "Dir.".into()
            },
            permuted_ratio_v: permuted.rmse_v / metrics.rmse_v.max(1e-12),
            metrics,
            permuted,
        });
    }
    Ok(rows)
}

/// Table I laid out like the paper's, the diagnostics beside it, and the paper's numbers.
pub fn table1_markdown(rows: &[Table1Row]) -> String {
    let mut s = String::from("| Network focus | Regress method | RMSE V̂ | RMSE ∂V̂ | MRE V̂ | MRE ∂V̂ | permuted images: RMSE V̂ (× own) | RMSE ∂V̂ | near goal: RMSE V̂ | RMSE ∂V̂ | samples | neighbour: RMSE V̂ | RMSE ∂V̂ | samples | trunk sees (RMSE / sd): cube offset, cube yaw | eval samples | model |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
    for r in rows {
        let (m, p) = (&r.metrics, &r.permuted);
        let near = m.near_goal.clone().unwrap_or_default();
        let pair = m.neighbour.clone().unwrap_or_default();
        // A subset without samples has no error to show ("–"), not 0.000.
        let of = |v: f64, n: usize| {
            if n == 0 {
                "–".to_string()
            } else {
                format!("{v:.3}")
            }
        };
        s += &format!(
            "| {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} (×{:.2}) | {:.3} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.focus, r.method, m.rmse_v, m.rmse_dv, m.mre_v, m.mre_dv, p.rmse_v, r.permuted_ratio_v,
            p.rmse_dv, of(near.rmse_v, near.samples), of(near.rmse_dv, near.samples), near.samples,
            of(pair.rmse_v, pair.samples), of(pair.rmse_dv, pair.samples), pair.samples,
            aux_cell(m), m.samples, r.model
        );
    }
    if let Some(near) = rows.first().and_then(|r| r.metrics.near_goal.as_ref()) {
        s += &format!(
            "\nPermuted images: each held-out sample paired with the image of a sample of another scene (θ and labels unchanged); a network that uses its camera is much worse (× own ≫ 1). Near goal: the held-out samples with true V_η < {}.{}\n",
            near.below,
            rows[0].metrics.neighbour.as_ref().map_or(String::new(), |p| format!(
                " Neighbour: those whose goal cube has another cube within {} m (both in the local crop when the tool is between them).",
                p.below
            ))
        );
    }
    if rows.iter().any(|r| r.metrics.aux.is_some()) {
        s += "\nTrunk sees: the auxiliary head (image features alone, training only) regressing the goal cube's offset from the tool (dx, dy) and its 4-fold yaw (cos 4ψ, sin 4ψ) on the held-out split, RMSE over the targets' standard deviation, each pair averaged: ≈ 1 where the features carry nothing of it, ≪ 1 where the trunk sees it (– without an auxiliary head).\n";
    }
    s += "\nPaper (Table I): global Siam. 0.27 / 0.99 / 0.14 / 2.14, Dir. 0.32 / 1.07 / 0.12 / 1.60; local Siam. 0.05 / 0.28 / 0.14 / 0.55, Dir. 0.04 / 0.28 / 0.10 / 0.55.\n";
    s
}

/// "offset, yaw" of [`crate::checkpoint::AuxMetrics::ratio`], each pair averaged; – without an
/// auxiliary head.
fn aux_cell(m: &EvalMetrics) -> String {
    m.aux.as_ref().map_or("–".into(), |a| {
        format!(
            "{:.2}, {:.2}",
            0.5 * (a.ratio[0] + a.ratio[1]),
            0.5 * (a.ratio[2] + a.ratio[3])
        )
    })
}
