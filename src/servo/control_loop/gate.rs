//! The convergence check (`hotswap.converge_check`, docs/servo.md "The convergence check").
//!
//! After the hand-over the local network alone drives, and its view holds whatever lies near
//! the tool: on the validation seeds a night-lit box beside the goal cube draws it there and
//! the episode grasps the box (probes 29aw, 29ax). The global network sees the whole table;
//! section III-D's rule hands control back to it when the local V̂ rises above ζ + ρ. The check
//! asks the global network, once, on the frame after the local network converges, whether its
//! V̂ is at or below that same ζ + ρ: a convergence it puts above is refused, and the arm
//! retreats home and reaches again while a retreat is left (`super::super::retreat`); with
//! none left, "refuse" ends the run in a safe stop and "retry" lets the convergence stand.
//! Nothing is grasped on a refusal.
//!
//! The global pass runs on the step after the convergence (the global network does not run
//! while the local one drives), so a convergence is decided one step late; the local network
//! drives that step as any other. With the check off no pass runs and nothing changes.

use super::{Ending, Estimates, Run};
use crate::servo::config::ConvergeCheck;
use crate::servo::hotswap::Network;
use crate::servo::record::{ConvergeCheckRecord, Observer, Outcome};

/// The check's state over a run.
#[derive(Default)]
pub(super) struct Gate {
    /// A convergence waiting for the global network's V̂ on the next step.
    pending: Option<Ending>,
    pub records: Vec<ConvergeCheckRecord>,
}

impl Gate {
    /// The next step must run the global network: a convergence waits for it.
    pub fn wants_global(&self) -> bool {
        self.pending.is_some()
    }
}

impl Run<'_, '_> {
    /// After the monitors, with their `ending`: a convergence under the local network waits
    /// for the global network's V̂ (decided now when it ran this step, else on the next one),
    /// and the one held from the previous step is decided on this step's global V̂.
    pub(super) fn gate(
        &mut self,
        t: f64,
        ending: Option<Ending>,
        est: &Estimates,
        observer: &mut dyn Observer,
    ) -> Option<Ending> {
        let global = est.global.map(|g| g.value);
        let on_converge = self.spec.actuation.on_converge;
        let ending = match ending {
            // A divergence ends the run whatever convergence was held.
            Some(other) if other.outcome != on_converge => {
                self.gate.pending = None;
                return Some(other);
            }
            converged => converged,
        };
        if let Some(held) = self.gate.pending.take() {
            let value = global.expect("a held convergence runs the global network");
            return self.decide(t, held, value, observer);
        }
        let ending = ending?;
        let mode = self.spec.config.hotswap.converge_check;
        if mode == ConvergeCheck::Off || self.swap.active() != Network::Local {
            return Some(ending);
        }
        match global {
            Some(value) => self.decide(t, ending, value, observer),
            None => {
                self.gate.pending = Some(ending);
                None
            }
        }
    }

    /// The convergence `held`, against the global network's V̂ `value` at `t`.
    fn decide(
        &mut self,
        t: f64,
        held: Ending,
        value: f64,
        observer: &mut dyn Observer,
    ) -> Option<Ending> {
        let threshold = self.swap.zeta + self.swap.rho;
        let above = value.is_nan() || value > threshold;
        let refused = match self.spec.config.hotswap.converge_check {
            ConvergeCheck::Refuse => above,
            // A second reach only: with no retreat left the convergence stands.
            ConvergeCheck::Retry => above && self.retreat.can_begin(),
            ConvergeCheck::Off | ConvergeCheck::Record => false,
        };
        self.gate.records.push(ConvergeCheckRecord {
            t,
            value_global: value,
            threshold,
            refused,
        });
        if !refused {
            return Some(held);
        }
        let why = format!(
            "convergence refused: the global network's V̂ = {value:.4} > ζ + ρ = {threshold:.4} (it does not see the goal under the tool)"
        );
        if self.retreat.begin_now(t) {
            observer.note(
                t,
                &format!("{why}; retreat: back to the home configuration, then the reach again"),
            );
            return None;
        }
        Some(Ending::new(
            Outcome::Stopped,
            format!("safe stop: {why}, and no retreat is left"),
        ))
    }
}
