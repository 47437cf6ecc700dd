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

/// The inputs every render benchmark draws: the benchmark cubes, the arm at home, day
/// preset with noise seed 1, gripper open.
pub struct RenderBenchInputs {
    pub theta: JointAngles,
    pub cubes: [Cube; 3],
    pub appearance: Appearance,
}

impl Default for RenderBenchInputs {
    fn default() -> Self {
        RenderBenchInputs {
            theta: JointAngles::from(crate::HOME_THETA),
            cubes: benchmark_cubes(),
            appearance: Appearance::preset_seeded(Lighting::Day, 1),
        }
    }
}

impl RenderBenchInputs {
    /// The scene state to render.
    pub fn state(&self) -> SceneState<'_> {
        SceneState {
            theta: &self.theta,
            cubes: &self.cubes,
            gripper_opening: 0.07,
            appearance: &self.appearance,
            distractors: &[],
        }
    }
}

/// Renderer benchmarks: the raw frame, the global and the local view of a three-cube scene,
/// and the global view as two bands of the workspace (`render_global_bands`,
/// `views.global = "workspace"`, `global_bands = 2`; two crops drawn instead of one).
pub fn run_render(renderer: &SceneRenderer, round: Duration) -> Vec<BenchResult> {
    let inputs = RenderBenchInputs::default();
    let state = inputs.state();
    let mut config = renderer.config.clone();
    config.views.global = crate::render::GlobalFrame::Workspace;
    config.views.global_bands = 2;
    let bands = SceneRenderer::new(renderer.model.clone(), config).expect("the same world");
    [
        ("render_raw", renderer, View::Raw),
        ("render_global", renderer, View::Global),
        ("render_global_bands", &bands, View::Global),
        ("render_local", renderer, View::Local),
    ]
    .into_iter()
    .map(|(name, r, view)| BenchResult {
        name: name.to_string(),
        ns_per_call: time_ns(round, |_| {
            black_box(r.render(black_box(&state), view));
        }),
    })
    .collect()
}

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
        },
        BenchResult {
            name: "train_step_bf16".into(),
            ns_per_call: train_bf16_ns,
        },
        BenchResult {
            name: "infer_global".into(),
            ns_per_call: infer_ns,
        },
    ]
}

/// One control step of `clf servo` with untrained networks of the CPU config (quarter width,
/// 128 px), of the CPU recipe's views (`_bands192_l160`: the global view in two workspace bands
/// at 192 px, the local one at 160, as `configs/cpu.toml`; `_bands192`: the same with the local
/// view at 128, the recipe until 2026-12-17) and of the paper config (full width,
/// 224 px): rendering the view(s), inference and the control law. `servo_step_global` runs the
/// global network only (before the hot swap), `servo_step_both` the global and the local
/// network (after it, as the paper runs them in parallel). 1e9 / ns is the achievable
/// closed-loop rate.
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
        let mut step = |both: bool| {
            let g = policy.estimate(Network::Global, &obs).expect("finite");
            let mut cmd = command(&g);
            if both {
                let l = policy.estimate(Network::Local, &obs).expect("finite");
                cmd += command(&l);
            }
            black_box(cmd);
        };
        for _ in 0..2 {
            step(true);
        }
        for (name, both) in [("servo_step_global", false), ("servo_step_both", true)] {
            out.push(BenchResult {
                name: format!("{name}{tag}"),
                ns_per_call: time_ns(round, |_| step(both)),
            });
        }
    }
    Ok(out)
}

/// The control-barrier safety filter per control step, on the states of 30 oracle episodes
/// from low starts (the tool 5–15 cm above the table, where the filter acts): `barrier_step`
/// is the mean over every step (what the filter adds to the loop), `barrier_pass` over the
/// steps whose command it leaves unchanged, `barrier_qp` over those that need the QP.
pub fn run_barrier(round: Duration) -> crate::Result<Vec<BenchResult>> {
    use crate::clf::limit_velocity;
    use crate::servo::{
        command, random_start_in, run_episode, BarrierFilter, EpisodeSetup, FilterMethod, Network,
        Observation, OraclePolicy, Period, ServoConfig, ServoPolicy, StartDistribution,
    };
    let model = RobotModel::ur5();
    let world = crate::scene::WorldConfig::default();
    let camera = crate::render::Camera::from_config(&crate::render::CameraConfig::default());
    let mut cfg = ServoConfig::default();
    cfg.control.period_s = Period::Fixed(1.0 / 35.0);
    let filter = BarrierFilter::new(&model, &world, &cfg)?;
    let limits = model.chain.velocity_limits();
    let opening = crate::servo::GripperGeometry::from_model(&model)?.max_opening;
    let appearance = Appearance::preset(Lighting::Day);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut steps = Vec::new();
    for _ in 0..30 {
        let cubes = world.place_cubes(&mut rng, 2);
        let start = random_start_in(&model, &world, StartDistribution::Low, &mut rng)?;
        let scene = crate::scene::SceneSpec {
            cubes: cubes
                .iter()
                .map(|c| crate::scene::CubeSpec {
                    position: c.position_xy,
                    yaw_deg: c.yaw.to_degrees(),
                })
                .collect(),
            ..Default::default()
        };
        let setup = EpisodeSetup {
            model: &model,
            world: &world,
            camera: &camera,
            scene: &scene,
            start,
            appearance,
            config: &cfg,
            shift: None,
        };
        let mut oracle = OraclePolicy::ur5();
        let e = run_episode(&setup, &mut oracle, &mut ())?;
        for r in &e.trace {
            let theta = JointAngles::from(r.theta);
            let obs = Observation {
                t: r.t,
                theta: &theta,
                cubes: &cubes,
                appearance: &appearance,
                gripper_opening: opening,
                frame: None,
                seen: None,
            };
            let est = oracle.estimate(Network::Local, &obs)?;
            steps.push((theta, limit_velocity(&command(&est), &limits)));
        }
    }
    let method = |(theta, wanted): &(JointAngles, nalgebra::Vector6<f64>)| {
        filter
            .filter(
                theta,
                opening,
                wanted,
                &crate::servo::Motion::at_rest(),
                &limits,
            )
            .method
    };
    let pass: Vec<_> = steps
        .iter()
        .filter(|s| method(s) == FilterMethod::Unchanged)
        .copied()
        .collect();
    let qp: Vec<_> = steps
        .iter()
        .filter(|s| method(s) == FilterMethod::Qp)
        .copied()
        .collect();
    let mut out = Vec::new();
    for (name, set) in [
        ("barrier_step", &steps),
        ("barrier_pass", &pass),
        ("barrier_qp", &qp),
    ] {
        if set.is_empty() {
            continue;
        }
        let ns = time_ns(round, |i| {
            let (theta, wanted) = &set[i % set.len()];
            black_box(filter.filter(
                theta,
                opening,
                wanted,
                &crate::servo::Motion::at_rest(),
                &limits,
            ));
        });
        out.push(BenchResult {
            name: name.into(),
            ns_per_call: ns,
        });
    }
    Ok(out)
}
