//! The hardware's actuation limits, applied by the one servo loop on the hardware backend:
//! the acceleration clamp on the commanded θ̇ and the joint-limit look-ahead.

use nalgebra::Vector6;

use super::config::ServoConfig;
use crate::robot::{JointAngles, RobotModel};

/// The speed limits of the command `theta_dot` (rad/s), as the servo loop applies them: the
/// speed clamp to `speed_limits`, then, with `control.stopping`, the stopping-distance limit on
/// the driving estimate's V and ∂V, reacting after `control.reaction_s` plus the step `dt` (s)
/// and slowing at `safety.max_acceleration`. Both keep the direction.
pub fn limit_speed(
    theta_dot: &Vector6<f64>,
    speed_limits: &Vector6<f64>,
    value: f64,
    gradient: &Vector6<f64>,
    cfg: &ServoConfig,
    dt: f64,
) -> Vector6<f64> {
    let wanted = crate::clf::limit_velocity(theta_dot, speed_limits);
    if !cfg.control.stopping {
        return wanted;
    }
    let reaction = cfg.control.reaction_s + dt;
    crate::clf::limit_stopping(
        &wanted,
        value,
        gradient,
        cfg.safety.max_acceleration,
        reaction,
    )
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
pub(super) fn joint_limit_ahead(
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
