//! The paper's Table I: learning results on the held-out 10 %.

use std::path::{Path, PathBuf};

use serde::Serialize;
use tch::{nn, Device};

use crate::dataset::Dataset;
use crate::net::ClfNet;
use crate::robot::RobotModel;
use crate::train::{evaluate, load_weights, meta_path, CheckpointMeta, EvalMetrics, Split};
use crate::{Error, Result};

/// One row of Table I.
#[derive(Debug, Clone, Serialize)]
pub struct Table1Row {
    pub model: String,
    /// "global" or "local".
    pub focus: String,
    /// "Siam." or "Dir." (vanilla regression).
    pub method: String,
    pub metrics: EvalMetrics,
}

/// Evaluates checkpoints on the held-out split of a dataset.
pub fn table1(data: &Path, models: &[PathBuf]) -> Result<Vec<Table1Row>> {
    let ds = Dataset::open(data)?;
    let chain = RobotModel::ur5().chain;
    let device = Device::cuda_if_available();
    let mut rows = Vec::new();
    for path in models {
        let meta = CheckpointMeta::from_file(&meta_path(path))?;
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
        let metrics = evaluate(
            &net,
            &ds,
            &chain,
            &meta.train_config,
            &meta.weights,
            device,
            Split::Eval,
        )?;
        rows.push(Table1Row {
            model: path.display().to_string(),
            focus: format!("{:?}", meta.view).to_lowercase(),
            method: if meta.siamese {
                "Siam.".into()
            } else {
                "Dir.".into()
            },
            metrics,
        });
    }
    Ok(rows)
}

/// Table I laid out like the paper's, plus the paper's numbers for comparison.
pub fn table1_markdown(rows: &[Table1Row]) -> String {
    let mut s = String::from("| Network focus | Regress method | RMSE V̂ | RMSE ∂V̂ | MRE V̂ | MRE ∂V̂ | eval samples | model |\n| --- | --- | --- | --- | --- | --- | --- | --- |\n");
    for r in rows {
        let m = &r.metrics;
        s += &format!(
            "| {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {} | {} |\n",
            r.focus, r.method, m.rmse_v, m.rmse_dv, m.mre_v, m.mre_dv, m.samples, r.model
        );
    }
    s += "\nPaper (Table I): global Siam. 0.27 / 0.99 / 0.14 / 2.14, Dir. 0.32 / 1.07 / 0.12 / 1.60; local Siam. 0.05 / 0.28 / 0.14 / 0.55, Dir. 0.04 / 0.28 / 0.10 / 0.55.\n";
    s
}
