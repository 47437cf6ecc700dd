//! Dataset generation: one sample (scenario, pose and IK, label, render) on one thread, for
//! the CPU-scale and paper-scale configs, global and local views.

use std::hint::black_box;
use std::time::Duration;

use super::{time_ns, BenchResult};
use crate::dataset::{DatasetConfig, SampleContext};
use crate::render::ViewKind;

pub fn run_dataset(round: Duration) -> crate::Result<Vec<BenchResult>> {
    let mut out = Vec::new();
    for (name, text) in [
        ("cpu", include_str!("../../configs/cpu.toml")),
        ("paper", include_str!("../../configs/paper.toml")),
    ] {
        let path = format!("configs/{name}.toml (built in)");
        let cfg = DatasetConfig::from_toml_str(text, std::path::Path::new(&path))?;
        for view in [ViewKind::Global, ViewKind::Local] {
            let ctx = SampleContext::new(cfg.clone(), view)?;
            let ns = time_ns(round, |i| {
                black_box(ctx.sample(i as u64).ok());
            });
            out.push(BenchResult {
                name: format!("sample_{name}_{view:?}").to_lowercase(),
                ns_per_call: ns,
                gflop: None,
            });
        }
    }
    Ok(out)
}
