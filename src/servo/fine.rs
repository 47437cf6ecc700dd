//! The fine local stage: a second local network on a tighter crop around the tool that
//! drives the last centimetres (probe 29v, reports/cpu/reality-gap/probes/README.md).
//!
//! Section III-D hands control from the global network to the local one when the global V̂
//! falls below ζ. The fine stage repeats that rule one level down, inside the local network's
//! time: while the local network drives, its V̂ < ζ_f hands the estimate to the fine
//! network, whose V̂ > ζ_f + ρ_f hands it back. Both networks estimate the same V_η of
//! eq. (2), so ζ_f is a level of that function: the fine checkpoint's own `clf thresholds`
//! calibration, where the goal cube lies whole in its crop. The servo loop sees one local
//! network; the global ↔ local hot swap and its ζ, ρ are the pair's. The convergence value,
//! settle tolerances and rest rule come from the fine calibration, since the arm converges
//! under the fine network.
//!
//! With `blend` the fine stage does not take the estimate over but joins it: below ζ_f the
//! estimate is the mean of both networks' (V̂ and ∂V̂), whose hand-back is the mean's
//! V̂ > ζ_f + ρ_f (probe 29as). Both estimate the same V_η, so their mean does too, and it
//! is a cLf where both are (the mean of two functions with a common minimum and gradients
//! that point away from it has that minimum and such gradients); a stationary point of the
//! mean that is not the goal needs the two gradients to cancel, where each network alone
//! stops at its own (the coarse one between two cubes, the fine one off in depth). The
//! convergence value is the mean of the two calibrations' (each the q95 of its network's V̂
//! at the goal on the same validation states).

use std::path::{Path, PathBuf};

use super::config::ServoConfig;
use super::thresholds::{thresholds_path, Thresholds};
use crate::estimator::Estimate;
use crate::{Error, Result};

/// A fine stage as given on the command line: its checkpoint, the side of its crop (raw
/// pixels) and its calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct FineSpec {
    pub checkpoint: PathBuf,
    /// `views.local_crop` of the fine network's training data (raw pixels).
    pub crop: usize,
    /// The fine calibration: its ζ is ζ_f (the local V̂ below which the fine network takes
    /// the estimate), its ρ is ρ_f (the fine network keeps it while its V̂ ≤ ζ_f + ρ_f), and
    /// its termination values (convergence value, settle, rest rule) are the loop's.
    pub thresholds: Box<Thresholds>,
    /// The file the calibration came from.
    pub thresholds_file: PathBuf,
    /// Below ζ_f the estimate is the mean of both networks' instead of the fine one's.
    pub blend: bool,
}

impl FineSpec {
    /// The fine stage of `checkpoint` (given by the flag `flag`) with a crop of `crop` raw
    /// pixels, calibrated by `<checkpoint stem>.thresholds.json`, which `clf thresholds
    /// --global G --local FINE --sim-config FILE` writes (FILE's `views.local_crop` the
    /// fine crop), for the global network `global`.
    pub fn resolve(checkpoint: &Path, crop: usize, global: &Path, flag: &str) -> Result<Self> {
        if crop < 8 {
            return Err(Error::InvalidArgument {
                flag: "--fine-crop".into(),
                field: crop.to_string(),
                message: "the fine crop's side must be at least 8 raw pixels".into(),
            });
        }
        if !checkpoint.is_file() {
            return Err(Error::InvalidArgument {
                flag: flag.into(),
                field: checkpoint.display().to_string(),
                message: "checkpoint not found".into(),
            });
        }
        let file = thresholds_path(checkpoint);
        if !file.exists() {
            return Err(Error::InvalidArgument {
                flag: flag.into(),
                field: file.display().to_string(),
                message: format!(
                    "no calibration beside the fine checkpoint: run `clf thresholds --global {} --local {} --sim-config FILE` with FILE's views.local_crop = {crop}",
                    global.display(),
                    checkpoint.display()
                ),
            });
        }
        let t = Thresholds::for_checkpoints(&file, global, checkpoint)?;
        Ok(FineSpec {
            checkpoint: checkpoint.to_path_buf(),
            crop,
            thresholds: Box::new(t),
            thresholds_file: file,
            blend: false,
        })
    }

    /// The stage a command line names: `fine` (given by the flag `flag`) with its `crop`
    /// (`--fine-crop`) for the global network `global`, blended when `blend`; `None` unless
    /// all three are given ([`FineSpec::resolve`] checks them).
    pub fn from_flags(
        fine: Option<&Path>,
        crop: Option<usize>,
        global: Option<&Path>,
        flag: &str,
        blend: bool,
    ) -> Result<Option<Self>> {
        match (fine, crop, global) {
            (Some(f), Some(crop), Some(g)) => {
                Ok(Some(Self::resolve(f, crop, g, flag)?.blended(blend)))
            }
            _ => Ok(None),
        }
    }

    /// The same stage, blended with the coarse network below ζ_f when `blend`.
    pub fn blended(mut self, blend: bool) -> Self {
        self.blend = blend;
        self
    }

    /// The pair's servo settings (`cfg`, the pair's calibration applied) with the fine
    /// calibration's termination values (the global ↔ local ζ and ρ stay the pair's); with
    /// `blend` the convergence value is the mean of the pair's and the fine one's.
    pub fn apply(&self, cfg: &ServoConfig) -> ServoConfig {
        let mut c = self.thresholds.apply(cfg);
        c.hotswap.zeta = cfg.hotswap.zeta;
        c.hotswap.rho = cfg.hotswap.rho;
        if self.blend {
            c.termination.converge_value =
                0.5 * (cfg.termination.converge_value + self.thresholds.converge_value);
        }
        c
    }

    /// A line for reports: where the fine stage's values came from.
    pub fn describe(&self) -> String {
        format!(
            "fine local stage {} ({} px crop{}): ζ_f = {:.3}, ρ_f = {:.3}, converge_value = {:.3}{} from {}",
            self.checkpoint.display(),
            self.crop,
            if self.blend { ", blended" } else { "" },
            self.thresholds.zeta,
            self.thresholds.rho,
            self.thresholds.converge_value,
            if self.blend {
                " (the loop's: its mean with the pair's)"
            } else {
                ""
            },
            self.thresholds_file.display()
        )
    }
}

/// Which local network gives the estimate: the switching rule of the fine stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FineSwitch {
    pub zeta: f64,
    pub rho: f64,
    /// The fine network has the estimate (with `blend`: a share of it).
    pub active: bool,
    /// Below ζ_f the estimate is the mean of both networks'.
    pub blend: bool,
}

impl FineSwitch {
    /// The switch of a fine stage, on the coarse network.
    pub fn of(spec: &FineSpec) -> Self {
        FineSwitch {
            blend: spec.blend,
            ..Self::new(spec.thresholds.zeta, spec.thresholds.rho)
        }
    }

    pub fn new(zeta: f64, rho: f64) -> Self {
        FineSwitch {
            zeta,
            rho,
            active: false,
            blend: false,
        }
    }

    /// Feeds the V̂ of the network that gave this step's estimate; `true` when it hands the
    /// estimate to the other one (the coarse one's V̂ < ζ_f, or the fine one's > ζ_f + ρ_f).
    pub fn update(&mut self, value: f64) -> bool {
        let switch = if self.active {
            value > self.zeta + self.rho
        } else {
            value < self.zeta
        };
        self.active ^= switch;
        switch
    }
}

/// One local step of a policy with a fine stage: `coarse` and `fine` compute each network's
/// estimate (rendering its view); the one the switch holds runs, and on a hand-over the
/// other runs too and gives the step's estimate, as the global → local swap does.
pub fn staged_estimate(
    switch: &mut FineSwitch,
    mut coarse: impl FnMut() -> Result<Estimate>,
    mut fine: impl FnMut() -> Result<Estimate>,
) -> Result<Estimate> {
    if switch.blend {
        return blended_estimate(switch, coarse, fine);
    }
    let first = if switch.active { fine()? } else { coarse()? };
    if !switch.update(first.value) {
        return Ok(first);
    }
    if switch.active {
        fine()
    } else {
        coarse()
    }
}

/// [`staged_estimate`] with `blend`: the coarse network runs every step; below ζ_f the fine
/// one runs too and the step's estimate is their mean, until the mean's V̂ exceeds ζ_f + ρ_f,
/// whose step is the coarse network's alone.
fn blended_estimate(
    switch: &mut FineSwitch,
    mut coarse: impl FnMut() -> Result<Estimate>,
    mut fine: impl FnMut() -> Result<Estimate>,
) -> Result<Estimate> {
    let was_active = switch.active;
    let c = coarse()?;
    if !was_active && !switch.update(c.value) {
        return Ok(c);
    }
    let f = fine()?;
    let mean = Estimate {
        value: 0.5 * (c.value + f.value),
        gradient: std::array::from_fn(|i| 0.5 * (c.gradient[i] + f.gradient[i])),
    };
    if was_active && switch.update(mean.value) {
        return Ok(c);
    }
    Ok(mean)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn est(value: f64) -> Estimate {
        Estimate {
            value,
            gradient: [value; 6],
        }
    }

    #[test]
    fn the_fine_network_takes_over_below_zeta_and_hands_back_above_zeta_plus_rho() {
        let mut s = FineSwitch::new(0.2, 0.02);
        // (coarse V̂, fine V̂) each step; the estimate is the fine one's once coarse < 0.2,
        // until the fine one exceeds 0.22.
        let steps = [
            (0.30, 0.5, 0.30),
            (0.21, 0.5, 0.21),
            (0.19, 0.18, 0.18), // hand-over: the fine network gives this step's estimate
            (0.5, 0.21, 0.21),  // within the hysteresis: stays fine
            (0.5, 0.219, 0.219),
            (0.15, 0.23, 0.15), // above ζ_f + ρ_f: back to coarse, whose estimate it is
            (0.21, 0.1, 0.21),
        ];
        for (k, (c, f, want)) in steps.into_iter().enumerate() {
            let (mut nc, mut nf) = (0, 0);
            let e = staged_estimate(
                &mut s,
                || {
                    nc += 1;
                    Ok(est(c))
                },
                || {
                    nf += 1;
                    Ok(est(f))
                },
            )
            .unwrap();
            assert_eq!(e.value, want, "step {k}");
            // One network a step, both on a hand-over step.
            let handover = k == 2 || k == 5;
            assert_eq!(nc + nf, if handover { 2 } else { 1 }, "step {k}");
        }
    }

    #[test]
    fn a_blended_stage_averages_both_networks_below_zeta_and_hands_back_on_the_mean() {
        let mut s = FineSwitch {
            blend: true,
            ..FineSwitch::new(0.2, 0.02)
        };
        // (coarse V̂, fine V̂, the step's V̂, networks run).
        let steps = [
            (0.30, 0.9, 0.30, 1),  // above ζ_f: the coarse network alone
            (0.19, 0.05, 0.12, 2), // hand-over: the mean from this step on
            (0.30, 0.12, 0.21, 2), // the mean within the hysteresis
            (0.30, 0.16, 0.30, 2), // the mean 0.23 > ζ_f + ρ_f: the coarse network's
            (0.25, 0.0, 0.25, 1),
        ];
        for (k, (c, f, want, runs)) in steps.into_iter().enumerate() {
            let (mut nc, mut nf) = (0, 0);
            let e = staged_estimate(
                &mut s,
                || {
                    nc += 1;
                    Ok(Estimate {
                        value: c,
                        gradient: [1.0, 0.0, 0.0, 0.0, 0.0, -2.0],
                    })
                },
                || {
                    nf += 1;
                    Ok(Estimate {
                        value: f,
                        gradient: [0.0, 3.0, 0.0, 0.0, 0.0, 4.0],
                    })
                },
            )
            .unwrap();
            assert!((e.value - want).abs() < 1e-12, "step {k}: {}", e.value);
            assert_eq!((nc, nf), (1, runs - 1), "step {k}");
            let g = if runs == 2 && want != c {
                [0.5, 1.5, 0.0, 0.0, 0.0, 1.0]
            } else {
                [1.0, 0.0, 0.0, 0.0, 0.0, -2.0]
            };
            assert_eq!(e.gradient, g, "step {k}");
        }
    }

    #[test]
    fn an_error_of_either_network_is_returned() {
        let mut s = FineSwitch::new(0.2, 0.02);
        let r = staged_estimate(&mut s, || Ok(est(0.1)), || Err(Error::NoGoals));
        assert!(matches!(r, Err(Error::NoGoals)));
    }
}
