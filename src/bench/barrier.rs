//! The control-barrier safety filter per control step.

use std::hint::black_box;
use std::time::Duration;

use rand::SeedableRng;

use super::{time_ns, BenchResult};
use crate::render::Appearance;
use crate::robot::{JointAngles, RobotModel};
use crate::scene::Lighting;

/// The control-barrier safety filter per control step, on the states of 30 oracle episodes
/// from low starts (the tool 5–15 cm above the table, where the filter acts): `barrier_step`
/// is the mean over every step (what the filter adds to the loop), `barrier_pass` over the
/// steps whose command it leaves unchanged, `barrier_qp` over those that need the QP.
pub fn run_barrier(round: Duration) -> crate::Result<Vec<BenchResult>> {
    use crate::servo::{BarrierFilter, FilterMethod, Period, ServoConfig};
    let model = RobotModel::ur5();
    let world = crate::scene::WorldConfig::default();
    let camera = crate::render::Camera::from_config(&crate::render::CameraConfig::default());
    let mut cfg = ServoConfig::default();
    cfg.control.period_s = Period::Fixed(crate::servo::PAPER_PERIOD_S);
    let filter = BarrierFilter::new(&model, &world, &cfg)?;
    let limits = model.chain.velocity_limits();
    let opening = crate::servo::GripperGeometry::from_model(&model)?.max_opening;
    let appearance = Appearance::preset(Lighting::Day);
    let steps = low_start_steps(&model, &world, &camera, &cfg, opening, &appearance)?;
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
            gflop: None,
        });
    }
    Ok(out)
}

/// (θ, the oracle's clamped command) at every step of 30 oracle episodes from low starts.
fn low_start_steps(
    model: &RobotModel,
    world: &crate::scene::WorldConfig,
    camera: &crate::render::Camera,
    cfg: &crate::servo::ServoConfig,
    opening: f64,
    appearance: &Appearance,
) -> crate::Result<Vec<(JointAngles, nalgebra::Vector6<f64>)>> {
    use crate::clf::limit_velocity;
    use crate::servo::{
        command, random_start_in, run_episode, EpisodeSetup, Network, Observation, OraclePolicy,
        ServoPolicy, StartDistribution,
    };
    let limits = model.chain.velocity_limits();
    let appearance = *appearance;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut steps = Vec::new();
    for _ in 0..30 {
        let cubes = world.place_cubes(&mut rng, 2);
        let start = random_start_in(model, world, StartDistribution::Low, &mut rng)?;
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
            model,
            world,
            camera,
            scene: &scene,
            start,
            appearance,
            config: cfg,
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
    Ok(steps)
}
