//! Retreat and retry: a global stage that has made no progress for `hotswap.retreat_s` takes
//! the tool back to where the home configuration holds it and starts the reach again
//! (docs/servo.md "Retreat and retry"). On by default since probe 29at (`retreat_s = 4`;
//! 0 turns it off).
//!
//! Why: on the validation seeds the one failure that recurs in both lightings is the global
//! network's stall with the tool pressed on the table 10–30 cm beyond the cube (the safety
//! filter holding it there, V̂ flat near 1 while the true V_η is ≈ 0.6; probes 29aj, 29ak
//! found neither on-policy data nor data drawn there moves it). From home the same networks
//! grasp each of those scenes in 4–6 s.
//!
//! The retreat is not the cLf's descent and reads no network: a joint-space move,
//! θ̇ = k (θ_home − θ), as a UR user's `movej` home, through the same speed clamp,
//! acceleration clamp and safety filter as every command (so the fingertips stay above the
//! table, the tool inside its extent and under the height limit). The tool may leave the
//! camera's view on the way (from a stretched arm the move swings it up): the check that ends
//! a run there is one of observability, not of safety, so it is suspended while the retreat
//! runs and holds again when it ends. A move of the tool alone to its home pose (resolved
//! rate) stays in view but leaves the arm on another branch than home's, and from there the
//! global network stalls again (tried on the four stalls of validation seed 9, 2026-12-25).
//! It ends within `RETREAT_TOLERANCE_RAD` of home on every joint or after `RETREAT_MAX_S`;
//! then the monitors and the hot swap start afresh.

use nalgebra::Vector6;

use super::config::HotSwapConfig;
use crate::robot::JointAngles;

/// Joint-space gain of the retreat (1/s): θ̇ = k (θ_home − θ), before the speed clamp.
pub const RETREAT_GAIN: f64 = 2.0;
/// The retreat ends when every joint is this close to home (rad) …
pub const RETREAT_TOLERANCE_RAD: f64 = 0.02;
/// … or after this long (s), wherever the arm is (the safety filter may hold it short).
pub const RETREAT_MAX_S: f64 = 6.0;

/// The retreat's state over an episode.
#[derive(Debug, Clone)]
pub struct Retreat {
    /// [`HotSwapConfig::retreat_s`]; 0: off.
    after_s: f64,
    /// Retreats left in this episode.
    left: usize,
    /// When the current retreat began (s), while one is under way.
    since: Option<f64>,
}

impl Retreat {
    pub fn new(cfg: &HotSwapConfig) -> Self {
        Retreat {
            after_s: cfg.retreat_s,
            left: cfg.retreats,
            since: None,
        }
    }

    /// Whether a retreat is under way.
    pub fn active(&self) -> bool {
        self.since.is_some()
    }

    /// After a step under the global network at `t`, `stalled_for` (s) since its V̂ last made
    /// progress ([`super::HotSwap::global_stalled_for`]): `true` when a retreat begins now.
    pub fn begin(&mut self, t: f64, stalled_for: f64) -> bool {
        if !self.can_begin() || stalled_for < self.after_s {
            return false;
        }
        self.left -= 1;
        self.since = Some(t);
        true
    }

    /// Whether a retreat could begin now, whatever the stall: retreats are on, one is left and
    /// none is under way.
    pub fn can_begin(&self) -> bool {
        self.after_s > 0.0 && self.left > 0 && !self.active()
    }

    /// At `t`, whatever the stall: `true` when a retreat begins now ([`Self::can_begin`]).
    /// The convergence check's refusal asks for it.
    pub fn begin_now(&mut self, t: f64) -> bool {
        self.begin(t, f64::INFINITY)
    }

    /// The retreat's joint velocity at `t` from `theta` (rad/s, before the clamps and the
    /// safety filter), or `None` when it has ended (home reached, or `RETREAT_MAX_S` passed;
    /// also when none is under way).
    pub fn velocity(&mut self, t: f64, theta: &JointAngles) -> Option<Vector6<f64>> {
        let since = self.since?;
        let error = JointAngles::from(crate::HOME_THETA) - theta;
        if error.amax() < RETREAT_TOLERANCE_RAD || t - since >= RETREAT_MAX_S {
            self.since = None;
            return None;
        }
        Some(error * RETREAT_GAIN)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(retreat_s: f64, retreats: usize) -> HotSwapConfig {
        HotSwapConfig {
            retreat_s,
            retreats,
            ..Default::default()
        }
    }

    #[test]
    fn on_by_default_after_four_seconds_and_off_at_zero() {
        let mut r = Retreat::new(&HotSwapConfig::default());
        assert!(!r.begin(10.0, 3.99));
        assert!(r.begin(10.0, 4.0));
        let mut r = Retreat::new(&config(0.0, 3));
        assert!(!r.begin(10.0, 100.0));
    }

    #[test]
    fn begins_after_the_stall_time_and_at_most_as_often_as_allowed() {
        let mut r = Retreat::new(&config(4.0, 1));
        assert!(!r.begin(3.0, 3.99));
        assert!(r.begin(4.0, 4.0));
        assert!(r.active());
        assert!(!r.begin(4.1, 5.0), "not while one is under way");
        let home = JointAngles::from(crate::HOME_THETA);
        assert_eq!(r.velocity(4.2, &home), None, "at home it ends at once");
        assert!(!r.active());
        assert!(!r.begin(20.0, 30.0), "one retreat allowed, one spent");
    }

    #[test]
    fn moves_each_joint_toward_home_and_ends_on_arrival_or_time() {
        let mut r = Retreat::new(&config(1.0, 2));
        let home = JointAngles::from(crate::HOME_THETA);
        let away = home + Vector6::new(0.5, -0.3, 0.2, 0.0, 0.01, -1.0);
        assert!(r.begin(0.0, 1.0));
        let v = r.velocity(0.1, &away).expect("under way");
        assert!((v - (home - away) * RETREAT_GAIN).norm() < 1e-12);
        // Within the tolerance on every joint: ended.
        let near = home + Vector6::repeat(0.9 * RETREAT_TOLERANCE_RAD);
        assert_eq!(r.velocity(0.2, &near), None);
        // A second one that never arrives ends at the time limit.
        assert!(r.begin(10.0, 1.0));
        assert!(r.velocity(10.0 + RETREAT_MAX_S - 1e-9, &away).is_some());
        assert_eq!(r.velocity(10.0 + RETREAT_MAX_S, &away), None);
    }
}
