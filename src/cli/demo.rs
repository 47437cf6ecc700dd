//! `clf demo`: closed-loop descent on the exact multi-goal cLf, printed as a table.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

use clf::clf::{descend, ClfParams, DescentOptions, Labeller, PoseError};
use clf::robot::RobotModel;
use clf::scene::{SceneSpec, WorldConfig};

use super::clf_params;

const DEMO_SCENE: &str = include_str!("../../configs/scenes/demo.toml");

#[derive(Args)]
pub struct DemoArgs {
    /// Scene file (default: configs/scenes/demo.toml, embedded).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    #[arg(long, default_value_t = ClfParams::DEFAULT_ETA)]
    pub eta: f64,
    /// Control period (s).
    #[arg(long, default_value_t = 0.02)]
    pub dt: f64,
    /// Simulated duration (s).
    #[arg(long, default_value_t = 8.0)]
    pub duration: f64,
}

pub fn run(model: &RobotModel, args: DemoArgs) -> Result<()> {
    let DemoArgs {
        scene,
        eta,
        dt,
        duration,
    } = args;
    demo(model, scene, clf_params(eta)?, dt, duration)
}

fn demo(
    model: &RobotModel,
    scene: Option<PathBuf>,
    params: ClfParams,
    dt: f64,
    duration: f64,
) -> Result<()> {
    anyhow::ensure!(dt > 0.0 && dt.is_finite(), "--dt: {dt} must be positive");
    anyhow::ensure!(
        duration > 0.0 && duration.is_finite(),
        "--duration: {duration} must be positive"
    );
    let (spec, name) = match &scene {
        Some(p) => (
            WorldConfig::default().load_scene(p)?,
            p.display().to_string(),
        ),
        None => (
            SceneSpec::from_toml_str(DEMO_SCENE, std::path::Path::new("configs/scenes/demo.toml"))?,
            "configs/scenes/demo.toml (built in)".to_string(),
        ),
    };
    let chain = &model.chain;
    let theta0 = spec
        .start_theta()
        .unwrap_or_else(|| clf::robot::JointAngles::from(clf::HOME_THETA));
    let labeller = Labeller::new(chain.clone(), params, true);
    let cubes = spec.cubes();
    let goals = labeller.goals(&cubes);
    anyhow::ensure!(!goals.is_empty(), "{name}: the scene has no cube");
    let home = chain.forward_kinematics(&theta0).tool_in_base;
    println!("clf demo: closed-loop descent on the exact multi-goal cLf (eq. 2, 3, 5)");
    println!(
        "robot {} ({} joints), scene {name}: {} cubes, η = {}",
        model.name,
        6,
        cubes.len(),
        params.eta
    );
    println!(
        "start θ = {:.3?} rad, tool at ({:.3}, {:.3}, {:.3}) m",
        theta0.as_slice(),
        home.translation.x,
        home.translation.y,
        home.translation.z
    );
    let opts = DescentOptions {
        dt,
        max_steps: (duration / dt).ceil() as usize,
        value_tolerance: 1e-8,
        clamp_velocity: true,
    };
    let steps = descend(chain, &goals, &params, &theta0, &opts);
    println!(
        "{:>7} {:>11} {:>11} {:>9} {:>9} {:>9} {:>5}",
        "t (s)", "V", "V_eta", "mu", "|θ̇| r/s", "err cm", "cube"
    );
    let every = (steps.len() / 20).max(1);
    for (k, s) in steps.iter().enumerate() {
        if k % every != 0 && k + 1 != steps.len() {
            continue;
        }
        let l = labeller.label_goals(&goals, &s.theta)?;
        let e = PoseError::from_tool_in_goal(&l.tool_in_goal);
        println!(
            "{:>7.2} {:>11.3e} {:>11.3e} {:>9.3} {:>9.3} {:>9.3} {:>5}",
            s.t,
            s.value,
            s.value_weighted,
            clf::clf::mu(s.value),
            s.theta_dot.norm(),
            e.distance_cm(),
            goals[s.goal].cube
        );
    }
    let last = steps.last().context("descent produced no step")?;
    let l = labeller.label_goals(&goals, &last.theta)?;
    let e = PoseError::from_tool_in_goal(&l.tool_in_goal);
    // V_η descends monotonically while the nearest goal stays the same (eq. 3); where the
    // min of eq. (2) switches goal, the function being descended changes.
    let switches = steps.windows(2).filter(|w| w[0].goal != w[1].goal).count();
    let monotone = steps
        .windows(2)
        .filter(|w| w[0].goal == w[1].goal)
        .all(|w| w[1].value_weighted <= w[0].value_weighted + 1e-12);
    println!(
        "final: cube {} reached, pose error x {:.3} y {:.3} z {:.3} cm, roll {:.3} pitch {:.3} yaw {:.3} deg",
        l.cube, e.x_cm, e.y_cm, e.z_cm, e.roll_deg, e.pitch_deg, e.yaw_deg
    );
    println!("V_eta decreased at every step with the same nearest goal: {monotone}; nearest-goal switches: {switches}");
    println!("final θ = {:.4?} rad", last.theta.as_slice());
    Ok(())
}
