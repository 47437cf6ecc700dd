//! `clf servo --robot fake`: the fake UR controller in-process, with the faults it can inject
//! (`--fake-stall`) and what it watches that clf cannot: the fingertips' height at every
//! controller cycle (125 Hz on CB3), through late steps, watchdog trips and the stop, written
//! to `fake.json` beside the run's summary.

use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde::Serialize;

use super::grasp::{fingertip_height, GripperGeometry};
use crate::hw::fake::{FakeController, Lowest, Series, Stall};
use crate::robot::{JointAngles, RobotModel};
use crate::Result;

/// Starts the fake at `start` on a free loopback address, stalling its state stream as
/// `stall` says and watching the fingertips (fully open, as while reaching).
pub(super) fn start_fake(
    series: Series,
    start: JointAngles,
    stall: Option<Stall>,
    model: &RobotModel,
) -> Result<Arc<FakeController>> {
    let fake = Arc::new(FakeController::start_on_free_loopback(
        series,
        start.into(),
    )?);
    let geometry = GripperGeometry::from_model(model)?;
    let chain = model.chain.clone();
    let inner_face = geometry.max_opening + geometry.inner_offset;
    fake.watch(Arc::new(move |q: &[f64; 6]| {
        let tool = chain.tool_in_base(&JointAngles::from(*q));
        fingertip_height(&geometry, &tool, inner_face)
    }));
    fake.set_stall(stall);
    Ok(fake)
}

/// What the fake saw of a run (`fake.json`).
#[derive(Debug, Clone, Serialize)]
pub struct FakeReport {
    /// The fingertips' lowest height above the table top over every controller cycle (m),
    /// until the arm came to rest after the run.
    pub lowest_fingertip_m: f64,
    /// Controller time of that minimum (s) and θ there (rad).
    pub lowest_at_s: f64,
    pub lowest_theta: [f64; 6],
    /// Controller cycles watched.
    pub cycles: u64,
    /// The injected stalls of the state stream: "MS/EVERY_MS", and how many began.
    pub stall: Option<String>,
    pub stalls: u64,
    /// Whether the arm was at rest when the report was taken.
    pub at_rest: bool,
    /// The controller's log: program starts and stops, watchdog trips, stalls.
    pub log: Vec<String>,
}

/// Waits (up to 2 s) for the fake arm to come to rest and clf's program to end after the run,
/// then writes `out/fake.json` (and a line on stderr) and returns it.
pub(super) fn report_fake(
    fake: &FakeController,
    stall: Option<Stall>,
    out: &Path,
) -> Result<FakeReport> {
    let until = Instant::now() + Duration::from_secs(2);
    let rest = |f: &FakeController| f.state().qd.iter().all(|v| v.abs() < 1e-6);
    while (!rest(fake) || fake.program_running()) && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(10));
    }
    let lowest = fake.lowest().unwrap_or(Lowest {
        value: f64::NAN,
        time_s: 0.0,
        q: [0.0; 6],
        cycles: 0,
    });
    let report = FakeReport {
        lowest_fingertip_m: lowest.value,
        lowest_at_s: lowest.time_s,
        lowest_theta: lowest.q,
        cycles: lowest.cycles,
        stall: stall.map(|s| format!("{}/{}", s.duration_s * 1e3, s.every_s * 1e3)),
        stalls: fake.stalls(),
        at_rest: rest(fake),
        log: fake.log(),
    };
    eprintln!(
        "fake controller: lowest fingertip {:.2} mm above the table over {} cycles (t = {:.3} s), {} injected stalls; fake.json",
        report.lowest_fingertip_m * 1e3,
        report.cycles,
        report.lowest_at_s,
        report.stalls
    );
    crate::io::write_atomic(
        &out.join("fake.json"),
        serde_json::to_string_pretty(&report)
            .expect("a report serialises")
            .as_bytes(),
    )?;
    Ok(report)
}
