//! The servo loop on the hardware interfaces ([`Robot`], [`FrameSource`]): a real UR arm and
//! camera, the fake controller, a recorded video, or the simulator behind the same traits.
//!
//! Per step: read the joint state (the next controller cycle) → take the newest frame →
//! the networks on views cut from it (hot swap as in simulation) → θ̇ = −μ∂V̂ (eq. 3) →
//! the safety layer → command. The safety layer cannot be turned off: joint velocities
//! clamped to the URDF limits × `velocity_scale`, the change of θ̇ to `max_acceleration`,
//! joint limits looked ahead, the workspace (table extent, height, table contact, camera
//! view), a deadline per step, divergence and non-finite outputs; every stop goes through
//! [`Robot::stop`] (`stopj`) and is reported with its reason.

use std::time::Instant;

use nalgebra::Vector6;

use super::config::ServoConfig;
use super::episode::{
    blended_command, estimate_step, late, timing_report, unsafe_or_late, Episode, Observer,
    Outcome, Phase, Summary, TraceRow, Workspace,
};
use super::grasp::GripperGeometry;
use super::hotswap::{HotSwap, Network};
use super::monitor::Monitor;
use super::policy::{Observation, ServoPolicy};
use crate::clf::{evaluate, grasp_goals, limit_velocity, mu, ClfParams, Cube, PoseError};
use crate::hw::calib::Calibration;
use crate::hw::{FrameSource, Robot};
use crate::render::{Appearance, RgbImage};
use crate::robot::{JointAngles, RobotModel};
use crate::scene::WorldConfig;
use crate::{Error, Result};

/// What a robot run needs besides the robot, the camera and the policy.
#[derive(Debug, Clone)]
pub struct RobotRun<'a> {
    pub model: &'a RobotModel,
    pub world: &'a WorldConfig,
    /// The camera's calibration: the in-view check and the local crop.
    pub calibration: &'a Calibration,
    pub config: &'a ServoConfig,
    /// Cubes known in advance (a simulated scene, or measured): the oracle's goals and the
    /// trace's true cLf. Empty on hardware with a network policy (true V is then NaN).
    pub cubes: &'a [Cube],
    /// Stream state and frames and run the networks, but never command motion.
    pub dry_run: bool,
}

/// The acceleration clamp: no joint's θ̇ may change by more than `max_acceleration · dt`
/// from `previous`. Keeps the direction of the wanted θ̇ whenever it can: the result is
/// α·`theta_dot` with the largest α ∈ [0, 1] that satisfies the clamp, so the arm speeds
/// up or slows down along the descent direction of eq. (3). Only when no such α exists (the
/// direction turned too fast for one step) does it move from `previous` towards the wanted
/// θ̇ by the largest allowed step.
pub fn limit_acceleration(
    theta_dot: &Vector6<f64>,
    previous: &Vector6<f64>,
    max_acceleration: f64,
    dt: f64,
) -> Vector6<f64> {
    let c = max_acceleration * dt;
    // |α w_k − p_k| ≤ c for every joint k: an interval of α per joint.
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for k in 0..6 {
        let (w, p) = (theta_dot[k], previous[k]);
        if w.abs() < 1e-15 {
            if p.abs() > c {
                lo = f64::INFINITY;
            }
            continue;
        }
        let (a, b) = ((p - c) / w, (p + c) / w);
        lo = lo.max(a.min(b));
        hi = hi.min(a.max(b));
    }
    if lo <= hi {
        return theta_dot * hi;
    }
    let delta = theta_dot - previous;
    let lead = delta.amax();
    if lead > c {
        previous + delta * (c / lead)
    } else {
        *theta_dot
    }
}

/// Why holding θ̇ for `lookahead_s` would bring a joint within `margin` of its limit.
fn joint_limit_ahead(
    model: &RobotModel,
    theta: &JointAngles,
    theta_dot: &Vector6<f64>,
    cfg: &ServoConfig,
) -> Option<String> {
    let s = &cfg.safety;
    let ahead = theta + theta_dot * s.lookahead_s;
    model.chain.joints.iter().enumerate().find_map(|(k, j)| {
        let (lo, hi) = (j.lower + s.joint_margin_rad, j.upper - s.joint_margin_rad);
        (ahead[k] < lo || ahead[k] > hi).then(|| {
            format!(
                "joint '{}' would reach {:.3} rad within {} s (limits [{:.3}, {:.3}] less {} rad)",
                j.name, ahead[k], s.lookahead_s, j.lower, j.upper, s.joint_margin_rad
            )
        })
    })
}

/// One untimed estimate of each network on a frame, to run before the robot connects:
/// libtorch initialises lazily and a first inference takes ~10× a normal one, which would
/// miss the step deadline (and the controller's watchdog) once the arm is live.
pub fn warm_up(
    policy: &mut dyn ServoPolicy,
    frame: &RgbImage,
    theta: &JointAngles,
    cubes: &[Cube],
) -> Result<()> {
    let appearance = Appearance::preset(crate::scene::Lighting::Day);
    let obs = Observation {
        t: 0.0,
        theta,
        cubes,
        appearance: &appearance,
        gripper_opening: 0.0,
        frame: Some(frame),
    };
    for n in [Network::Global, Network::Local] {
        match policy.estimate(n, &obs) {
            Ok(_) | Err(Error::NonFinite { .. }) => {}
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

/// Runs the loop until convergence, divergence, a safety stop, the timeout or the end of
/// the frames; the arm is stopped in every case before this returns (errors included).
/// Start it right after connecting the robot (the controller's watchdog counts from the
/// program's start), with the camera streaming and the policy warmed up ([`warm_up`]).
pub fn run_robot(
    run: &RobotRun,
    robot: &mut dyn Robot,
    frames: &mut dyn FrameSource,
    policy: &mut dyn ServoPolicy,
    observer: &mut dyn Observer,
) -> Result<Episode> {
    let result = run_inner(run, robot, frames, policy, observer);
    let stopped = robot.stop();
    match (result, stopped) {
        (Ok(e), Ok(())) => Ok(e),
        (Ok(_), Err(e)) => Err(e),
        (Err(e), _) => Err(e),
    }
}

fn run_inner(
    run: &RobotRun,
    robot: &mut dyn Robot,
    frames: &mut dyn FrameSource,
    policy: &mut dyn ServoPolicy,
    observer: &mut dyn Observer,
) -> Result<Episode> {
    let cfg = run.config;
    let chain = &run.model.chain;
    let geometry = GripperGeometry::from_model(run.model)?;
    let params = ClfParams::default();
    let limits = (chain.velocity_limits() * cfg.control.velocity_scale)
        .map(|v| v.min(cfg.safety.max_joint_speed));
    let opening = geometry.max_opening;
    let workspace = Workspace {
        model: run.model,
        world: run.world,
        camera: &run.calibration.camera,
        termination: &cfg.termination,
    };
    let goals = grasp_goals(run.cubes, true);
    let mut swap = HotSwap::new(&cfg.hotswap);
    let appearance = Appearance::preset(crate::scene::Lighting::Day);
    observer.note(
        0.0,
        &format!(
            "robot {}; camera {}; safety: |θ̇| ≤ {:.2} × URDF limits and ≤ {} rad/s, |Δθ̇|/dt ≤ {} rad/s², deadline {} s, joint margin {} rad{}",
            robot.describe(),
            frames.describe(),
            cfg.control.velocity_scale,
            cfg.safety.max_joint_speed,
            cfg.safety.max_acceleration,
            cfg.safety.deadline_s,
            cfg.safety.joint_margin_rad,
            if run.dry_run { "; DRY RUN: no motion" } else { "" }
        ),
    );
    let first = robot.read_state()?;
    let t0 = first.t;
    let mut state = first;
    let wall0 = Instant::now();
    let mut monitor = Monitor::new(cfg);
    let mut switches = Vec::new();
    let mut previous = Vector6::zeros();
    let mut last_command: Option<f64> = None;
    let mut last_command_at: Option<Instant> = None;
    let (outcome, reason, error);
    loop {
        let step_start = Instant::now();
        let t = state.t - t0;
        let theta = state.theta;
        // A dry run checks only the time: the arm is wherever the operator left it.
        let check = if run.dry_run {
            late(t, cfg)
        } else {
            unsafe_or_late(&workspace, &geometry, &theta, opening, t, cfg)
        };
        if let Some((o, why)) = check {
            (outcome, reason, error) = (o, why, false);
            break;
        }
        let Some(frame) = frames.next_frame()? else {
            (outcome, reason, error) = (Outcome::Stopped, "the camera stream ended".into(), false);
            break;
        };
        let obs = Observation {
            t,
            theta: &theta,
            cubes: run.cubes,
            appearance: &appearance,
            gripper_opening: opening,
            frame: Some(&frame.image),
        };
        let (active, global, local) =
            match estimate_step(policy, &mut swap, &obs, &mut switches, observer) {
                Ok(e) => e,
                Err(e @ Error::NonFinite { .. }) => {
                    (outcome, reason, error) = (Outcome::Stopped, format!("safe stop: {e}"), true);
                    break;
                }
                Err(e) => return Err(e),
            };
        let blend = swap.blend(t);
        let wanted = limit_velocity(&blended_command(blend, &active, &global, local), &limits);
        let dt = last_command.map_or(robot.period_s(), |tc| (t - tc).max(robot.period_s()));
        let theta_dot = limit_acceleration(&wanted, &previous, cfg.safety.max_acceleration, dt);
        if !run.dry_run {
            if let Some(why) = joint_limit_ahead(run.model, &theta, &theta_dot, cfg) {
                (outcome, reason, error) = (Outcome::Diverged, why, false);
                break;
            }
        }
        // The step, and the gap since the last command (what the controller's watchdog sees).
        let late = match last_command_at {
            Some(at) => at.elapsed(),
            None => step_start.elapsed(),
        }
        .max(step_start.elapsed())
        .as_secs_f64();
        if late > cfg.safety.deadline_s {
            (outcome, reason, error) = (
                Outcome::Stopped,
                format!(
                    "missed the control deadline: {:.1} ms since the last command (limit {} ms)",
                    late * 1e3,
                    cfg.safety.deadline_s * 1e3
                ),
                true,
            );
            break;
        }
        if !run.dry_run {
            robot.command_velocity(&theta_dot)?;
            previous = theta_dot;
        }
        last_command_at = Some(Instant::now());
        last_command = Some(t);
        let truth = evaluate(chain, &theta, &goals, &params);
        let predicted_dv = Vector6::from(active.gradient).dot(&theta_dot) * dt;
        let stalled = monitor.stalled(active.value, t, dt, observer);
        let tool = chain.tool_in_base(&theta);
        let row = TraceRow {
            t,
            wall_s: wall0.elapsed().as_secs_f64(),
            phase: Phase::Reach,
            theta: theta.into(),
            theta_dot: theta_dot.into(),
            value_hat: active.value,
            value_global: global.value,
            value_local: local.map(|e| e.value),
            value_true: truth.as_ref().map_or(f64::NAN, |e| e.value),
            value_true_eta: truth.as_ref().map_or(f64::NAN, |e| e.value_weighted),
            mu: mu(active.value),
            network: swap.active(),
            blend: blend.map(|b| b.1),
            goal: truth.as_ref().map_or(0, |e| e.goal),
            cube: truth.as_ref().map_or(0, |e| goals[e.goal].cube),
            predicted_dv,
            no_progress: stalled,
            gripper_opening: opening,
            tool_xyz: tool.translation.vector.into(),
        };
        monitor.push(row, tool, observer);
        if !run.dry_run {
            if let Some(why) = monitor.diverged(active.value, t) {
                (outcome, reason, error) = (Outcome::Diverged, why, false);
                break;
            }
            if monitor.converged(active.value, t) {
                (outcome, reason, error) = (
                    Outcome::Converged,
                    format!(
                        "converged at V̂ = {:.4}; arm stopped (no gripper is driven)",
                        active.value
                    ),
                    false,
                );
                break;
            }
        }
        state = match robot.read_state() {
            Ok(s) => s,
            Err(e @ Error::Robot(_)) => {
                (outcome, reason, error) = (Outcome::Stopped, e.to_string(), true);
                break;
            }
            Err(e) => return Err(e),
        };
    }
    let no_progress_s = monitor.no_progress_s;
    let rows = monitor.rows;
    let steps = rows.len();
    let wall = wall0.elapsed().as_secs_f64();
    let final_theta = rows.last().map(|r| JointAngles::from(r.theta));
    let truth = final_theta.and_then(|th| evaluate(chain, &th, &goals, &params));
    let summary = Summary {
        outcome,
        reason,
        policy: policy.name().into(),
        goal: truth.as_ref().map(|e| e.goal),
        cube: truth.as_ref().map(|e| goals[e.goal].cube),
        pose_error: truth
            .as_ref()
            .map(|e| PoseError::from_tool_in_goal(&e.goal_in_tool.inverse())),
        grasp: None,
        steps,
        sim_time_s: rows.last().map_or(0.0, |r| r.t),
        wall_time_s: wall,
        rate_hz: if wall > 0.0 { steps as f64 / wall } else { 0.0 },
        switches,
        events: Vec::new(),
        no_progress_s,
        final_value_hat: rows.last().map(|r| r.value_hat),
        final_value_true: truth.map(|e| e.value),
        timing: policy.timing().map(timing_report),
        error,
    };
    observer.note(
        summary.sim_time_s,
        &format!("{:?}: {}", summary.outcome, summary.reason),
    );
    Ok(Episode {
        trace: rows,
        summary,
    })
}
