//! One closed-loop episode in simulation: the one servo loop ([`super::control_loop`]) on the
//! simulated arm ([`SimRobot`]) with the views rendered from the simulated scene, its events,
//! and the grasp after convergence.

use super::config::{Period, ServoConfig};
use super::control_loop::{run_loop, Actuation, Cubes, Deadline, LoopSpec, Workspace};
use super::grasp::{check_grasp, GraspCheck, GripperGeometry};
use super::policy::{warm_up_at, Observation, ServoPolicy};
use super::record::{Episode, Observer, Outcome, Phase, TraceRow};
use super::shift::TrialShift;
use super::world_view::WorldView;
use crate::clf::grasp_goals;
use crate::hw::sim::{SimClock, SimRobot};
use crate::render::{Appearance, Camera};
use crate::robot::{JointAngles, RobotModel};
use crate::scene::{DynamicScene, SceneSpec, WorldConfig};
use crate::{Error, Result};
use nalgebra::Vector6;

/// What an episode runs on.
#[derive(Debug, Clone)]
pub struct EpisodeSetup<'a> {
    pub model: &'a RobotModel,
    pub world: &'a WorldConfig,
    /// The nominal camera (the in-view check).
    pub camera: &'a Camera,
    pub scene: &'a SceneSpec,
    pub start: JointAngles,
    /// The look; its noise seed is varied per step, like a real sensor.
    pub appearance: Appearance,
    pub config: &'a ServoConfig,
    /// The world of this trial when it is not the one the networks were trained in
    /// (`--shift`): camera, lens, sensor, light, timing, arm, distractors, cube size.
    pub shift: Option<&'a TrialShift>,
}

/// Runs one episode to its end. With `control.period_s = "auto"` the policy is warmed up
/// first (libtorch's first call takes ~10× a normal one), and no step integrates more than
/// `safety.deadline_s` of wall time: a later step is reported (`late_steps`), not integrated.
pub fn run_episode(
    setup: &EpisodeSetup,
    policy: &mut dyn ServoPolicy,
    observer: &mut dyn Observer,
) -> Result<Episode> {
    let cfg = setup.config;
    let model = setup.model;
    let geometry = GripperGeometry::from_model(model)?;
    let opening = setup.scene.gripper_opening.unwrap_or(geometry.max_opening);
    let shift = setup.shift;
    let mut scene = setup.scene.clone();
    if let Some(s) = shift {
        let edge = scene.cube_edge.unwrap_or(setup.world.cube_edge);
        scene.cube_edge = Some(edge + s.cube_edge_delta);
    }
    let appearance = shift.map_or(setup.appearance, |s| s.appearance(&setup.appearance));
    let mut cubes = Cubes::Scene(DynamicScene::new(&scene, setup.world.cube_edge));
    let (clock, deadline) = match cfg.control.period_s {
        Period::Fixed(p) => (SimClock::Fixed(p), Deadline::Ignore),
        Period::Auto(_) => {
            warm_up(policy, setup, opening)?;
            (SimClock::Wall(cfg.control.min_period_s), Deadline::Report)
        }
    };
    let mut robot = SimRobot::new(setup.start, clock).with_max_step(cfg.safety.deadline_s);
    if let Some(s) = shift {
        robot = robot.with_dynamics(s.arm);
    }
    let world = shift.map(|s| {
        let first = scene.cubes_with_edge(setup.world.cube_edge);
        WorldView::new(
            robot.theta_source(),
            s.latency_s,
            s.exposure_s,
            s.distractors(setup.world, &first),
        )
    });
    let spec = LoopSpec {
        model,
        workspace: Workspace {
            model,
            world: setup.world,
            camera: setup.camera,
            termination: &cfg.termination,
        },
        config: cfg,
        actuation: Actuation {
            speed_limits: model.chain.velocity_limits() * cfg.control.velocity_scale,
            // An arm that follows commands through its dynamics (`--shift lag_ms`) is the
            // hardware's: the servo runs the hardware's acceleration clamp for it.
            acceleration_clamp: shift.is_some_and(|s| s.arm.lag_s > 0.0),
            deadline,
            dry_run: false,
            on_converge: Outcome::Grasped,
        },
        opening,
        appearance,
        vary_noise: true,
    };
    let end = run_loop(&spec, &mut cubes, &mut robot, None, world, policy, observer)?;
    let mut episode = end.episode;
    if episode.summary.outcome == Outcome::Grasped {
        // The grasp happens where the arm truly is, not where its encoders say.
        let offset = shift.map_or(Vector6::zeros(), |s| s.arm.encoder_offset);
        grasp(
            &mut episode,
            &end.cubes,
            &(end.theta - offset),
            model,
            &geometry,
            cfg,
            opening,
        )?;
    }
    let s = &episode.summary;
    observer.note(s.sim_time_s, &format!("{:?}: {}", s.outcome, s.reason));
    Ok(episode)
}

/// One untimed estimate of each network at the start, before the clock starts.
fn warm_up(policy: &mut dyn ServoPolicy, setup: &EpisodeSetup, opening: f64) -> Result<()> {
    let cubes = setup.scene.cubes_with_edge(setup.world.cube_edge);
    let obs = Observation {
        t: 0.0,
        theta: &setup.start,
        cubes: &cubes,
        appearance: &setup.appearance,
        gripper_opening: opening,
        frame: None,
        seen: None,
    };
    warm_up_at(policy, &obs)
}

/// After convergence: the grasp criterion on the nearest goal's cube, and the gripper's
/// closing appended to the trace.
fn grasp(
    episode: &mut Episode,
    cubes: &[crate::clf::Cube],
    theta: &JointAngles,
    model: &RobotModel,
    geometry: &GripperGeometry,
    cfg: &ServoConfig,
    opening: f64,
) -> Result<()> {
    let chain = &model.chain;
    // The nearest goal at θ, found by the loop's summary for the same cubes.
    let goal = episode.summary.goal.ok_or(Error::NoGoals)?;
    let cube = cubes[grasp_goals(cubes, true)[goal].cube];
    let tool = chain.tool_in_base(theta);
    let term = &cfg.termination;
    let check = check_grasp(
        geometry,
        &cfg.grasp,
        term.max_table_penetration,
        &tool,
        &cube,
    );
    let summary = &mut episode.summary;
    close_gripper(
        &mut episode.trace,
        &check,
        &cfg.grasp,
        opening,
        summary.sim_time_s,
    );
    summary.sim_time_s = episode.trace.last().map_or(summary.sim_time_s, |r| r.t);
    if !check.success {
        summary.outcome = Outcome::FailedGrasp;
        summary.reason = check.reasons.join("; ");
    } else {
        summary.reason = format!(
            "converged at V̂ = {:.4}; cube held",
            summary.final_value_hat.unwrap_or(f64::NAN)
        );
    }
    summary.grasp = Some(check);
    Ok(())
}

/// Appends the closing of the gripper to the trace: the fingers move at `close_speed` from
/// `open` to where they stop on the cube (fully closed when they miss it).
fn close_gripper(
    rows: &mut Vec<TraceRow>,
    check: &GraspCheck,
    cfg: &super::config::GraspConfig,
    open: f64,
    t0: f64,
) {
    let Some(last) = rows.last().cloned() else {
        return;
    };
    let target = if check.clearance_m >= 0.0 && check.width_overlap_m > 0.0 {
        check.closed_opening_m
    } else {
        0.0
    };
    let dt = 0.02;
    let mut q = open;
    let mut t = t0;
    while q > target {
        q = (q - cfg.close_speed * dt).max(target);
        t += dt;
        let mut row = last.clone();
        row.t = t;
        row.phase = Phase::Grasp;
        row.theta_dot = [0.0; 6];
        row.predicted_dv = 0.0;
        row.no_progress = false;
        row.gripper_opening = q;
        rows.push(row);
    }
}
