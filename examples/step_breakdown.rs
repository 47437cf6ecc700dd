//! Times the parts of one Siamese training step (loss forward, backward, Adam) as `clf bench`
//! runs it, to compare with scripts/bench_pytorch_step.py --breakdown.
//!
//! `cargo run --release --example step_breakdown`

use std::time::Instant;

use clf::net::{clf_loss, siamese_descriptors, ClfNet, LossWeights, ModelConfig};
use tch::{nn, Device, Kind, Tensor};

fn main() {
    tch::set_num_threads(2);
    let model = ModelConfig {
        width: 0.25,
        hidden: [2048, 1024],
        ..Default::default()
    };
    let vs = nn::VarStore::new(Device::Cpu);
    let net = ClfNet::new_seeded(&vs.root(), &model, 0);
    let mut adam = clf::train::Adam::new(&vs, 1e-3);
    let chain = clf::robot::RobotModel::ur5().chain;
    let b = 32;
    let images = Tensor::randint(255, [b, 128, 128, 3], (Kind::Uint8, Device::Cpu));
    let thetas: Vec<[f32; 6]> = (0..b)
        .map(|k| [0.01 * k as f32, -1.2, 1.3, -1.6, -1.5, 0.2])
        .collect();
    let g7 = siamese_descriptors(&chain, &thetas, 0.05);
    let v = Tensor::rand([b], (Kind::Float, Device::Cpu));
    let dv = Tensor::randn([b, 6], (Kind::Float, Device::Cpu));
    let w = LossWeights::new(1.0, 6.0, 0.5, 0.05);
    let (mut tf, mut tb, mut ta) = (0.0, 0.0, 0.0);
    for k in 0..12 {
        let t0 = Instant::now();
        let x = ClfNet::prepare_images(&images, Device::Cpu);
        let p = clf_loss(&net, &x, &g7, &v, &dv, &w, true);
        let t1 = Instant::now();
        adam.zero_grad();
        p.total.backward();
        let t2 = Instant::now();
        adam.step();
        let t3 = Instant::now();
        if k >= 2 {
            tf += (t1 - t0).as_secs_f64();
            tb += (t2 - t1).as_secs_f64();
            ta += (t3 - t2).as_secs_f64();
        }
    }
    println!(
        "forward {:.1} ms, backward {:.1} ms, adam {:.1} ms",
        tf * 100.0,
        tb * 100.0,
        ta * 100.0
    );
}
