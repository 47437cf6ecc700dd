//! The closed-loop servo: the oracle converges and grasps, divergence and non-finite outputs
//! stop the arm, dynamic scenes are followed, the grasp criterion and the hot-swap threshold
//! hold geometrically, bad input is refused (the switching rule itself: tests/hotswap.rs).

mod common;

use std::path::Path;

use clf::clf::Cube;
use clf::estimator::Estimate;
use clf::render::{Appearance, Camera, CameraConfig, SceneRenderer, SimConfig};
use clf::robot::{JointAngles, RobotModel};
use clf::scene::{Lighting, SceneSpec, WorldConfig};
use clf::servo::{
    check_grasp, run_episode, EpisodeSetup, GraspConfig, GripperGeometry, HotSwapConfig, Network,
    Observation, OraclePolicy, Outcome, Period, ServoConfig, ServoPolicy, ShiftSpec, TrialShift,
};
use clf::Error;
use nalgebra::{Point3, Rotation3, Translation3, Vector3};
use rand::Rng;

fn fixed_config() -> ServoConfig {
    let mut cfg = ServoConfig::default();
    cfg.control.period_s = Period::Fixed(0.02);
    cfg
}

struct Rig {
    model: RobotModel,
    world: WorldConfig,
    camera: Camera,
}

impl Rig {
    fn new() -> Self {
        Rig {
            model: RobotModel::ur5(),
            world: WorldConfig::default(),
            camera: Camera::from_config(&CameraConfig::default()),
        }
    }

    fn run(
        &self,
        scene: &SceneSpec,
        start: JointAngles,
        cfg: &ServoConfig,
        policy: &mut dyn ServoPolicy,
    ) -> clf::servo::Episode {
        self.run_shifted(scene, start, cfg, policy, None)
    }

    fn run_shifted(
        &self,
        scene: &SceneSpec,
        start: JointAngles,
        cfg: &ServoConfig,
        policy: &mut dyn ServoPolicy,
        shift: Option<&TrialShift>,
    ) -> clf::servo::Episode {
        let setup = EpisodeSetup {
            model: &self.model,
            world: &self.world,
            camera: &self.camera,
            scene,
            start,
            appearance: Appearance::preset(Lighting::Day),
            config: cfg,
            shift,
        };
        run_episode(&setup, policy, &mut ()).unwrap()
    }
}

fn scene_of(cubes: &[([f64; 2], f64)], events: &str) -> SceneSpec {
    let mut text = String::new();
    for (p, yaw) in cubes {
        text += &format!(
            "[[cubes]]\nposition = [{}, {}]\nyaw_deg = {yaw}\n",
            p[0], p[1]
        );
    }
    text += events;
    SceneSpec::from_toml_str(&text, Path::new("test.toml")).unwrap()
}

/// A scene of these cubes and no events.
fn scene_with(cubes: &[Cube]) -> SceneSpec {
    let spec: Vec<([f64; 2], f64)> = cubes
        .iter()
        .map(|c| (c.position_xy, c.yaw.to_degrees()))
        .collect();
    scene_of(&spec, "")
}

fn home() -> JointAngles {
    JointAngles::from(clf::HOME_THETA)
}

#[test]
fn oracle_converges_and_grasps_from_twenty_random_starts_and_scenes() {
    let rig = Rig::new();
    let cfg = fixed_config();
    let mut rng = common::rng(11);
    for trial in 0..20 {
        let want = 1 + trial % 3;
        let cubes = loop {
            let c = rig.world.sample_cubes(&mut rng);
            if c.len() == want {
                break c;
            }
        };
        let scene = scene_with(&cubes);
        let start = clf::servo::random_start(&rig.model, &mut rng).unwrap();
        let ep = rig.run(&scene, start, &cfg, &mut OraclePolicy::ur5());
        let s = &ep.summary;
        assert_eq!(
            s.outcome,
            Outcome::Grasped,
            "trial {trial} ({want} cubes): {}",
            s.reason
        );
        let e = s.pose_error.unwrap();
        assert!(
            e.distance_cm() < 1.0 && e.yaw_deg.abs() < 2.0,
            "trial {trial}: {e:?}"
        );
        // V_η = V̂ (oracle) never rises while the nearest goal stays the same.
        for w in ep.trace.windows(2) {
            if w[0].goal == w[1].goal && w[1].phase == clf::servo::Phase::Reach {
                assert!(
                    w[1].value_true_eta <= w[0].value_true_eta + 1e-9,
                    "trial {trial} t {}",
                    w[1].t
                );
            }
        }
        assert!(s.switches.iter().any(|sw| sw.to == Network::Local));
    }
}

/// The largest rise of the true V_η over the reach while the goal stays the same: how far the
/// arm overshoots and comes back.
fn largest_rise(ep: &clf::servo::Episode) -> f64 {
    let reach: Vec<_> = ep
        .trace
        .iter()
        .filter(|r| r.phase == clf::servo::Phase::Reach)
        .collect();
    let mut rise: f64 = 0.0;
    let mut low = f64::INFINITY;
    for (k, r) in reach.iter().enumerate() {
        if k > 0 && r.goal != reach[k - 1].goal {
            low = f64::INFINITY;
        }
        low = low.min(r.value_true_eta);
        rise = rise.max(r.value_true_eta - low);
    }
    rise
}

/// The exact cLf of what a late frame shows: the oracle at the θ of the frame's instant, as a
/// perfect camera-based estimator is under latency.
struct LateOracle(OraclePolicy);

impl ServoPolicy for LateOracle {
    fn name(&self) -> &str {
        "late-oracle"
    }
    fn estimate(&mut self, n: Network, obs: &Observation) -> clf::Result<Estimate> {
        let seen = obs.seen.expect("a shifted episode has a seen world");
        let late = Observation {
            theta: &seen.theta,
            ..*obs
        };
        self.0.estimate(n, &late)
    }
}

#[test]
fn with_the_stopping_limit_a_late_frame_and_a_lagged_arm_do_not_overshoot_the_goal() {
    // The frame is 60 ms old and the arm follows θ̇ through a 30 ms first-order lag within
    // 4 rad/s² (a UR under speedj): eq. (3) unlimited brings the arm to the goal faster than
    // it can brake, and it overshoots; limited to the stopping speed it comes to rest without
    // climbing back.
    let rig = Rig::new();
    let spec = ShiftSpec::parse("latency_ms=60,lag_ms=30", "--shift").unwrap();
    let mut rng = common::rng(17);
    let (mut worst_on, mut worst_off, mut missed_off) = (0.0f64, 0.0f64, 0);
    for trial in 0..6 {
        let cubes = rig.world.sample_cubes(&mut rng);
        let scene = scene_with(&cubes);
        let start = clf::servo::random_start(&rig.model, &mut rng).unwrap();
        let mut cfg = fixed_config();
        let shift = TrialShift::draw(&spec, 3, trial, cfg.safety.max_acceleration);
        let late = || LateOracle(OraclePolicy::ur5());
        let on = rig.run_shifted(&scene, start, &cfg, &mut late(), Some(&shift));
        assert_eq!(on.summary.outcome, Outcome::Grasped, "trial {trial}");
        worst_on = worst_on.max(largest_rise(&on));
        cfg.control.stopping = false;
        let off = rig.run_shifted(&scene, start, &cfg, &mut late(), Some(&shift));
        worst_off = worst_off.max(largest_rise(&off));
        if off.summary.outcome != Outcome::Grasped {
            missed_off += 1;
        }
    }
    eprintln!("largest rise of V_eta: stopping on {worst_on:.4}, off {worst_off:.4}");
    // Measured: 0.064 with the limit, 3.5 without it, and without it all 6 time out (the arm
    // circles the goal, never settling).
    assert!(worst_on < 0.1, "with the limit: {worst_on}");
    assert!(worst_off > 1.0, "without it: {worst_off}");
    assert!(
        missed_off >= 3,
        "without the limit {missed_off} of 6 missed"
    );
}

/// The oracle's estimate with the gradient reversed: drives the arm up the cLf.
struct PushAway(OraclePolicy);

impl ServoPolicy for PushAway {
    fn name(&self) -> &str {
        "push-away"
    }
    fn estimate(&mut self, n: Network, obs: &Observation) -> clf::Result<Estimate> {
        let mut e = self.0.estimate(n, obs)?;
        e.gradient = e.gradient.map(|g| -g);
        Ok(e)
    }
}

#[test]
fn a_policy_that_pushes_away_is_stopped_as_divergent() {
    let rig = Rig::new();
    let scene = scene_of(&[([0.45, 0.1], 0.0)], "");
    let mut cfg = fixed_config();
    cfg.control.timeout_s = 30.0;
    // At full speed the arm leaves the camera view before V̂ has risen for long.
    let fast = rig.run(&scene, home(), &cfg, &mut PushAway(OraclePolicy::ur5()));
    assert_eq!(
        fast.summary.outcome,
        Outcome::Diverged,
        "{}",
        fast.summary.reason
    );
    // Slowly, the rising V̂ itself triggers the stop, and the progress monitor flags it
    // before that.
    cfg.control.velocity_scale = 0.05;
    let ep = rig.run(&scene, home(), &cfg, &mut PushAway(OraclePolicy::ur5()));
    let s = &ep.summary;
    assert_eq!(s.outcome, Outcome::Diverged, "{}", s.reason);
    assert!(s.reason.contains("V̂ rose"), "{}", s.reason);
    let t_div = cfg.termination.diverge_window_s + cfg.termination.diverge_time_s;
    assert!(s.sim_time_s < t_div + 0.1, "{}", s.sim_time_s);
    let first_flag = ep.trace.iter().find(|r| r.no_progress).map(|r| r.t);
    assert!(
        first_flag.is_some_and(|t| t < s.sim_time_s),
        "{first_flag:?}"
    );
}

/// The oracle with V̂ raised by a constant: a learned cLf that floors above the convergence
/// value at the goal, with an exact gradient (the arm reaches the goal and rests there).
struct Floored(OraclePolicy, f64);

impl ServoPolicy for Floored {
    fn name(&self) -> &str {
        "floored"
    }
    fn estimate(&mut self, n: Network, obs: &Observation) -> clf::Result<Estimate> {
        let mut e = self.0.estimate(n, obs)?;
        e.value += self.1;
        Ok(e)
    }
}

#[test]
fn a_floored_cl_f_at_rest_under_the_local_network_converges_by_the_rest_rule_only() {
    let rig = Rig::new();
    let scene = scene_of(&[([0.45, 0.1], 20.0)], "");
    let mut cfg = fixed_config();
    cfg.control.timeout_s = 12.0;
    cfg.hotswap.zeta = 0.3;
    // V̂ never falls below 0.1 > converge_value: without the rest rule the arm rests at the
    // goal until the time limit.
    let floor = 0.1;
    let off = rig.run(
        &scene,
        home(),
        &cfg,
        &mut Floored(OraclePolicy::ur5(), floor),
    );
    assert_eq!(
        off.summary.outcome,
        Outcome::Timeout,
        "{}",
        off.summary.reason
    );
    assert!(!off.summary.at_rest);
    assert!(off.summary.pose_error.unwrap().distance_cm() < 1.0);
    // With it, the episode converges 1.5 s of stalled time after the hand-over, and grasps.
    cfg.termination.rest_converge_s = 1.5;
    let on = rig.run(
        &scene,
        home(),
        &cfg,
        &mut Floored(OraclePolicy::ur5(), floor),
    );
    let s = &on.summary;
    assert_eq!(s.outcome, Outcome::Grasped, "{}", s.reason);
    assert!(s.at_rest);
    let handover = s
        .switches
        .iter()
        .rfind(|sw| sw.to == Network::Local)
        .expect("handed over")
        .t;
    let reach: Vec<_> = on
        .trace
        .iter()
        .filter(|r| r.phase == clf::servo::Phase::Reach)
        .collect();
    let end = reach.last().unwrap().t;
    // The stalled time since the hand-over, summed from the trace: the rule's 1.5 s.
    let stalled: f64 = reach
        .windows(2)
        .filter(|w| w[1].t > handover && w[1].no_progress)
        .map(|w| w[1].t - w[0].t)
        .sum();
    assert!(
        (stalled - 1.5).abs() <= 0.021,
        "stalled {stalled} s, end {end}, swap {handover}"
    );
    assert!(end < off.summary.sim_time_s - 1.0);
    // The exact cLf settles below the convergence value first: the rule never fires.
    let exact = rig.run(&scene, home(), &cfg, &mut OraclePolicy::ur5());
    assert_eq!(exact.summary.outcome, Outcome::Grasped);
    assert!(!exact.summary.at_rest);
    // Under the global network alone (no hot swap) it does not apply.
    cfg.hotswap.enabled = false;
    let global = rig.run(
        &scene,
        home(),
        &cfg,
        &mut Floored(OraclePolicy::ur5(), floor),
    );
    assert_eq!(
        global.summary.outcome,
        Outcome::Timeout,
        "{}",
        global.summary.reason
    );
    // What `clf thresholds` measures for the rule, on a trace of known rows (0.02 s apart):
    // stalled steps under the local network count from its latest take-over to the first
    // step at the goal; a stall before a hand-back to the global network does not.
    let mut trace = off.trace[..120].to_vec();
    for (i, r) in trace.iter_mut().enumerate() {
        r.network = if (40..50).contains(&i) {
            Network::Global
        } else {
            Network::Local
        };
        r.no_progress = (20..30).contains(&i) || (60..70).contains(&i) || i >= 101;
        r.value_true_eta = if i == 100 { 0.01 } else { 1.0 };
    }
    let s = clf::eval::local_stall_before_goal(&trace, 0.02).unwrap();
    assert!((s - 0.2).abs() < 1e-9, "{s}");
    trace[100].value_true_eta = 1.0;
    assert_eq!(clf::eval::local_stall_before_goal(&trace, 0.02), None);
}

/// Returns NaN after `after` calls.
struct NanAfter(OraclePolicy, usize);

impl ServoPolicy for NanAfter {
    fn name(&self) -> &str {
        "nan"
    }
    fn estimate(&mut self, n: Network, obs: &Observation) -> clf::Result<Estimate> {
        if self.1 == 0 {
            return Err(Error::NonFinite {
                context: "network output".into(),
                field: "V̂".into(),
                value: f64::NAN,
            });
        }
        self.1 -= 1;
        self.0.estimate(n, obs)
    }
}

#[test]
fn a_non_finite_output_stops_the_arm_at_once_with_a_message() {
    let rig = Rig::new();
    let scene = scene_of(&[([0.45, 0.1], 0.0)], "");
    let ep = rig.run(
        &scene,
        home(),
        &fixed_config(),
        &mut NanAfter(OraclePolicy::ur5(), 5),
    );
    let s = &ep.summary;
    assert_eq!(s.outcome, Outcome::Stopped);
    assert!(s.error);
    assert!(s.reason.contains("not finite"), "{}", s.reason);
    assert_eq!(s.steps, 5);
}

#[test]
fn removing_the_approached_cube_sends_the_arm_to_the_other() {
    let rig = Rig::new();
    // Home is nearest to cube 0; remove it at 1 s.
    let cubes = [([0.45, 0.12], 10.0), ([0.40, -0.35], -20.0)];
    let plain = rig.run(
        &scene_of(&cubes, ""),
        home(),
        &fixed_config(),
        &mut OraclePolicy::ur5(),
    );
    assert_eq!(plain.summary.cube, Some(0));
    let events = "[[events]]\nt = 1.0\naction = \"remove\"\ncube = 0\n";
    let ep = rig.run(
        &scene_of(&cubes, events),
        home(),
        &fixed_config(),
        &mut OraclePolicy::ur5(),
    );
    let s = &ep.summary;
    assert_eq!(s.outcome, Outcome::Grasped, "{}", s.reason);
    assert_eq!(s.cube, Some(1));
    assert_eq!(s.events.len(), 1);
    assert!(ep.trace.iter().any(|r| r.t < 1.0 && r.cube == 0));
    assert!(ep.trace.iter().all(|r| r.t < 1.0 || r.cube == 1));
}

#[test]
fn moving_the_cube_is_followed_to_its_new_place() {
    let rig = Rig::new();
    let events = "[[events]]\nt = 0.3\naction = \"move\"\ncube = 0\nposition = [0.35, -0.25]\nyaw_deg = 40.0\n";
    let ep = rig.run(
        &scene_of(&[([0.50, 0.15], 0.0)], events),
        home(),
        &fixed_config(),
        &mut OraclePolicy::ur5(),
    );
    let s = &ep.summary;
    assert_eq!(s.outcome, Outcome::Grasped, "{}", s.reason);
    assert!(s.sim_time_s > 0.3);
    let last = ep.trace.last().unwrap();
    assert!(
        (last.tool_xyz[0] - 0.35).abs() < 0.01 && (last.tool_xyz[1] + 0.25).abs() < 0.01,
        "{:?}",
        last.tool_xyz
    );
    // The true V jumps at the move; the servo does not call it divergence.
    let before = ep.trace.iter().rev().find(|r| r.t < 0.3).unwrap();
    let after = ep.trace.iter().find(|r| r.t >= 0.3).unwrap();
    assert!(after.value_true_eta > 3.0 * before.value_true_eta);
    // The cLf knows no obstacles: moved once the fingers are down at the first cube, the
    // descent to the new goal sweeps them through the table. Without the safety filter that
    // is caught after contact and stopped (the last line of defence) ...
    let late = events.replace("t = 0.3", "t = 0.6");
    let mut unfiltered = fixed_config();
    unfiltered.barrier.enabled = false;
    let ep = rig.run(
        &scene_of(&[([0.50, 0.15], 0.0)], &late),
        home(),
        &unfiltered,
        &mut OraclePolicy::ur5(),
    );
    assert_eq!(ep.summary.outcome, Outcome::Diverged);
    assert!(
        ep.summary.reason.contains("hit the table"),
        "{}",
        ep.summary.reason
    );
    // ... and with it (the default) the fingers slide over the table to the new goal.
    let ep = rig.run(
        &scene_of(&[([0.50, 0.15], 0.0)], &late),
        home(),
        &fixed_config(),
        &mut OraclePolicy::ur5(),
    );
    assert_eq!(
        ep.summary.outcome,
        Outcome::Grasped,
        "{}",
        ep.summary.reason
    );
    assert!(ep.summary.barrier.steps > 0);
    assert!(ep.summary.barrier.min_table_clearance_m > -1e-3);
}

#[test]
fn removing_the_last_cube_stops_the_arm() {
    let rig = Rig::new();
    let events = "[[events]]\nt = 0.5\naction = \"remove\"\ncube = 0\n";
    let ep = rig.run(
        &scene_of(&[([0.45, 0.1], 0.0)], events),
        home(),
        &fixed_config(),
        &mut OraclePolicy::ur5(),
    );
    assert_eq!(ep.summary.outcome, Outcome::Stopped);
    assert!(!ep.summary.error);
    assert!(ep.summary.reason.contains("no cube"));
    assert!((ep.summary.sim_time_s - 0.5).abs() < 0.03);
}

#[test]
fn an_added_cube_nearer_the_tool_becomes_the_goal() {
    let rig = Rig::new();
    let events = "[[events]]\nt = 0.1\naction = \"add\"\nposition = [0.47, -0.02]\nyaw_deg = 5.0\n";
    let ep = rig.run(
        &scene_of(&[([0.35, -0.40], 0.0)], events),
        home(),
        &fixed_config(),
        &mut OraclePolicy::ur5(),
    );
    assert_eq!(
        ep.summary.outcome,
        Outcome::Grasped,
        "{}",
        ep.summary.reason
    );
    assert_eq!(ep.summary.cube, Some(1));
}

fn tool_at(cube: &Cube, dx: [f64; 3], yaw_deg: f64, tilt_deg: f64) -> clf::se3::Pose {
    let [x, y, z] = cube.centre();
    let r = Rotation3::from_axis_angle(&Vector3::z_axis(), cube.yaw + yaw_deg.to_radians())
        * Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
        * Rotation3::from_axis_angle(&Vector3::y_axis(), tilt_deg.to_radians());
    clf::se3::Pose::from_parts(Translation3::new(x + dx[0], y + dx[1], z + dx[2]), r)
}

#[test]
fn grasp_criterion_accepts_the_goal_and_rejects_each_kind_of_miss() {
    let model = RobotModel::ur5();
    let g = GripperGeometry::from_model(&model).unwrap();
    // From the URDF: 70 mm stroke per finger, 35 mm pads ending 10 mm beyond {H}.
    assert!((g.max_opening - 0.07).abs() < 1e-9);
    assert!((g.pad_half_width - 0.0175).abs() < 1e-9);
    assert!((g.pad_z[1] - 0.01).abs() < 1e-9 && (g.pad_z[0] + 0.10).abs() < 1e-9);
    let cfg = GraspConfig::default();
    let cube = Cube {
        position_xy: [0.45, 0.1],
        yaw: 0.4,
        edge: 0.05,
    };
    let check = |dx: [f64; 3], yaw: f64, tilt: f64| {
        check_grasp(&g, &cfg, 0.01, &tool_at(&cube, dx, yaw, tilt), &cube)
    };
    let ok = check([0.0; 3], 0.0, 0.0);
    assert!(ok.success, "{:?}", ok.reasons);
    assert!((ok.closed_opening_m - 0.025).abs() < 1e-9);
    assert!((ok.width_overlap_m - 0.035).abs() < 1e-9);
    // Symmetric: 90° off is as good as aligned; 10° is within tolerance, 30° is not.
    assert!(check([0.0; 3], 90.0, 0.0).success);
    assert!(check([0.0; 3], 10.0, 0.0).success);
    let yaw = check([0.0; 3], 30.0, 0.0);
    assert!(
        !yaw.success && yaw.reasons[0].contains("closing axis"),
        "{:?}",
        yaw.reasons
    );
    assert!((yaw.axis_angle_deg - 30.0).abs() < 1e-6);
    // 3 cm across the pads (along the tool's y) leaves 12.5 mm of overlap.
    let (s, c) = (cube.yaw.sin(), cube.yaw.cos());
    let across = check([-0.03 * s, 0.03 * c, 0.0], 0.0, 0.0);
    assert!(!across.success, "{:?}", across);
    assert!((across.width_overlap_m - 0.0125).abs() < 1e-6);
    // 5 cm off along the closing axis: a finger lands on the cube.
    let along = check([0.05 * c, 0.05 * s, 0.0], 0.0, 0.0);
    assert!(
        along.reasons.iter().any(|r| r.contains("lands on")),
        "{:?}",
        along.reasons
    );
    // 4.5 cm too high: the pads barely reach the cube's top.
    let high = check([0.0, 0.0, 0.045], 0.0, 0.0);
    assert!(
        high.reasons.iter().any(|r| r.contains("depth")),
        "{:?}",
        high.reasons
    );
    // 3 cm too low: fingertips 1.5 cm into the table.
    let low = check([0.0, 0.0, -0.03], 0.0, 0.0);
    assert!(
        low.reasons.iter().any(|r| r.contains("table")),
        "{:?}",
        low.reasons
    );
    assert!((low.fingertip_height_m + 0.015).abs() < 1e-6);
    let tilted = check([0.0; 3], 0.0, 25.0);
    assert!(
        tilted.reasons.iter().any(|r| r.contains("tilted")),
        "{:?}",
        tilted.reasons
    );
}

#[test]
fn below_zeta_plus_rho_the_cube_is_inside_the_local_crop() {
    // V_η ≥ η‖p_A‖², so V_η ≤ ζ + ρ bounds the tool–goal distance; at that distance in any
    // direction, from any workspace corner, the cube centre must project inside the crop
    // (centred on the projected tool point) with half a cube edge to spare.
    let hs = HotSwapConfig::default();
    let eta = clf::clf::ClfParams::DEFAULT_ETA;
    let r = ((hs.zeta + hs.rho) / eta).sqrt();
    let sim = SimConfig::default();
    let camera = Camera::from_config(&sim.camera);
    let w = WorldConfig::default();
    let half_crop = sim.views.local_crop as f64 / 2.0;
    let mut rng = common::rng(3);
    let mut worst: f64 = 0.0;
    for &x in &w.workspace_x {
        for &y in &w.workspace_y {
            let c = Point3::new(x, y, 0.025);
            let uc = camera.project(&c).unwrap();
            for _ in 0..500 {
                let d = Vector3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(0.0..1.0),
                )
                .normalize();
                let tool = c + d * r;
                let ut = camera.project(&tool).unwrap();
                // Pixels of half a cube edge at this depth.
                let depth = (c - Point3::from(sim.camera.position)).norm();
                let margin = 0.025 * camera.fy / depth;
                let off = (uc[0] - ut[0]).abs().max((uc[1] - ut[1]).abs()) + margin;
                worst = worst.max(off);
            }
        }
    }
    assert!(worst < half_crop, "worst {worst:.1} px of {half_crop}");
}

#[test]
fn the_shipped_servo_config_is_the_built_in_default() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/servo.toml");
    assert_eq!(
        ServoConfig::from_file(path).unwrap(),
        ServoConfig::default()
    );
}

#[test]
fn bad_servo_configs_and_scene_events_are_refused_naming_the_field() {
    let err = |text: &str| {
        ServoConfig::from_toml_str(text, Path::new("s.toml"))
            .unwrap_err()
            .to_string()
    };
    assert!(err("[hotswap]\nzeta = -1.0\n").contains("hotswap.zeta"));
    assert!(err("[hotswap]\nstall_s = -2.0\n").contains("hotswap.stall_s"));
    assert!(err("[hotswap]\ndwell_s = -0.5\n").contains("hotswap.dwell_s"));
    let veto = err("[hotswap]\nveto = 0.4\n");
    assert!(
        veto.contains("hotswap.veto") && veto.contains("monitor_every"),
        "{veto}"
    );
    let retreat = err("[hotswap]\nretreat_s = 4.0\nstall_s = 0.0\n");
    assert!(
        retreat.contains("hotswap.retreat_s") && retreat.contains("stall_s"),
        "{retreat}"
    );
    assert!(err("[control]\nperiod_s = 0.0\n").contains("control.period_s"));
    assert!(err("[control]\nperiod_s = \"fast\"\n").contains("s.toml"));
    assert!(err("[control]\nvelocity_scale = 2.0\n").contains("velocity_scale"));
    let e = err("[control]\nreaction_s = -0.01\n");
    assert!(
        e.contains("control.reaction_s") && e.contains(">= 0"),
        "{e}"
    );
    let e = err("[control]\nreaction_s = 0.6\n");
    assert!(e.contains("control.reaction_s") && e.contains("0.5"), "{e}");
    assert!(err("[grasp]\nmax_tilt = 3.0\n").contains("unknown field"));
    let scene_err = |events: &str| {
        let text = format!("[[cubes]]\nposition = [0.45, 0.1]\n{events}");
        SceneSpec::from_toml_str(&text, Path::new("scene.toml"))
            .unwrap_err()
            .to_string()
    };
    let e = scene_err("[[events]]\nt = 1.0\naction = \"remove\"\ncube = 0\n[[events]]\nt = 2.0\naction = \"move\"\ncube = 0\nposition = [0.4, 0.0]\n");
    assert!(e.contains("events[1].cube") && e.contains("removed"), "{e}");
    let e = scene_err("[[events]]\nt = 1.0\naction = \"move\"\ncube = 3\nposition = [0.4, 0.0]\n");
    assert!(
        e.contains("events[0].cube") && e.contains("does not exist"),
        "{e}"
    );
    let e = scene_err("[[events]]\nt = 1.0\naction = \"add\"\n");
    assert!(e.contains("events[0].position"), "{e}");
    let e = scene_err("[[events]]\nt = -1.0\naction = \"add\"\nposition = [0.4, 0.0]\n");
    assert!(e.contains("events[0].t"), "{e}");
    let e = scene_err("[[events]]\nt = 1.0\naction = \"jump\"\n");
    assert!(e.contains("scene.toml"), "{e}");
    // An added cube with the next id can be moved later; a move onto another cube or off
    // the table is caught by the world check.
    let text = "[[cubes]]\nposition = [0.45, 0.1]\n[[events]]\nt = 1.0\naction = \"add\"\nposition = [0.4, -0.3]\n[[events]]\nt = 2.0\naction = \"move\"\ncube = 1\nposition = [0.45, 0.12]\n";
    let spec = SceneSpec::from_toml_str(text, Path::new("scene.toml")).unwrap();
    let e = WorldConfig::default()
        .check_scene(&spec, "scene.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("events[1].position") && e.contains("overlaps"),
        "{e}"
    );
}

// --- The network policy end to end (tiny checkpoints trained in seconds). ---

#[test]
fn the_network_policy_runs_the_loop_and_bad_checkpoints_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (global, local) = common::tiny_checkpoints(dir.path(), true);
    let scene_path = dir.path().join("scene.toml");
    std::fs::write(
        &scene_path,
        "[[cubes]]\nposition = [0.45, 0.1]\nyaw_deg = 10.0\n",
    )
    .unwrap();
    let mut cfg = fixed_config();
    cfg.control.timeout_s = 1.0;
    let opts =
        |global: &Path, local: &Path, sim: SimConfig, binding: bool| clf::servo::ServoOptions {
            policy: clf::servo::PolicyChoice::Network {
                global: global.to_path_buf(),
                local: local.to_path_buf(),
                fine: None,
            },
            scene: clf::servo::SceneChoice::File(scene_path.clone()),
            random_start: false,
            lighting: None,
            seed: 0,
            config: cfg.clone(),
            sim,
            sim_views_binding: binding,
            shift: clf::servo::ShiftSpec::none(),
            shift_draw: (0, 0),
            out: dir.path().join("servo"),
            animate: true,
            progress: false,
        };
    let (ep, files) =
        clf::servo::run_servo(&opts(&global, &local, SimConfig::default(), false)).unwrap();
    let s = &ep.summary;
    assert_eq!(s.policy, "network");
    assert!(s.steps > 10 && s.rate_hz > 0.0);
    let timing = s.timing.unwrap();
    assert!(timing.global_infer_ms > 0.0 && timing.global_render_ms > 0.0);
    assert!(ep.trace.iter().all(|r| r
        .value_global
        .map_or(r.network == Network::Local, f64::is_finite)));
    for f in [&files.trace, &files.summary, &files.plot] {
        assert!(std::fs::metadata(f).unwrap().len() > 0, "{}", f.display());
    }
    let gif = std::fs::read(files.animation.unwrap()).unwrap();
    assert_eq!(&gif[..6], b"GIF89a");
    let lines = std::fs::read_to_string(&files.trace).unwrap();
    assert_eq!(lines.lines().count(), ep.trace.len());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&files.summary).unwrap()).unwrap();
    for k in [
        "outcome",
        "pose_error",
        "steps",
        "sim_time_s",
        "wall_time_s",
        "rate_hz",
    ] {
        assert!(!summary[k].is_null(), "{k}");
    }

    let fail = |o: clf::servo::ServoOptions| clf::servo::run_servo(&o).unwrap_err().to_string();
    let missing = dir.path().join("nope.safetensors");
    let e = fail(opts(&missing, &local, SimConfig::default(), false));
    assert!(
        e.contains("nope.safetensors") && e.contains("not found"),
        "{e}"
    );
    let e = fail(opts(&local, &global, SimConfig::default(), false));
    assert!(
        e.contains("view") && e.contains("trained on local views"),
        "{e}"
    );
    // A sim config that asks for 224 px views refuses the 32 px checkpoints.
    let e = fail(opts(&global, &local, SimConfig::default(), true));
    assert!(e.contains("input_size") && e.contains("32 x 32"), "{e}");
    let mut bad = opts(&global, &local, SimConfig::default(), false);
    let bad_scene = dir.path().join("bad.toml");
    std::fs::write(&bad_scene, "[[cubes]]\nposition = [0.45, 9.0]\n").unwrap();
    bad.scene = clf::servo::SceneChoice::File(bad_scene);
    let e = fail(bad);
    assert!(e.contains("bad.toml") && e.contains("off the table"), "{e}");
    let _ = SceneRenderer::ur5_default().unwrap();
}

/// The oracle, sleeping on the calls listed (1-based): a slow first network call, a
/// descheduled step.
struct SlowOracle {
    inner: OraclePolicy,
    calls: usize,
    slow: Vec<usize>,
}

impl ServoPolicy for SlowOracle {
    fn name(&self) -> &str {
        "slow-oracle"
    }

    fn estimate(&mut self, n: Network, obs: &Observation) -> clf::Result<Estimate> {
        self.calls += 1;
        if self.slow.contains(&self.calls) {
            std::thread::sleep(std::time::Duration::from_millis(300));
        }
        self.inner.estimate(n, obs)
    }
}

#[test]
fn with_period_auto_the_policy_is_warmed_up_and_a_late_step_is_reported_not_integrated() {
    let rig = Rig::new();
    let mut cfg = ServoConfig::default();
    cfg.control.timeout_s = 0.4;
    let scene = scene_of(&[([0.45, 0.1], 0.0)], "");
    // Calls 1 and 2: the warm-up of both networks; call 9: a step in the run.
    let mut policy = SlowOracle {
        inner: OraclePolicy::ur5(),
        calls: 0,
        slow: vec![1, 9],
    };
    let e = rig.run(&scene, home(), &cfg, &mut policy);
    assert_eq!(e.summary.late_steps, 1, "{:?}", e.summary);
    let longest = e
        .trace
        .windows(2)
        .map(|w| w[1].t - w[0].t)
        .fold(0.0, f64::max);
    assert!(
        longest <= cfg.safety.deadline_s + 1e-9,
        "a step of {longest} s was integrated"
    );
    assert!(
        longest > 0.5 * cfg.safety.deadline_s,
        "the late step was integrated as the deadline"
    );
}

#[test]
fn a_global_network_trained_on_workspace_bands_is_served_that_view_and_mismatches_are_refused() {
    use clf::checkpoint::{CheckpointMeta, TrainConfig};
    use clf::dataset::{generate, DatasetConfig, GenerateOptions};
    use clf::render::ViewKind;
    use clf::render::{global_bands, global_view_of_frame, GlobalFrame, SceneState, View};
    use clf::servo::NetworkPolicy;
    use clf::train::{train, TrainOptions};
    let dir = tempfile::tempdir().unwrap();
    let (frame_global, local) = common::tiny_checkpoints(dir.path(), true);
    let mut cfg =
        DatasetConfig::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/tiny.toml"))
            .unwrap();
    cfg.views.global = GlobalFrame::Workspace;
    cfg.views.global_bands = 2;
    let data = dir.path().join("data-ws");
    let gen = GenerateOptions {
        view: ViewKind::Global,
        out: data.clone(),
        resume: false,
        slice: None,
        progress: false,
        max_new_shards: None,
    };
    generate(&cfg, &gen).unwrap();
    let tcfg = TrainConfig::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/configs/train_tiny.toml"
    ))
    .unwrap();
    let run = dir.path().join("run-ws");
    let topts = TrainOptions {
        data,
        out: run.clone(),
        siamese: true,
        resume: false,
        pretrained: None,
        init: None,
        epochs: Some(1),
        progress: false,
    };
    train(&tcfg, &topts).unwrap();
    let ws_global = run.join("best.safetensors");
    let spec = CheckpointMeta::for_weights(&ws_global)
        .unwrap()
        .global_view
        .expect("the checkpoint records its global view");
    assert_eq!(
        (spec.global, spec.global_bands),
        (GlobalFrame::Workspace, 2)
    );
    assert_eq!(spec.workspace_x, cfg.world.workspace_x);
    assert!(CheckpointMeta::for_weights(&frame_global)
        .unwrap()
        .global_view
        .is_none());

    // A raw frame of the default world; the views the servo cuts from it.
    let model = RobotModel::ur5();
    let raw_renderer = SceneRenderer::new(model.clone(), SimConfig::default()).unwrap();
    let theta = JointAngles::from(clf::HOME_THETA);
    let app = Appearance::preset(Lighting::Day);
    let cubes = [Cube {
        position_xy: [0.45, 0.2],
        yaw: 0.4,
        edge: 0.05,
    }];
    let state = SceneState {
        theta: &theta,
        cubes: &cubes,
        gripper_opening: 0.07,
        appearance: &app,
        distractors: &[],
    };
    let frame = raw_renderer.render(&state, View::Raw).image;
    let n = CheckpointMeta::for_weights(&ws_global).unwrap().input_size;
    let mut ws_views = SimConfig::default().views;
    ws_views.size = n;
    ws_views.global = GlobalFrame::Workspace;
    ws_views.global_bands = 2;
    let want_ws = global_view_of_frame(
        &frame,
        &global_bands(&raw_renderer.camera, &raw_renderer.config.world, &ws_views),
        n,
    );
    let want_frame = frame.resize_area(n, n);
    // An unbound sim config that asks for the workspace view does not change a frame-trained
    // network's view; the workspace-trained one gets its bands from its checkpoint.
    let mut ws_sim = SimConfig::default();
    ws_sim.views.size = n;
    ws_sim.views.global = GlobalFrame::Workspace;
    ws_sim.views.global_bands = 2;
    for (global, sim, want) in [
        (&ws_global, SimConfig::default(), &want_ws),
        (&frame_global, ws_sim.clone(), &want_frame),
    ] {
        let p = NetworkPolicy::load(global, &local, &model, &sim, false).unwrap();
        let got = p.views_of_frame(Network::Global, &frame, &theta).unwrap();
        assert_eq!(got.data, want.data, "{}", global.display());
    }
    // Refused by name: a sim config file asking for another global view, or a world whose
    // workspace is another part of the table.
    let e = NetworkPolicy::load(&frame_global, &local, &model, &ws_sim, true)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("global_view") && e.contains("best.safetensors"),
        "{e}"
    );
    // A bound sim config's views.global_size sizes the global view: the checkpoint's size
    // loads, another is refused naming the key.
    let mut sized = ws_sim.clone();
    sized.views.global_size = Some(n);
    assert!(NetworkPolicy::load(&ws_global, &local, &model, &sized, true).is_ok());
    sized.views.global_size = Some(n + 8);
    let e = NetworkPolicy::load(&ws_global, &local, &model, &sized, true)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("views.global_size"), "{e}");
    let mut moved = SimConfig::default();
    moved.world.workspace_x = [0.3, 0.6];
    let e = NetworkPolicy::load(&ws_global, &local, &model, &moved, false)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("global_view.workspace"), "{e}");
}
