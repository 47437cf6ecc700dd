//! The servo loop on the hardware interfaces: the fake controller converges as the simulated
//! arm and the pure simulation do; the safety layer (acceleration clamp, deadline, joint-limit
//! look-ahead, NaN, dry run) stops or holds the arm. The safety filter near the table on the
//! fake controller is tests/hardware_table.rs; replay and interrupts tests/replay.rs; the
//! camera side (sources, calibration, lens) tests/cameras.rs.

mod common;

use std::path::Path;
use std::time::Duration;

use clf::estimator::Estimate;
use clf::hw::sim::{SimClock, SimRobot};
use clf::hw::{Frame, FrameSource};
use clf::render::Appearance;
use clf::robot::{JointAngles, RobotModel};
use clf::scene::Lighting;
use clf::servo::{
    check_grasp, limit_acceleration, run_episode, Episode, EpisodeSetup, GripperGeometry, Network,
    Observation, OraclePolicy, Outcome, Period, ServoConfig, ServoPolicy,
};
use common::hw_rig::{sim_rig_parts, Rig};
use nalgebra::Vector6;
use proptest::prelude::*;

fn final_tool(model: &RobotModel, e: &Episode) -> clf::se3::Pose {
    model
        .chain
        .tool_in_base(&JointAngles::from(e.trace.last().unwrap().theta))
}

#[test]
fn the_loop_on_the_fake_controller_converges_as_the_simulated_arm_and_the_simulation() {
    let _one_at_a_time = common::real_time();
    let rig = Rig::new();
    let start = rig.scene.start_theta().unwrap();
    // The defaults but a 0.4 s step deadline under a 2 Hz watchdog: this test is about where
    // the loop goes, on a CI machine whose two cores are shared (the deadline has its own test).
    let mut cfg = ServoConfig::default();
    cfg.safety.deadline_s = 0.4;
    cfg.safety.watchdog_hz = 2.0;

    let mut sim = SimRobot::new(start, SimClock::Fixed(0.008));
    let mut cam = rig.camera(sim.theta_source());
    let on_sim = rig
        .run(&cfg, &mut sim, &mut cam, &mut OraclePolicy::ur5(), false)
        .unwrap();

    let (fake, mut ur, mut cam) = rig.fake_controller(start, &cfg);
    let on_fake = rig
        .run(&cfg, &mut ur, &mut cam, &mut OraclePolicy::ur5(), false)
        .unwrap();
    drop(ur);

    let mut pure_cfg = cfg.clone();
    pure_cfg.control.period_s = Period::Fixed(0.008);
    let camera = rig.calibration.camera;
    let setup = EpisodeSetup {
        model: &rig.model,
        world: &rig.world,
        camera: &camera,
        scene: &rig.scene,
        start,
        appearance: Appearance::preset(Lighting::Day),
        config: &pure_cfg,
        shift: None,
    };
    let pure = run_episode(&setup, &mut OraclePolicy::ur5(), &mut ()).unwrap();

    for e in [&on_sim, &on_fake] {
        assert_eq!(
            e.summary.outcome,
            Outcome::Converged,
            "{:?}",
            e.summary.reason
        );
        assert_eq!(e.summary.goal, pure.summary.goal);
    }
    let pe = on_sim.summary.pose_error.unwrap();
    assert!(pe.x_cm.hypot(pe.y_cm).hypot(pe.z_cm) < 0.5, "{pe:?}");
    assert!(pe.yaw_deg.abs() < 1.0, "{pe:?}");
    assert_eq!(pure.summary.outcome, Outcome::Grasped);
    // The simulated arm, on a fixed 8 ms clock, ends within 2 mm and 0.5° of the pure
    // simulation (0.72 mm and 0.22° on every run). The fake runs in real time: when the settle
    // test fires after V̂ falls below the convergence value depends on the steps' wall-clock
    // lengths (steps that miss a cycle span two), so its final pose is held to what the loop
    // itself defines, converged on the same goal, and to the simulation's grasp criterion on
    // the cube the pure simulation grasped, not to a distance from the simulated arm or the
    // goal (0.1–0.85 mm from the arm on an idle machine, 1.2 mm on a loaded CI one, and past
    // the 5 mm above from the goal under two busy processes: a bound on the host's timing).
    let p = final_tool(&rig.model, &pure);
    let geometry = GripperGeometry::from_model(&rig.model).unwrap();
    let check = |tool: &clf::se3::Pose, cube: &clf::clf::Cube| {
        let t = &cfg.termination;
        check_grasp(&geometry, &cfg.grasp, t.max_table_penetration, tool, cube)
    };
    let cubes = rig.cubes();
    let target = cubes.iter().find(|c| check(&p, c).success).unwrap();
    for e in [&on_sim, &on_fake] {
        let g = check(&final_tool(&rig.model, e), target);
        assert!(g.success, "{:?}", g.reasons);
    }
    let d = p.inv_mul(&final_tool(&rig.model, &on_sim));
    assert!(
        d.translation.vector.norm() * 1e3 < 2.0,
        "{:?}",
        d.translation
    );
    assert!(clf::se3::rotation_angle(&d.rotation).to_degrees() < 0.5);
    // The loop's clock is the controller's: every step spans a whole number (≥ 1) of its
    // 8 ms cycles, however long the step took on the wall clock (a step that misses a cycle
    // on a shared CI machine spans two; no step is timed by the host).
    for dt in on_fake.trace.windows(2).map(|w| w[1].t - w[0].t) {
        let cycles = dt / 0.008;
        assert!(
            cycles.round() >= 1.0 && (cycles - cycles.round()).abs() < 1e-6,
            "a step of {dt} s is not a whole number of 8 ms cycles"
        );
    }
    assert!(fake.state().qd.iter().all(|v| v.abs() < 1e-3));
    // The approach lasted seconds of the controller's clock (4.5 s on an idle machine), however
    // many steps the host fitted into them.
    let span = on_fake.trace.last().unwrap().t - on_fake.trace[0].t;
    assert!(span > 2.0, "{span} s");
}

proptest! {
    #[test]
    fn the_acceleration_clamp_holds_and_keeps_the_direction_when_it_can(
        w in prop::array::uniform6(-2.0f64..2.0),
        p in prop::array::uniform6(-2.0f64..2.0),
        a in 0.5f64..10.0,
        dt in 0.002f64..0.05,
    ) {
        let (w, p) = (Vector6::from(w), Vector6::from(p));
        let out = limit_acceleration(&w, &p, a, dt);
        prop_assert!((out - p).amax() <= a * dt * (1.0 + 1e-9) + 1e-12);
        // Brute force: is some α w (α ∈ [0, 1]) within the clamp?
        let feasible = (0..=2000).map(|k| k as f64 / 2000.0).rfind(|al| (w * *al - p).amax() <= a * dt);
        if let Some(al) = feasible {
            let alpha = out.dot(&w) / w.norm_squared();
            prop_assert!((out - w * alpha).amax() < 1e-9, "not along w");
            prop_assert!(alpha >= al - 1e-9, "alpha {alpha} < feasible {al}");
        }
    }
}

/// A camera that gets slow after `fast` frames.
struct SlowAfter<F> {
    inner: F,
    fast: u64,
    n: u64,
}

impl<F: FrameSource> FrameSource for SlowAfter<F> {
    fn describe(&self) -> String {
        "slow".into()
    }
    fn next_frame(&mut self) -> clf::Result<Option<Frame>> {
        self.n += 1;
        if self.n > self.fast {
            std::thread::sleep(Duration::from_millis(150));
        }
        self.inner.next_frame()
    }
}

/// V̂ = 1 and ∂V̂ fixed: pushes the arm along −∂V̂ forever (or NaN after `nan_after` calls).
struct Push {
    gradient: [f64; 6],
    nan_after: usize,
    calls: usize,
}

impl ServoPolicy for Push {
    fn name(&self) -> &str {
        "push"
    }
    fn estimate(&mut self, _n: Network, _o: &Observation) -> clf::Result<Estimate> {
        self.calls += 1;
        let v = if self.calls > self.nan_after {
            f64::NAN
        } else {
            1.0
        };
        if v.is_nan() {
            return Err(clf::Error::NonFinite {
                context: "push".into(),
                field: "V̂".into(),
                value: v,
            });
        }
        Ok(Estimate {
            value: v,
            gradient: self.gradient,
        })
    }
}

#[test]
fn a_missed_deadline_stops_the_arm_with_the_reason() {
    let _one_at_a_time = common::real_time();
    let rig = Rig::new();
    let (mut robot, cam) = sim_rig_parts(&rig, rig.scene.start_theta().unwrap());
    let mut slow = SlowAfter {
        inner: cam,
        fast: 5,
        n: 0,
    };
    let e = rig
        .run(
            &ServoConfig::default(),
            &mut robot,
            &mut slow,
            &mut OraclePolicy::ur5(),
            false,
        )
        .unwrap();
    assert_eq!(e.summary.outcome, Outcome::Stopped);
    assert!(
        e.summary.reason.contains("missed the control deadline"),
        "{}",
        e.summary.reason
    );
    assert!(e.summary.error);
    assert_eq!(e.trace.len(), 5);
    assert_eq!(robot.calls.last(), Some(&"stop"));
}

#[test]
fn non_finite_estimates_and_joint_limits_ahead_stop_the_arm() {
    let _one_at_a_time = common::real_time();
    let rig = Rig::new();
    // The stops under test are the estimate's and the joint limit's, not the deadline's
    // (tested above): a 0.3 s deadline inside a 3 Hz watchdog keeps a step the scheduler
    // delays on a busy machine from stopping the run first.
    let mut cfg = ServoConfig::default();
    cfg.safety.deadline_s = 0.3;
    cfg.safety.watchdog_hz = 3.0;
    // NaN on the 4th estimate.
    let (mut robot, mut cam) = sim_rig_parts(&rig, rig.scene.start_theta().unwrap());
    let mut push = Push {
        gradient: [0.0, 0.0, 0.0, 0.0, 0.0, -1.0],
        nan_after: 3,
        calls: 0,
    };
    let e = rig
        .run(&cfg, &mut robot, &mut cam, &mut push, false)
        .unwrap();
    assert_eq!(e.summary.outcome, Outcome::Stopped);
    assert!(
        e.summary.reason.contains("not finite"),
        "{}",
        e.summary.reason
    );
    assert_eq!(robot.calls.last(), Some(&"stop"));

    // Wrist 3 just below its +2π limit, pushed upwards.
    let mut start = rig.scene.start_theta().unwrap();
    start[5] = 2.0 * std::f64::consts::PI - 0.2;
    let (mut robot, mut cam) = sim_rig_parts(&rig, start);
    let mut push = Push {
        gradient: [0.0, 0.0, 0.0, 0.0, 0.0, -1.0],
        nan_after: usize::MAX,
        calls: 0,
    };
    let e = rig
        .run(&cfg, &mut robot, &mut cam, &mut push, false)
        .unwrap();
    assert_eq!(e.summary.outcome, Outcome::Diverged);
    assert!(
        e.summary.reason.contains("would reach"),
        "{}",
        e.summary.reason
    );
    let last = e.trace.last().unwrap();
    assert!(last.theta[5] < 2.0 * std::f64::consts::PI - cfg.safety.joint_margin_rad);
    // The speed never exceeded the cap, nor did it change faster than the clamp.
    for w in e.trace.windows(2) {
        assert!(w[1].theta_dot[5] <= cfg.safety.max_joint_speed + 1e-12);
        let dv = (w[1].theta_dot[5] - w[0].theta_dot[5]).abs();
        assert!(dv <= cfg.safety.max_acceleration * 0.008 + 1e-9, "{dv}");
    }
}

#[test]
fn a_dry_run_streams_and_estimates_without_commanding() {
    let _one_at_a_time = common::real_time();
    let rig = Rig::new();
    let start = rig.scene.start_theta().unwrap();
    let (mut robot, mut cam) = sim_rig_parts(&rig, start);
    let mut cfg = ServoConfig::default();
    cfg.control.timeout_s = 0.1;
    let e = rig
        .run(&cfg, &mut robot, &mut cam, &mut OraclePolicy::ur5(), true)
        .unwrap();
    assert_eq!(e.summary.outcome, Outcome::Timeout);
    assert!(!robot.calls.contains(&"command"));
    assert!(e.trace.len() > 10);
    assert!(e.trace.iter().all(|r| JointAngles::from(r.theta) == start));
    assert!(
        e.trace[0].theta_dot.iter().any(|v| *v != 0.0),
        "the would-be command is traced"
    );
}

#[test]
fn safety_limits_cannot_be_switched_off() {
    let _one_at_a_time = common::real_time();
    for (key, v) in [
        ("max_acceleration", "0.0"),
        ("max_acceleration", "50.0"),
        ("max_joint_speed", "inf"),
        ("max_joint_speed", "5.0"),
        ("deadline_s", "-1.0"),
        ("deadline_s", "nan"),
        ("joint_margin_rad", "0.0"),
        ("watchdog_hz", "0.5"),
        ("watchdog_hz", "1000.0"),
    ] {
        let text = format!("[safety]\n{key} = {v}\n");
        let err = ServoConfig::from_toml_str(&text, Path::new("s.toml"))
            .unwrap_err()
            .to_string();
        assert!(err.contains(&format!("safety.{key}")), "{key} = {v}: {err}");
    }
    // The step deadline must be shorter than the watchdog's period.
    let err = ServoConfig::from_toml_str(
        "[safety]\ndeadline_s = 0.3\nwatchdog_hz = 5.0\n",
        Path::new("s.toml"),
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("safety.deadline_s") && err.contains("watchdog"),
        "{err}"
    );
}

#[test]
fn settings_that_would_defeat_the_safety_layer_are_refused_on_hardware_by_name() {
    let ok = ServoConfig::default();
    ok.validate_for_hardware(Path::new("s.toml")).unwrap();
    for (section, key, v) in [
        ("barrier", "alpha_table", "1e9"),
        ("barrier", "alpha_workspace", "1e9"),
        ("barrier", "alpha_joint", "0.0001"),
        ("barrier", "fingertip_margin", "0.0"),
        ("barrier", "arm_margin", "0.0"),
        ("barrier", "workspace_margin", "0.0"),
        ("barrier", "actuation_lag_s", "0.0"),
        ("barrier", "enabled", "false"),
        ("termination", "max_table_penetration", "10.0"),
    ] {
        let text = format!("[{section}]\n{key} = {v}\n");
        // Valid for simulation (a study may want it), refused for the robot.
        let cfg = ServoConfig::from_toml_str(&text, Path::new("s.toml")).unwrap();
        let err = cfg
            .validate_for_hardware(Path::new("s.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains(&format!("s.toml: {section}.{key}")),
            "{key} = {v}: {err}"
        );
        if key != "enabled" {
            assert!(err.contains("the hardware path allows"), "{err}");
        }
    }
    // Every bound is one the defaults satisfy, so the shipped config runs.
    for (field, lo, hi) in clf::servo::HARDWARE_BOUNDS {
        assert!(lo < hi, "{field}");
    }
}
