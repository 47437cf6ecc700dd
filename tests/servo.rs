//! The closed-loop servo: the oracle converges and grasps, divergence and non-finite outputs
//! stop the arm, the grasp criterion and the hot-swap threshold hold geometrically, bad input
//! is refused (the switching rule itself: tests/hotswap.rs; dynamic scenes:
//! tests/scene_events.rs; the network policy end to end: tests/servo_network.rs).

mod common;

use std::path::Path;

use clf::clf::Cube;
use clf::estimator::Estimate;
use clf::render::{Camera, SimConfig};
use clf::robot::RobotModel;
use clf::scene::{SceneSpec, WorldConfig};
use clf::servo::{
    check_grasp, GraspConfig, GripperGeometry, HotSwapConfig, Network, Observation, OraclePolicy,
    Outcome, ServoConfig, ServoPolicy, ShiftSpec, TrialShift,
};
use clf::Error;
use common::sim_rig::{fixed_config, home, scene_of, scene_with, Rig};
use nalgebra::{Point3, Rotation3, Translation3, Vector3};
use rand::Rng;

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
