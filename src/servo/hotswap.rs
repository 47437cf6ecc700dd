//! The global → local hot swap of section III-D, with hysteresis and a blended hand-over.

use nalgebra::Vector6;
use serde::Serialize;

use super::config::HotSwapConfig;
use super::policy::{command, Observation, ServoPolicy};
use super::record::Observer;
use crate::estimator::Estimate;
use crate::Result;

/// Which network drives the arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Network {
    Global,
    Local,
}

/// A switch between networks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Switch {
    /// Simulated time (s).
    pub t: f64,
    pub to: Network,
    /// The V̂ that triggered it (the local network's on a stalled global one).
    pub value: f64,
    /// The global network had stalled ([`HotSwapConfig::stall_s`]).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub on_stall: bool,
    /// The global network took control back ([`HotSwapConfig::veto`]); `value` is its mean V̂.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub on_veto: bool,
}

/// What made a switch: section III-D's rule, a stalled global network, or the global veto.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Cause {
    Rule,
    Stall,
    Veto,
}

/// A stalled global network has not lowered its V̂ below this fraction of its lowest.
pub const STALL_PROGRESS: f64 = 0.95;

/// The switching rule. Start on the global network; switch to the local network when the
/// global V̂ < ζ; stay local while the local V̂ ≤ ζ + ρ, back to global above it (the paper's
/// small hysteresis ρ > 0, so noise in V̂ near ζ does not make the networks chatter).
#[derive(Debug, Clone)]
pub struct HotSwap {
    pub zeta: f64,
    pub rho: f64,
    /// Length of the blended hand-over (s).
    pub blend_s: f64,
    pub enabled: bool,
    /// [`HotSwapConfig::monitor_every`].
    pub monitor_every: usize,
    /// [`HotSwapConfig::stall_s`].
    pub stall_s: f64,
    /// [`HotSwapConfig::dwell_s`].
    pub dwell_s: f64,
    /// [`HotSwapConfig::veto`], [`HotSwapConfig::veto_s`].
    pub veto: f64,
    pub veto_s: f64,
    active: Network,
    last_switch: Option<Switch>,
    /// The global network's lowest V̂ since it took control, and when it last fell below
    /// [`STALL_PROGRESS`] of the one before (s).
    global_best: (f64, f64),
    /// When the driving global network's V̂ last fell below [`STALL_PROGRESS`] of its lowest
    /// (s; unlike `global_best.1` not moved by the stalled-global check).
    global_progress_t: f64,
    /// The global network's V̂ (t, value) while the local one drives, the last `veto_s`.
    veto_window: std::collections::VecDeque<(f64, f64)>,
}

impl HotSwap {
    pub fn new(cfg: &HotSwapConfig) -> Self {
        HotSwap {
            zeta: cfg.zeta,
            rho: cfg.rho,
            blend_s: cfg.blend_s,
            enabled: cfg.enabled,
            monitor_every: cfg.monitor_every,
            stall_s: cfg.stall_s,
            dwell_s: cfg.dwell_s,
            veto: cfg.veto,
            veto_s: cfg.veto_s,
            active: Network::Global,
            last_switch: None,
            global_best: (f64::INFINITY, 0.0),
            global_progress_t: 0.0,
            veto_window: Default::default(),
        }
    }

    /// Feeds the driving global network's V̂ at `t`: `true` when it has not fallen below
    /// [`STALL_PROGRESS`] of its lowest for `stall_s` (off at 0, and under the local network).
    pub fn global_stalled(&mut self, t: f64, value_global: f64) -> bool {
        if !self.enabled || self.stall_s <= 0.0 || self.active != Network::Global {
            return false;
        }
        let (best, since) = &mut self.global_best;
        if value_global < STALL_PROGRESS * *best {
            (*best, *since) = (value_global, t);
            self.global_progress_t = t;
            return false;
        }
        t - *since >= self.stall_s
    }

    /// How long (s) the driving global network's V̂ has gone at `t` without falling below
    /// [`STALL_PROGRESS`] of its lowest (0 under the local network, and with the stalled-global
    /// check off: `stall_s` = 0 feeds no values).
    pub fn global_stalled_for(&self, t: f64) -> f64 {
        if self.active != Network::Global || !self.enabled || self.stall_s <= 0.0 {
            return 0.0;
        }
        t - self.global_progress_t
    }

    /// The reach starts again at `t` (after a retreat): the global network drives, its
    /// progress measured afresh.
    pub fn restart(&mut self, t: f64) {
        self.active = Network::Global;
        self.global_best = (f64::INFINITY, t);
        self.global_progress_t = t;
        self.veto_window.clear();
    }

    /// On a stalled global network, the local network's V̂ at `t`: it takes over if that is
    /// below ζ (the calibration puts ζ below the local V̂ of a cube outside its crop);
    /// otherwise the global network keeps control and is asked again after `stall_s`.
    pub fn take_over_stalled(&mut self, t: f64, value_local: f64) -> Option<Switch> {
        if value_local >= self.zeta {
            self.global_best.1 = t;
            return None;
        }
        Some(self.switch_to(t, Network::Local, value_local, Cause::Stall))
    }

    /// Hands control to `to` at `t` and records the switch (`value`: the V̂ that caused it);
    /// the global network takes control with its progress measured afresh.
    fn switch_to(&mut self, t: f64, to: Network, value: f64, cause: Cause) -> Switch {
        self.active = to;
        if to == Network::Global {
            self.global_best = (f64::INFINITY, t);
            self.global_progress_t = t;
        }
        let s = Switch {
            t,
            to,
            value,
            on_stall: cause == Cause::Stall,
            on_veto: cause == Cause::Veto,
        };
        self.veto_window.clear();
        self.last_switch = Some(s);
        s
    }

    /// Feeds the global network's V̂ at `t` while the local one drives: the switch back to the
    /// global network when the mean of the values fed over the last `veto_s` is above `veto`
    /// and the local network has driven for at least `veto_s` (off at `veto` = 0, within the
    /// dwell time, and under the global network).
    pub fn global_veto(&mut self, t: f64, value_global: f64) -> Option<Switch> {
        if !self.enabled || self.veto <= 0.0 || self.active != Network::Local {
            return None;
        }
        let w = &mut self.veto_window;
        while w.front().is_some_and(|&(ts, _)| t - ts >= self.veto_s) {
            w.pop_front();
        }
        w.push_back((t, value_global));
        let mean = w.iter().map(|&(_, v)| v).sum::<f64>() / w.len() as f64;
        let since = self.last_switch.map_or(0.0, |s| s.t);
        if t - since < self.veto_s || self.dwelling(t) || mean <= self.veto {
            return None;
        }
        Some(self.switch_to(t, Network::Global, mean, Cause::Veto))
    }

    /// `t` is within `dwell_s` of the last switch.
    fn dwelling(&self, t: f64) -> bool {
        self.last_switch.is_some_and(|s| t - s.t < self.dwell_s)
    }

    /// The network in control.
    pub fn active(&self) -> Network {
        self.active
    }

    /// Feeds the active network's V̂ at time `t`; returns the switch it causes, if any. Within
    /// `dwell_s` of the last switch there is none, whatever V̂ says.
    pub fn update(&mut self, t: f64, value_active: f64) -> Option<Switch> {
        if !self.enabled || self.dwelling(t) {
            return None;
        }
        let to = match self.active {
            Network::Global if value_active < self.zeta => Network::Local,
            Network::Local if value_active > self.zeta + self.rho => Network::Global,
            _ => return None,
        };
        Some(self.switch_to(t, to, value_active, Cause::Rule))
    }

    /// During a hand-over, the network being left and the weight w ∈ (0, 1) of the new
    /// one's command: θ̇ = (1 − w) θ̇_old + w θ̇_new, w rising linearly over `blend_s`.
    /// `None` outside a hand-over.
    pub fn blend(&self, t: f64) -> Option<(Network, f64)> {
        let s = self.last_switch?;
        if self.blend_s <= 0.0 {
            return None;
        }
        let w = (t - s.t) / self.blend_s;
        if w >= 1.0 {
            return None;
        }
        let from = match s.to {
            Network::Global => Network::Local,
            Network::Local => Network::Global,
        };
        Some((from, w.max(0.0)))
    }
}

/// The estimates of one step (number `step`): (the active network's, the global's and the
/// local's if each ran). The global network runs while it drives or is being handed over
/// from, on the step the local one hands control back, and every `hotswap.monitor_every`
/// steps otherwise; the local one while it drives or is being handed over from. The switching
/// rule reads the driving network's V̂ only (and, with the veto on, the monitored global V̂),
/// so skipping the other network changes nothing the arm does.
pub(super) fn estimate_step(
    policy: &mut dyn ServoPolicy,
    swap: &mut HotSwap,
    (obs, step): (&Observation, usize),
    switches: &mut Vec<Switch>,
    observer: &mut dyn Observer,
) -> Result<(Estimate, Option<Estimate>, Option<Estimate>)> {
    let blending_from = swap.blend(obs.t).map(|(from, _)| from);
    let every = swap.monitor_every;
    let needs_global = swap.active() == Network::Global
        || blending_from == Some(Network::Global)
        || (every > 0 && step % every == 0);
    let needs_local = swap.active() == Network::Local || blending_from == Some(Network::Local);
    let mut global = if needs_global {
        Some(policy.estimate(Network::Global, obs)?)
    } else {
        None
    };
    let mut local = if needs_local {
        Some(policy.estimate(Network::Local, obs)?)
    } else {
        None
    };
    if let Some(g) = global.filter(|g| swap.global_stalled(obs.t, g.value)) {
        let l = match local {
            Some(l) => l,
            None => policy.estimate(Network::Local, obs)?,
        };
        local = Some(l);
        if let Some(s) = swap.take_over_stalled(obs.t, l.value) {
            observer.note(
                obs.t,
                &format!(
                    "hot swap to Local on a stalled global network (V̂ = {:.4}): local V̂ = {:.4} < ζ",
                    g.value, s.value
                ),
            );
            switches.push(s);
            policy.on_switch(s.to);
            local = Some(policy.estimate(Network::Local, obs)?);
        }
    }
    if let Some(s) = global.and_then(|g| swap.global_veto(obs.t, g.value)) {
        observer.note(
            obs.t,
            &format!(
                "hot swap to Global on its veto: global V̂ averaged {:.4} > {:.4} over {} s while the local network drove",
                s.value, swap.veto, swap.veto_s
            ),
        );
        switches.push(s);
        policy.on_switch(s.to);
    }
    let signal = match swap.active() {
        Network::Local => local.expect("the local network ran").value,
        Network::Global => global.expect("the global network ran").value,
    };
    if let Some(s) = swap.update(obs.t, signal) {
        observer.note(
            obs.t,
            &format!("hot swap to {:?} at V̂ = {:.4}", s.to, s.value),
        );
        switches.push(s);
        policy.on_switch(s.to);
        match s.to {
            Network::Local if local.is_none() => {
                local = Some(policy.estimate(Network::Local, obs)?)
            }
            Network::Global if global.is_none() => {
                global = Some(policy.estimate(Network::Global, obs)?)
            }
            _ => {}
        }
    }
    let active = match swap.active() {
        Network::Global => global.expect("the global network ran"),
        Network::Local => local.expect("the local network ran"),
    };
    Ok((active, global, local))
}

/// θ̇ = −μ∂V̂ (eq. 3) of the active network, blended linearly with the previous network's
/// during a hand-over (`blend` = (previous network, weight of the new one)).
pub(super) fn blended_command(
    blend: Option<(Network, f64)>,
    active: &Estimate,
    global: Option<Estimate>,
    local: Option<Estimate>,
) -> Vector6<f64> {
    let theta_dot = command(active);
    let old = blend.and_then(|(from, w)| match from {
        Network::Global => global.map(|g| (g, w)),
        Network::Local => local.map(|l| (l, w)),
    });
    match old {
        Some((old, w)) => (1.0 - w) * command(&old) + w * theta_dot,
        None => theta_dot,
    }
}
