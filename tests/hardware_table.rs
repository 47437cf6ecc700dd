//! The safety filter on the hardware path, near the table: a policy that pushes the tool down
//! is held above it on the fake controller whatever the config says, and stalls of the state
//! stream inside and past the step deadline, and the watchdog, keep the fingertips off it.

mod common;

use std::time::Duration;

use clf::hw::fake::FakeController;
use clf::robot::JointAngles;
use clf::servo::{OraclePolicy, Outcome};
use common::hw_rig::{low_start, shared_machine_config, sim_rig_parts, PushDown, Rig};

#[test]
fn the_safety_filter_acts_on_the_fake_controller_and_cannot_be_switched_off() {
    let _one_at_a_time = common::real_time();
    let rig = Rig::new();
    let start = low_start(&rig.model);
    let mut cfg = shared_machine_config();
    // Under a 2 Hz watchdog a command may act for 0.5 s on the hardware path, so the table
    // barriers' α is ≈ 0.6/s (1/(e D)): 5 s bring the fingertips from ≈ 6 cm to within a
    // few mm of the margin.
    cfg.control.timeout_s = 5.0;
    // A policy that presses down stalls; the retreat (after 4 s) would lift the arm before
    // the end, and this test is about the filter holding it at the margin.
    cfg.hotswap.retreat_s = 0.0;
    let (fake, mut ur, mut cam) = rig.fake_controller(start, &cfg);
    let e = rig
        .run(
            &cfg,
            &mut ur,
            &mut cam,
            &mut PushDown(rig.model.clone()),
            false,
        )
        .unwrap();
    drop(ur);
    assert_eq!(e.summary.outcome, Outcome::Timeout, "{}", e.summary.reason);
    assert!(e.summary.barrier.steps > 10, "{:?}", e.summary.barrier);
    // The fake arm, not the loop's model of it: its fingertips stay above the table top.
    let tip = fingertips(&rig);
    let lowest = e
        .trace
        .iter()
        .map(|r| tip(r.theta))
        .fold(f64::INFINITY, f64::min);
    let now = tip(fake.state().q);
    assert!(
        lowest > 0.0 && now > 0.0,
        "lowest fingertip {lowest} m, now {now} m"
    );
    assert!(
        now < 0.01,
        "the arm went down to the margin: fingertips {now} m"
    );

    // Off is refused on the hardware path, by name, before anything moves.
    let mut off = cfg.clone();
    off.barrier.enabled = false;
    let (mut robot, mut cam) = sim_rig_parts(&rig, start);
    let err = rig
        .run(&off, &mut robot, &mut cam, &mut OraclePolicy::ur5(), false)
        .unwrap_err()
        .to_string();
    assert!(err.contains("barrier.enabled"), "{err}");
    assert!(!robot.calls.contains(&"command"), "{:?}", robot.calls);
}

/// The fingertips' height above the table top (m) at θ, fully open (as while reaching).
fn fingertips(rig: &Rig) -> impl Fn([f64; 6]) -> f64 + Send + Sync + 'static {
    let geometry = clf::servo::GripperGeometry::from_model(&rig.model).unwrap();
    let chain = rig.model.chain.clone();
    move |q: [f64; 6]| {
        let tool = chain.tool_in_base(&JointAngles::from(q));
        clf::servo::fingertip_height(
            &geometry,
            &tool,
            geometry.max_opening + geometry.inner_offset,
        )
    }
}

/// Has the fake watch the fingertips at every controller cycle.
fn watch_fingertips(rig: &Rig, fake: &FakeController) {
    let tip = fingertips(rig);
    fake.watch(std::sync::Arc::new(move |q: &[f64; 6]| tip(*q)));
}

#[test]
fn stalls_of_the_state_stream_inside_and_past_the_deadline_and_the_watchdog_keep_the_fingertips_off_the_table(
) {
    let _one_at_a_time = common::real_time();
    let rig = Rig::new();
    let start = low_start(&rig.model);
    // Deadline 0.4 s, watchdog 2 Hz: a command may act for up to 0.5 s before the
    // controller stops the program, and the filter is built for that (Δ = 1/watchdog_hz).
    let mut cfg = shared_machine_config();
    cfg.control.timeout_s = 5.0;
    // The fingertips near the table throughout: no retreat home from the push-down stall.
    cfg.hotswap.retreat_s = 0.0;
    // A stall inside the deadline (the run goes on), one past the deadline but inside the
    // watchdog (clf stops the arm when it returns), one past the watchdog (the controller
    // stops the program while clf waits). Each comes when the push-down policy has brought
    // the fingertips close to the table.
    for (stall, ends) in [
        ("150/1300", None),
        ("450/1900", Some("")),
        ("900/2500", Some("the controller stopped clf's program")),
    ] {
        let (fake, mut ur, mut cam) = rig.fake_controller(start, &cfg);
        watch_fingertips(&rig, &fake);
        fake.set_stall(Some(stall.parse().unwrap()));
        let e = rig
            .run(
                &cfg,
                &mut ur,
                &mut cam,
                &mut PushDown(rig.model.clone()),
                false,
            )
            .unwrap();
        drop(ur);
        let until = std::time::Instant::now() + Duration::from_secs(2);
        while fake.state().qd.iter().any(|v| v.abs() > 1e-6) && std::time::Instant::now() < until {
            std::thread::sleep(Duration::from_millis(10));
        }
        let lowest = fake.lowest().unwrap();
        eprintln!(
            "stall {stall}: {:?} ({}), lowest fingertip {:.2} mm at t = {:.2} s over {} cycles",
            e.summary.outcome,
            e.summary.reason,
            lowest.value * 1e3,
            lowest.time_s,
            lowest.cycles
        );
        assert!(fake.stalls() >= 1, "stall {stall}: none injected");
        assert!(
            lowest.value > 0.0,
            "stall {stall}: fingertips {} m",
            lowest.value
        );
        assert!(lowest.cycles > 100, "{lowest:?}");
        match ends {
            // Inside the deadline: the run goes on to its timeout (or, on a starved machine,
            // a missed deadline).
            None => assert!(
                matches!(e.summary.outcome, Outcome::Timeout | Outcome::Stopped),
                "stall {stall}: {:?} {}",
                e.summary.outcome,
                e.summary.reason
            ),
            Some(why) => {
                assert_eq!(e.summary.outcome, Outcome::Stopped, "{}", e.summary.reason);
                assert!(e.summary.reason.contains(why), "{}", e.summary.reason);
            }
        }
        if stall.starts_with("900") {
            assert!(
                fake.log().iter().any(|l| l.contains("watchdog")),
                "{:?}",
                fake.log()
            );
        }
    }
}

#[test]
fn stall_specs_parse_and_cover_the_right_times() {
    use clf::hw::fake::Stall;
    let s: Stall = "150/500".parse().unwrap();
    assert_eq!((s.duration_s, s.every_s), (0.15, 0.5));
    // The first stall begins at 0.5 s; none before.
    assert!(!s.covers(0.0) && !s.covers(0.1) && !s.covers(0.49));
    assert!(s.covers(0.5) && s.covers(0.64) && !s.covers(0.66) && s.covers(1.1));
    for bad in ["150", "0/500", "500/500", "x/500", "150/-1", "NaN/500"] {
        let e = bad.parse::<Stall>().unwrap_err();
        assert!(e.contains("MS/EVERY_MS"), "{bad}: {e}");
    }
}
