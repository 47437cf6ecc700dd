//! The losses of section III-B/C: ℓ_D (eq. 8), ℓ_C (eq. 9) and L = ℓ_D + γ ℓ_C (eq. 10).

use serde::{Deserialize, Serialize};
use tch::{Kind, Tensor};

use super::model::ClfNet;

/// Loss weights.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LossWeights {
    /// α and β of eq. (8) (paper: 1 and 6).
    pub alpha: f64,
    pub beta: f64,
    /// γ of eq. (10) (paper: 0.5 global, 0.1 local; 0 = vanilla regression).
    pub gamma: f64,
    /// Δθ of the Siamese perturbation (rad; paper: 0.05).
    pub delta_theta: f64,
    /// Near-goal emphasis of ℓ_D: sample i weighs 1 + `near_goal_weight` · exp(−V_i /
    /// `near_goal_scale`) (V_i its value label), the weights normalised to mean 1 over the
    /// batch. 0 (the paper, and checkpoints without the field) weighs every sample alike.
    #[serde(default)]
    pub near_goal_weight: f64,
    #[serde(default = "default_near_goal_scale")]
    pub near_goal_scale: f64,
    /// How ℓ_D weighs K > 1 hypotheses ([`multiple_choice_loss`]).
    #[serde(default)]
    pub slot_loss: SlotLoss,
}

/// ℓ_D of a network of K > 1 hypotheses ([`super::ModelConfig::slots`]), per sample.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SlotLoss {
    /// The mean of the nearest hypothesis's error and the selected one's (the one of least
    /// V̂). The selected hypothesis is then pulled toward every label, its own cube's and the
    /// other's, so where two cubes are equally likely it settles at ⅔ of one and ⅓ of the
    /// other instead of committing (probe 29m). The default, as checkpoints without the field
    /// were trained.
    #[default]
    Mean,
    /// The nearest hypothesis's error, plus α times the selected hypothesis's V̂ shortfall
    /// below the label, squared (one-sided: it only stops a hypothesis that follows no label
    /// from undercutting the others). Each hypothesis's gradient then learns only from the
    /// labels it is nearest.
    NearestFloor,
}

/// V_η scale of the near-goal emphasis (0.1 ≈ the tool 7 cm from the goal, or 13° of yaw).
pub fn default_near_goal_scale() -> f64 {
    0.1
}

impl LossWeights {
    /// Eq. (8)–(10)'s weights with every sample weighing alike.
    pub fn new(alpha: f64, beta: f64, gamma: f64, delta_theta: f64) -> Self {
        LossWeights {
            alpha,
            beta,
            gamma,
            delta_theta,
            near_goal_weight: 0.0,
            near_goal_scale: default_near_goal_scale(),
            slot_loss: SlotLoss::default(),
        }
    }

    /// ℓ_D: the mean of per-sample errors [B], weighted by [`Self::sample_weights`].
    fn weighted_mean(&self, per_sample: Tensor, value: &Tensor) -> Tensor {
        match self.sample_weights(value) {
            Some(sw) => (per_sample * sw).mean(Kind::Float),
            None => per_sample.mean(Kind::Float),
        }
    }

    /// L = ℓ_D + γ ℓ_C (eq. 10); ℓ_D alone when γ = 0.
    fn total(&self, data: &Tensor, consistency: &Tensor) -> Tensor {
        if self.gamma == 0.0 {
            data.shallow_clone()
        } else {
            data + consistency * self.gamma
        }
    }

    /// The per-sample weights of ℓ_D for value labels `value` [B] (mean 1), or `None` when
    /// every sample weighs alike.
    fn sample_weights(&self, value: &Tensor) -> Option<Tensor> {
        (self.near_goal_weight > 0.0).then(|| {
            let w =
                (value.clamp_min(0.0) / -self.near_goal_scale).exp() * self.near_goal_weight + 1.0;
            &w / w.mean(Kind::Float)
        })
    }
}

/// The loss and its parts, each a scalar tensor.
#[derive(Debug)]
pub struct LossParts {
    pub total: Tensor,
    pub data: Tensor,
    pub consistency: Tensor,
    /// Network outputs at the unperturbed θ, [B, 7].
    pub outputs: Tensor,
    /// The normalised image features f̃ [B, F] the outputs came from.
    pub features: Tensor,
}

/// Computes L for a batch. With K > 1 hypotheses ([`super::ModelConfig::slots`]) see
/// [`multiple_choice_loss`]. For a model with standardised outputs each error is divided by
/// its label's standard deviation (eqs. 8 and 9 in standard units), otherwise raw as printed. `images` [B, 3, N, N]; `g7` [7B, 72] from
/// [`super::siamese_descriptors`]; `value` [B]; `gradient` [B, 6].
///
/// The backbone runs once per image; its features are repeated for the 7 joint vectors and
/// the FC head runs on all 7B rows in one pass (section III-C). ℓ_C is always computed (it is
/// logged for vanilla models too); with γ = 0 it does not enter the gradient.
pub fn clf_loss(
    net: &ClfNet,
    images: &Tensor,
    g7: &Tensor,
    value: &Tensor,
    gradient: &Tensor,
    w: &LossWeights,
    train: bool,
) -> LossParts {
    let b = images.size()[0];
    let features = net.features(images, train);
    let k = net.slots();
    if k > 1 {
        let out = net.head_shared(&features, g7, 7).view([7, b, k, 7]);
        return multiple_choice_loss(net, &out, value, gradient, w, features);
    }
    let out = net.head_shared(&features, g7, 7).view([7, b, 7]);
    let base = out.get(0);
    let v_hat = base.select(1, 0);
    let dv_hat = base.narrow(1, 1, 6);
    // Errors in units of each label's spread when the model standardises its outputs.
    let scale = net.error_scale();
    let (s_v, s_dv) = (scale.get(0), scale.narrow(0, 1, 6));
    let e_v = ((&v_hat - value) / &s_v).square();
    let e_dv = ((&dv_hat - gradient) / &s_dv)
        .square()
        .mean_dim(1, false, Kind::Float);
    let per_sample = e_v * w.alpha + e_dv * w.beta;
    let data = w.weighted_mean(per_sample, value);
    // Finite differences (V̂(θ + Δθ e_i) − V̂(θ)) / Δθ, [B, 6].
    let v_pert = out.narrow(0, 1, 6).select(2, 0).transpose(0, 1);
    let fd = (v_pert - v_hat.unsqueeze(1)) / w.delta_theta;
    let consistency = ((&dv_hat - fd) / &s_dv).square().mean(Kind::Float);
    let total = w.total(&data, &consistency);
    LossParts {
        total,
        data,
        consistency,
        outputs: base,
        features,
    }
}

/// [`clf_loss`] for K > 1 hypotheses, `out` [7, B, K, 7] (block 0 at θ, blocks 1..6 at the
/// Siamese perturbations). ℓ_D per sample is built from errors of eq. (8)'s form: that of the
/// hypothesis nearest the label (multiple choice learning: where the image leaves the nearer
/// cube open, one hypothesis can follow each cube's labels instead of one regressing their
/// mean), and a term on the hypothesis the network outputs, the one of least V̂, so that a
/// hypothesis that follows no label cannot undercut the others ([`SlotLoss`]). ℓ_C (eq. 9)
/// holds for every hypothesis, each against its own finite differences.
pub fn multiple_choice_loss(
    net: &ClfNet,
    out: &Tensor,
    value: &Tensor,
    gradient: &Tensor,
    w: &LossWeights,
    features: Tensor,
) -> LossParts {
    let [b, k] = [out.size()[1], out.size()[2]];
    let base = out.get(0);
    let v_hat = base.select(2, 0);
    let dv_hat = base.narrow(2, 1, 6);
    let scale = net.error_scale();
    let (s_v, s_dv) = (scale.get(0), scale.narrow(0, 1, 6));
    let e_v = ((&v_hat - value.unsqueeze(1)) / &s_v).square();
    let e_dv = ((&dv_hat - gradient.unsqueeze(1)) / &s_dv)
        .square()
        .mean_dim(2, false, Kind::Float);
    let per_slot = e_v * w.alpha + e_dv * w.beta;
    let chosen = v_hat.argmin(1, true).detach();
    let nearest = per_slot.min_dim(1, false).0;
    let per_sample = match w.slot_loss {
        SlotLoss::Mean => (per_slot.gather(1, &chosen, false).squeeze_dim(1) + nearest) * 0.5,
        SlotLoss::NearestFloor => {
            let selected = v_hat.gather(1, &chosen, false).squeeze_dim(1);
            let short = ((value - selected) / &s_v).relu().square();
            nearest + short * w.alpha
        }
    };
    let data = w.weighted_mean(per_sample, value);
    // Finite differences per hypothesis, [6, B, K], against ∂V̂ laid out the same way.
    let v_pert = out.narrow(0, 1, 6).select(3, 0);
    let fd = (v_pert - v_hat.unsqueeze(0)) / w.delta_theta;
    let consistency = ((dv_hat.permute([2, 0, 1]) - fd) / s_dv.view([6, 1, 1]))
        .square()
        .mean(Kind::Float);
    let total = w.total(&data, &consistency);
    LossParts {
        total,
        data,
        consistency,
        outputs: super::select_slot(&base.view([b, 7 * k])),
        features,
    }
}
