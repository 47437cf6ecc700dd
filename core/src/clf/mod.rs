//! The multi-goal control Lyapunov function (cLf) of section II: goals from cubes, the value
//! V = min_j V_j (eq. 2), its joint-space gradient (eq. 5) under the metric M (eq. 4), the gain
//! μ(t) and velocity law (eq. 3), and the labeller that produces training targets.

mod goals;
mod label;
mod lyapunov;
mod oracle;

pub use goals::{grasp_goals, Cube, Goal, PoseError};
pub use label::{Label, LabelJson, Labeller};
pub use lyapunov::{
    clf_gradient, clf_value, clf_value_weighted, evaluate, limit_stopping, limit_velocity, mu,
    stopping_speed, velocity_command, ClfEval, ClfParams,
};
pub use oracle::{descend, DescentOptions, DescentStep};
