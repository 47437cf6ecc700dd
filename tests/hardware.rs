//! The servo loop on the hardware interfaces: the fake controller converges as the simulated
//! arm and the pure simulation do; the safety layer (acceleration clamp, deadline, joint-limit
//! look-ahead, NaN, dry run) stops or holds the arm; replay of a recording on the fake
//! controller; an interrupt. The camera side (sources, calibration, lens) is tests/cameras.rs.

mod common;

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use clf::estimator::Estimate;
use clf::hw::calib::Calibration;
use clf::hw::camera::FfmpegSource;
use clf::hw::fake::{FakeController, Series};
use clf::hw::sim::{SimCamera, SimClock, SimRobot};
use clf::hw::ur::{UrOptions, UrRobot};
use clf::hw::{Frame, FrameSource, JointState, Robot};
use clf::render::{Appearance, Camera, CameraConfig, SceneRenderer, SimConfig};
use clf::robot::{JointAngles, RobotModel};
use clf::scene::{Lighting, SceneSpec, WorldConfig};
use clf::servo::{
    check_grasp, limit_acceleration, run_episode, run_robot, Episode, EpisodeSetup,
    GripperGeometry, Network, Observation, OraclePolicy, Outcome, Period, RobotRun, ServoConfig,
    ServoPolicy,
};
use nalgebra::{Rotation3, Translation3, Vector3, Vector6};
use proptest::prelude::*;

struct Rig {
    model: RobotModel,
    world: WorldConfig,
    calibration: Calibration,
    scene: SceneSpec,
}

impl Rig {
    fn new() -> Self {
        Rig {
            model: RobotModel::ur5(),
            world: WorldConfig::default(),
            calibration: Calibration::pinhole(Camera::from_config(&CameraConfig::default())),
            scene: common::demo_scene(),
        }
    }

    fn cubes(&self) -> Vec<clf::clf::Cube> {
        self.scene.cubes_with_edge(self.world.cube_edge)
    }

    fn camera(&self, theta: clf::hw::sim::ThetaSource) -> SimCamera {
        let r = SceneRenderer::new(self.model.clone(), SimConfig::default()).unwrap();
        SimCamera::new(
            r,
            self.cubes(),
            Appearance::preset(Lighting::Day),
            0.04,
            theta,
        )
    }

    fn run(
        &self,
        cfg: &ServoConfig,
        robot: &mut dyn Robot,
        frames: &mut dyn FrameSource,
        policy: &mut dyn ServoPolicy,
        dry_run: bool,
    ) -> clf::Result<Episode> {
        let cubes = self.cubes();
        let run = RobotRun {
            model: &self.model,
            world: &self.world,
            calibration: &self.calibration,
            config: cfg,
            cubes: &cubes,
            dry_run,
        };
        run_robot(&run, robot, frames, policy, &mut ())
    }
}

impl Rig {
    /// A fake CB3 controller at `start`, a UR client connected to it with the config's
    /// watchdog, and a simulated camera that follows the fake arm.
    fn fake_controller(
        &self,
        start: JointAngles,
        cfg: &ServoConfig,
    ) -> (std::sync::Arc<FakeController>, UrRobot, SimCamera) {
        let fake = std::sync::Arc::new(
            FakeController::start_on_free_loopback(Series::Cb3, start.into()).unwrap(),
        );
        let mut options = UrOptions::new(&fake.host().to_string());
        options.watchdog_hz = cfg.safety.watchdog_hz;
        let ur = UrRobot::connect(&options).unwrap();
        let f = fake.clone();
        let cam = self.camera(std::sync::Arc::new(move || JointAngles::from(f.state().q)));
        (fake, ur, cam)
    }
}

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

/// Records what the loop asks of the arm.
struct Recording<R> {
    inner: R,
    calls: Vec<&'static str>,
}

impl<R: Robot> Robot for Recording<R> {
    fn describe(&self) -> String {
        self.inner.describe()
    }
    fn read_state(&mut self) -> clf::Result<JointState> {
        self.inner.read_state()
    }
    fn command_velocity(&mut self, v: &Vector6<f64>) -> clf::Result<()> {
        self.calls.push("command");
        self.inner.command_velocity(v)
    }
    fn stop(&mut self) -> clf::Result<()> {
        self.calls.push("stop");
        self.inner.stop()
    }
    fn period_s(&self) -> f64 {
        self.inner.period_s()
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

fn sim_rig_parts(rig: &Rig, start: JointAngles) -> (Recording<SimRobot>, SimCamera) {
    let sim = SimRobot::new(start, SimClock::Fixed(0.008));
    let cam = rig.camera(sim.theta_source());
    (
        Recording {
            inner: sim,
            calls: vec![],
        },
        cam,
    )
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

/// Pushes the tool straight down: V̂ = 1, ∂V̂ = J_z(θ)ᵀ, so eq. (3) commands θ̇ = −J_zᵀ.
struct PushDown(RobotModel);

impl ServoPolicy for PushDown {
    fn name(&self) -> &str {
        "push-down"
    }

    fn estimate(&mut self, _n: Network, o: &Observation) -> clf::Result<Estimate> {
        let gz: Vector6<f64> = self.0.chain.jacobian_base(o.theta).row(5).transpose();
        Ok(Estimate {
            value: 1.0,
            gradient: gz.into(),
        })
    }
}

/// A start with the tool 8 cm above the table over the demo cubes, pointing down.
fn low_start(model: &RobotModel) -> JointAngles {
    let ur = clf::robot::UrGeometry::from_chain(&model.chain).unwrap();
    let r = Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let pose = clf::se3::Pose::from_parts(Translation3::new(0.45, 0.1, 0.08), r);
    ur.solve_tool(&pose)
        .nearest(&JointAngles::from(clf::HOME_THETA))
        .unwrap()
}

/// The defaults but a 0.4 s step deadline under a 2 Hz watchdog: for tests about what the
/// loop does, on a CI machine whose two cores are shared (the deadline has its own test).
fn shared_machine_config() -> ServoConfig {
    let mut cfg = ServoConfig::default();
    cfg.safety.deadline_s = 0.4;
    cfg.safety.watchdog_hz = 2.0;
    cfg
}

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

// ---- replay ----

#[test]
fn a_recorded_session_replays_on_the_fake_controller() {
    let _one_at_a_time = common::real_time();
    common::ffmpeg_available();
    let dir = tempfile::tempdir().unwrap();
    // Record 20 frames of the simulated camera at the scene's start pose.
    let rig = Rig::new();
    let start = rig.scene.start_theta().unwrap();
    let mut cam = rig.camera(std::sync::Arc::new(move || start));
    for k in 0..20 {
        let f = cam.next_frame().unwrap().unwrap();
        f.image
            .save_png(dir.path().join(format!("f{k:03}.png")))
            .unwrap();
    }
    let video = dir.path().join("session.avi");
    let st = Command::new("ffmpeg")
        .args([
            "-hide_banner",
            "-loglevel",
            "error",
            "-y",
            "-framerate",
            "10",
            "-i",
        ])
        .arg(dir.path().join("f%03d.png"))
        .args(["-c:v", "mjpeg", "-q:v", "2"])
        .arg(&video)
        .status()
        .unwrap();
    assert!(st.success());
    let models = concat!(env!("CARGO_MANIFEST_DIR"), "/models/cpu");
    let replay = |name: &str, extra: &[&str]| -> (serde_json::Value, Vec<serde_json::Value>) {
        let out = dir.path().join(name);
        // A shared CI machine: the child competes with the test harness, so allow a 0.4 s
        // step under a 2 Hz watchdog (the defaults are 0.1 s and 5 Hz).
        let cfg = dir.path().join("servo.toml");
        std::fs::write(&cfg, "[safety]\ndeadline_s = 0.4\nwatchdog_hz = 2.0\n").unwrap();
        let o = Command::new(env!("CARGO_BIN_EXE_clf"))
            .args(["servo", "--robot", "fake", "--camera"])
            .arg(&video)
            .args(["--policy", "network", "--global"])
            .arg(format!("{models}/global-siamese.safetensors"))
            .arg("--local")
            .arg(format!("{models}/local-siamese.safetensors"))
            .arg("--scene")
            .arg(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/configs/scenes/demo.toml"
            ))
            .arg("--config")
            .arg(&cfg)
            // The replay mechanics, whatever thresholds the shipped pair was calibrated with.
            .args(["--thresholds", "config"])
            .arg("--out")
            .arg(&out)
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(out.join("clf.png").exists() && out.join("final.png").exists());
        let s = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
            .unwrap();
        let rows = std::fs::read_to_string(out.join("trace.jsonl"))
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        (s, rows)
    };
    // Dry run: every recorded frame through the networks, the fake arm still.
    let (s, rows) = replay("dry", &["--dry-run"]);
    assert_eq!(s["outcome"], "stopped", "{s}");
    assert_eq!(s["reason"], "the camera stream ended");
    assert!(rows.len() >= 10, "{} rows", rows.len());
    assert!(rows
        .iter()
        .all(|r| r["value_hat"].as_f64().unwrap().is_finite()));
    assert!(rows.iter().all(|r| r["theta"] == rows[0]["theta"]));
    // Live: the fake arm follows the commands until the recording ends or the safety layer
    // stops it (the recorded frames do not follow the fake arm), never with an error.
    let recording = dir.path().join("again.avi");
    let (s, rows) = replay("live", &["--record", recording.to_str().unwrap()]);
    let outcome = s["outcome"].as_str().unwrap();
    assert!(outcome == "stopped" || outcome == "diverged", "{s}");
    assert_eq!(s["error"], false, "{s}");
    assert!(rows.len() >= 5, "{} rows", rows.len());
    assert_ne!(rows.last().unwrap()["theta"], rows[0]["theta"]);
    // --record wrote the frames the loop used (the warm-up frame and one per step).
    let mut back = FfmpegSource::open(recording.to_str().unwrap(), 1280, 768).unwrap();
    let mut n = 0;
    while back.next_frame().unwrap().is_some() {
        n += 1;
    }
    assert!(
        n >= rows.len() / 2 && n <= rows.len() + 1,
        "{n} frames for {} steps",
        rows.len()
    );
}

#[test]
fn an_interrupt_stops_the_fake_arm_by_clf_before_the_watchdog_and_keeps_the_run() {
    let _one_at_a_time = common::real_time();
    let rig = Rig::new();
    let start = low_start(&rig.model);
    let mut cfg = shared_machine_config();
    cfg.control.timeout_s = 30.0;
    let (fake, mut ur, mut cam) = rig.fake_controller(start, &cfg);
    clf::interrupt::clear();
    // SIGINT's handler does exactly this; the push-down policy keeps the arm busy.
    let signal = std::thread::spawn(|| {
        std::thread::sleep(std::time::Duration::from_millis(800));
        clf::interrupt::request();
    });
    let e = rig.run(
        &cfg,
        &mut ur,
        &mut cam,
        &mut PushDown(rig.model.clone()),
        false,
    );
    signal.join().unwrap();
    clf::interrupt::clear();
    let e = e.unwrap();
    // At rest when the run returns: clf held the arm (speedj to zero) before anything else.
    assert!(fake.state().qd.iter().all(|v| v.abs() < 1e-3));
    drop(ur);
    assert_eq!(e.summary.outcome, Outcome::Stopped, "{}", e.summary.reason);
    assert!(
        e.summary.reason.contains("interrupted"),
        "{}",
        e.summary.reason
    );
    assert!(e.summary.error, "an interrupted run exits non-zero");
    assert!(e.trace.len() > 5 && e.summary.sim_time_s < 5.0);
    // clf stopped the arm and ended its program itself; the watchdog never had to.
    // The client's exit ends the program within a few controller cycles (waited for, not slept
    // for: a loaded machine can hold the fake's thread past a fixed sleep).
    let exited = |log: &[String]| log.iter().any(|l| l.contains("program exited"));
    assert!(
        common::wait_until(Duration::from_secs(5), || exited(&fake.log())),
        "{:#?}",
        fake.log()
    );
    let log = fake.log();
    assert!(
        !log.iter().any(|l| l.contains("RTDE input watchdog")),
        "{log:#?}"
    );
}
