//! The labeller: training targets (V, ∂V, j*) for a scene and a joint configuration.

use serde::Serialize;

use super::goals::{grasp_goals, Cube, Goal};
use super::lyapunov::{evaluate, ClfParams};
use crate::robot::{Chain, JointAngles};
use crate::se3::{to_rows, Pose};
use crate::{Error, Result};

/// Produces cLf labels for one arm.
#[derive(Debug, Clone)]
pub struct Labeller {
    pub chain: Chain,
    pub params: ClfParams,
    /// Use each cube's four yaw-symmetric grasp frames (default) or only one.
    pub symmetric: bool,
}

/// One label: the regression targets of section III for an image taken at θ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Label {
    /// V (eq. 2).
    pub value: f64,
    /// V_η, the function whose exact gradient `gradient` is (equals V at η = 1).
    pub value_weighted: f64,
    /// ∂_θ V, eq. (5) with the metric M (rad⁻¹).
    pub gradient: [f64; 6],
    /// j*: index of the nearest goal in [`Labeller::goals`] order.
    pub goal: usize,
    /// The cube that goal belongs to.
    pub cube: usize,
    /// X_{G_j*} in the base frame.
    pub goal_in_base: Pose,
    /// ᴳX_H = X_G⁻¹ X_H, the pose error of Table II.
    pub tool_in_goal: Pose,
}

/// JSON form of a [`Label`], as `clf label` prints it.
#[derive(Debug, Serialize)]
pub struct LabelJson {
    #[serde(rename = "V")]
    pub value: f64,
    #[serde(rename = "V_eta")]
    pub value_weighted: f64,
    #[serde(rename = "dV")]
    pub gradient: [f64; 6],
    pub goal: usize,
    pub cube: usize,
    pub goal_pose: [[f64; 4]; 4],
}

impl From<&Label> for LabelJson {
    fn from(l: &Label) -> Self {
        LabelJson {
            value: l.value,
            value_weighted: l.value_weighted,
            gradient: l.gradient,
            goal: l.goal,
            cube: l.cube,
            goal_pose: to_rows(&l.goal_in_base),
        }
    }
}

impl Labeller {
    pub fn new(chain: Chain, params: ClfParams, symmetric: bool) -> Self {
        Labeller {
            chain,
            params,
            symmetric,
        }
    }

    /// The goal frames of `cubes`, in the order `Label::goal` indexes them.
    pub fn goals(&self, cubes: &[Cube]) -> Vec<Goal> {
        grasp_goals(cubes, self.symmetric)
    }

    /// Labels θ for a scene's cubes. Errors: no cube, or a non-finite θ.
    pub fn label(&self, cubes: &[Cube], theta: &JointAngles) -> Result<Label> {
        let goals = self.goals(cubes);
        self.label_goals(&goals, theta)
    }

    /// Labels θ against goals computed once (the fast path for dataset generation).
    pub fn label_goals(&self, goals: &[Goal], theta: &JointAngles) -> Result<Label> {
        if let Some(i) = theta.iter().position(|q| !q.is_finite()) {
            return Err(Error::NonFinite {
                context: "label".into(),
                field: format!("theta[{i}]"),
                value: theta[i],
            });
        }
        let eval = evaluate(&self.chain, theta, goals, &self.params).ok_or(Error::NoGoals)?;
        Ok(Label {
            value: eval.value,
            value_weighted: eval.value_weighted,
            gradient: eval.gradient.into(),
            goal: eval.goal,
            cube: goals[eval.goal].cube,
            goal_in_base: goals[eval.goal].goal_in_base,
            tool_in_goal: eval.goal_in_tool.inverse(),
        })
    }
}
