//! Measures whether data loading (shard streaming, augmentation, g(θ)) overlaps the training
//! step: the speed of the real loop against the bare forward/backward/Adam step on the same,
//! pre-loaded batches.
//!
//! `cargo run --release --example loader_overlap -- DATASET_DIR [TRAIN_CONFIG] [BATCHES]`

use std::time::Instant;

use clf::checkpoint::TrainConfig;
use clf::dataset::Dataset;
use clf::net::{clf_loss, ClfNet, LossWeights};
use clf::train::{spawn_loader, Adam, LoaderSpec, Split};
use tch::{nn, Device};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let data = args
        .get(1)
        .expect("usage: loader_overlap DATASET_DIR [TRAIN_CONFIG] [BATCHES]");
    let cfg_path = args
        .get(2)
        .cloned()
        .unwrap_or_else(|| "configs/train_cpu.toml".into());
    let batches: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(24);
    let cfg = TrainConfig::from_file(&cfg_path).unwrap();
    tch::set_num_threads(cfg.train.threads.max(1) as i32);
    let ds = Dataset::open(data).unwrap();
    let chain = clf::robot::RobotModel::ur5().chain;
    let vs = nn::VarStore::new(Device::Cpu);
    let net = ClfNet::new_seeded(&vs.root(), &cfg.model, 1);
    let mut adam = Adam::new(&vs, 1e-3);
    let w = LossWeights::new(1.0, 6.0, 0.5, 0.05);
    let spec = |epoch| LoaderSpec {
        dataset: ds.clone(),
        chain: chain.clone(),
        split: Split::Train,
        batch_size: cfg.train.batch_size,
        eval_fraction: cfg.train.eval_fraction,
        seed: 1,
        epoch,
        augment: Some(cfg.augment.clone()),
        center_crop: None,
        delta_theta: 0.05,
        value_target: clf::checkpoint::ValueTarget::VEta,
        value_cap: 0.0,
        verify_checksums: epoch == 0,
        permute_images: None,
    };
    let mut step = |b: &clf::train::Batch| {
        let x = ClfNet::prepare_images(&b.images, Device::Cpu);
        let p = clf_loss(&net, &x, &b.g7, &b.value, &b.gradient, &w, true);
        adam.zero_grad();
        p.total.backward();
        adam.step();
    };
    // Pre-load the batches (timing the loader alone), then time the bare steps.
    let t = Instant::now();
    let (rx, h) = spawn_loader(spec(1), 4);
    let pre: Vec<_> = rx.iter().take(batches).map(|b| b.unwrap()).collect();
    let loader_alone = t.elapsed().as_secs_f64();
    drop(h);
    step(&pre[0]);
    let t = Instant::now();
    for b in &pre {
        step(b);
    }
    let bare = t.elapsed().as_secs_f64();
    // The real loop: loader thread feeding the same number of batches.
    let (rx, _h) = spawn_loader(spec(1), cfg.train.prefetch);
    let t = Instant::now();
    for b in rx.iter().take(batches) {
        step(&b.unwrap());
    }
    let looped = t.elapsed().as_secs_f64();
    let samples = (batches * cfg.train.batch_size) as f64;
    println!(
        "loader alone: {:.1} ms per batch (one thread)",
        1e3 * loader_alone / batches as f64
    );
    println!(
        "bare step: {:.1} samples/s; loop with loader: {:.1} samples/s; ratio {:.1} %",
        samples / bare,
        samples / looped,
        100.0 * bare / looped
    );
}
