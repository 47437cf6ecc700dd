//! The cLf value, its gradient and the velocity law.
//!
//! Notation: A = ᴴX_G = X_H⁻¹ X_G (eq. 1) with rotation R_A and translation p_A (m).
//!
//! **Value** (section II-B): V_j = ‖A − 1₄‖²_F = 6 − 2 tr R_A + ‖p_A‖², V = min_j V_j (eq. 2).
//!
//! **Gradient** (eq. 5, corrected): with the body twist ξ_i = J(θ) e_i of joint i,
//! ∂A/∂θ_i = −ξ̂_i A, so ∂V/∂θ_i = −2 tr((A − 1)ᵀ ξ̂_i A). (Eq. (5) as printed has
//! +2 tr((A − 1)ᵀ ξ̂_i), which drops the factor A and the sign.) Expanding the trace,
//! tr((A − 1)ᵀ ξ̂ A) = c_Ω·Ω + c_V·V with c_Ω = (R₃₂ − R₂₃, R₁₃ − R₃₁, R₂₁ − R₁₂) of R_A and
//! c_V = p_A, so ∂_θ V = −2 J(θ)ᵀ c. The metric M = diag(1₃, η1₃) of eq. (4) enters by
//! replacing ξ_i with M J(θ) e_i: ∂^M_θ V = −2 J(θ)ᵀ M c.
//!
//! **What η does, exactly.** Because p_A·(Ω × p_A) = 0, the rotational part of the twist does
//! not change ‖p_A‖², and ∂^M_θ V is *exactly* the gradient of the weighted cLf
//! V_η = ‖R_A − 1₃‖²_F + η‖p_A‖² (the Frobenius norm with the translation column weighted by
//! η). At η = 1 it is the gradient of V; for η ≠ 1 it is the gradient of V_η, not of V. The
//! velocity law θ̇ = −μ ∂^M V therefore descends V_η monotonically (V̇_η = −μ‖∂^M V‖²) and
//! reaches the same goals. [`ClfEval`] reports both V and V_η.
//!
//! **Which goal.** The multi-goal cLf is V_η = min_j V_η,j: the minimum of eq. (2) taken over
//! the same weighted function whose gradient eq. (5) gives, so the descended function is one
//! continuous cLf and V̇_η ≤ 0 holds across goal changes too. At η = 1 this is the paper's
//! V = min_j V_j exactly. (Taking the minimum over the unweighted V_j while descending V_η
//! would let orientation pick the goal: 1 m of position weighs like one 33° rotation in V, so
//! a well-aligned cube half a metre away would beat a nearby one turned by 30°.)

use nalgebra::{Matrix6, Vector3, Vector6};
use serde::{Deserialize, Serialize};

use super::goals::Goal;
use crate::robot::{Chain, JointAngles};
use crate::se3::Pose;

/// Parameters of the cLf.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClfParams {
    /// η of the inner product M = diag(1₃, η 1₃) on se(3) (eq. 4): weight of translation
    /// against rotation in the gradient. Dimension 1/m² (V's translation term is in m²).
    pub eta: f64,
}

impl ClfParams {
    /// The default metric weight. η = 1 weights 1 cm of position error like 0.08° of
    /// rotation, which leaves translation to converge far more slowly than rotation;
    /// η = 20 makes 1 cm weigh like 0.4°, so both converge on similar time scales under
    /// eq. (3). Chosen by the oracle convergence study in docs/clf.md ("Choosing η").
    pub const DEFAULT_ETA: f64 = 20.0;
}

impl Default for ClfParams {
    fn default() -> Self {
        ClfParams {
            eta: Self::DEFAULT_ETA,
        }
    }
}

/// V_j = ‖X_H⁻¹ X_G − 1₄‖²_F for one goal (section II-B).
#[inline]
pub fn clf_value(tool_in_base: &Pose, goal_in_base: &Pose) -> f64 {
    let a = tool_in_base.inv_mul(goal_in_base);
    6.0 - 2.0 * a.rotation.matrix().trace() + a.translation.vector.norm_squared()
}

/// V_η = ‖R_A − 1₃‖²_F + η ‖p_A‖², the function whose exact gradient eq. (5) gives under M.
#[inline]
pub fn clf_value_weighted(tool_in_base: &Pose, goal_in_base: &Pose, eta: f64) -> f64 {
    let a = tool_in_base.inv_mul(goal_in_base);
    6.0 - 2.0 * a.rotation.matrix().trace() + eta * a.translation.vector.norm_squared()
}

/// ∂_θ V for one goal, eq. (5) with the metric M (see the module docs):
/// ∂^M_θ V = −2 J(θ)ᵀ M c(A), `relative` = A = X_H⁻¹ X_G, `jacobian_body` = J(θ).
#[inline]
pub fn clf_gradient(relative: &Pose, jacobian_body: &Matrix6<f64>, eta: f64) -> Vector6<f64> {
    let r = relative.rotation.matrix();
    let c_omega = Vector3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    );
    let p = relative.translation.vector;
    let c = Vector6::new(
        c_omega.x,
        c_omega.y,
        c_omega.z,
        eta * p.x,
        eta * p.y,
        eta * p.z,
    );
    -2.0 * jacobian_body.tr_mul(&c)
}

/// The cLf at one θ: value, gradient and the goal that attains the minimum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClfEval {
    /// V_j* (eq. 2's Frobenius form, unweighted) of the selected goal j*.
    pub value: f64,
    /// V_η = min_j V_η,j, the cLf being descended (equals `value` at η = 1).
    pub value_weighted: f64,
    /// ∂^M_θ V (eq. 5 with the metric M), rad⁻¹.
    pub gradient: Vector6<f64>,
    /// j* = argmin_j V_η,j, an index into the goal list.
    pub goal: usize,
    /// ᴴX_{G_j*} = X_H⁻¹ X_{G_j*}.
    pub goal_in_tool: Pose,
}

/// Evaluates the multi-goal cLf at θ. `None` when `goals` is empty.
///
/// One forward-kinematics pass and one body Jacobian serve every goal; the minimum is taken
/// over V_η,j (see the module docs, "Which goal"; at η = 1 this is eq. (2)).
pub fn evaluate(
    chain: &Chain,
    theta: &JointAngles,
    goals: &[Goal],
    params: &ClfParams,
) -> Option<ClfEval> {
    let frames = chain.forward_kinematics(theta);
    let x_h = frames.tool_in_base;
    let (goal, value) = goals
        .iter()
        .enumerate()
        .map(|(j, g)| (j, clf_value_weighted(&x_h, &g.goal_in_base, params.eta)))
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    let relative = x_h.inv_mul(&goals[goal].goal_in_base);
    let jac = chain.jacobian_body_at(&frames);
    let gradient = clf_gradient(&relative, &jac, params.eta);
    Some(ClfEval {
        value: clf_value(&x_h, &goals[goal].goal_in_base),
        value_weighted: value,
        gradient,
        goal,
        goal_in_tool: relative,
    })
}

/// μ(t) = min(1/V, 1) (section II-C): full gain near the goal, scaled down far from it.
#[inline]
pub fn mu(value: f64) -> f64 {
    if value > 1.0 {
        1.0 / value
    } else {
        1.0
    }
}

/// The velocity law of eq. (3): θ̇_i = −μ(t) ∂_θi V (rad/s).
#[inline]
pub fn velocity_command(value: f64, gradient: &Vector6<f64>) -> Vector6<f64> {
    -mu(value) * gradient
}

/// Scales θ̇ down uniformly so no joint exceeds its velocity limit (rad/s); the direction is
/// kept, so the command still descends the cLf. Unchanged when within the limits.
#[inline]
pub fn limit_velocity(theta_dot: &Vector6<f64>, limits: &Vector6<f64>) -> Vector6<f64> {
    let ratio = theta_dot
        .iter()
        .zip(limits.iter())
        .map(|(v, l)| v.abs() / l)
        .fold(0.0, f64::max);
    if ratio > 1.0 {
        theta_dot / ratio
    } else {
        *theta_dot
    }
}

/// The largest joint speed (rad/s, the fastest joint) from which the arm, holding its speed
/// for `reaction_s` and then slowing every joint at `max_acceleration` (rad/s²), stops within
/// the distance the cLf says is left: s·D + s²/(2a) ≤ d, solved as s = 2d / (D + √(D² + 2d/a)).
///
/// d is read from V and its gradient g = ∂V as for a quadratic V = ½ eᵀHe about the goal:
/// 2V/‖g‖ = eᵀHe/‖He‖ ≤ ‖e‖ (Cauchy–Schwarz; equal when e is an eigenvector of H), so the
/// distance along the descent direction is never overestimated; the fastest joint's share of
/// it is d = 2V‖g‖_∞/‖g‖². Near the goal s ≈ d/D: the loop's rate is held to 1/D, the delay
/// margin of a first-order loop; far from it s ≈ √(2ad). `f64::INFINITY` when g = 0 (nothing
/// to limit) and 0 when V ≤ 0.
pub fn stopping_speed(
    value: f64,
    gradient: &Vector6<f64>,
    max_acceleration: f64,
    reaction_s: f64,
) -> f64 {
    let g2 = gradient.norm_squared();
    if g2 == 0.0 {
        return f64::INFINITY;
    }
    let d = 2.0 * value.max(0.0) * gradient.amax() / g2;
    let (a, r) = (max_acceleration, reaction_s);
    2.0 * d / (r + (r * r + 2.0 * d / a).sqrt())
}

/// Scales θ̇ down uniformly so its fastest joint is no faster than [`stopping_speed`]; the
/// direction is kept, so V̇ = ∂V·θ̇ keeps its sign and eq. (3) still descends the cLf.
pub fn limit_stopping(
    theta_dot: &Vector6<f64>,
    value: f64,
    gradient: &Vector6<f64>,
    max_acceleration: f64,
    reaction_s: f64,
) -> Vector6<f64> {
    let s = stopping_speed(value, gradient, max_acceleration, reaction_s);
    let fastest = theta_dot.amax();
    if fastest > s {
        theta_dot * (s / fastest)
    } else {
        *theta_dot
    }
}
