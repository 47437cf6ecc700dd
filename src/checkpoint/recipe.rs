//! Training configs (`configs/train_cpu.toml`, `configs/train_paper.toml`, `configs/train_tiny.toml`).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::net::{ModelConfig, TrunkPrecision};
use crate::render::ViewKind;
use crate::{Error, Result};

/// Loss settings (eqs. 8–10).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LossConfig {
    pub alpha: f64,
    pub beta: f64,
    /// γ for global and local models trained with `--siamese` (paper: 0.5, 0.1).
    pub gamma_global: f64,
    pub gamma_local: f64,
    pub delta_theta: f64,
    /// Regress V̂ on V_η (the function whose exact gradient the ∂V labels are; consistent
    /// with the Siamese constraint) or on the unweighted V of eq. (2).
    pub value_target: ValueTarget,
    /// Weight of the auxiliary head's mean squared error (models with
    /// [`crate::net::ModelConfig::aux_head`]); added to L of eq. (10) in training only.
    #[serde(default)]
    pub aux_weight: f64,
    /// Near-goal emphasis of ℓ_D ([`crate::net::LossWeights::near_goal_weight`]); 0 = none.
    #[serde(default)]
    pub near_goal_weight: f64,
    /// Its V_η scale.
    #[serde(default = "crate::net::default_near_goal_scale")]
    pub near_goal_scale: f64,
    /// ℓ_D of a network of several hypotheses ([`crate::net::SlotLoss`]; `model.slots`).
    #[serde(default)]
    pub slot_loss: crate::net::SlotLoss,
    /// Training samples whose V_η exceeds this are trained toward V_η = this and ∂V_η = 0
    /// (the labels of min(V_η, cap), [`cap_labels`]); evaluation and Table I keep the true
    /// labels. What the servo reads of a local network is whether V̂ is below ζ (the hand-over)
    /// and its value and gradient near the goals; far from them it needs only V̂ above ζ + ρ.
    /// A cap well above ζ keeps a few samples with very large labels (poses about a
    /// distractor, `dataset.distractor_pose_fraction`) from taking the loss. 0 (the default;
    /// left out of the file): none.
    #[serde(default, skip_serializing_if = "is_zero_f64")]
    pub value_cap: f64,
}

fn is_zero_f64(x: &f64) -> bool {
    *x == 0.0
}

/// The labels (V, V_η, ∂) of min(V_η, `cap`): above the cap, V_η = cap, V scaled with it and
/// ∂ = 0; at or below it (or with `cap` 0), unchanged.
pub fn cap_labels(v: f32, v_eta: f32, gradient: [f32; 6], cap: f32) -> (f32, f32, [f32; 6]) {
    if cap > 0.0 && v_eta > cap {
        (v * cap / v_eta, cap, [0.0; 6])
    } else {
        (v, v_eta, gradient)
    }
}

/// Which value label V̂ learns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ValueTarget {
    VEta,
    V,
    /// s = √V_η and ∂s = ∂V_η / (2 s): the same cLf's minima, reparametrised so that the
    /// gradient's size does not grow with the distance to a goal. Why: where a network cannot
    /// tell which of two goals is the nearer (between two cubes), its MSE estimate of the
    /// gradient is the average of the two goals' gradients weighted by how likely each is.
    /// With V_η's gradients (∝ distance) the farther goal pulls harder and the average has a
    /// *stable* zero between the goals, a rest point that grasps neither; with s's gradients
    /// (of unit size) the average points to the likelier goal and its zero is unstable. The
    /// network's outputs are mapped back before anything reads them
    /// ([`ValueTarget::to_value_scale`]): V̂ = max(ŝ, 0)², ∂V̂ = 2 max(ŝ, 0) ∂ŝ, so the
    /// controller (eq. 3), the thresholds and Table I all see V_η's scale.
    SqrtVEta,
}

/// The least s = √V_η that the gradient label ∂V_η / (2 s) divides by.
pub const SQRT_TARGET_FLOOR: f32 = 1e-3;

impl ValueTarget {
    /// The (value, gradient) labels this target regresses, from a sample's V, V_η and ∂V_η.
    pub fn labels(self, v: f32, v_eta: f32, gradient: [f32; 6]) -> (f32, [f32; 6]) {
        match self {
            ValueTarget::VEta => (v_eta, gradient),
            ValueTarget::V => (v, gradient),
            ValueTarget::SqrtVEta => {
                let s = v_eta.max(0.0).sqrt();
                let k = 0.5 / s.max(SQRT_TARGET_FLOOR);
                (s, gradient.map(|g| g * k))
            }
        }
    }

    /// Outputs or labels `[B, 7]` (value, then ∂) of this target on the value scale the
    /// servo and Table I read: V_η (or V) and its gradient. The identity except for
    /// [`ValueTarget::SqrtVEta`].
    pub fn to_value_scale(self, x: &tch::Tensor) -> tch::Tensor {
        match self {
            ValueTarget::VEta | ValueTarget::V => x.shallow_clone(),
            ValueTarget::SqrtVEta => {
                let s = x.narrow(1, 0, 1).clamp_min(0.0);
                tch::Tensor::cat(&[s.square(), x.narrow(1, 1, 6) * &s * 2.0], 1)
            }
        }
    }

    /// [`Self::to_value_scale`] of one output row.
    pub fn to_value_scale_row(self, x: &[f64; 7]) -> [f64; 7] {
        match self {
            ValueTarget::VEta | ValueTarget::V => *x,
            ValueTarget::SqrtVEta => {
                let s = x[0].max(0.0);
                std::array::from_fn(|i| if i == 0 { s * s } else { x[i] * s * 2.0 })
            }
        }
    }
}

/// Optimisation settings (section IV-B).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptimConfig {
    pub epochs: usize,
    pub batch_size: usize,
    pub lr: f64,
    /// Multiply the learning rate by this when the evaluation loss has not improved for
    /// `lr_patience` epochs (paper: halve after 5).
    pub lr_factor: f64,
    pub lr_patience: usize,
    /// Stop when the evaluation loss has not improved for this many epochs.
    pub early_stop_patience: usize,
    pub eval_fraction: f64,
    pub seed: u64,
    /// CPU threads for libtorch (0 = libtorch's default).
    pub threads: usize,
    /// Batches the loader thread prepares ahead.
    pub prefetch: usize,
    /// Learning-rate schedule: the paper's plateau halving, or a cosine decay to 0 over
    /// `epochs` (the plateau rule then only picks the best checkpoint and stops early).
    #[serde(default)]
    pub schedule: Schedule,
    /// Linear warm-up from 0 to `lr` over this many epochs (fractions allowed; 0 = none).
    #[serde(default)]
    pub warmup_epochs: f64,
    /// The trunk's precision in training steps ([`crate::net::TrunkPrecision`]): `"fp32"`
    /// (default) or `"bf16"` (mixed precision, ≈ 1.35× the samples per second on a CPU with
    /// AVX-512 BF16; docs/speed.md "Speed"). Evaluation and inference run fp32 either way.
    #[serde(default, skip_serializing_if = "TrunkPrecision::is_fp32")]
    pub precision: TrunkPrecision,
}

/// Learning-rate schedules.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Schedule {
    /// Halve after `lr_patience` epochs without a better evaluation loss (section IV-B).
    #[default]
    Plateau,
    /// lr · ½(1 + cos(π t)) at the fraction t of all training steps done.
    Cosine,
}

impl OptimConfig {
    /// The learning rate at optimiser step `step` of a run of `epochs` epochs of
    /// `steps_per_epoch` steps, before any plateau factor: warm-up, then the schedule.
    pub fn lr_at(&self, step: i64, steps_per_epoch: f64, epochs: usize) -> f64 {
        let s = step as f64;
        let warm = self.warmup_epochs * steps_per_epoch;
        let w = if warm > 0.0 { (s / warm).min(1.0) } else { 1.0 };
        let c = match self.schedule {
            Schedule::Plateau => 1.0,
            Schedule::Cosine => {
                let t = (s / (epochs as f64 * steps_per_epoch)).clamp(0.0, 1.0);
                0.5 * (1.0 + (std::f64::consts::PI * t).cos())
            }
        };
        self.lr * w * c
    }
}

/// A training config.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    pub model: ModelConfig,
    /// Image side the model expects (the dataset must match).
    pub input_size: usize,
    /// The global network's image side where it differs from `input_size` (a dataset with
    /// `views.global_size`; [`TrainConfig::for_view`]). Absent: `input_size` for both.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub global_input_size: Option<usize>,
    pub loss: LossConfig,
    pub train: OptimConfig,
    #[serde(default)]
    pub augment: AugmentConfig,
    /// The local network's `[model]` where it differs from the global one's: a table of
    /// `[model]` keys (e.g. `pool_grid = 4`) laid over `[model]` when the dataset is of the
    /// local view ([`TrainConfig::for_view`]). Absent: one architecture for both (the paper,
    /// section IV-D).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model_local: Option<toml::Table>,
}

impl TrainConfig {
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self> {
        Self::from_file_with(path, &[])
    }

    /// Reads a config with `KEY=VALUE` overrides applied first (`clf train --set`): KEY is a
    /// dotted path such as `model.coord_channels` or `train.epochs`, VALUE a TOML value
    /// (`true`, `0.9`, `"cosine"`, `[1024, 512]`). An override of a key the config format does
    /// not have is refused like one in the file.
    pub fn from_file_with(path: impl AsRef<Path>, overrides: &[String]) -> Result<Self> {
        let path = path.as_ref();
        let table = crate::io::read_toml_with(path, overrides)?;
        let cfg: TrainConfig = crate::io::parse_toml(&table.to_string(), path)?;
        cfg.validate(path)?;
        Ok(cfg)
    }

    /// The config a network of `view` trains with: `[model_local]` laid over `[model]` for
    /// the local view, `[model]` as it is for the global one, whose `input_size` is
    /// `global_input_size` when given; the result has neither `[model_local]` nor
    /// `global_input_size` (it is what the checkpoint records). The error names the key.
    pub fn for_view(&self, view: ViewKind) -> std::result::Result<TrainConfig, String> {
        let mut cfg = self.clone();
        cfg.model_local = None;
        cfg.global_input_size = None;
        if let (ViewKind::Global, Some(n)) = (view, self.global_input_size) {
            cfg.input_size = n;
        }
        if let (ViewKind::Local, Some(patch)) = (view, &self.model_local) {
            let mut model = toml::Table::try_from(&self.model).map_err(|e| e.to_string())?;
            model.extend(patch.clone());
            cfg.model = toml::Value::Table(model)
                .try_into()
                .map_err(|e: toml::de::Error| e.message().to_string())?;
        }
        Ok(cfg)
    }

    pub fn validate(&self, path: &Path) -> Result<()> {
        let bad = |field: &str, message: String| Error::InvalidFile {
            path: path.to_path_buf(),
            field: field.into(),
            message,
        };
        if self.model_local.is_some() {
            let local = self
                .for_view(ViewKind::Local)
                .map_err(|m| bad("model_local", m))?;
            local.validate(path).map_err(|e| match e {
                Error::InvalidFile {
                    path,
                    field,
                    message,
                } => Error::InvalidFile {
                    path,
                    field: format!("model_local (the local network's {field})"),
                    message,
                },
                e => e,
            })?;
        }
        self.check_model_and_train()
            .and_then(|()| self.check_loss_and_augment())
            .map_err(|(field, message)| bad(field, message))
    }

    /// The model's sizes and the optimiser's settings in range.
    fn check_model_and_train(&self) -> std::result::Result<(), (&'static str, String)> {
        if !(self.model.width > 0.0 && self.model.width <= 4.0) {
            return Err((
                "model.width",
                format!("{} is not in (0, 4]", self.model.width),
            ));
        }
        if !(1..=8).contains(&self.model.pool_grid) {
            return Err((
                "model.pool_grid",
                format!("{} is not in 1..=8", self.model.pool_grid),
            ));
        }
        if self.model.attention_pool && self.model.pool_grid != 1 {
            return Err((
                "model.attention_pool",
                format!(
                    "pools the whole map: pool_grid must be 1, not {}",
                    self.model.pool_grid
                ),
            ));
        }
        if !(1..=8).contains(&self.model.slots) {
            return Err((
                "model.slots",
                format!("{} is not in 1..=8", self.model.slots),
            ));
        }
        if self.model.hidden.iter().any(|&h| h <= 0) {
            return Err(("model.hidden", "sizes must be positive".into()));
        }
        if let Some(n) = self.global_input_size.filter(|&n| n < 16) {
            return Err(("global_input_size", format!("{n} px is too small (>= 16)")));
        }
        if self.input_size < 16 {
            return Err((
                "input_size",
                format!("{} px is too small (>= 16)", self.input_size),
            ));
        }
        let t = &self.train;
        if t.epochs == 0 || t.batch_size < 2 {
            return Err((
                "train.batch_size",
                "epochs >= 1 and batch_size >= 2 are needed".into(),
            ));
        }
        if !(t.lr > 0.0 && t.lr.is_finite() && t.lr_factor > 0.0 && t.lr_factor < 1.0) {
            return Err((
                "train.lr",
                "lr must be positive and lr_factor in (0, 1)".into(),
            ));
        }
        if !(t.warmup_epochs >= 0.0 && t.warmup_epochs <= t.epochs as f64) {
            return Err((
                "train.warmup_epochs",
                format!("{} is not in [0, epochs]", t.warmup_epochs),
            ));
        }
        if !(t.eval_fraction > 0.0 && t.eval_fraction < 1.0) {
            return Err((
                "train.eval_fraction",
                format!("{} is not in (0, 1)", t.eval_fraction),
            ));
        }
        Ok(())
    }

    /// The loss weights and the augmentation in range.
    fn check_loss_and_augment(&self) -> std::result::Result<(), (&'static str, String)> {
        let l = &self.loss;
        for (f, v) in [
            ("loss.alpha", l.alpha),
            ("loss.beta", l.beta),
            ("loss.gamma_global", l.gamma_global),
            ("loss.gamma_local", l.gamma_local),
            ("loss.aux_weight", l.aux_weight),
            ("loss.near_goal_weight", l.near_goal_weight),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err((f, format!("{v} must be a non-negative number")));
            }
        }
        if !(l.delta_theta > 0.0 && l.delta_theta < 1.0) {
            return Err((
                "loss.delta_theta",
                format!("{} rad is not in (0, 1)", l.delta_theta),
            ));
        }
        if !(l.value_cap >= 0.0 && l.value_cap.is_finite()) {
            return Err((
                "loss.value_cap",
                format!("{} must be a V_η >= 0 (0: no cap)", l.value_cap),
            ));
        }
        if !(l.near_goal_scale > 0.0 && l.near_goal_scale.is_finite()) {
            return Err((
                "loss.near_goal_scale",
                format!("{} must be a positive V_η", l.near_goal_scale),
            ));
        }
        if (l.aux_weight > 0.0) != self.model.aux_head {
            return Err((
                "loss.aux_weight",
                "a positive aux_weight and model.aux_head = true go together".into(),
            ));
        }
        let a = &self.augment;
        if !(a.crop_fraction > 0.0 && a.crop_fraction <= 1.0) {
            return Err((
                "augment.crop_fraction",
                format!("{} is not in (0, 1]", a.crop_fraction),
            ));
        }
        Ok(())
    }
}

/// On-the-fly augmentation (section IV-B; `train::augment` applies it): a random crop of
/// `crop_fraction` of the side (paper: 180/224), a rotation within ±`rotation_deg` (paper:
/// 3°), then brightness, contrast, saturation and hue jitter (paper: up to 10 %).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AugmentConfig {
    pub enabled: bool,
    pub crop_fraction: f64,
    pub rotation_deg: f64,
    pub brightness: f64,
    pub contrast: f64,
    pub saturation: f64,
    /// Hue shift as a fraction of the colour circle (torchvision's convention).
    pub hue: f64,
}

impl Default for AugmentConfig {
    fn default() -> Self {
        AugmentConfig {
            enabled: true,
            crop_fraction: 180.0 / 224.0,
            rotation_deg: 3.0,
            brightness: 0.1,
            contrast: 0.1,
            saturation: 0.1,
            hue: 0.1,
        }
    }
}
