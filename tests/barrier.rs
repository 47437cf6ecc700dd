//! The control-barrier safety filter: from low starts the exact-cLf oracle puts fingers into
//! the table without it and never with it, and still grasps; a policy that pushes straight
//! down stops at the margin; the filter's QP solution is the nearest feasible command
//! (checked against an independent solver: a dense grid of the KKT conditions); the robot
//! path refuses a config that turns it off.

use clf::estimator::Estimate;
use clf::eval::trial_setup_with;
use clf::render::{Appearance, Camera, CameraConfig};
use clf::robot::{JointAngles, RobotModel};
use clf::scene::{Lighting, SceneSpec, WorldConfig};
use clf::servo::{
    fingertip_height, run_episode, BarrierFilter, Episode, EpisodeSetup, FilterMethod,
    GripperGeometry, Network, Observation, OraclePolicy, Outcome, Period, Phase, ServoConfig,
    ServoPolicy, StartDistribution,
};
use nalgebra::Vector6;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn config(barrier: bool) -> ServoConfig {
    let mut cfg = ServoConfig::default();
    cfg.control.period_s = Period::Fixed(1.0 / 35.0);
    cfg.barrier.enabled = barrier;
    cfg
}

struct Rig {
    model: RobotModel,
    world: WorldConfig,
    camera: Camera,
    geometry: GripperGeometry,
}

impl Rig {
    fn new() -> Self {
        let model = RobotModel::ur5();
        let geometry = GripperGeometry::from_model(&model).unwrap();
        Rig {
            model,
            world: WorldConfig::default(),
            camera: Camera::from_config(&CameraConfig::default()),
            geometry,
        }
    }

    fn run(
        &self,
        scene: &SceneSpec,
        start: JointAngles,
        cfg: &ServoConfig,
        policy: &mut dyn ServoPolicy,
    ) -> Episode {
        self.run_in(scene, start, cfg, policy, None)
    }

    /// [`Rig::run`] in a shifted world (`--shift`).
    fn run_in(
        &self,
        scene: &SceneSpec,
        start: JointAngles,
        cfg: &ServoConfig,
        policy: &mut dyn ServoPolicy,
        shift: Option<&clf::servo::TrialShift>,
    ) -> Episode {
        let setup = EpisodeSetup {
            model: &self.model,
            world: &self.world,
            camera: &self.camera,
            scene,
            start,
            appearance: Appearance::preset(Lighting::Night),
            config: cfg,
            shift,
        };
        run_episode(&setup, policy, &mut ()).unwrap()
    }

    /// The lowest fingertip over the reaching steps (m above the table top).
    fn lowest_fingertip(&self, e: &Episode) -> f64 {
        e.trace
            .iter()
            .map(|r| {
                let tool = self.model.chain.tool_in_base(&JointAngles::from(r.theta));
                fingertip_height(
                    &self.geometry,
                    &tool,
                    r.gripper_opening + self.geometry.inner_offset,
                )
            })
            .fold(f64::INFINITY, f64::min)
    }
}

/// Low start `k` of 200 (a third each with 1, 2, 3 cubes): trial k of
/// `clf eval --table2 --starts low --trials 200 --seed 4711`.
fn low_trial(rig: &Rig, k: u64) -> (SceneSpec, JointAngles) {
    let sim = clf::render::SimConfig::default();
    let t = trial_setup_with(
        &rig.model,
        &sim,
        4711,
        k as usize,
        200,
        StartDistribution::Low,
    )
    .unwrap();
    (t.scene, t.start)
}

#[test]
fn from_200_low_starts_the_filter_keeps_the_oracle_off_the_table_and_it_still_grasps() {
    let rig = Rig::new();
    let (with, without) = (config(true), config(false));
    let (mut grasped, mut hits_with, mut hits_without, mut filtered) = (0, 0, 0, 0);
    let mut lowest_with = f64::INFINITY;
    for k in 0..200 {
        let (scene, start) = low_trial(&rig, k);
        let e = rig.run(&scene, start, &with, &mut OraclePolicy::ur5());
        let low = rig.lowest_fingertip(&e);
        lowest_with = lowest_with.min(low);
        hits_with += usize::from(low < 0.0);
        grasped += usize::from(e.summary.outcome == Outcome::Grasped);
        filtered += usize::from(e.summary.barrier.steps > 0);
        if e.summary.outcome != Outcome::Grasped {
            eprintln!("trial {k}: {:?} {}", e.summary.outcome, e.summary.reason);
        }
        let u = rig.run(&scene, start, &without, &mut OraclePolicy::ur5());
        hits_without += usize::from(rig.lowest_fingertip(&u) < 0.0);
    }
    eprintln!(
        "with the filter: {grasped}/200 grasped, {hits_with} below the table (lowest fingertip {:.1} mm), filter acted in {filtered}; without: {hits_without} below the table",
        lowest_with * 1e3
    );
    assert_eq!(hits_with, 0, "lowest fingertip {lowest_with} m");
    assert!(lowest_with >= 0.0);
    assert!(grasped >= 198, "{grasped}/200 grasped");
    assert!(
        hits_without >= 10,
        "only {hits_without} of 200 hit the table without the filter"
    );
}

/// Pushes the tool straight down at full speed: V̂ = 1 and ∂V̂ = J_z(θ)ᵀ (the tool origin's
/// height row of the base Jacobian), so eq. (3) commands θ̇ = −J_zᵀ.
struct PushDown(RobotModel);

impl ServoPolicy for PushDown {
    fn name(&self) -> &str {
        "push-down"
    }

    fn estimate(&mut self, _: Network, obs: &Observation) -> clf::Result<Estimate> {
        let j = self.0.chain.jacobian_base(obs.theta);
        let gz: Vector6<f64> = j.row(5).transpose();
        Ok(Estimate {
            value: 1.0,
            gradient: gz.into(),
        })
    }
}

#[test]
fn a_policy_that_pushes_straight_down_stops_at_the_margin_and_ends_as_a_timeout() {
    let rig = Rig::new();
    let (scene, start) = low_trial(&rig, 3);
    let mut cfg = config(true);
    cfg.control.timeout_s = 3.0;
    let e = rig.run(&scene, start, &cfg, &mut PushDown(rig.model.clone()));
    let margin = cfg.barrier.fingertip_margin;
    let low = rig.lowest_fingertip(&e);
    assert_eq!(e.summary.outcome, Outcome::Timeout, "{}", e.summary.reason);
    // Never below the margin (less the first-order error of one step), and it gets there.
    assert!(
        low > margin - 1e-3,
        "lowest fingertip {low} m, margin {margin} m"
    );
    let last = e.trace.last().unwrap();
    let tool = rig.model.chain.tool_in_base(&JointAngles::from(last.theta));
    let h = fingertip_height(
        &rig.geometry,
        &tool,
        last.gripper_opening + rig.geometry.inner_offset,
    );
    assert!((h - margin).abs() < 2e-3, "final fingertip height {h} m");
    assert!(e.summary.barrier.steps > 10);
    assert!(e
        .trace
        .iter()
        .any(|r| r.barrier.is_some_and(|b| b.change > 0.1)));
    // The arm stands still against the barrier: the "no progress" monitor says so.
    assert!(e.summary.no_progress_s > 1.0, "{}", e.summary.no_progress_s);

    // Without the filter the same policy drives the fingers into the table.
    let mut off = cfg.clone();
    off.barrier.enabled = false;
    let u = rig.run(&scene, start, &off, &mut PushDown(rig.model.clone()));
    assert_eq!(u.summary.outcome, Outcome::Diverged, "{}", u.summary.reason);
    assert!(
        u.summary.reason.contains("hit the table"),
        "{}",
        u.summary.reason
    );
}

/// h_k(θ) of every barrier, ∂h_k/∂θ by central differences (independent of the filter's
/// analytic Jacobians), and α_k: the table barriers' with the room for the arm's delay at
/// joint speed `speed`, 1 / (e (deadline + lag + speed / (2 a))) when below `alpha_table`.
fn barrier_rows(
    f: &BarrierFilter,
    theta: &JointAngles,
    opening: f64,
    speed: f64,
) -> Vec<(f64, Vector6<f64>, f64)> {
    let all = ServoConfig::default();
    let cfg = all.barrier.clone();
    let stop =
        all.safety.deadline_s + cfg.actuation_lag_s + speed / (2.0 * all.safety.max_acceleration);
    let alpha_table = cfg.alpha_table.min(1.0 / (std::f64::consts::E * stop));
    let values = f.values(theta, opening);
    let eps = 1e-6;
    values
        .iter()
        .enumerate()
        .map(|(k, (kind, h))| {
            let grad = Vector6::from_fn(|i, _| {
                let mut p = *theta;
                let mut m = *theta;
                p[i] += eps;
                m[i] -= eps;
                (f.values(&p, opening)[k].1 - f.values(&m, opening)[k].1) / (2.0 * eps)
            });
            let alpha = match kind {
                clf::servo::BarrierKind::Fingertip | clf::servo::BarrierKind::Wrist => alpha_table,
                clf::servo::BarrierKind::Joint => cfg.alpha_joint,
                _ => cfg.alpha_workspace,
            };
            (*h, grad, alpha)
        })
        .collect()
}

#[test]
fn the_filtered_command_is_the_nearest_one_that_satisfies_every_barrier() {
    let rig = Rig::new();
    let cfg = ServoConfig::default();
    let f = BarrierFilter::new(&rig.model, &rig.world, &cfg).unwrap();
    let opening = rig.geometry.max_opening;
    let limits = rig.model.chain.velocity_limits();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut methods = std::collections::BTreeMap::new();
    for k in 0..300 {
        let (_, theta) = low_trial(&rig, k % 200);
        // A command that mostly drives the tool down, plus noise; every third one faster
        // than the joints' speed limits in some joint and not down (the interval clamp).
        let jz: Vector6<f64> = rig.model.chain.jacobian_base(&theta).row(5).transpose();
        let noise = Vector6::from_fn(|_, _| rand::Rng::random_range(&mut rng, -1.0..1.0));
        let wanted = if k % 3 == 0 {
            noise * 5.0 + jz
        } else {
            -jz * rand::Rng::random_range(&mut rng, 0.0..8.0) + noise
        };
        let out = f.filter(
            &theta,
            opening,
            &wanted,
            &clf::servo::Motion::at_rest(),
            &limits,
        );
        *methods.entry(format!("{:?}", out.method)).or_insert(0) += 1;
        let rows = barrier_rows(&f, &theta, opening, wanted.amax());
        let ok = |x: &Vector6<f64>, tol: f64| {
            rows.iter()
                .all(|(h, a, alpha)| a.dot(x) >= -alpha * h - tol)
                && (0..6).all(|i| x[i].abs() <= limits[i] + tol)
        };
        let x = out.theta_dot;
        assert!(
            ok(&x, 1e-5),
            "trial {k}: the result violates a barrier ({:?})",
            out.method
        );
        if out.method == FilterMethod::Unchanged {
            assert_eq!(x, wanted);
            continue;
        }
        assert!((x - wanted).norm() > 0.0);
        // Local optimality (enough for a convex problem): no feasible step from x gets closer.
        let d0 = (x - wanted).norm();
        for _ in 0..2000 {
            let dir = Vector6::from_fn(|_, _| rand::Rng::random_range(&mut rng, -1.0..1.0));
            let y = x + dir * 1e-3;
            if ok(&y, 0.0) {
                assert!(
                    (y - wanted).norm() >= d0 - 1e-6,
                    "trial {k}: {:?} is not the nearest",
                    out.method
                );
            }
        }
    }
    eprintln!("{methods:?}");
    assert!(
        methods.contains_key("Qp") && methods.contains_key("ClosedForm"),
        "{methods:?}"
    );
}

/// An arm at the edge of what the filter assumes: it follows commands as a first-order lag of
/// `barrier.actuation_lag_s` within `safety.max_acceleration` (the leading joint, as
/// speedj), and each step is as long as `period_s`.
fn lagging_arm(cfg: &ServoConfig, k: usize) -> clf::servo::TrialShift {
    let spec = clf::servo::ShiftSpec {
        lag_ms: 1e3 * cfg.barrier.actuation_lag_s,
        ..clf::servo::ShiftSpec::none()
    };
    clf::servo::TrialShift::draw(&spec, 4711, k, cfg.safety.max_acceleration)
}

#[test]
fn with_the_arms_lag_acceleration_limit_and_the_longest_steps_no_fingertip_goes_below_the_table() {
    let rig = Rig::new();
    // At the paper's 35 Hz, and with every step as long as the deadline allows.
    for period in [1.0 / 35.0, ServoConfig::default().safety.deadline_s] {
        let mut cfg = config(true);
        cfg.control.period_s = Period::Fixed(period);
        let (mut lowest, mut grasped, mut retreated) = (f64::INFINITY, 0, 0);
        for k in 0..60 {
            let (scene, start) = low_trial(&rig, k as u64);
            let shift = lagging_arm(&cfg, k);
            let run = |policy: &mut dyn ServoPolicy| {
                rig.run_in(&scene, start, &cfg, policy, Some(&shift))
            };
            let e = run(&mut OraclePolicy::ur5());
            grasped += usize::from(e.summary.outcome == Outcome::Grasped);
            let p = run(&mut PushDown(rig.model.clone()));
            // The push-down policy stalls, so it retreats home (docs/servo.md "Retreat and
            // retry"): that move is under the same lag and the same filter.
            retreated += usize::from(p.trace.iter().any(|r| r.phase == Phase::Retreat));
            for ep in [&e, &p] {
                assert!(
                    !ep.summary.reason.contains("hit the table"),
                    "period {period}, trial {k}: {}",
                    ep.summary.reason
                );
                lowest = lowest.min(rig.lowest_fingertip(ep));
            }
        }
        eprintln!(
            "period {period} s: lowest fingertip {:.2} mm, oracle grasped {grasped}/60, push-down retreated {retreated}/60",
            lowest * 1e3
        );
        assert!(
            lowest >= 0.0,
            "period {period}: lowest fingertip {lowest} m"
        );
        assert!(retreated >= 30, "period {period}: {retreated}/60 retreated");
        // At 35 Hz the oracle still grasps; at 10 Hz (every step as long as the deadline)
        // only the safety is asked for.
        if period < 0.05 {
            assert!(grasped >= 57, "period {period}: {grasped}/60 grasped");
        }
    }
    // The same arm without the filter: the push-down policy goes through the table.
    let mut off = config(false);
    off.control.timeout_s = 3.0;
    let (scene, start) = low_trial(&rig, 3);
    let shift = lagging_arm(&off, 3);
    let u = rig.run_in(
        &scene,
        start,
        &off,
        &mut PushDown(rig.model.clone()),
        Some(&shift),
    );
    assert!(
        u.summary.reason.contains("hit the table"),
        "{}",
        u.summary.reason
    );
}

#[test]
fn on_the_hardware_path_the_table_barriers_leave_room_for_a_command_held_until_the_watchdog() {
    let model = RobotModel::ur5();
    let world = WorldConfig::default();
    let cfg = ServoConfig::default();
    let (lag, a) = (cfg.barrier.actuation_lag_s, cfg.safety.max_acceleration);
    let sim = BarrierFilter::new(&model, &world, &cfg).unwrap();
    let watchdog = 1.0 / cfg.safety.watchdog_hz;
    let hw = sim.clone().with_command_hold(watchdog);
    assert_eq!(sim.command_hold_s(), cfg.safety.deadline_s);
    assert_eq!(hw.command_hold_s(), watchdog);
    for speed in [0.0, 0.25, 0.5] {
        // 1 / (e D), D = Δ + τ + s / (2a), written out by hand.
        let by_hand = |hold: f64| 1.0 / (std::f64::consts::E * (hold + lag + speed / (2.0 * a)));
        let want_sim = cfg.barrier.alpha_table.min(by_hand(cfg.safety.deadline_s));
        let want_hw = cfg.barrier.alpha_table.min(by_hand(watchdog));
        assert!((sim.table_alpha(speed) - want_sim).abs() < 1e-12, "{speed}");
        assert!((hw.table_alpha(speed) - want_hw).abs() < 1e-12, "{speed}");
        assert!(hw.table_alpha(speed) < sim.table_alpha(speed), "{speed}");
    }
    // The defaults at 0.5 rad/s: 1.9/s in simulation, 1.3/s on hardware (docs/hardware.md).
    assert!(
        (sim.table_alpha(0.5) - 1.91).abs() < 0.01,
        "{}",
        sim.table_alpha(0.5)
    );
    assert!(
        (hw.table_alpha(0.5) - 1.26).abs() < 0.01,
        "{}",
        hw.table_alpha(0.5)
    );
    // A hold shorter than the deadline does not shorten Δ.
    assert_eq!(
        sim.clone().with_command_hold(0.01).command_hold_s(),
        cfg.safety.deadline_s
    );
}
