//! Chooses η of the metric M (eq. 4): closed-loop descent on the exact cLf (eq. 3) from
//! random starts to random single-cube scenes, for several η; reports the median and 90th
//! percentile time until the tool is within 1 cm and 1° of the goal.
//!
//! `cargo run --release --example eta_study`

use clf::clf::{descend, grasp_goals, ClfParams, Cube, DescentOptions, PoseError};
use clf::robot::{JointAngles, RobotModel, UrGeometry};
use clf::se3::Pose;
use nalgebra::{Rotation3, Translation3, Vector3};
use rand::{Rng, SeedableRng};

fn main() {
    let model = RobotModel::ur5();
    let chain = &model.chain;
    let ur = UrGeometry::from_chain(chain).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2024);
    // Trials: a cube in the workspace and a start pose 10..40 cm above/around it, pointing down
    // within ±30° tilt and any yaw.
    let mut trials = Vec::new();
    while trials.len() < 200 {
        let cube = Cube {
            position_xy: [rng.random_range(0.25..0.65), rng.random_range(-0.5..0.5)],
            yaw: rng.random_range(-3.1..3.1),
            edge: 0.05,
        };
        let start = Pose::from_parts(
            Translation3::new(
                cube.position_xy[0] + rng.random_range(-0.25..0.25),
                cube.position_xy[1] + rng.random_range(-0.25..0.25),
                rng.random_range(0.15..0.45),
            ),
            Rotation3::from_axis_angle(&Vector3::z_axis(), rng.random_range(-3.1..3.1))
                * Rotation3::from_axis_angle(
                    &Vector3::x_axis(),
                    std::f64::consts::PI + rng.random_range(-0.5..0.5),
                )
                * Rotation3::from_axis_angle(&Vector3::y_axis(), rng.random_range(-0.5..0.5)),
        );
        let home = JointAngles::from(clf::HOME_THETA);
        if let Some(theta0) = ur.solve_tool(&start).nearest(&home) {
            trials.push((cube, theta0));
        }
    }
    println!(
        "{:>6} {:>10} {:>10} {:>10} {:>8}",
        "eta", "median s", "p90 s", "max s", "reached"
    );
    for eta in [1.0, 3.0, 10.0, 20.0, 50.0, 100.0] {
        let params = ClfParams { eta };
        let opts = DescentOptions {
            dt: 0.02,
            max_steps: 1000,
            value_tolerance: 0.0,
            clamp_velocity: true,
        };
        let mut times = Vec::new();
        for (cube, theta0) in &trials {
            let goals = grasp_goals(std::slice::from_ref(cube), true);
            let steps = descend(chain, &goals, &params, theta0, &opts);
            let t = steps.iter().find(|s| {
                let x = chain.tool_in_base(&s.theta);
                let e = PoseError::from_tool_in_goal(&(goals[s.goal].goal_in_base.inverse() * x));
                e.distance_cm() < 1.0
                    && e.roll_deg.abs() < 1.0
                    && e.pitch_deg.abs() < 1.0
                    && e.yaw_deg.abs() < 1.0
            });
            times.push(t.map_or(f64::INFINITY, |s| s.t));
        }
        times.sort_by(f64::total_cmp);
        let reached = times.iter().filter(|t| t.is_finite()).count();
        println!(
            "{:>6} {:>10.2} {:>10.2} {:>10.2} {:>5}/{}",
            eta,
            times[times.len() / 2],
            times[times.len() * 9 / 10],
            times[times.len() - 1],
            reached,
            times.len()
        );
    }
}
