//! The episode's record and the cLf monitors over it, shared by the simulated and the
//! hardware loop: "no progress" (V̂ falling less than eq. (3) predicts), divergence (V̂
//! rising over every window) and convergence (V̂ below the threshold with the tool settled, or
//! the loop at rest under the local network).

use super::config::ServoConfig;
use super::hotswap::Network;
use super::record::{Observer, TraceRow};
use crate::se3::Pose;

/// The trace so far and the monitors' state.
pub(super) struct Monitor<'a> {
    cfg: &'a ServoConfig,
    pub rows: Vec<TraceRow>,
    tools: Vec<Pose>,
    rising_since: Option<f64>,
    was_stalled: bool,
    /// Time flagged "no progress" (s).
    pub no_progress_s: f64,
    /// Of it, the time since the local network last took over (0 while the global one acts).
    local_no_progress_s: f64,
    /// The windows look at rows from this one on ([`Self::restart`]).
    start: usize,
}

/// How an episode converged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Convergence {
    /// V̂ below `termination.converge_value` with the tool settled.
    Settled,
    /// Under the local network, "no progress" for `termination.rest_converge_s` since the
    /// hand-over: the loop has come to rest where the learned cLf can take it no further.
    AtRest { no_progress_s: f64 },
}

impl<'a> Monitor<'a> {
    pub fn new(cfg: &'a ServoConfig) -> Self {
        Monitor {
            cfg,
            rows: Vec::new(),
            tools: Vec::new(),
            rising_since: None,
            was_stalled: false,
            no_progress_s: 0.0,
            local_no_progress_s: 0.0,
            start: 0,
        }
    }

    /// The reach starts again (after a retreat): the progress, divergence and settle windows
    /// look only at the rows from the next one on.
    pub fn restart(&mut self) {
        self.start = self.rows.len();
        self.rising_since = None;
        self.was_stalled = false;
        self.local_no_progress_s = 0.0;
    }

    /// Whether V̂ is short of the progress eq. (3) predicts at `t`; notes the moment it
    /// becomes so and counts `dt` of stalled time (apart for the `active` local network).
    pub fn stalled(
        &mut self,
        value_hat: f64,
        t: f64,
        dt: f64,
        active: Network,
        observer: &mut dyn Observer,
    ) -> bool {
        let stalled = no_progress(&self.rows[self.start..], value_hat, t, self.cfg);
        if stalled && !self.was_stalled {
            observer.note(t, "no progress: V̂ is not decreasing as eq. (3) predicts");
        }
        self.was_stalled = stalled;
        if stalled {
            self.no_progress_s += dt;
        }
        match active {
            Network::Global => self.local_no_progress_s = 0.0,
            Network::Local if stalled => self.local_no_progress_s += dt,
            Network::Local => {}
        }
        stalled
    }

    /// Records a step (reported to the observer) and the tool pose it ended at.
    pub fn push(&mut self, row: TraceRow, tool: Pose, observer: &mut dyn Observer) {
        observer.step(&row);
        self.rows.push(row);
        self.tools.push(tool);
    }

    /// After [`Self::push`]: why the episode diverged, if V̂ has risen long enough.
    pub fn diverged(&mut self, value_hat: f64, t: f64) -> Option<String> {
        rising(
            &self.rows[self.start..],
            value_hat,
            t,
            &self.cfg.termination,
            &mut self.rising_since,
        )
    }

    /// After [`Self::push`]: V̂ below the convergence threshold with the tool settled, or the
    /// local network without progress for `termination.rest_converge_s` (when above 0).
    pub fn converged(&self, value_hat: f64, t: f64) -> Option<Convergence> {
        let term = &self.cfg.termination;
        let (rows, tools) = (&self.rows[self.start..], &self.tools[self.start..]);
        if value_hat < term.converge_value && settled(rows, tools, t, self.cfg) {
            return Some(Convergence::Settled);
        }
        (term.rest_converge_s > 0.0 && self.local_no_progress_s >= term.rest_converge_s).then_some(
            Convergence::AtRest {
                no_progress_s: self.local_no_progress_s,
            },
        )
    }
}

/// Index of the last row at or before `t0`, if any row is that old.
fn window_start(rows: &[TraceRow], t0: f64) -> Option<usize> {
    let n = rows.partition_point(|r| r.t <= t0);
    n.checked_sub(1)
}

/// The tool stayed within `settle_mm` / `settle_deg` of its current pose over `settle_s`.
fn settled(rows: &[TraceRow], tools: &[Pose], t: f64, cfg: &ServoConfig) -> bool {
    let term = &cfg.termination;
    let Some(k) = window_start(rows, t - term.settle_s) else {
        return false;
    };
    let now = tools.last().expect("a row was pushed");
    let (mm, deg) = tool_excursion(&tools[k..], now);
    mm <= term.settle_mm && deg <= term.settle_deg
}

/// The settle test's statistic: the largest distance (mm) and rotation (°) of `poses` from
/// `now` (the calibration measures the same, [`crate::eval::window_excursions`]).
pub fn tool_excursion<'a>(poses: impl IntoIterator<Item = &'a Pose>, now: &Pose) -> (f64, f64) {
    poses.into_iter().fold((0.0f64, 0.0f64), |(mm, deg), p| {
        let d = p.inv_mul(now);
        (
            mm.max(d.translation.vector.norm() * 1e3),
            deg.max(crate::se3::rotation_angle(&d.rotation).to_degrees()),
        )
    })
}

/// The cLf as a progress measure: over the last `monitor.window_s`, V̂ fell by less than
/// `min_fraction` of the decrease eq. (3) predicts, or (above convergence) by less than
/// `stall_fraction` of itself.
fn no_progress(rows: &[TraceRow], value_hat: f64, t: f64, cfg: &ServoConfig) -> bool {
    let m = &cfg.monitor;
    window_start(rows, t - m.window_s).is_some_and(|k| {
        let predicted: f64 = rows[k..].iter().map(|r| r.predicted_dv).sum();
        let achieved = rows[k].value_hat - value_hat;
        let short_of_prediction =
            -predicted > m.min_predicted && achieved < m.min_fraction * -predicted;
        let stuck = value_hat > cfg.termination.converge_value
            && achieved < m.stall_fraction * rows[k].value_hat;
        short_of_prediction || stuck
    })
}

/// Divergence: V̂ rose over every `diverge_window_s` window for `diverge_time_s` on end.
/// `rising_since` carries the start of the current rise between steps.
fn rising(
    rows: &[TraceRow],
    value_hat: f64,
    t: f64,
    term: &super::config::TerminationConfig,
    rising_since: &mut Option<f64>,
) -> Option<String> {
    let k = window_start(rows, t - term.diverge_window_s)?;
    let v0 = rows[k].value_hat;
    if value_hat - v0 > term.diverge_margin + term.diverge_relative * v0 {
        let since = *rising_since.get_or_insert(t);
        (t - since >= term.diverge_time_s)
            .then(|| format!("V̂ rose for {:.2} s (now {value_hat:.3})", t - since))
    } else {
        *rising_since = None;
        None
    }
}
