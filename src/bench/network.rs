//! The networks: a training step, batch-one inference, and the servo step that runs them.

use std::hint::black_box;
use std::time::Duration;

use super::{benchmark_cubes, time_ns, BenchResult};
use crate::render::Appearance;
use crate::robot::{JointAngles, RobotModel};
use crate::scene::Lighting;

/// Network benchmarks: one Siamese training step (forward, ℓ_D + γ ℓ_C, backward, Adam) of
/// the quarter-width ResNet18 at N = 128, batch 32, on synthetic inputs, with the trunk in
/// fp32 (`train_step`) and in mixed bf16 (`train_step_bf16`, `train.precision = "bf16"`);
/// and one batch-1 forward pass of the same network (`infer_global`).
pub fn run_network(round: Duration) -> Vec<BenchResult> {
    use crate::estimator::ClfEstimator;
    use crate::net::TrunkPrecision;
    use crate::net::{clf_loss, siamese_descriptors, ClfNet, LossWeights, ModelConfig};
    use tch::{nn, Kind, Tensor};
    let model = ModelConfig {
        width: 0.25,
        hidden: [2048, 1024],
        ..Default::default()
    };
    let device = crate::device::device();
    tch::manual_seed(0);
    let vs = nn::VarStore::new(device);
    let mut net = ClfNet::new(&vs.root(), &model);
    let mut adam = crate::train::Adam::new(&vs, 1e-3);
    let chain = RobotModel::ur5().chain;
    let b = 32;
    let images = Tensor::randint(255, [b, 128, 128, 3], (Kind::Uint8, device));
    let thetas: Vec<[f32; 6]> = (0..b)
        .map(|k| [0.01 * k as f32, -1.2, 1.3, -1.6, -1.5, 0.2])
        .collect();
    let g7 = siamese_descriptors(&chain, &thetas, 0.05);
    let v = Tensor::rand([b], (Kind::Float, device));
    let dv = Tensor::randn([b, 6], (Kind::Float, device));
    let w = LossWeights::new(1.0, 6.0, 0.5, 0.05);
    let mut time_step = |net: &ClfNet| {
        let mut step = || {
            let x = ClfNet::prepare_images(&images, device);
            let parts = clf_loss(net, &x, &g7, &v, &dv, &w, true);
            adam.zero_grad();
            parts.total.backward();
            adam.step();
        };
        for _ in 0..2 {
            step(); // warm-up
        }
        time_ns(round, |_| step())
    };
    let train_ns = time_step(&net);
    net.set_trunk_precision(TrunkPrecision::Bf16);
    let train_bf16_ns = time_step(&net);
    let policy = ClfEstimator::untrained(&model, 128, device);
    let image = crate::render::RgbImage::new(128, 128);
    let theta = JointAngles::from(crate::HOME_THETA);
    for _ in 0..3 {
        let _ = policy.infer(&image, &theta);
    }
    let infer_ns = time_ns(round, |_| {
        black_box(policy.infer(&image, &theta).ok());
    });
    vec![
        BenchResult {
            name: "train_step".into(),
            ns_per_call: train_ns,
            gflop: None,
        },
        BenchResult {
            name: "train_step_bf16".into(),
            ns_per_call: train_bf16_ns,
            gflop: None,
        },
        BenchResult {
            name: "infer_global".into(),
            ns_per_call: infer_ns,
            gflop: None,
        },
    ]
}

/// One control step of `clf servo` with untrained networks of the CPU config (quarter width,
/// 128 px), of the CPU recipe's views (`_bands192_l160`: the global view in two workspace bands
/// at 192 px, the local one at 160, as `configs/cpu.toml`; `_bands192`: the same with the local
/// view at 128, the recipe until 2026-12-17) and of the paper config (full width,
/// 224 px): rendering the view(s), inference and the control law. `servo_step_global` runs the
/// global network only (before the hot swap), `servo_step_local` the local one (after it, as
/// the loop runs since `hotswap.monitor_every` = 0), `servo_step_both` the two (after it with
/// `monitor_every = 1`, as the paper runs them in parallel). Networks run on the process's
/// backend (`--backend`). 1e9 / ns is the achievable closed-loop rate.
pub fn run_servo(round: Duration) -> crate::Result<Vec<BenchResult>> {
    use crate::net::ModelConfig;
    use crate::servo::{command, Network, NetworkPolicy, Observation, ServoPolicy};
    let model = RobotModel::ur5();
    let cubes = benchmark_cubes();
    let appearance = Appearance::preset(Lighting::Day);
    let theta = JointAngles::from(crate::HOME_THETA);
    let mut out = Vec::new();
    let sim = |size: usize, global_size: Option<usize>| {
        let mut sim = crate::render::SimConfig::default();
        sim.views.size = size;
        if global_size.is_some() {
            sim.views.global_size = global_size;
            sim.views.global = crate::render::GlobalFrame::Workspace;
            sim.views.global_bands = 2;
        }
        sim
    };
    let configs = [
        ("", 0.25, sim(128, None)),
        ("_bands192", 0.25, sim(128, Some(192))),
        ("_bands192_l160", 0.25, sim(160, Some(192))),
        ("_paper", 1.0, sim(224, None)),
    ];
    for (tag, width, sim) in configs {
        let cfg = ModelConfig {
            width,
            hidden: [2048, 1024],
            ..Default::default()
        };
        let device = crate::device::device();
        let mut policy = NetworkPolicy::untrained_in(&model, &cfg, &sim, device)?;
        let obs = Observation {
            t: 0.0,
            theta: &theta,
            cubes: &cubes,
            appearance: &appearance,
            gripper_opening: 0.07,
            frame: None,
            seen: None,
        };
        let mut step = |nets: &[Network]| {
            let cmd = nets.iter().fold(nalgebra::Vector6::zeros(), |c, &n| {
                c + command(&policy.estimate(n, &obs).expect("finite"))
            });
            black_box(cmd);
        };
        for _ in 0..2 {
            step(&[Network::Global, Network::Local]);
        }
        for (name, nets) in [
            ("servo_step_global", &[Network::Global][..]),
            ("servo_step_local", &[Network::Local][..]),
            ("servo_step_both", &[Network::Global, Network::Local][..]),
        ] {
            out.push(BenchResult {
                name: format!("{name}{tag}"),
                ns_per_call: time_ns(round, |_| step(nets)),
                gflop: None,
            });
        }
    }
    Ok(out)
}
