//! Faults the fake controller can inject, and what it can watch, for testing clf's safety
//! layer at the edges of its timing: a state stream that stalls (a late step as clf sees it:
//! the arm moves on at the last command while clf waits), and a per-cycle probe of the arm
//! (the true lowest fingertip over every controller cycle, not only at clf's steps).

use std::sync::Arc;

/// The RTDE state stream stalls for `duration_s` every `every_s` of controller time (the
/// first stall at `every_s`): no output package leaves the fake in a stall, while the arm
/// keeps following the last command and the watchdog keeps counting. A client that waits
/// for fresh state (clf does) runs its step that much late.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stall {
    pub duration_s: f64,
    pub every_s: f64,
}

impl Stall {
    /// Whether controller time `t` (s) falls in a stall.
    pub fn covers(&self, t: f64) -> bool {
        t >= self.every_s && t % self.every_s < self.duration_s
    }
}

impl std::str::FromStr for Stall {
    type Err = String;
    /// `MS/EVERY_MS`, e.g. `150/500`: 150 ms without state every 500 ms.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let bad = || {
            format!(
                "'{s}': give MS/EVERY_MS (a stall of MS milliseconds every EVERY_MS, 0 < MS < EVERY_MS), e.g. 150/500"
            )
        };
        let (a, b) = s.split_once('/').ok_or_else(bad)?;
        let ms: f64 = a.trim().parse().map_err(|_| bad())?;
        let every: f64 = b.trim().parse().map_err(|_| bad())?;
        if !(ms.is_finite() && every.is_finite() && ms > 0.0 && ms < every) {
            return Err(bad());
        }
        Ok(Stall {
            duration_s: ms * 1e-3,
            every_s: every * 1e-3,
        })
    }
}

/// A function of the joint angles (rad) evaluated after every controller cycle, e.g. the
/// fingertips' height above the table (m); the fake keeps its minimum.
pub type Probe = Arc<dyn Fn(&[f64; 6]) -> f64 + Send + Sync>;

/// The probe and the lowest value it gave.
pub(super) struct Watch {
    pub probe: Probe,
    pub lowest: Option<Lowest>,
}

/// The probe's minimum over every controller cycle since it was set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lowest {
    pub value: f64,
    /// Controller time of the minimum (s).
    pub time_s: f64,
    pub q: [f64; 6],
    /// Cycles probed.
    pub cycles: u64,
}

impl Watch {
    pub fn observe(&mut self, q: &[f64; 6], time_s: f64) {
        let value = (self.probe)(q);
        let cycles = self.lowest.map_or(0, |l| l.cycles) + 1;
        match &mut self.lowest {
            Some(l) if l.value <= value => l.cycles = cycles,
            _ => {
                self.lowest = Some(Lowest {
                    value,
                    time_s,
                    q: *q,
                    cycles,
                })
            }
        }
    }
}
