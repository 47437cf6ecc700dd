//! One closed-loop episode in simulation: observe → estimate (V̂, ∂V̂) → θ̇ = −μ ∂V̂ (eq. 3)
//! → clamp → integrate, with the hot swap, scene events, safety checks, the live cLf
//! progress monitor, and the grasp after convergence.

use std::time::Instant;

use nalgebra::{Point3, Vector6};
use serde::Serialize;

use super::config::{Period, ServoConfig};
use super::grasp::{check_grasp, fingertip_height, GraspCheck, GripperGeometry};
use super::hotswap::{HotSwap, Network, Switch};
use super::monitor::Monitor;
use super::policy::{command, Observation, PolicyTiming, ServoPolicy};
use crate::clf::{evaluate, grasp_goals, limit_velocity, mu, ClfParams, PoseError};
use crate::policy::Estimate;
use crate::render::{Appearance, Camera};
use crate::robot::{JointAngles, RobotModel};
use crate::scene::{AppliedEvent, DynamicScene, SceneSpec, WorldConfig};
use crate::{Error, Result};

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Converged, closed the gripper, and the cube is held.
    Grasped,
    /// Converged and closed the gripper, but the criterion failed.
    FailedGrasp,
    /// V̂ kept rising, or the arm left the workspace, the camera view or its joint limits, or
    /// hit the table: stopped safely.
    Diverged,
    /// Neither converged nor diverged within the time limit.
    Timeout,
    /// Converged on hardware and stopped: clf drives no gripper there.
    Converged,
    /// Stopped safely for another reason: no cube left, or a non-finite network output.
    Stopped,
}

/// What the arm is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Phase {
    Reach,
    Grasp,
}

/// One control step (one line of trace.jsonl).
#[derive(Debug, Clone, Serialize)]
pub struct TraceRow {
    /// Simulated time (s) and wall time since the start (s).
    pub t: f64,
    pub wall_s: f64,
    pub phase: Phase,
    /// θ (rad) and the commanded θ̇ (rad/s) after blending and clamping.
    pub theta: [f64; 6],
    pub theta_dot: [f64; 6],
    /// V̂ of the network in control, of the global network, and of the local network when
    /// it ran this step.
    pub value_hat: f64,
    pub value_global: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub value_local: Option<f64>,
    /// The true V (eq. 2) and V_η of the current cubes.
    pub value_true: f64,
    pub value_true_eta: f64,
    /// μ = min(1/V̂, 1) (eq. 3).
    pub mu: f64,
    pub network: Network,
    /// Weight of the new network's command during a hand-over.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub blend: Option<f64>,
    /// The nearest goal of the true cLf: index into the current goal list, and the scene id
    /// of its cube.
    pub goal: usize,
    pub cube: usize,
    /// V̂'s change that eq. (3) predicts over this step, ∂V̂ · θ̇ dt.
    pub predicted_dv: f64,
    /// Over the last `monitor.window_s`, V̂ fell by less than `monitor.min_fraction` of the
    /// decrease eq. (3) predicts, or (above convergence) by less than `monitor.stall_fraction`
    /// of itself.
    pub no_progress: bool,
    /// Per-finger opening (m).
    pub gripper_opening: f64,
    /// Tool frame origin in the base frame (m).
    pub tool_xyz: [f64; 3],
}

/// Mean time per call of each network's rendering and inference (ms).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TimingReport {
    pub global_render_ms: f64,
    pub global_infer_ms: f64,
    pub local_render_ms: f64,
    pub local_infer_ms: f64,
    /// Steps on which the local network ran.
    pub local_steps: usize,
}

/// summary.json.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub outcome: Outcome,
    /// Why it ended, in words.
    pub reason: String,
    pub policy: String,
    /// The nearest goal at the end (index into the goal list) and its cube's scene id.
    pub goal: Option<usize>,
    pub cube: Option<usize>,
    /// ᴳX_H of the nearest goal at the end (Table II's units).
    pub pose_error: Option<PoseError>,
    pub grasp: Option<GraspCheck>,
    /// Control steps while reaching.
    pub steps: usize,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    /// Reaching steps per wall-clock second: the achieved closed-loop rate.
    pub rate_hz: f64,
    pub switches: Vec<Switch>,
    pub events: Vec<AppliedEvent>,
    /// Simulated time flagged "no progress" (s).
    pub no_progress_s: f64,
    pub final_value_hat: Option<f64>,
    pub final_value_true: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub timing: Option<TimingReport>,
    /// `true` when it stopped because of an error (a non-finite network output).
    pub error: bool,
}

/// A finished episode.
#[derive(Debug, Clone)]
pub struct Episode {
    pub trace: Vec<TraceRow>,
    pub summary: Summary,
}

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
}

/// Live reports while an episode runs.
pub trait Observer {
    /// After each control step.
    fn step(&mut self, _row: &TraceRow) {}
    /// A notable moment: a switch, an event, "no progress", the end.
    fn note(&mut self, _t: f64, _message: &str) {}
}

/// An observer that ignores everything.
impl Observer for () {}

/// Runs one episode to its end.
pub fn run_episode(
    setup: &EpisodeSetup,
    policy: &mut dyn ServoPolicy,
    observer: &mut dyn Observer,
) -> Result<Episode> {
    let cfg = setup.config;
    let chain = &setup.model.chain;
    let world = setup.world;
    let geometry = GripperGeometry::from_model(setup.model)?;
    let params = ClfParams::default();
    let limits = chain.velocity_limits() * cfg.control.velocity_scale;
    let opening = setup.scene.gripper_opening.unwrap_or(geometry.max_opening);
    let mut scene = DynamicScene::new(setup.scene, world.cube_edge);
    let workspace = Workspace {
        model: setup.model,
        world,
        camera: setup.camera,
        termination: &cfg.termination,
    };
    let mut swap = HotSwap::new(&cfg.hotswap);
    let mut appearance = setup.appearance;
    let noise_seed = appearance.noise_seed;

    let mut theta = setup.start;
    let mut t = 0.0;
    let wall0 = Instant::now();
    let mut monitor = Monitor::new(cfg);
    let mut switches = Vec::new();
    let mut events = Vec::new();
    let (outcome, reason, error);
    let term = &cfg.termination;
    loop {
        for e in scene.advance(t) {
            observer.note(t, &format!("event: {:?} cube {}", e.action, e.cube));
            events.push(e);
        }
        let (cubes, ids) = scene.cubes();
        if cubes.is_empty() {
            (outcome, reason, error) =
                (Outcome::Stopped, "no cube left in the scene".into(), false);
            break;
        }
        if let Some((o, why)) = unsafe_or_late(&workspace, &geometry, &theta, opening, t, cfg) {
            (outcome, reason, error) = (o, why, false);
            break;
        }
        let step_start = Instant::now();
        appearance.noise_seed = noise_seed.wrapping_add(monitor.rows.len() as u64);
        let obs = Observation {
            t,
            theta: &theta,
            cubes: &cubes,
            appearance: &appearance,
            gripper_opening: opening,
            frame: None,
        };
        let estimates = estimate_step(policy, &mut swap, &obs, &mut switches, observer);
        let (active, global, local) = match estimates {
            Ok(e) => e,
            Err(e @ Error::NonFinite { .. }) => {
                (outcome, reason, error) = (Outcome::Stopped, format!("safe stop: {e}"), true);
                break;
            }
            Err(e) => return Err(e),
        };
        let blend = swap.blend(t);
        let theta_dot = limit_velocity(&blended_command(blend, &active, &global, local), &limits);
        let goals = grasp_goals(&cubes, true);
        let truth = evaluate(chain, &theta, &goals, &params).ok_or(Error::NoGoals)?;
        let dt = match cfg.control.period_s {
            Period::Fixed(p) => p,
            Period::Auto(_) => step_start
                .elapsed()
                .as_secs_f64()
                .max(cfg.control.min_period_s),
        };
        let predicted_dv = Vector6::from(active.gradient).dot(&theta_dot) * dt;
        let tool = chain.tool_in_base(&theta);
        // The cLf as a progress measure: V̂'s fall over the window against eq. (3)'s prediction.
        let stalled = monitor.stalled(active.value, t, dt, observer);
        let row = TraceRow {
            t,
            wall_s: wall0.elapsed().as_secs_f64(),
            phase: Phase::Reach,
            theta: theta.into(),
            theta_dot: theta_dot.into(),
            value_hat: active.value,
            value_global: global.value,
            value_local: local.map(|e| e.value),
            value_true: truth.value,
            value_true_eta: truth.value_weighted,
            mu: mu(active.value),
            network: swap.active(),
            blend: blend.map(|b| b.1),
            goal: truth.goal,
            cube: ids[goals[truth.goal].cube],
            predicted_dv,
            no_progress: stalled,
            gripper_opening: opening,
            tool_xyz: tool.translation.vector.into(),
        };
        monitor.push(row, tool, observer);
        if let Some(why) = monitor.diverged(active.value, t) {
            (outcome, reason, error) = (Outcome::Diverged, why, false);
            break;
        }
        if monitor.converged(active.value, t) {
            (outcome, reason, error) = (Outcome::Grasped, String::new(), false);
            break;
        }
        theta += theta_dot * dt;
        t += dt;
    }
    let no_progress_s = monitor.no_progress_s;
    let mut rows = monitor.rows;
    let reach_steps = rows.len();
    let loop_wall = wall0.elapsed().as_secs_f64();
    let mut summary = Summary {
        outcome,
        reason,
        policy: policy.name().into(),
        goal: None,
        cube: None,
        pose_error: None,
        grasp: None,
        steps: reach_steps,
        sim_time_s: t,
        wall_time_s: loop_wall,
        rate_hz: if loop_wall > 0.0 {
            reach_steps as f64 / loop_wall
        } else {
            0.0
        },
        switches,
        events,
        no_progress_s,
        final_value_hat: rows.last().map(|r| r.value_hat),
        final_value_true: rows.last().map(|r| r.value_true),
        timing: policy.timing().map(timing_report),
        error,
    };
    let (cubes, ids) = scene.cubes();
    let goals = grasp_goals(&cubes, true);
    if let Some(truth) = evaluate(chain, &theta, &goals, &params) {
        summary.goal = Some(truth.goal);
        summary.cube = Some(ids[goals[truth.goal].cube]);
        summary.pose_error = Some(PoseError::from_tool_in_goal(&truth.goal_in_tool.inverse()));
        if outcome == Outcome::Grasped {
            let cube = cubes[goals[truth.goal].cube];
            let tool = chain.tool_in_base(&theta);
            let check = check_grasp(
                &geometry,
                &cfg.grasp,
                term.max_table_penetration,
                &tool,
                &cube,
            );
            close_gripper(&mut rows, &check, &cfg.grasp, opening, t);
            summary.sim_time_s = rows.last().map_or(t, |r| r.t);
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
        }
    }
    observer.note(
        summary.sim_time_s,
        &format!("{:?}: {}", summary.outcome, summary.reason),
    );
    Ok(Episode {
        trace: rows,
        summary,
    })
}

/// The estimates of one step: (the active network's, the global's, the local's if it ran).
/// The global network runs every step (its V̂ is the monitor and the switching signal); the
/// local one while it is active or being handed over from, as the paper runs both in parallel.
pub(super) fn estimate_step(
    policy: &mut dyn ServoPolicy,
    swap: &mut HotSwap,
    obs: &Observation,
    switches: &mut Vec<Switch>,
    observer: &mut dyn Observer,
) -> Result<(Estimate, Estimate, Option<Estimate>)> {
    let global = policy.estimate(Network::Global, obs)?;
    let needs_local = swap.active() == Network::Local
        || swap
            .blend(obs.t)
            .is_some_and(|(from, _)| from == Network::Local);
    let mut local = if needs_local {
        Some(policy.estimate(Network::Local, obs)?)
    } else {
        None
    };
    let signal = match (swap.active(), local) {
        (Network::Local, Some(l)) => l.value,
        _ => global.value,
    };
    if let Some(s) = swap.update(obs.t, signal) {
        observer.note(
            obs.t,
            &format!("hot swap to {:?} at V̂ = {:.4}", s.to, s.value),
        );
        switches.push(s);
        if s.to == Network::Local && local.is_none() {
            local = Some(policy.estimate(Network::Local, obs)?);
        }
    }
    let active = match swap.active() {
        Network::Global => global,
        Network::Local => local.expect("the local network ran"),
    };
    Ok((active, global, local))
}

/// θ̇ = −μ∂V̂ (eq. 3) of the active network, blended linearly with the previous network's
/// during a hand-over (`blend` = (previous network, weight of the new one)).
pub(super) fn blended_command(
    blend: Option<(Network, f64)>,
    active: &Estimate,
    global: &Estimate,
    local: Option<Estimate>,
) -> Vector6<f64> {
    let theta_dot = command(active);
    let old = blend.and_then(|(from, w)| match from {
        Network::Global => Some((*global, w)),
        Network::Local => local.map(|l| (l, w)),
    });
    match old {
        Some((old, w)) => (1.0 - w) * command(&old) + w * theta_dot,
        None => theta_dot,
    }
}

/// The checks before a step: θ unsafe (→ diverged, see [`safety_violation`]) or the time
/// limit passed (→ timeout).
pub(super) fn unsafe_or_late(
    workspace: &Workspace,
    geometry: &GripperGeometry,
    theta: &JointAngles,
    opening: f64,
    t: f64,
    cfg: &ServoConfig,
) -> Option<(Outcome, String)> {
    if let Some(why) = safety_violation(workspace, geometry, theta, opening) {
        return Some((Outcome::Diverged, why));
    }
    late(t, cfg)
}

/// The time limit passed (→ timeout).
pub(super) fn late(t: f64, cfg: &ServoConfig) -> Option<(Outcome, String)> {
    (t > cfg.control.timeout_s).then(|| {
        (
            Outcome::Timeout,
            format!("no convergence within {} s", cfg.control.timeout_s),
        )
    })
}

/// Where the arm may be: the robot, the table's extent, the camera view and the limits.
pub(super) struct Workspace<'a> {
    pub model: &'a RobotModel,
    pub world: &'a WorldConfig,
    pub camera: &'a Camera,
    pub termination: &'a super::config::TerminationConfig,
}

/// Why θ is unsafe, if it is: joint limits, the workspace box, the table, the camera view.
pub(super) fn safety_violation(
    setup: &Workspace,
    geometry: &GripperGeometry,
    theta: &JointAngles,
    opening: f64,
) -> Option<String> {
    let chain = &setup.model.chain;
    if let Err(e) = chain.check_limits(theta) {
        return Some(format!("joint limit: {e}"));
    }
    let tool = chain.tool_in_base(theta);
    let p = tool.translation.vector;
    let w = setup.world;
    if p.x < w.table_x[0] || p.x > w.table_x[1] || p.y < w.table_y[0] || p.y > w.table_y[1] {
        return Some(format!(
            "tool at ({:.3}, {:.3}) m left the table's extent",
            p.x, p.y
        ));
    }
    let term = setup.termination;
    if p.z > term.max_tool_height {
        return Some(format!(
            "tool {:.3} m above the table (max {})",
            p.z, term.max_tool_height
        ));
    }
    let tip = fingertip_height(geometry, &tool, opening + geometry.inner_offset);
    if tip < -term.max_table_penetration {
        return Some(format!(
            "gripper hit the table (fingertips {:.1} cm below its top)",
            -100.0 * tip
        ));
    }
    match setup.camera.project(&Point3::from(p)) {
        Some(uv) if setup.camera.contains(uv) => None,
        _ => Some("tool left the camera view".into()),
    }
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

pub(super) fn timing_report(t: [PolicyTiming; 2]) -> TimingReport {
    let per = |d: std::time::Duration, n: usize| d.as_secs_f64() * 1e3 / n.max(1) as f64;
    TimingReport {
        global_render_ms: per(t[0].render, t[0].calls),
        global_infer_ms: per(t[0].infer, t[0].calls),
        local_render_ms: per(t[1].render, t[1].calls),
        local_infer_ms: per(t[1].infer, t[1].calls),
        local_steps: t[1].calls,
    }
}
