//! Hot-swap and convergence thresholds measured for one pair of trained networks
//! (`clf thresholds`, [`crate::eval::calibrate_thresholds`]), stored beside the local
//! checkpoint and applied by `clf servo` and `clf eval --table2` whenever that pair runs.
//!
//! ζ and ρ (section III-D) and the convergence value are on the V̂ scale of the networks that
//! produce V̂: an exact V̂ reaches 0 at the goal, a learned one floors where it cannot resolve
//! what is left (the cube's yaw at the global network's resolution, say). Values chosen from
//! geometry alone ([`super::HotSwapConfig::default`]) then never fire, so they are measured
//! on validation episodes instead; the file records the numbers behind them.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::config::ServoConfig;
use crate::checkpoint::CheckpointMeta;
use crate::{Error, Result};

/// Format tag of a thresholds file.
pub const THRESHOLDS_FORMAT: &str = "clf-thresholds-1";

/// A checkpoint the thresholds belong to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointRef {
    /// As given when calibrating (informative; the hash identifies it).
    pub path: String,
    /// SHA-256 of the weights file.
    pub sha256: String,
    /// "global" or "local".
    pub view: String,
    pub input_size: usize,
}

/// Quantiles of a sample of V̂ values (the evidence behind a threshold). An empty sample's
/// quantiles are NaN, written as JSON `null`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Quantiles {
    pub samples: usize,
    #[serde(deserialize_with = "nan_if_null")]
    pub q05: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub q50: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub q95: f64,
}

fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

impl Quantiles {
    /// Quantiles of `values` (linear interpolation between order statistics); NaN when empty.
    pub fn of(values: &[f64]) -> Self {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        let q = |p: f64| {
            if v.is_empty() {
                return f64::NAN;
            }
            let x = p * (v.len() - 1) as f64;
            let (i, f) = (x.floor() as usize, x - x.floor());
            v[i] + f * (v[(i + 1).min(v.len() - 1)] - v[i])
        };
        Quantiles {
            samples: v.len(),
            q05: q(0.05),
            q50: q(0.5),
            q95: q(0.95),
        }
    }
}

/// What the calibration measured (V_η scale).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ThresholdEvidence {
    /// True V_η below this counts as "at the goal".
    pub goal_band: f64,
    /// Global V̂ at the goal: ζ must lie above its q95 for the hot swap to fire.
    pub global_at_goal: Quantiles,
    /// Global V̂ while the goal cube is not wholly inside the local crop: ζ must lie below
    /// its q05, so the local network only takes over when it can see the cube.
    pub global_cube_outside_crop: Quantiles,
    /// Local V̂ with the cube inside the crop after a hand-over (global V̂ < ζ): ζ + ρ must
    /// cover its q95, or the local network hands back while it sees the cube.
    pub local_after_handover: Quantiles,
    /// Local V̂ while the goal cube is not wholly inside the crop (informative: ζ + ρ above
    /// its q05 lets the local network keep control of a cube it cannot see).
    pub local_cube_outside_crop: Quantiles,
    /// Local V̂ at the goal: the convergence value is its q95.
    pub local_at_goal: Quantiles,
    /// The closed-loop rest stage (files of `clf-thresholds-1` before it: none).
    #[serde(default)]
    pub rest: Option<RestMotion>,
}

/// The arm at rest at the goal under the local network, in closed loop: what the settle test
/// must accept ([`crate::eval::calibrate_thresholds`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RestMotion {
    /// Simulated seconds each validation episode ran.
    pub rest_s: f64,
    /// Episodes whose last seconds lay at the goal under the local network.
    pub episodes_at_rest: usize,
    /// The settle window (s) the excursions are measured over.
    pub settle_s: f64,
    /// The tool's largest distance (mm) and rotation (°) from its current pose over the
    /// window, at every step at rest: `settle_mm` / `settle_deg` are their q95.
    pub excursion_mm: Quantiles,
    pub excursion_deg: Quantiles,
    /// The local V̂ at those steps: the convergence value covers its q95 too.
    pub local_value: Quantiles,
    /// In the episodes that reach the goal under the local network, the "no progress" time
    /// from its take-over to the arrival: `rest_converge_s` is its q95 (files before it: none).
    #[serde(default)]
    pub local_stall_before_goal_s: Quantiles,
}

/// A thresholds file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Thresholds {
    pub format: String,
    pub global: CheckpointRef,
    pub local: CheckpointRef,
    /// Seed and number of the validation episodes (never Table II's seed, 2019).
    pub seed: u64,
    pub episodes: usize,
    /// States the networks were queried at.
    pub states: usize,
    pub zeta: f64,
    pub rho: f64,
    pub converge_value: f64,
    /// The settle test's tolerances (`termination.settle_mm` / `settle_deg`) measured at rest
    /// ([`RestMotion`]); `None` (older files, or no rest stage): the servo config's.
    #[serde(default)]
    pub settle_mm: Option<f64>,
    #[serde(default)]
    pub settle_deg: Option<f64>,
    /// The rest rule (`termination.rest_converge_s`) measured in the rest stage
    /// ([`RestMotion::local_stall_before_goal_s`]); `None` (older files, or no episode reached
    /// the goal): the servo config's.
    #[serde(default)]
    pub rest_converge_s: Option<f64>,
    pub evidence: ThresholdEvidence,
    /// What the calibration would have liked to hold and does not.
    pub warnings: Vec<String>,
}

/// Where the thresholds of a pair live: beside the local checkpoint,
/// `<local stem>.thresholds.json`.
pub fn thresholds_path(local: &Path) -> PathBuf {
    let stem = local
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "local".into());
    local.with_file_name(format!("{stem}.thresholds.json"))
}

pub use crate::io::file_sha256;

impl Thresholds {
    /// Reads a thresholds file and checks that it belongs to these two checkpoints (by the
    /// hashes of their weights); a file for other checkpoints is an error naming it.
    pub fn for_checkpoints(path: &Path, global: &Path, local: &Path) -> Result<Self> {
        let t: Thresholds = crate::io::read_tagged_json(
            path,
            "thresholds",
            THRESHOLDS_FORMAT,
            |t: &Thresholds| &t.format,
        )?;
        for (which, r, ckpt) in [("global", &t.global, global), ("local", &t.local, local)] {
            let meta = CheckpointMeta::for_weights(ckpt)?;
            let view = format!("{:?}", meta.view).to_lowercase();
            if view != r.view || meta.input_size != r.input_size {
                return Err(Error::InvalidFile {
                    path: path.to_path_buf(),
                    field: format!("{which}.view/input_size"),
                    message: format!(
                        "calibrated for a {} network at {} px, but {} is a {view} network at {} px",
                        r.view,
                        r.input_size,
                        ckpt.display(),
                        meta.input_size
                    ),
                });
            }
            let h = file_sha256(ckpt)?;
            if h != r.sha256 {
                return Err(Error::InvalidFile {
                    path: path.to_path_buf(),
                    field: format!("{which}.sha256"),
                    message: format!(
                        "calibrated for {} (sha256 {}…), not for {} (sha256 {}…); rerun `clf thresholds` for these checkpoints",
                        r.path,
                        &r.sha256[..12.min(r.sha256.len())],
                        ckpt.display(),
                        &h[..12]
                    ),
                });
            }
        }
        for (field, v) in [
            ("zeta", t.zeta),
            ("rho", t.rho),
            ("converge_value", t.converge_value),
            ("settle_mm", t.settle_mm.unwrap_or(0.0)),
            ("settle_deg", t.settle_deg.unwrap_or(0.0)),
            ("rest_converge_s", t.rest_converge_s.unwrap_or(0.0)),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::InvalidFile {
                    path: path.to_path_buf(),
                    field: field.into(),
                    message: format!("{v} is not a non-negative number"),
                });
            }
        }
        Ok(t)
    }

    /// The servo settings with these thresholds in place of ζ, ρ and the convergence value.
    pub fn apply(&self, cfg: &ServoConfig) -> ServoConfig {
        let mut c = cfg.clone();
        c.hotswap.zeta = self.zeta;
        c.hotswap.rho = self.rho;
        c.termination.converge_value = self.converge_value;
        if let Some(mm) = self.settle_mm {
            c.termination.settle_mm = mm;
        }
        if let Some(deg) = self.settle_deg {
            c.termination.settle_deg = deg;
        }
        if let Some(s) = self.rest_converge_s {
            c.termination.rest_converge_s = s;
        }
        c
    }

    /// Takes the settle tolerances from the rest stage (the q95 excursions, never below
    /// `cfg`'s) and raises the convergence value to the q95 of the local V̂ at rest if that is
    /// higher (no episode at rest: `cfg`'s tolerances and the value as it was, with a warning);
    /// the rest rule is the q95 of the local network's stalled time before it reaches the goal,
    /// never below two monitor windows (no episode gets there: `cfg`'s, with a warning).
    pub fn apply_rest(&mut self, cfg: &ServoConfig, rest: RestMotion) {
        let term = &cfg.termination;
        if rest.excursion_mm.samples == 0 {
            self.warnings.push(format!(
                "no validation episode came to rest at the goal under the local network within {} s: the settle tolerances stay {} mm / {}°",
                rest.rest_s, term.settle_mm, term.settle_deg
            ));
        } else {
            self.settle_mm = Some(rest.excursion_mm.q95.max(term.settle_mm));
            self.settle_deg = Some(rest.excursion_deg.q95.max(term.settle_deg));
            self.converge_value = self.converge_value.max(rest.local_value.q95);
        }
        if rest.local_stall_before_goal_s.samples == 0 {
            self.warnings.push(format!(
                "no validation episode reached the goal under the local network within {} s: the rest rule stays rest_converge_s = {} s",
                rest.rest_s, term.rest_converge_s
            ));
        } else {
            let floor = 2.0 * cfg.monitor.window_s;
            self.rest_converge_s = Some(rest.local_stall_before_goal_s.q95.max(floor));
        }
        self.evidence.rest = Some(rest);
    }
}

/// Which thresholds a run of the networks (`global`, `local`) uses.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ThresholdChoice {
    /// The calibrated file beside the local checkpoint when there is one, else the
    /// configuration's values (with a notice).
    Auto,
    /// This file (must match the checkpoints).
    File(PathBuf),
    /// The configuration's values, calibrated file or not.
    Config,
}

/// The servo settings a network pair runs with, and a line saying where ζ, ρ and the
/// convergence value came from.
pub fn resolve_thresholds(
    choice: &ThresholdChoice,
    cfg: &ServoConfig,
    global: &Path,
    local: &Path,
) -> Result<(ServoConfig, String)> {
    let from_config = |why: &str| {
        format!(
            "{why}: ζ = {}, ρ = {}, converge_value = {} from the servo config",
            cfg.hotswap.zeta, cfg.hotswap.rho, cfg.termination.converge_value
        )
    };
    let path = match choice {
        ThresholdChoice::Config => return Ok((cfg.clone(), from_config("thresholds"))),
        ThresholdChoice::File(p) => p.clone(),
        ThresholdChoice::Auto => {
            let p = thresholds_path(local);
            if !p.exists() {
                let why = format!(
                    "no calibrated thresholds for {} (run `clf thresholds`; looked for {})",
                    local.display(),
                    p.display()
                );
                return Ok((cfg.clone(), from_config(&why)));
            }
            p
        }
    };
    let t = Thresholds::for_checkpoints(&path, global, local)?;
    let applied = t.apply(cfg);
    let line = format!(
        "calibrated thresholds {}: ζ = {:.3}, ρ = {:.3}, converge_value = {:.3}, settled within {:.1} mm / {:.1}° over {} s, at rest after {} ({} validation episodes, seed {})",
        path.display(),
        t.zeta,
        t.rho,
        t.converge_value,
        applied.termination.settle_mm,
        applied.termination.settle_deg,
        applied.termination.settle_s,
        match applied.termination.rest_converge_s {
            s if s > 0.0 => format!("{s:.1} s without progress under the local network"),
            _ => "never (rest rule off)".into(),
        },
        t.episodes,
        t.seed
    );
    Ok((applied, line))
}
