//! What a servo run records, shared by the loop, its monitors and its outputs: the outcome,
//! one trace row per control step, the summary, and the observer that sees them live.

use serde::Serialize;

use super::barrier::{BarrierKind, FilterMethod};
use super::grasp::GraspCheck;
use super::hotswap::{Network, Switch};
use crate::clf::PoseError;
use crate::scene::AppliedEvent;

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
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
    /// Back to the home configuration after a stalled global stage ([`super::retreat`]).
    Retreat,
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
    /// V̂ of the network in control, and of the global and the local network when each ran
    /// this step (the global one does not while the local one drives, unless
    /// `hotswap.monitor_every` asks for it).
    pub value_hat: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub value_global: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub value_local: Option<f64>,
    /// The true V (eq. 2) and V_η of the current cubes.
    pub value_true: f64,
    pub value_true_eta: f64,
    /// μ = min(1/V̂, 1) (eq. 3).
    pub mu: f64,
    pub network: Network,
    /// The fine local stage gave the local estimate (docs/servo.md "The fine local stage").
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub fine: bool,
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
    /// The safety filter, on the steps it changed θ̇ (`theta_dot` is its result).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub barrier: Option<BarrierStep>,
    /// The least room of the table barriers before this step (m above the margins).
    pub table_clearance_m: f64,
}

/// What the safety filter did in one step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BarrierStep {
    pub method: FilterMethod,
    /// ‖θ̇ filtered − θ̇ commanded‖ (rad/s).
    pub change: f64,
    /// The constraint it held at its bound with the least room.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub binding: Option<BarrierKind>,
}

/// The safety filter over a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct BarrierSummary {
    /// Whether the filter acted (`barrier.enabled`).
    pub enabled: bool,
    /// Steps on which it changed θ̇, and the largest change (rad/s).
    pub steps: usize,
    pub max_change: f64,
    /// The least room of the table barriers over the run (m above the margins).
    pub min_table_clearance_m: f64,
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
    pub barrier: BarrierSummary,
    /// Simulation: steps whose wall time exceeded `safety.deadline_s`; each was integrated
    /// as the deadline, not as the time it took (hardware stops at the first instead).
    pub late_steps: usize,
    /// Converged by the rest rule (`termination.rest_converge_s`: no progress under the local
    /// network), not by the settle test below the convergence value.
    pub at_rest: bool,
    /// The convergence checks (`hotswap.converge_check`), in order.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub converge_checks: Vec<ConvergeCheckRecord>,
}

/// One convergence check: the global network's V̂ on the frame the local network converged
/// on, against ζ + ρ.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ConvergeCheckRecord {
    /// Simulated time (s).
    pub t: f64,
    pub value_global: f64,
    /// ζ + ρ.
    pub threshold: f64,
    pub refused: bool,
}

/// A finished episode.
#[derive(Debug, Clone)]
pub struct Episode {
    pub trace: Vec<TraceRow>,
    pub summary: Summary,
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

/// Mean time per call of each network's rendering and inference (ms).
pub(super) fn timing_report(t: [super::policy::PolicyTiming; 2]) -> TimingReport {
    let per = |d: std::time::Duration, n: usize| d.as_secs_f64() * 1e3 / n.max(1) as f64;
    TimingReport {
        global_render_ms: per(t[0].render, t[0].calls),
        global_infer_ms: per(t[0].infer, t[0].calls),
        local_render_ms: per(t[1].render, t[1].calls),
        local_infer_ms: per(t[1].infer, t[1].calls),
        local_steps: t[1].calls,
    }
}
