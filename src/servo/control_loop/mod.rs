//! The one servo loop, for simulation and hardware alike (sections II-C, III-D), over the
//! hardware interfaces [`Robot`] and [`FrameSource`]:
//!
//! read the joint state → the checks (workspace, table, camera view, time limit) → the newest
//! frame → (V̂, ∂V̂) of the global network and, with the hot swap, the local one → θ̇ = −μ∂V̂
//! (eq. 3), blended during a hand-over → the speed clamp → on hardware the acceleration clamp
//! → the control-barrier safety filter ([`BarrierFilter`]) → on hardware the joint-limit
//! look-ahead and the step deadline → command → trace row, "no progress", divergence and
//! convergence monitors.
//!
//! What only one backend has lives outside: the simulator's scene events ([`Cubes::Scene`]),
//! rendering the views from the simulated state (no [`FrameSource`]), and the grasp after
//! convergence ([`super::run_episode`]); the hardware's dry run, acceleration clamp, deadline
//! stop and `stopj` ([`super::run_robot`]).

use std::ops::ControlFlow::{self, Break, Continue};
use std::time::Instant;

use nalgebra::Vector6;

use super::actuation::{joint_limit_ahead, limit_acceleration, limit_speed};
use super::barrier::{BarrierFilter, FilterMethod, Motion};
pub(super) use super::checks::Workspace;
use super::checks::{late, unsafe_or_late};
use super::config::ServoConfig;
use super::grasp::GripperGeometry;
use super::hotswap::{blended_command, estimate_step, HotSwap, Network, Switch};
use super::monitor::{Convergence, Monitor};
use super::policy::{Observation, ServoPolicy};
use super::record::{BarrierStep, Episode, Observer, Outcome, Phase, TraceRow};
use super::retreat::Retreat;
use super::world_view::WorldView;
use crate::clf::{evaluate, grasp_goals, mu, ClfParams, Cube};
use crate::estimator::Estimate;
use crate::hw::{FrameSource, JointState, Robot};
use crate::render::Appearance;
use crate::robot::{JointAngles, RobotModel};
use crate::scene::{AppliedEvent, DynamicScene};
use crate::{Error, Result};

mod finish;
mod gate;

/// What the loop knows of the cubes.
pub(super) enum Cubes<'a> {
    /// A simulated scene: cubes appear, move and vanish on its schedule; the run stops when
    /// none is left.
    Scene(DynamicScene),
    /// Fixed cubes known in advance (a simulated scene on the hardware path, or measured):
    /// the oracle's goals and the trace's true cLf. Empty on hardware with the networks.
    Known(&'a [Cube]),
}

impl Cubes<'_> {
    /// The cubes at `t` and their scene ids; applied events are noted and kept.
    fn at(
        &mut self,
        t: f64,
        events: &mut Vec<AppliedEvent>,
        observer: &mut dyn Observer,
    ) -> (Vec<Cube>, Vec<usize>) {
        match self {
            Cubes::Scene(scene) => {
                for e in scene.advance(t) {
                    observer.note(t, &format!("event: {:?} cube {}", e.action, e.cube));
                    events.push(e);
                }
                scene.cubes()
            }
            Cubes::Known(c) => (c.to_vec(), (0..c.len()).collect()),
        }
    }
}

/// What a step longer than `safety.deadline_s` does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Deadline {
    /// Hardware: stop (the controller's watchdog would).
    Stop,
    /// Simulation on the wall clock: report it; the simulated arm integrates at most the
    /// deadline ([`crate::hw::sim::SimRobot::with_max_step`]).
    Report,
    /// Simulation on a fixed step: wall time does not matter.
    Ignore,
}

/// How commands reach the arm.
#[derive(Debug, Clone, Copy)]
pub(super) struct Actuation {
    /// Per-joint speed limits (rad/s): a faster command is scaled down uniformly.
    pub speed_limits: Vector6<f64>,
    /// The acceleration clamp and the joint-limit look-ahead (hardware).
    pub acceleration_clamp: bool,
    pub deadline: Deadline,
    /// Stream state and frames and run the networks, but never command motion.
    pub dry_run: bool,
    /// What convergence is: `Grasped` (simulation: the grasp follows) or `Converged`.
    pub on_converge: Outcome,
}

/// Everything fixed over a run.
pub(super) struct LoopSpec<'a> {
    pub model: &'a RobotModel,
    pub workspace: Workspace<'a>,
    pub config: &'a ServoConfig,
    pub actuation: Actuation,
    /// Per-finger gripper opening while reaching (m).
    pub opening: f64,
    pub appearance: Appearance,
    /// Vary the appearance's noise seed per step, like a real sensor (simulated views).
    pub vary_noise: bool,
}

/// A finished run: the episode, and θ and the cubes when it ended.
pub(super) struct LoopEnd {
    pub episode: Episode,
    pub theta: JointAngles,
    pub cubes: Vec<Cube>,
}

/// How a run ended.
struct Ending {
    outcome: Outcome,
    reason: String,
    /// Whether a fault caused it (a robot error, a non-finite estimate, an interrupt, a
    /// missed deadline on hardware).
    error: bool,
}

impl Ending {
    fn new(outcome: Outcome, reason: impl Into<String>) -> Self {
        Ending {
            outcome,
            reason: reason.into(),
            error: false,
        }
    }

    fn fault(outcome: Outcome, reason: impl Into<String>) -> Self {
        Ending {
            error: true,
            ..Ending::new(outcome, reason)
        }
    }
}

/// What a step talks to.
struct Io<'x> {
    robot: &'x mut dyn Robot,
    frames: Option<&'x mut dyn FrameSource>,
    policy: &'x mut dyn ServoPolicy,
    observer: &'x mut dyn Observer,
}

/// A step's estimates: the active network's, the global's and the local's if each ran, and
/// the hand-over's blend (previous network, weight of the new one).
struct Estimates {
    active: Estimate,
    global: Option<Estimate>,
    local: Option<Estimate>,
    blend: Option<(Network, f64)>,
    sight: Sight,
}

/// What the step's networks saw, kept to run another network on the same frame (the
/// convergence check, [`gate`]).
struct Sight {
    frame: Option<crate::render::RgbImage>,
    seen: Option<super::world_view::Seen>,
    appearance: Appearance,
}

impl Sight {
    /// The networks' observation of this sight at `t` in `(θ, cubes)`.
    fn observation<'a>(
        &'a self,
        t: f64,
        (theta, cubes): (&'a JointAngles, &'a [Cube]),
        gripper_opening: f64,
    ) -> Observation<'a> {
        Observation {
            t,
            theta,
            cubes,
            appearance: &self.appearance,
            gripper_opening,
            frame: self.frame.as_ref(),
            seen: self.seen.as_ref(),
        }
    }
}

/// A non-finite network output is a safe stop; any other error is returned.
fn safe_stop(e: Error) -> Result<Ending> {
    match e {
        e @ Error::NonFinite { .. } => {
            Ok(Ending::fault(Outcome::Stopped, format!("safe stop: {e}")))
        }
        e => Err(e),
    }
}

/// What a step commanded: the filtered θ̇ with what the filter did, over `dt` (s).
struct Sent {
    filtered: super::barrier::Filtered,
    dt: f64,
}

/// The state carried between steps.
struct Run<'s, 'a> {
    spec: &'s LoopSpec<'a>,
    filter: BarrierFilter,
    geometry: GripperGeometry,
    swap: HotSwap,
    monitor: Monitor<'a>,
    switches: Vec<Switch>,
    events: Vec<AppliedEvent>,
    previous: Vector6<f64>,
    last_command: Option<(f64, Instant)>,
    wall0: Instant,
    late_steps: usize,
    filtering: bool,
    at_rest: bool,
    /// What the simulated camera shows, when it is not θ and the cubes (`--shift`).
    world: Option<WorldView>,
    /// Retreat and retry on a stalled global network ([`super::retreat`]).
    retreat: Retreat,
    /// The convergence checks so far ([`gate`]).
    checks: Vec<super::record::ConvergeCheckRecord>,
}

/// Runs the loop until convergence, divergence, a safety stop, the time limit or the end of
/// the frames. `frames = None`: the policy renders its views of the simulated state itself,
/// of `world` when given (what the camera shows: [`WorldView`]), else of θ and the cubes.
pub(super) fn run_loop(
    spec: &LoopSpec,
    cubes: &mut Cubes,
    robot: &mut dyn Robot,
    frames: Option<&mut dyn FrameSource>,
    world: Option<WorldView>,
    policy: &mut dyn ServoPolicy,
    observer: &mut dyn Observer,
) -> Result<LoopEnd> {
    let mut filter = BarrierFilter::new(spec.model, spec.workspace.world, spec.config)?;
    if spec.actuation.deadline == Deadline::Stop {
        // Hardware: a late step runs until clf returns or the controller's watchdog stops
        // the program (module docs of `barrier`).
        filter = filter.with_command_hold(1.0 / spec.config.safety.watchdog_hz);
    }
    let mut run = Run {
        spec,
        filter,
        geometry: GripperGeometry::from_model(spec.model)?,
        swap: HotSwap::new(&spec.config.hotswap),
        monitor: Monitor::new(spec.config),
        switches: Vec::new(),
        events: Vec::new(),
        previous: Vector6::zeros(),
        last_command: None,
        wall0: Instant::now(),
        late_steps: 0,
        filtering: false,
        at_rest: false,
        world,
        retreat: Retreat::new(&spec.config.hotswap),
        checks: Vec::new(),
    };
    let mut io = Io {
        robot,
        // Each trait object's lifetime shortened to the loop's (a coercion Option does not do).
        frames: frames.map(|f| -> &mut dyn FrameSource { f }),
        policy,
        observer,
    };
    let first = io.robot.read_state()?;
    let t0 = first.t;
    let mut state = first;
    let (ending, now) = loop {
        let t = state.t - t0;
        let now = cubes.at(t, &mut run.events, io.observer);
        if matches!(cubes, Cubes::Scene(_)) && now.0.is_empty() {
            break (
                Ending::new(Outcome::Stopped, "no cube left in the scene"),
                now,
            );
        }
        if crate::interrupt::requested() {
            let why = "interrupted (SIGINT/SIGTERM): the arm was stopped";
            break (Ending::fault(Outcome::Stopped, why), now);
        }
        if let Some(ending) = run.step(t, &state, &now, &mut io)? {
            break (ending, now);
        }
        state = match io.robot.read_state() {
            Ok(s) => s,
            Err(e @ Error::Robot(_)) => {
                break (Ending::fault(Outcome::Stopped, e.to_string()), now)
            }
            Err(e) => return Err(e),
        };
    };
    let t = state.t - t0;
    let episode = run.finish(ending, &state.theta, t, &now, io.policy);
    Ok(LoopEnd {
        episode,
        theta: state.theta,
        cubes: now.0,
    })
}

impl Run<'_, '_> {
    /// One control step at time `t` (s since the start) in the measured `state`: the checks,
    /// the estimates, the command, the trace row and the monitors. `Some` ends the run.
    fn step(
        &mut self,
        t: f64,
        state: &JointState,
        now: &(Vec<Cube>, Vec<usize>),
        io: &mut Io,
    ) -> Result<Option<Ending>> {
        let step_start = Instant::now();
        if let Some(ending) = self.checks(t, &state.theta) {
            return Ok(Some(ending));
        }
        let retreat = self.retreat_velocity(t, &state.theta, io);
        let est = match self.estimate(t, &state.theta, &now.0, retreat.is_some(), io)? {
            Continue(est) => est,
            Break(ending) => return Ok(Some(ending)),
        };
        let sent = match self.command(t, state, &est, retreat, step_start, io)? {
            Continue(sent) => sent,
            Break(ending) => return Ok(Some(ending)),
        };
        let phase = if retreat.is_some() {
            Phase::Retreat
        } else {
            Phase::Reach
        };
        let fine = io.policy.fine_active();
        self.record(
            t,
            &state.theta,
            now,
            (&est, fine, phase),
            &sent,
            io.observer,
        );
        if self.spec.actuation.dry_run || retreat.is_some() {
            return Ok(None);
        }
        let ending = self.monitors(t, est.active.value, io.observer);
        let ending = self.gate(t, ending, &est, (&state.theta, &now.0), io)?;
        let stalled_for = self.swap.global_stalled_for(t);
        if ending.is_none() && self.retreat.begin(t, stalled_for) {
            let why = format!(
                "retreat: the global network has made no progress for {stalled_for:.1} s; back to the home configuration, then the reach again"
            );
            io.observer.note(t, &why);
        }
        Ok(ending)
    }

    /// While a retreat is under way, its joint velocity at `t`; when it ends here, the reach
    /// starts again (the monitors, the hot swap and the policy's stages afresh).
    fn retreat_velocity(
        &mut self,
        t: f64,
        theta: &JointAngles,
        io: &mut Io,
    ) -> Option<Vector6<f64>> {
        let was = self.retreat.active();
        let v = self.retreat.velocity(t, theta);
        if was && v.is_none() {
            self.monitor.restart();
            self.swap.restart(t);
            io.policy.on_switch(Network::Global);
            io.observer.note(
                t,
                "retreat over: the reach starts again under the global network",
            );
        }
        v
    }

    /// The checks before a step: θ unsafe or the time limit passed. A dry run checks only
    /// the time: the arm is wherever the operator left it.
    fn checks(&self, t: f64, theta: &JointAngles) -> Option<Ending> {
        let (spec, cfg) = (self.spec, self.spec.config);
        let check = if spec.actuation.dry_run {
            late(t, cfg)
        } else {
            let in_view = !self.retreat.active();
            let arm = (theta, spec.opening);
            unsafe_or_late(&spec.workspace, &self.geometry, arm, in_view, t, cfg)
        };
        check.map(|(outcome, why)| Ending::new(outcome, why))
    }

    /// The newest frame (hardware) or the simulated world, and the networks' estimates; a
    /// non-finite estimate is a safe stop.
    fn estimate(
        &mut self,
        t: f64,
        theta: &JointAngles,
        cubes: &[Cube],
        retreating: bool,
        io: &mut Io,
    ) -> Result<ControlFlow<Ending, Estimates>> {
        let spec = self.spec;
        let frame = match io.frames.as_mut() {
            Some(f) => match f.next_frame()? {
                Some(frame) => Some(frame.image),
                None => {
                    return Ok(Break(Ending::new(
                        Outcome::Stopped,
                        "the camera stream ended",
                    )))
                }
            },
            None => None,
        };
        let mut appearance = spec.appearance;
        if spec.vary_noise {
            appearance.noise_seed = appearance
                .noise_seed
                .wrapping_add(self.monitor.rows.len() as u64);
        }
        let sight = Sight {
            frame,
            seen: self.world.as_mut().map(|w| w.seen(t, cubes)),
            appearance,
        };
        let obs = sight.observation(t, (theta, cubes), spec.opening);
        let step = self.monitor.rows.len();
        // During a retreat the global network runs for the trace only: no switch is made.
        let estimates = if retreating {
            io.policy
                .estimate(Network::Global, &obs)
                .map(|g| (g, Some(g), None))
        } else {
            estimate_step(
                io.policy,
                &mut self.swap,
                (&obs, step),
                &mut self.switches,
                io.observer,
            )
        };
        match estimates {
            Ok((active, global, local)) => Ok(Continue(Estimates {
                active,
                global,
                local,
                blend: self.swap.blend(t).filter(|_| !retreating),
                sight,
            })),
            Err(e) => safe_stop(e).map(Break),
        }
    }

    /// θ̇ = −μ∂V̂ (eq. 3), blended during a hand-over → the speed clamp → the stopping-distance
    /// limit (`control.stopping`, on the driving network's V̂ and ∂V̂) → on hardware the
    /// acceleration clamp → the safety filter → on hardware the joint-limit look-ahead → the
    /// deadline; then sent to the arm, unless a dry run. During a retreat its velocity
    /// `retreat` takes the place of eq. (3)'s, through the same clamps and filter.
    fn command(
        &mut self,
        t: f64,
        state: &JointState,
        est: &Estimates,
        retreat: Option<Vector6<f64>>,
        step_start: Instant,
        io: &mut Io,
    ) -> Result<ControlFlow<Ending, Sent>> {
        let spec = self.spec;
        let (cfg, act, theta) = (spec.config, &spec.actuation, &state.theta);
        let blended = retreat
            .unwrap_or_else(|| blended_command(est.blend, &est.active, est.global, est.local));
        let period = io.robot.period_s();
        let dt = self
            .last_command
            .map_or(period, |(tc, _)| (t - tc).max(period));
        let max_acceleration = cfg.safety.max_acceleration;
        let gradient = Vector6::from(est.active.gradient);
        let wanted = limit_speed(
            &blended,
            &act.speed_limits,
            est.active.value,
            &gradient,
            cfg,
            dt,
        );
        let motion = Motion {
            measured: state.theta_dot,
            reach: act
                .acceleration_clamp
                .then_some((self.previous, max_acceleration * dt)),
        };
        let commanded = if act.acceleration_clamp {
            limit_acceleration(&wanted, &self.previous, max_acceleration, dt)
        } else {
            wanted
        };
        let filtered =
            self.filter
                .filter(theta, spec.opening, &commanded, &motion, &act.speed_limits);
        let theta_dot = filtered.theta_dot;
        self.note_filter(t, &filtered, io.observer);
        if act.acceleration_clamp && !act.dry_run {
            if let Some(why) = joint_limit_ahead(spec.model, theta, &theta_dot, cfg) {
                return Ok(Break(Ending::new(Outcome::Diverged, why)));
            }
        }
        if let Some(ending) = self.deadline(step_start, t, io.observer) {
            return Ok(Break(ending));
        }
        if !act.dry_run {
            io.robot.command_velocity(&theta_dot)?;
            self.previous = theta_dot;
        }
        self.last_command = Some((t, Instant::now()));
        Ok(Continue(Sent { filtered, dt }))
    }

    /// The step's trace row, and the progress monitor: V̂'s fall over the window against
    /// eq. (3)'s prediction. The true cLf of the known cubes is computed for the record
    /// only; nothing in the control path reads it.
    fn record(
        &mut self,
        t: f64,
        theta: &JointAngles,
        (cubes, ids): &(Vec<Cube>, Vec<usize>),
        (est, fine, phase): (&Estimates, bool, Phase),
        sent: &Sent,
        observer: &mut dyn Observer,
    ) {
        let (spec, active, filtered) = (self.spec, &est.active, &sent.filtered);
        let theta_dot = filtered.theta_dot;
        let chain = &spec.model.chain;
        let goals = grasp_goals(cubes, true);
        let truth = evaluate(chain, theta, &goals, &ClfParams::default());
        let predicted_dv = Vector6::from(active.gradient).dot(&theta_dot) * sent.dt;
        let stalled = phase == Phase::Reach
            && self
                .monitor
                .stalled(active.value, t, sent.dt, self.swap.active(), observer);
        let tool = chain.tool_in_base(theta);
        let row = TraceRow {
            t,
            wall_s: self.wall0.elapsed().as_secs_f64(),
            phase,
            theta: (*theta).into(),
            theta_dot: theta_dot.into(),
            value_hat: active.value,
            value_global: est.global.map(|e| e.value),
            value_local: est.local.map(|e| e.value),
            value_true: truth.as_ref().map_or(f64::NAN, |e| e.value),
            value_true_eta: truth.as_ref().map_or(f64::NAN, |e| e.value_weighted),
            mu: mu(active.value),
            network: self.swap.active(),
            fine,
            blend: est.blend.map(|b| b.1),
            goal: truth.as_ref().map_or(0, |e| e.goal),
            cube: truth.as_ref().map_or(0, |e| ids[goals[e.goal].cube]),
            predicted_dv,
            no_progress: stalled,
            gripper_opening: spec.opening,
            tool_xyz: tool.translation.vector.into(),
            barrier: (filtered.method != FilterMethod::Unchanged).then_some(BarrierStep {
                method: filtered.method,
                change: filtered.change,
                binding: filtered.binding,
            }),
            table_clearance_m: filtered.table_clearance,
        };
        self.monitor.push(row, tool, observer);
    }

    /// The divergence and convergence monitors on the active network's V̂.
    fn monitors(&mut self, t: f64, value: f64, observer: &mut dyn Observer) -> Option<Ending> {
        if let Some(why) = self.monitor.diverged(value, t) {
            return Some(Ending::new(Outcome::Diverged, why));
        }
        let how = self.monitor.converged(value, t)?;
        if let Convergence::AtRest { no_progress_s } = how {
            self.at_rest = true;
            observer.note(
                t,
                &format!(
                    "at rest under the local network: no progress for {no_progress_s:.1} s since the hand-over, V̂ = {value:.4}"
                ),
            );
        }
        let on_converge = self.spec.actuation.on_converge;
        let why = match on_converge {
            Outcome::Converged => format!(
                "converged at V̂ = {value:.4} ({}); arm stopped (no gripper is driven)",
                match how {
                    Convergence::Settled => "settled below the convergence value",
                    Convergence::AtRest { .. } => "at rest under the local network",
                }
            ),
            _ => String::new(),
        };
        Some(Ending::new(on_converge, why))
    }

    /// Notes when the safety filter starts acting, and what it holds.
    fn note_filter(&mut self, t: f64, f: &super::barrier::Filtered, observer: &mut dyn Observer) {
        let acting = f.method != FilterMethod::Unchanged;
        if acting && !self.filtering {
            observer.note(
                t,
                &format!(
                    "safety filter: θ̇ changed by {:.3} rad/s ({:?}, {:?})",
                    f.change, f.method, f.binding
                ),
            );
        }
        self.filtering = acting;
    }

    /// The step deadline, and the gap since the last command (what a controller's watchdog
    /// sees): hardware stops; simulation on the wall clock reports the step.
    fn deadline(
        &mut self,
        step_start: Instant,
        t: f64,
        observer: &mut dyn Observer,
    ) -> Option<Ending> {
        let cfg = self.spec.config;
        let late = match self.last_command {
            Some((_, at)) => at.elapsed(),
            None => step_start.elapsed(),
        }
        .max(step_start.elapsed())
        .as_secs_f64();
        if late <= cfg.safety.deadline_s {
            return None;
        }
        match self.spec.actuation.deadline {
            Deadline::Stop => Some(Ending::fault(
                Outcome::Stopped,
                format!(
                    "missed the control deadline: {:.1} ms since the last command (limit {} ms)",
                    late * 1e3,
                    cfg.safety.deadline_s * 1e3
                ),
            )),
            Deadline::Report => {
                self.late_steps += 1;
                observer.note(
                    t,
                    &format!(
                        "late step: {:.1} ms (deadline {} ms), integrated as the deadline",
                        late * 1e3,
                        cfg.safety.deadline_s * 1e3
                    ),
                );
                None
            }
            Deadline::Ignore => None,
        }
    }
}
