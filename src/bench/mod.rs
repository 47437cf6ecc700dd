//! The project's one benchmark harness: every speed figure clf reports is defined here once,
//! in a suite, and measured by [`time_ns`]. `clf bench [--suite …]` runs it from the
//! binary (on any machine the binary runs on) and `cargo bench` (benches/clf.rs) runs the
//! same suites from the source tree.
//!
//! Each figure is the median over 7 rounds of the mean time per call in a round that runs
//! for at least the round time (`--round-ms`), after a calibration that sizes the rounds.

mod barrier;
mod dataset;
mod hardware;
mod inference;
mod kinematics;
mod network;
mod render;
mod startup;

use std::time::{Duration, Instant};

use serde::Serialize;

use crate::clf::Cube;
use crate::robot::RobotModel;

pub use barrier::run_barrier;
pub use dataset::run_dataset;
pub use hardware::run_hardware;
pub use inference::{forward_flops, run_inference};
pub use kinematics::run_kinematics;
pub use network::{run_network, run_servo};
pub use render::{run_render, RenderBenchInputs};
pub use startup::run_startup;

/// The three-cube scene every benchmark uses (across the workspace, different yaws).
pub fn benchmark_cubes() -> [Cube; 3] {
    [
        Cube {
            position_xy: [0.40, -0.30],
            yaw: 0.35,
            edge: 0.05,
        },
        Cube {
            position_xy: [0.55, 0.05],
            yaw: -0.6,
            edge: 0.05,
        },
        Cube {
            position_xy: [0.35, 0.35],
            yaw: 1.05,
            edge: 0.05,
        },
    ]
}

/// One benchmark result.
#[derive(Debug, Clone, Serialize)]
pub struct BenchResult {
    pub name: String,
    pub ns_per_call: f64,
    /// The floating-point work of one call (GFLOP), where the figure is a computation whose
    /// rate is worth comparing with the machine's GEMM rate (`clf bench` prints GFLOP/s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gflop: Option<f64>,
}

impl BenchResult {
    /// A figure with its work per call.
    pub fn with_work(name: &str, ns_per_call: f64, gflop: f64) -> Self {
        BenchResult {
            name: name.into(),
            ns_per_call,
            gflop: Some(gflop),
        }
    }
}

/// Times `f` (called with a rotating index) and returns nanoseconds per call.
pub fn time_ns<F: FnMut(usize)>(round: Duration, mut f: F) -> f64 {
    // Calibrate the batch so one round lasts about `round`.
    let mut batch = 1usize;
    loop {
        let t0 = Instant::now();
        for i in 0..batch {
            f(i);
        }
        if t0.elapsed() >= round / 10 || batch > 1 << 30 {
            break;
        }
        batch *= 2;
    }
    let batch = batch * 10;
    let mut rounds: Vec<f64> = (0..7)
        .map(|_| {
            let t0 = Instant::now();
            for i in 0..batch {
                f(i);
            }
            t0.elapsed().as_nanos() as f64 / batch as f64
        })
        .collect();
    rounds.sort_by(f64::total_cmp);
    rounds[3]
}

/// A group of figures (`clf bench --suite`, `cargo bench -- <suite>`), run in the order of
/// the variants (`clap::ValueEnum::value_variants`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Suite {
    /// FK, Jacobians, IK, g(θ), the cLf and its labels.
    Kinematics,
    /// The raw frame and the views.
    Render,
    /// A training step and batch-one inference.
    Network,
    /// One servo step: the views and the networks.
    Servo,
    /// The safety filter per step.
    Barrier,
    /// The hardware path: RTDE codec, views of a camera frame, the lens, the robot loop.
    Hardware,
    /// One dataset sample (scenario, pose, IK, label, render).
    Dataset,
    /// Batch-one inference of the shipped networks (models/cpu, or CLF_BENCH_MODELS) on
    /// libtorch and ONNX Runtime, against the machine's GEMM rate.
    Inference,
    /// Whole `clf` processes of commands that need no network, in each binary.
    Startup,
}

impl Suite {
    /// The suite's name on the command line (clap's, from the variant).
    pub fn name(self) -> String {
        clap::ValueEnum::to_possible_value(&self)
            .expect("no suite is skipped")
            .get_name()
            .to_string()
    }

    /// Runs the suite's figures with `round` per timing round.
    pub fn run(self, model: &RobotModel, round: Duration) -> crate::Result<Vec<BenchResult>> {
        Ok(match self {
            Suite::Kinematics => run_kinematics(model, round),
            Suite::Render => {
                let sim = crate::render::SimConfig::default();
                run_render(
                    &crate::render::SceneRenderer::new(model.clone(), sim)?,
                    round,
                )
            }
            Suite::Network => run_network(round),
            Suite::Servo => run_servo(round)?,
            Suite::Barrier => run_barrier(round)?,
            Suite::Hardware => run_hardware(round)?,
            Suite::Dataset => run_dataset(round)?,
            Suite::Inference => run_inference(round)?,
            Suite::Startup => run_startup(round)?,
        })
    }
}
