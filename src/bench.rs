//! `clf bench`: a quick in-process benchmark of the hot paths (under a minute).
//!
//! Each figure is the median over 7 rounds of the mean time per call in a round that runs
//! for at least `round_ms` milliseconds. Criterion benches (`cargo bench`) give the careful
//! numbers; this report is for comparing machines and builds quickly.

use std::hint::black_box;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use serde::Serialize;

use crate::clf::{grasp_goals, Cube, Labeller};
use crate::render::{Appearance, SceneRenderer, SceneState, View};
use crate::robot::{joint_descriptor, JointAngles, RobotModel, UrGeometry};
use crate::scene::Lighting;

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

/// Runs the kinematics and cLf benchmarks of the foundation.
pub fn run_kinematics(model: &RobotModel, round: Duration) -> Vec<BenchResult> {
    let chain = &model.chain;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let thetas: Vec<JointAngles> = (0..256)
        .map(|_| JointAngles::from_fn(|_, _| rng.random_range(-3.0..3.0)))
        .collect();
    let n = thetas.len();
    let mut out = Vec::new();
    let mut push = |name: &str, ns: f64| {
        out.push(BenchResult {
            name: name.to_string(),
            ns_per_call: ns,
        })
    };
    push(
        "fk",
        time_ns(round, |i| {
            black_box(chain.forward_kinematics(black_box(&thetas[i % n])));
        }),
    );
    push(
        "jacobian_body",
        time_ns(round, |i| {
            black_box(chain.jacobian_body(black_box(&thetas[i % n])));
        }),
    );
    if let Ok(ur) = UrGeometry::from_chain(chain) {
        let poses: Vec<_> = thetas
            .iter()
            .map(|t| chain.forward_kinematics(t).flange_in_base)
            .collect();
        push(
            "ik_all",
            time_ns(round, |i| {
                black_box(ur.solve_flange(black_box(&poses[i % n])));
            }),
        );
    }
    push(
        "g_theta",
        time_ns(round, |i| {
            black_box(joint_descriptor(
                &chain.forward_kinematics(black_box(&thetas[i % n])),
            ));
        }),
    );
    let cubes = benchmark_cubes();
    let labeller = Labeller::new(chain.clone(), Default::default(), true);
    let goals = grasp_goals(&cubes, true);
    push(
        "label",
        time_ns(round, |i| {
            black_box(labeller.label_goals(&goals, black_box(&thetas[i % n])).ok());
        }),
    );
    out
}

/// Renderer benchmarks: the raw frame, the global and the local view of a three-cube scene.
pub fn run_render(renderer: &SceneRenderer, round: Duration) -> Vec<BenchResult> {
    let cubes = benchmark_cubes();
    let theta = JointAngles::from(crate::HOME_THETA);
    let appearance = Appearance::preset_seeded(Lighting::Day, 1);
    let state = SceneState {
        theta: &theta,
        cubes: &cubes,
        gripper_opening: 0.07,
        appearance: &appearance,
    };
    [
        ("render_raw", View::Raw),
        ("render_global", View::Global),
        ("render_local", View::Local),
    ]
    .into_iter()
    .map(|(name, view)| BenchResult {
        name: name.to_string(),
        ns_per_call: time_ns(round, |_| {
            black_box(renderer.render(black_box(&state), view));
        }),
    })
    .collect()
}
