//! Criterion benches of dataset generation: one sample (scenario, pose + IK, label, render)
//! on one thread, for the CPU-scale (128 px) and paper-scale (224 px) configs, global and local.
//!
//! `cargo bench --bench dataset`

use std::hint::black_box;

use clf::dataset::{DatasetConfig, SampleContext};
use clf::render::ViewKind;
use criterion::{criterion_group, criterion_main, Criterion};

fn benches(c: &mut Criterion) {
    for (name, file) in [("cpu", "cpu.toml"), ("paper", "paper.toml")] {
        let path = format!("{}/configs/{file}", env!("CARGO_MANIFEST_DIR"));
        let cfg = DatasetConfig::from_file(path).unwrap();
        for view in [ViewKind::Global, ViewKind::Local] {
            let ctx = SampleContext::new(cfg.clone(), view).unwrap();
            let mut i = 0u64;
            c.bench_function(&format!("sample_{name}_{view:?}").to_lowercase(), |b| {
                b.iter(|| {
                    i += 1;
                    black_box(ctx.sample(i).unwrap())
                })
            });
        }
    }
}

criterion_group!(dataset, benches);
criterion_main!(dataset);
