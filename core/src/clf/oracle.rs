//! Closed-loop descent on the exact cLf (the "oracle"): integrates eq. (3) with the true goal
//! poses. It is the upper bound a learned cLf can reach and a check of the control law.

use nalgebra::Vector6;

use super::goals::Goal;
use super::lyapunov::{evaluate, limit_velocity, velocity_command, ClfParams};
use crate::robot::{Chain, JointAngles};

/// Integration settings for [`descend`].
#[derive(Debug, Clone, Copy)]
pub struct DescentOptions {
    /// Control period (s).
    pub dt: f64,
    /// Maximum number of steps.
    pub max_steps: usize,
    /// Stop when V falls below this.
    pub value_tolerance: f64,
    /// Scale θ̇ uniformly so no joint exceeds its URDF velocity limit (keeps the direction,
    /// so V still decreases).
    pub clamp_velocity: bool,
}

impl Default for DescentOptions {
    fn default() -> Self {
        DescentOptions {
            dt: 0.02,
            max_steps: 1500,
            value_tolerance: 1e-6,
            clamp_velocity: true,
        }
    }
}

/// One step of the descent.
#[derive(Debug, Clone, Copy)]
pub struct DescentStep {
    /// Simulated time (s).
    pub t: f64,
    pub theta: JointAngles,
    /// V and V_η at θ.
    pub value: f64,
    pub value_weighted: f64,
    pub goal: usize,
    /// The commanded θ̇ (rad/s) after clamping.
    pub theta_dot: Vector6<f64>,
}

/// Integrates θ̇ = −μ ∂^M V (eq. 3) with explicit Euler steps from `theta0`; returns the
/// trajectory including the final state. Empty when there are no goals.
pub fn descend(
    chain: &Chain,
    goals: &[Goal],
    params: &ClfParams,
    theta0: &JointAngles,
    opts: &DescentOptions,
) -> Vec<DescentStep> {
    let limits = chain.velocity_limits();
    let mut theta = *theta0;
    let mut out = Vec::new();
    for k in 0..=opts.max_steps {
        let Some(eval) = evaluate(chain, &theta, goals, params) else {
            break;
        };
        let mut theta_dot = velocity_command(eval.value, &eval.gradient);
        if opts.clamp_velocity {
            theta_dot = limit_velocity(&theta_dot, &limits);
        }
        let done = eval.value < opts.value_tolerance || k == opts.max_steps;
        out.push(DescentStep {
            t: k as f64 * opts.dt,
            theta,
            value: eval.value,
            value_weighted: eval.value_weighted,
            goal: eval.goal,
            theta_dot,
        });
        if done {
            break;
        }
        theta += theta_dot * opts.dt;
    }
    out
}
