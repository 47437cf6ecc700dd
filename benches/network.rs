//! Criterion benches of the network: `ClfEstimator::infer` (batch 1, the servo's call) for the CPU
//! config (quarter width, 128 px) and the paper config (full width, 224 px), 2 threads.
//!
//! `cargo bench --bench network`

use std::hint::black_box;

use clf::estimator::ClfEstimator;
use clf::net::ModelConfig;
use clf::render::RgbImage;
use clf::robot::JointAngles;
use criterion::{criterion_group, criterion_main, Criterion};
use tch::Device;

fn benches(c: &mut Criterion) {
    tch::set_num_threads(2);
    let theta = JointAngles::from(clf::HOME_THETA);
    for (name, width, n) in [
        ("policy_infer_cpu_w0.25_128", 0.25, 128),
        ("policy_infer_paper_w1_224", 1.0, 224),
    ] {
        let policy = ClfEstimator::untrained(
            &ModelConfig {
                width,
                hidden: [2048, 1024],
                ..Default::default()
            },
            n,
            Device::Cpu,
        );
        let image = RgbImage::new(n, n);
        c.bench_function(name, |b| {
            b.iter(|| black_box(policy.infer(black_box(&image), &theta).unwrap()))
        });
    }
}

criterion_group!(network, benches);
criterion_main!(network);
