//! Criterion benches of the renderer: the raw 1280 × 768 frame, the global N = 224 view (the
//! whole frame, and two bands of the workspace) and the local view, for the benchmark
//! three-cube scene at home, one thread.
//!
//! `cargo bench --bench render`

use std::hint::black_box;

use clf::render::{GlobalFrame, SceneRenderer, View};
use criterion::{criterion_group, criterion_main, Criterion};

fn benches(c: &mut Criterion) {
    let renderer = SceneRenderer::ur5_default().unwrap();
    let mut config = renderer.config.clone();
    config.views.global = GlobalFrame::Workspace;
    config.views.global_bands = 2;
    let bands = SceneRenderer::new(renderer.model.clone(), config).unwrap();
    let inputs = clf::bench::RenderBenchInputs::default();
    let state = inputs.state();
    for (name, r, view) in [
        ("render_raw_1280x768", &renderer, View::Raw),
        ("render_global_224", &renderer, View::Global),
        ("render_global_bands_224", &bands, View::Global),
        ("render_local_224", &renderer, View::Local),
    ] {
        c.bench_function(name, |b| {
            b.iter(|| black_box(r.render(black_box(&state), view)))
        });
    }
}

criterion_group!(render, benches);
criterion_main!(render);
