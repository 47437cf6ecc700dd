//! `clf ur probe`: measures what only the real controller can tell — the timing of its RTDE
//! state stream (period, jitter, missed cycles) and, with motion allowed, the latency from a
//! velocity command to the first state that shows it — as `docs/hardware.md` asks.

use std::time::{Duration, Instant};

use nalgebra::Vector6;
use serde::Serialize;

use super::ur::{UrOptions, UrRobot};
use super::Robot;
use crate::{Error, Result};

/// Summary statistics of a sample (ms).
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Stats {
    pub n: usize,
    pub mean_ms: f64,
    pub sd_ms: f64,
    pub max_ms: f64,
    /// 99.9th percentile (nearest rank).
    pub p999_ms: f64,
}

impl Stats {
    pub fn of(seconds: &[f64]) -> Option<Self> {
        if seconds.is_empty() {
            return None;
        }
        let n = seconds.len();
        let ms: Vec<f64> = seconds.iter().map(|s| s * 1e3).collect();
        let mean = ms.iter().sum::<f64>() / n as f64;
        let var = ms.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n.max(2) - 1) as f64;
        let mut sorted = ms.clone();
        sorted.sort_by(f64::total_cmp);
        let rank = ((0.999 * n as f64).ceil() as usize).clamp(1, n) - 1;
        Some(Stats {
            n,
            mean_ms: mean,
            sd_ms: var.sqrt(),
            max_ms: sorted[n - 1],
            p999_ms: sorted[rank],
        })
    }
}

/// What `clf ur probe` reports.
#[derive(Debug, Clone, Serialize)]
pub struct ProbeReport {
    pub robot: String,
    pub controller_period_ms: f64,
    /// Differences of the controller's `timestamp` between consecutive states.
    pub controller_steps: Stats,
    /// Consecutive states (as this client received them) more than 1.5 controller periods
    /// apart: cycles the controller skipped, or states this client was too slow to see.
    pub missed_cycles: usize,
    /// Arrival times of the states on this host (network + scheduling jitter).
    pub arrival_steps: Stats,
    /// Command → first state whose joint-6 velocity shows it (with `--move`), and the same in
    /// controller cycles.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub command_latency: Option<Stats>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub command_latency_cycles: Option<f64>,
}

/// Streams states for `seconds`; with `move_wrist`, then steps joint 6 to ±`speed` rad/s and
/// back `trials` times (each 0.3 s, alternating direction, so the wrist ends where it
/// started), timing each response.
pub fn probe(
    opts: &UrOptions,
    seconds: f64,
    move_wrist: bool,
    speed: f64,
    trials: usize,
) -> Result<ProbeReport> {
    if !(seconds.is_finite() && seconds > 0.0 && seconds <= 600.0) {
        return Err(Error::Robot(format!(
            "probe: {seconds} s must be in (0, 600]"
        )));
    }
    if !(speed.is_finite() && speed > 0.0 && speed <= 0.25) {
        return Err(Error::Robot(format!(
            "probe: speed {speed} rad/s must be in (0, 0.25]"
        )));
    }
    let mut o = opts.clone();
    o.dry_run = !move_wrist;
    let mut robot = UrRobot::connect(&o)?;
    let period = robot.period_s();
    let mut steps = Vec::new();
    let mut arrivals = Vec::new();
    let start = Instant::now();
    let mut last = robot.read_state()?;
    let mut last_at = Instant::now();
    let hold = |robot: &mut UrRobot| -> Result<()> {
        if move_wrist {
            robot.command_velocity(&Vector6::zeros())
        } else {
            Ok(())
        }
    };
    while start.elapsed().as_secs_f64() < seconds {
        hold(&mut robot)?;
        let s = robot.read_state()?;
        let now = Instant::now();
        steps.push(s.t - last.t);
        arrivals.push(now.duration_since(last_at).as_secs_f64());
        last = s;
        last_at = now;
    }
    let missed = steps.iter().filter(|&&d| d > 1.5 * period).count();
    let mut latencies = Vec::new();
    if move_wrist {
        for k in 0..trials {
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            let mut qd = Vector6::zeros();
            qd[5] = sign * speed;
            let sent = Instant::now();
            robot.command_velocity(&qd)?;
            let mut seen = None;
            while sent.elapsed() < Duration::from_millis(300) {
                let s = robot.read_state()?;
                if seen.is_none() && sign * s.theta_dot[5] > 0.1 * speed {
                    seen = Some(sent.elapsed().as_secs_f64());
                }
                robot.command_velocity(&qd)?;
            }
            robot.stop()?;
            latencies.push(seen.ok_or_else(|| {
                Error::Robot("probe: joint 6 did not move within 0.3 s of the command".into())
            })?);
        }
    }
    let command_latency = Stats::of(&latencies);
    Ok(ProbeReport {
        robot: robot.describe(),
        controller_period_ms: period * 1e3,
        controller_steps: Stats::of(&steps).expect("states were read"),
        missed_cycles: missed,
        arrival_steps: Stats::of(&arrivals).expect("states were read"),
        command_latency_cycles: command_latency.map(|l| l.mean_ms / (period * 1e3)),
        command_latency,
    })
}
