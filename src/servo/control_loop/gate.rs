//! The convergence check (`hotswap.converge_check`, docs/servo.md "The convergence check").
//!
//! After the hand-over the local network alone drives, and its view holds whatever lies near
//! the tool: on the validation seeds a night-lit box beside the goal cube draws it there and
//! the episode grasps the box (probes 29aw, 29ax). The global network sees the whole table;
//! section III-D's rule hands control back to it when the local V̂ rises above ζ + ρ. The check
//! asks the global network, once, on the frame the local network converged on, whether its V̂
//! is at or below that same ζ + ρ: a convergence it puts above is refused, and the arm retreats
//! home and reaches again while a retreat is left (`super::super::retreat`); with none left,
//! "refuse" ends the run in a safe stop and "retry" lets the convergence stand. Nothing is
//! grasped on a refusal.
//!
//! The global pass runs on the converging step's own frame (the global network does not run
//! while the local one drives), after the step's command, as the monitors do: a convergence
//! the check accepts ends the run exactly where it ends without the check.

use super::{safe_stop, Ending, Estimates, Io, Run};
use crate::clf::Cube;
use crate::robot::JointAngles;
use crate::servo::config::ConvergeCheck;
use crate::servo::hotswap::Network;
use crate::servo::record::{ConvergeCheckRecord, Observer, Outcome};
use crate::Result;

impl Run<'_, '_> {
    /// After the monitors, with their `ending` for the step at `t` in `(θ, cubes)`: a
    /// convergence under the local network stands only if the global network's V̂ on the same
    /// frame (`est.sight`; run now unless it ran this step) is at or below ζ + ρ.
    pub(super) fn gate(
        &mut self,
        t: f64,
        ending: Option<Ending>,
        est: &Estimates,
        (theta, cubes): (&JointAngles, &[Cube]),
        io: &mut Io,
    ) -> Result<Option<Ending>> {
        let Some(ending) = ending else {
            return Ok(None);
        };
        let mode = self.spec.config.hotswap.converge_check;
        let converging = ending.outcome == self.spec.actuation.on_converge;
        if mode == ConvergeCheck::Off || !converging || self.swap.active() != Network::Local {
            return Ok(Some(ending));
        }
        let value = match est.global {
            Some(g) => g.value,
            None => {
                let obs = est.sight.observation(t, (theta, cubes), self.spec.opening);
                match io.policy.estimate(Network::Global, &obs) {
                    Ok(g) => g.value,
                    Err(e) => return safe_stop(e).map(Some),
                }
            }
        };
        Ok(self.decide(t, ending, value, io.observer))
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
        self.checks.push(ConvergeCheckRecord {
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
