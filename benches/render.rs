//! Criterion benches of the renderer: the raw 1280 × 768 frame, the global N = 224 view and
//! the local view, for the benchmark three-cube scene at home, one thread.
//!
//! `cargo bench --bench render`

use std::hint::black_box;

use clf::render::{SceneRenderer, View};
use criterion::{criterion_group, criterion_main, Criterion};

fn benches(c: &mut Criterion) {
    let renderer = SceneRenderer::ur5_default().unwrap();
    let inputs = clf::bench::RenderBenchInputs::default();
    let state = inputs.state();
    for (name, view) in [
        ("render_raw_1280x768", View::Raw),
        ("render_global_224", View::Global),
        ("render_local_224", View::Local),
    ] {
        c.bench_function(name, |b| {
            b.iter(|| black_box(renderer.render(black_box(&state), view)))
        });
    }
}

criterion_group!(render, benches);
criterion_main!(render);
