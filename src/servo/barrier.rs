//! The control-barrier safety filter (CBF) between every policy and the arm.
//!
//! A cLf (eq. 2) says where to go; it does not say what not to hit: from a low start the
//! descent of eq. (3) can go down faster than sideways and put the fingers into the table.
//! Each step the filter replaces the commanded θ̇ by the nearest θ̇* (Euclidean in joint
//! space, rad/s — the UR5's joints share one velocity limit) that satisfies
//!
//! ```text
//!   ḣ_k(θ, θ̇*) = ∂h_k/∂θ · θ̇* ≥ −α_k h_k(θ)   for every barrier h_k ≥ 0,
//!   |θ̇*_i| ≤ the velocity limit of joint i,
//! ```
//!
//! so that no h_k can reach zero: h_k decays at most exponentially, at rate α_k (Ames et al.,
//! "Control barrier function based quadratic programs", 2017).
//!
//! A continuous-time barrier assumes the command acts at once. A real arm does not: a
//! command acts until the next one, up to Δ later; the arm follows it through its servo delay (`barrier.actuation_lag_s`, a
//! first-order time constant τ); and it changes speed at most at `safety.max_acceleration`
//! a, the leading joint first (speedj), so reaching a command that differs by up to the
//! joint speed s (‖θ̇‖∞) takes up to s / a, on average s / (2a). What the arm does lags what
//! the barrier asks by up to D = Δ + τ + s / (2a). A barrier ḣ ≥ −α h obeyed with a delay D,
//! ḣ(t) = −α h(t − D), stays positive (decays without overshoot) exactly when α D ≤ 1/e
//! (the delay equation's characteristic root is real), so the table barriers (fingertips,
//! wrist, flange) use
//!
//! ```text
//!   α_table,eff = min(α_table, 1 / (e D)),  D = Δ + τ + s / (2a),
//!   s = max(‖θ̇ measured‖∞, ‖θ̇ wanted‖∞, ‖previous command‖∞),
//! ```
//!
//! and, with an acceleration limit, each joint's command stays within a Δt of the previous
//! one, so that the arm can follow it at all ([`Motion::reach`]).
//!
//! Δ is the longest a command can act before something stops it. In simulation that is
//! `safety.deadline_s` (0.1 s): the simulated arm integrates no longer step. On the hardware
//! path clf's own deadline check runs only when clf runs: a process descheduled, or a state
//! stream that stalls, leaves the last command acting until the controller's RTDE watchdog
//! stops the program, 1 / `safety.watchdog_hz` (0.2 s) after the last write; clf's stop
//! brakes at no less than a (the controller's is assumed to). So the hardware path uses
//! Δ = 1 / `watchdog_hz`
//! ([`BarrierFilter::with_command_hold`]). (Δ = 0.1 s, τ = 30 ms, a = 4 rad/s², s = 0.5
//! rad/s: α ≤ 1.9/s, 1.9 cm/s at 1 cm above the margin; on hardware, Δ = 0.2 s: α ≤ 1.3/s.)
//! `tests/barrier.rs` holds it against an arm with that lag and limit, at 35 Hz and with
//! every step as long as Δ; `tests/hardware_table.rs` on the fake controller with its state
//! stream stalled past the deadline and past the watchdog.
//!
//! The barriers, on what a real cell knows too (base frame {B}, z up, the table top at
//! z = 0):
//! - each fingertip corner's height above the table minus `fingertip_margin`, and each wrist
//!   joint frame's and the flange's minus `arm_margin` (∂h/∂θ: the z row of the point's
//!   position Jacobian);
//! - the tool origin inside the table's extent in x and y, and below the height limit, less
//!   `workspace_margin`;
//! - each joint inside its URDF limits less `safety.joint_margin_rad` (∂h/∂θ a unit row: with
//!   the velocity limits, an interval per joint).
//!
//! The problem is a QP in six variables. When θ̇ already satisfies every constraint it passes
//! unchanged; when one constraint (or only the joint intervals) is violated, the projection
//! has a closed form and is used when it satisfies the rest; otherwise the QP is solved
//! exactly with Clarabel. Should the constraints be jointly infeasible (the arm already
//! inside a margin with too little speed left), the right-hand sides are relaxed to
//! "go no further in", which θ̇ = 0 always satisfies.
//!
//! What it does not know: the cubes, people, anything not in the URDF and the world config.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
};
use nalgebra::{Vector3, Vector6};
use serde::Serialize;

use super::config::ServoConfig;
use super::grasp::GripperGeometry;
use crate::robot::{Chain, JointAngles, RobotModel};
use crate::scene::WorldConfig;
use crate::Result;

/// What a barrier keeps the arm from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BarrierKind {
    /// A fingertip corner above the table top.
    Fingertip,
    /// A wrist joint frame or the flange above the table top.
    Wrist,
    /// The tool origin inside the table's extent.
    Workspace,
    /// The tool origin below the height limit.
    Height,
    /// A joint inside its limits.
    Joint,
}

/// How the filtered θ̇ was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FilterMethod {
    /// The command satisfied every constraint.
    Unchanged,
    /// The projection onto one violated constraint (or the joint intervals).
    ClosedForm,
    /// The QP, solved by Clarabel.
    Qp,
    /// The QP with the right-hand sides relaxed to "no further in" (the strict one was
    /// infeasible).
    Relaxed,
    /// Even that failed: θ̇ = 0.
    Stop,
}

/// One step's filtering.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Filtered {
    pub theta_dot: Vector6<f64>,
    pub method: FilterMethod,
    /// ‖θ̇* − θ̇‖ (rad/s).
    pub change: f64,
    /// The barrier with the least room among those the result holds at their bound.
    pub binding: Option<BarrierKind>,
    /// The smallest barrier value h_k(θ) of the table barriers (m): how far the lowest
    /// fingertip or wrist point is above its margin.
    pub table_clearance: f64,
}

/// How the arm moves when a command is filtered.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    /// The measured joint velocity (rad/s).
    pub measured: Vector6<f64>,
    /// With an acceleration limit: the previous command (rad/s) and the most any joint's
    /// command may change from it this step (rad/s, `max_acceleration` × the step).
    pub reach: Option<(Vector6<f64>, f64)>,
}

impl Motion {
    /// At rest, without an acceleration limit.
    pub fn at_rest() -> Self {
        Motion {
            measured: Vector6::zeros(),
            reach: None,
        }
    }
}

/// One linear constraint a · θ̇ ≥ b of barrier value h.
#[derive(Debug, Clone, Copy)]
struct Row {
    kind: BarrierKind,
    a: Vector6<f64>,
    b: f64,
    h: f64,
}

/// The filter for one arm, world and config.
#[derive(Debug, Clone)]
pub struct BarrierFilter {
    chain: Chain,
    geometry: GripperGeometry,
    table_x: [f64; 2],
    table_y: [f64; 2],
    max_tool_height: f64,
    joint_margin: f64,
    /// Δ, the longest a command acts (s; `safety.deadline_s`, or the watchdog period on
    /// hardware), and a (`safety.max_acceleration`) of the braking room.
    command_hold_s: f64,
    max_acceleration: f64,
    cfg: super::config::BarrierConfig,
}

/// Slack for "satisfied" (rad/s · the row's scale).
const TOL: f64 = 1e-9;

impl BarrierFilter {
    pub fn new(model: &RobotModel, world: &WorldConfig, cfg: &ServoConfig) -> Result<Self> {
        Ok(BarrierFilter {
            chain: model.chain.clone(),
            geometry: GripperGeometry::from_model(model)?,
            table_x: world.table_x,
            table_y: world.table_y,
            max_tool_height: cfg.termination.max_tool_height,
            joint_margin: cfg.safety.joint_margin_rad,
            command_hold_s: cfg.safety.deadline_s,
            max_acceleration: cfg.safety.max_acceleration,
            cfg: cfg.barrier.clone(),
        })
    }

    /// The filter for commands that may act for up to `hold_s` (s) before the arm is
    /// stopped, instead of `safety.deadline_s`: the hardware path gives the controller
    /// watchdog's period (see the module docs). A hold shorter than the deadline is refused
    /// (the deadline is always allowed).
    pub fn with_command_hold(mut self, hold_s: f64) -> Self {
        self.command_hold_s = self.command_hold_s.max(hold_s);
        self
    }

    /// Δ: how long a command may act before the arm is stopped (s).
    pub fn command_hold_s(&self) -> f64 {
        self.command_hold_s
    }

    /// Whether the filter acts (`barrier.enabled`).
    pub fn enabled(&self) -> bool {
        self.cfg.enabled
    }

    /// α of the table barriers at joint speed `speed` (rad/s, ‖θ̇‖∞): `alpha_table`, or less
    /// where the arm needs longer to stop (see the module docs).
    pub fn table_alpha(&self, speed: f64) -> f64 {
        let delay = self.command_hold_s
            + self.cfg.actuation_lag_s
            + speed.max(0.0) / (2.0 * self.max_acceleration);
        self.cfg
            .alpha_table
            .min(1.0 / (std::f64::consts::E * delay))
    }

    /// The barrier values h_k(θ) (m or rad; ≥ 0 where θ is safe), with their kinds.
    pub fn values(&self, theta: &JointAngles, opening: f64) -> Vec<(BarrierKind, f64)> {
        let (rows, _, _) = self.constraints(
            theta,
            opening,
            &Vector6::repeat(f64::INFINITY),
            self.cfg.alpha_table,
        );
        let mut v: Vec<(BarrierKind, f64)> = rows.iter().map(|r| (r.kind, r.h)).collect();
        for (k, j) in self.chain.joints.iter().enumerate() {
            let m = self.joint_margin;
            v.push((
                BarrierKind::Joint,
                (theta[k] - j.lower - m).min(j.upper - m - theta[k]),
            ));
        }
        v
    }

    /// The halfspace rows and the per-joint interval [lo, hi] (velocity limits ∩ joint
    /// barriers) at θ with per-finger opening `opening` (m); the table barriers at
    /// `alpha_table` (1/s).
    fn constraints(
        &self,
        theta: &JointAngles,
        opening: f64,
        speed_limits: &Vector6<f64>,
        alpha_table: f64,
    ) -> (Vec<Row>, Vector6<f64>, Vector6<f64>) {
        let c = &self.cfg;
        let frames = self.chain.forward_kinematics(theta);
        let tool = frames.tool_in_base;
        let mut rows = Vec::with_capacity(16);
        let mut above = |kind, frame: usize, p: Vector3<f64>, margin: f64| {
            let jz = self
                .chain
                .point_jacobian_at(&frames, frame, &p)
                .row(2)
                .transpose();
            let h = p.z - margin;
            rows.push(Row {
                kind,
                a: jz,
                b: -alpha_table * h,
                h,
            });
        };
        let inner = opening + self.geometry.inner_offset;
        for p in self.geometry.fingertip_points(inner) {
            above(
                BarrierKind::Fingertip,
                6,
                (tool * p).coords,
                c.fingertip_margin,
            );
        }
        for k in 4..=6 {
            let p = frames.joints_in_base[k - 1].translation.vector;
            above(BarrierKind::Wrist, k, p, c.arm_margin);
        }
        above(
            BarrierKind::Wrist,
            6,
            frames.flange_in_base.translation.vector,
            c.arm_margin,
        );
        // The tool origin: x, y within the table's extent, z below the height limit.
        let p = tool.translation.vector;
        let j = self.chain.point_jacobian_at(&frames, 6, &p);
        let m = c.workspace_margin;
        let mut inside = |kind, a: Vector6<f64>, h: f64| {
            rows.push(Row {
                kind,
                a,
                b: -c.alpha_workspace * h,
                h,
            })
        };
        let (jx, jy, jz) = (
            j.row(0).transpose(),
            j.row(1).transpose(),
            j.row(2).transpose(),
        );
        inside(BarrierKind::Workspace, jx, p.x - self.table_x[0] - m);
        inside(BarrierKind::Workspace, -jx, self.table_x[1] - m - p.x);
        inside(BarrierKind::Workspace, jy, p.y - self.table_y[0] - m);
        inside(BarrierKind::Workspace, -jy, self.table_y[1] - m - p.y);
        inside(BarrierKind::Height, -jz, self.max_tool_height - m - p.z);
        // Joints: θ̇_k ≥ −α (θ_k − lower − m) and θ̇_k ≤ α (upper − m − θ_k), within ±limit.
        let mut lo = Vector6::zeros();
        let mut hi = Vector6::zeros();
        for (k, jt) in self.chain.joints.iter().enumerate() {
            let l = speed_limits[k];
            let down = -c.alpha_joint * (theta[k] - jt.lower - self.joint_margin);
            let up = c.alpha_joint * (jt.upper - self.joint_margin - theta[k]);
            lo[k] = down.max(-l).min(l);
            hi[k] = up.min(l).max(lo[k]);
        }
        (rows, lo, hi)
    }

    /// The nearest θ̇ to `wanted` that satisfies every barrier at θ (see the module docs),
    /// with the arm as `motion` says (its speed sets the braking room; with an acceleration
    /// limit, each joint's θ̇ stays within reach of the previous command);
    /// `speed_limits` (rad/s, per joint) bound it too. With `barrier.enabled = false`,
    /// `wanted` is returned unchanged (the values are still measured).
    pub fn filter(
        &self,
        theta: &JointAngles,
        opening: f64,
        wanted: &Vector6<f64>,
        motion: &Motion,
        speed_limits: &Vector6<f64>,
    ) -> Filtered {
        let mut speed = wanted.amax().max(motion.measured.amax());
        if let Some((previous, _)) = motion.reach {
            speed = speed.max(previous.amax());
        }
        let alpha = self.table_alpha(speed);
        let (rows, mut lo, mut hi) = self.constraints(theta, opening, speed_limits, alpha);
        if let Some((previous, step)) = motion.reach {
            // Within reach of the previous command; where a joint barrier asks for more
            // than the arm can do in one step, the reach wins (the barrier's room is for it).
            for k in 0..6 {
                lo[k] = lo[k].max(previous[k] - step).min(previous[k] + step);
                hi[k] = hi[k].min(previous[k] + step).max(lo[k]);
            }
        }
        let table_clearance = rows
            .iter()
            .filter(|r| matches!(r.kind, BarrierKind::Fingertip | BarrierKind::Wrist))
            .map(|r| r.h)
            .fold(f64::INFINITY, f64::min);
        let done = |x: Vector6<f64>, method| Filtered {
            theta_dot: x,
            method,
            change: (x - wanted).norm(),
            binding: binding(&rows, &lo, &hi, &x, speed_limits),
            table_clearance,
        };
        if !self.cfg.enabled || feasible(&rows, &lo, &hi, wanted) {
            return Filtered {
                theta_dot: *wanted,
                method: FilterMethod::Unchanged,
                change: 0.0,
                binding: None,
                table_clearance,
            };
        }
        // Closed forms: the joint intervals alone (a clamp), or one violated halfspace.
        let clamped = wanted.zip_zip_map(&lo, &hi, |w, l, h| w.clamp(l, h));
        let violated: Vec<&Row> = rows
            .iter()
            .filter(|r| r.a.dot(wanted) < r.b - TOL)
            .collect();
        let candidate = match violated.as_slice() {
            [] => Some(clamped),
            [r] if clamped == *wanted && r.a.norm_squared() > 1e-12 => {
                Some(wanted + r.a * ((r.b - r.a.dot(wanted)) / r.a.norm_squared()))
            }
            _ => None,
        };
        if let Some(x) = candidate.filter(|x| feasible(&rows, &lo, &hi, x)) {
            return done(x, FilterMethod::ClosedForm);
        }
        let all = with_intervals(&rows, &lo, &hi);
        if let Some(x) = solve_working_set(&all, wanted, false) {
            return done(x, FilterMethod::Qp);
        }
        if let Some(x) = solve_working_set(&all, wanted, true) {
            return done(x, FilterMethod::Relaxed);
        }
        done(Vector6::zeros(), FilterMethod::Stop)
    }
}

fn feasible(rows: &[Row], lo: &Vector6<f64>, hi: &Vector6<f64>, x: &Vector6<f64>) -> bool {
    (0..6).all(|k| x[k] >= lo[k] - TOL && x[k] <= hi[k] + TOL)
        && rows.iter().all(|r| r.a.dot(x) >= r.b - TOL)
}

/// The barrier the result holds at its bound with the least room h (halfspaces), or a
/// joint whose interval (tighter than its speed limit) binds.
fn binding(
    rows: &[Row],
    lo: &Vector6<f64>,
    hi: &Vector6<f64>,
    x: &Vector6<f64>,
    speed_limits: &Vector6<f64>,
) -> Option<BarrierKind> {
    let tight = 1e-6;
    let row = rows
        .iter()
        .filter(|r| r.a.dot(x) <= r.b + tight * (1.0 + r.b.abs()))
        .min_by(|a, b| a.h.total_cmp(&b.h));
    if let Some(r) = row {
        return Some(r.kind);
    }
    let joint_binds = (0..6).any(|k| {
        let at_lo = (x[k] - lo[k]).abs() < tight && lo[k] > -speed_limits[k];
        let at_hi = (x[k] - hi[k]).abs() < tight && hi[k] < speed_limits[k];
        at_lo || at_hi
    });
    joint_binds.then_some(BarrierKind::Joint)
}

/// The halfspaces plus the joint intervals as rows (x_k ≥ lo_k, −x_k ≥ −hi_k).
fn with_intervals(rows: &[Row], lo: &Vector6<f64>, hi: &Vector6<f64>) -> Vec<Row> {
    let mut all = rows.to_vec();
    for k in 0..6 {
        let e = Vector6::from_fn(|i, _| if i == k { 1.0 } else { 0.0 });
        all.push(Row {
            kind: BarrierKind::Joint,
            a: e,
            b: lo[k],
            h: f64::INFINITY,
        });
        all.push(Row {
            kind: BarrierKind::Joint,
            a: -e,
            b: -hi[k],
            h: f64::INFINITY,
        });
    }
    all
}

/// min ½‖x − u‖² s.t. a_k · x ≥ b_k for every row, solved on a working set: the rows `u`
/// violates first, then each row a solution violates is added and the QP solved again. A
/// solution of a subset that satisfies every row is the solution of the whole problem (its
/// feasible set is smaller and contains the point); the full set is the last resort.
/// `relaxed` replaces each b_k by min(b_k, 0), so x = 0 is feasible.
fn solve_working_set(all: &[Row], u: &Vector6<f64>, relaxed: bool) -> Option<Vector6<f64>> {
    let rows: Vec<Row> = all
        .iter()
        .map(|r| Row {
            b: if relaxed { r.b.min(0.0) } else { r.b },
            ..*r
        })
        .collect();
    let mut set: Vec<usize> = (0..rows.len())
        .filter(|&k| rows[k].a.dot(u) < rows[k].b - TOL)
        .collect();
    for _ in 0..4 {
        let chosen: Vec<Row> = set.iter().map(|&k| rows[k]).collect();
        let x = solve_qp(&chosen, u)?;
        let missing: Vec<usize> = (0..rows.len())
            .filter(|&k| !set.contains(&k) && rows[k].a.dot(&x) < rows[k].b - TOL)
            .collect();
        if missing.is_empty() {
            return Some(x);
        }
        set.extend(missing);
    }
    solve_qp(&rows, u)
}

/// min ½‖x − u‖² s.t. a_k · x ≥ b_k, by Clarabel.
fn solve_qp(rows: &[Row], u: &Vector6<f64>) -> Option<Vector6<f64>> {
    let m = rows.len();
    // Clarabel's form: A x + s = b, s ≥ 0, i.e. A x ≤ b: rows −a_k, right-hand sides −b_k.
    let nz: Vec<f64> = (0..6)
        .flat_map(|col| rows.iter().map(move |r| -r.a[col]))
        .collect();
    let rhs: Vec<f64> = rows.iter().map(|r| -r.b).collect();
    let a = CscMatrix::new(
        m,
        6,
        (0..=6).map(|c| c * m).collect(),
        (0..6).flat_map(|_| 0..m).collect(),
        nz,
    );
    let p = CscMatrix::identity(6);
    let q: Vec<f64> = u.iter().map(|v| -v).collect();
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        // P = I and rows of unit-scale Jacobians: already well scaled.
        .equilibrate_enable(false)
        .build()
        .ok()?;
    let cones = [NonnegativeConeT(m)];
    let mut solver = DefaultSolver::new(&p, &q, &a, &rhs, &cones, settings).ok()?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            let x = Vector6::from_column_slice(&solver.solution.x);
            x.iter().all(|v| v.is_finite()).then_some(x)
        }
        _ => None,
    }
}
