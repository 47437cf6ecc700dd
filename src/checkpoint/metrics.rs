//! What training and evaluation measure: the metrics of an evaluation pass (Table I's
//! columns and the losses) and one epoch's line of metrics.jsonl, as a checkpoint records
//! them (`train::sums` accumulates them).

use serde::{Deserialize, Serialize};

/// Evaluation metrics on a split (Table I and the losses).
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct EvalMetrics {
    pub samples: usize,
    pub loss: f64,
    pub data_loss: f64,
    pub consistency_loss: f64,
    pub rmse_v: f64,
    pub rmse_dv: f64,
    pub mre_v: f64,
    pub mre_dv: f64,
    /// The same errors on the samples whose true value lies below `EvalPass::near_goal`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub near_goal: Option<SubsetMetrics>,
    /// The same errors on the samples whose goal cube has another cube closer than
    /// `EvalPass::neighbour_within` (m): the multi-goal case, both cubes in the local crop.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub neighbour: Option<SubsetMetrics>,
    /// What the trunk sees, for a model with an auxiliary head ([`crate::net::ModelConfig::aux_head`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aux: Option<AuxMetrics>,
}

/// The auxiliary head's held-out errors, per target of [`crate::train::AUX_TARGETS`] (the goal
/// cube's offset from the tool, dx and dy in units of [`crate::train::aux_position_unit`], and its
/// 4-fold yaw, cos 4ψ and sin 4ψ): RMSE, and the targets' standard deviation (the RMSE of the
/// best constant). `ratio` = RMSE / sd: ≈ 1 where the image features carry nothing of that
/// quantity, ≪ 1 where the trunk sees it (the head reads the features alone, no θ). The
/// global network's floor near the goal is the cube's yaw it cannot resolve; this says so.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct AuxMetrics {
    pub rmse: [f64; 4],
    pub sd: [f64; 4],
    pub ratio: [f64; 4],
}

/// Errors on a subset of an evaluation pass (V_η scale).
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct SubsetMetrics {
    /// The subset's bound: true value below this (near goal), or the other cube nearer than
    /// this many metres (neighbour).
    pub below: f64,
    pub samples: usize,
    pub rmse_v: f64,
    pub rmse_dv: f64,
    pub mre_v: f64,
    pub mre_dv: f64,
}

/// One epoch's line of metrics.jsonl.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct EpochMetrics {
    pub epoch: usize,
    pub lr: f64,
    pub train_loss: f64,
    pub train_data_loss: f64,
    pub train_consistency_loss: f64,
    pub train_samples_per_s: f64,
    pub eval: EvalMetrics,
    pub seconds: f64,
}
