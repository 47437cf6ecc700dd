//! The convergence check (`hotswap.converge_check`, src/servo/control_loop/gate.rs): the
//! global network's V̂ once on the frame after the local network converges, against ζ + ρ.

mod common;

use clf::estimator::Estimate;
use clf::robot::JointAngles;
use clf::servo::{
    ConvergeCheck, Episode, Network, Observation, OraclePolicy, Outcome, Period, Phase,
    ServoConfig, ServoPolicy,
};

/// The oracle, with the global network's V̂ set to `global` from the local network's first
/// estimate on, until the arm has been within 0.05 rad of home on every joint after it (a
/// global network that says the goal is not under the tool, until a retreat). Counts the
/// global network's calls while the local network has driven.
struct Disagreeing {
    oracle: OraclePolicy,
    global: Option<f64>,
    local_seen: bool,
    home_since: bool,
    /// The global V̂ stays set after a retreat too.
    forever: bool,
    global_calls_after_local: usize,
}

impl Disagreeing {
    fn new(global: Option<f64>) -> Self {
        Disagreeing {
            oracle: OraclePolicy::ur5(),
            global,
            local_seen: false,
            home_since: false,
            forever: false,
            global_calls_after_local: 0,
        }
    }
}

impl ServoPolicy for Disagreeing {
    fn name(&self) -> &str {
        "disagreeing oracle"
    }
    fn estimate(&mut self, n: Network, obs: &Observation) -> clf::Result<Estimate> {
        let home = JointAngles::from(clf::HOME_THETA);
        self.home_since |= !self.forever && self.local_seen && (home - obs.theta).amax() < 0.05;
        let mut e = self.oracle.estimate(n, obs)?;
        match n {
            Network::Local => self.local_seen = true,
            Network::Global if self.local_seen => {
                self.global_calls_after_local += 1;
                if let Some(v) = self.global.filter(|_| !self.home_since) {
                    e.value = v;
                }
            }
            Network::Global => {}
        }
        Ok(e)
    }
}

const ZETA: f64 = 0.3;

fn config(check: ConvergeCheck) -> ServoConfig {
    let mut cfg = ServoConfig::default();
    cfg.control.period_s = Period::Fixed(0.02);
    cfg.control.timeout_s = 20.0;
    cfg.hotswap.zeta = ZETA;
    cfg.hotswap.converge_check = check;
    cfg
}

fn run(cfg: &ServoConfig, policy: &mut Disagreeing) -> Episode {
    common::one_cube_episode(cfg, JointAngles::from(clf::HOME_THETA), policy)
}

fn reach_rows(ep: &Episode) -> usize {
    ep.trace.iter().filter(|r| r.phase == Phase::Reach).count()
}

#[test]
fn off_runs_no_global_pass_and_record_changes_nothing() {
    let mut off = Disagreeing::new(None);
    let a = run(&config(ConvergeCheck::Off), &mut off);
    assert_eq!(a.summary.outcome, Outcome::Grasped, "{}", a.summary.reason);
    assert!(a.summary.converge_checks.is_empty());
    let local_rows = a
        .trace
        .iter()
        .filter(|r| r.network == Network::Local)
        .count();
    assert!(local_rows > 20, "{local_rows}");
    // The hand-over blend runs the global network while it is left (on the switch step before
    // the local one, so not counted); after it none.
    let blend_rows = a
        .trace
        .iter()
        .filter(|r| r.network == Network::Local && r.blend.is_some())
        .count();
    assert_eq!(off.global_calls_after_local, blend_rows - 1);

    // (A global V̂ set here would change the blend's command: μ = min(1/V̂, 1).)
    let mut rec = Disagreeing::new(None);
    let b = run(&config(ConvergeCheck::Record), &mut rec);
    assert_eq!(b.summary.outcome, Outcome::Grasped, "{}", b.summary.reason);
    // The same commands step for step, and the run ends on the same step: the global
    // network ran once more, on the converging step's frame.
    assert_eq!(a.trace.len(), b.trace.len());
    for (x, y) in a.trace.iter().zip(&b.trace) {
        assert_eq!((x.theta, x.theta_dot), (y.theta, y.theta_dot), "t {}", x.t);
    }
    assert_eq!(a.summary.pose_error, b.summary.pose_error);
    assert_eq!(rec.global_calls_after_local, blend_rows);
    let checks = &b.summary.converge_checks;
    assert_eq!(checks.len(), 1);
    let c = checks[0];
    assert!(!c.refused, "record never refuses");
    // On the converging step's own frame: the oracle's global V̂ there is the true V_η of the
    // last reaching row.
    let last = &b.trace[reach_rows(&b) - 1];
    assert_eq!(c.t, last.t);
    assert!(
        (c.value_global - last.value_true_eta).abs() < 1e-9,
        "{c:?} {}",
        last.value_true_eta
    );
    assert_eq!(c.threshold, ZETA + config(ConvergeCheck::Off).hotswap.rho);
}

#[test]
fn a_refused_convergence_retreats_and_the_reach_then_grasps() {
    let mut p = Disagreeing::new(Some(1.0));
    let ep = run(&config(ConvergeCheck::Refuse), &mut p);
    let s = &ep.summary;
    assert_eq!(s.outcome, Outcome::Grasped, "{}", s.reason);
    let checks = &s.converge_checks;
    assert_eq!(checks.len(), 2, "{checks:?}");
    assert!(checks[0].refused && checks[0].value_global == 1.0);
    assert!(!checks[1].refused);
    // After the refusal the arm retreats (no grasp there), then reaches again.
    let first = ep.trace.iter().position(|r| r.t > checks[0].t).unwrap();
    assert_eq!(ep.trace[first].phase, Phase::Retreat);
    assert!(ep.trace[first..].iter().any(|r| r.phase == Phase::Reach));
    assert!(s.sim_time_s > checks[0].t);
}

#[test]
fn without_a_retreat_left_a_refusal_is_a_safe_stop() {
    for retreats in [0, 1] {
        let mut cfg = config(ConvergeCheck::Refuse);
        cfg.hotswap.retreats = retreats;
        if retreats == 1 {
            cfg.hotswap.retreat_s = 0.0; // the retreat off
        }
        let mut p = Disagreeing::new(Some(1.0));
        let ep = run(&cfg, &mut p);
        let s = &ep.summary;
        assert_eq!(s.outcome, Outcome::Stopped, "{}", s.reason);
        assert!(
            s.reason.contains("refused") && s.reason.contains("no retreat"),
            "{}",
            s.reason
        );
        assert!(s.grasp.is_none(), "nothing is grasped");
        assert!(ep.trace.iter().all(|r| r.phase != Phase::Retreat));
        // "retry" lets the same convergence stand: the grasp follows, the check recorded.
        cfg.hotswap.converge_check = ConvergeCheck::Retry;
        let ep = run(&cfg, &mut Disagreeing::new(Some(1.0)));
        let s = &ep.summary;
        assert_eq!(s.outcome, Outcome::Grasped, "{}", s.reason);
        assert_eq!(s.converge_checks.len(), 1);
        assert!(!s.converge_checks[0].refused && s.converge_checks[0].value_global == 1.0);
    }
}

#[test]
fn retry_refuses_once_and_then_lets_the_convergence_stand() {
    // A global network that disagrees at every convergence (its V̂ set also after the
    // retreat): "refuse" retreats once and then stops; "retry" retreats once and then grasps.
    let mut cfg = config(ConvergeCheck::Retry);
    let mut always = Disagreeing::new(Some(1.0));
    always.forever = true;
    let ep = run(&cfg, &mut always);
    let s = &ep.summary;
    assert_eq!(s.outcome, Outcome::Grasped, "{}", s.reason);
    let refused: Vec<bool> = s.converge_checks.iter().map(|c| c.refused).collect();
    assert_eq!(refused, [true, false]);
    assert!(ep.trace.iter().any(|r| r.phase == Phase::Retreat));
    cfg.hotswap.converge_check = ConvergeCheck::Refuse;
    let mut always = Disagreeing::new(Some(1.0));
    always.forever = true;
    let ep = run(&cfg, &mut always);
    assert_eq!(
        ep.summary.outcome,
        Outcome::Stopped,
        "{}",
        ep.summary.reason
    );
    assert_eq!(ep.summary.converge_checks.len(), 2);
}

#[test]
fn the_level_is_zeta_plus_rho_inclusive() {
    let rho = config(ConvergeCheck::Off).hotswap.rho;
    let level = ZETA + rho;
    let mut at = Disagreeing::new(Some(level));
    let a = run(&config(ConvergeCheck::Refuse), &mut at);
    assert_eq!(a.summary.outcome, Outcome::Grasped, "{}", a.summary.reason);
    assert!(!a.summary.converge_checks[0].refused);
    let mut above = Disagreeing::new(Some(level + 1e-9));
    let b = run(&config(ConvergeCheck::Refuse), &mut above);
    assert!(b.summary.converge_checks[0].refused);
    // "record" measures the same value and never refuses.
    let mut above = Disagreeing::new(Some(level + 1e-9));
    let c = run(&config(ConvergeCheck::Record), &mut above);
    assert_eq!(c.summary.outcome, Outcome::Grasped, "{}", c.summary.reason);
    assert_eq!(c.summary.converge_checks.len(), 1);
    assert!(!c.summary.converge_checks[0].refused);
}

#[test]
fn with_the_global_monitor_running_the_check_decides_on_the_convergence_step() {
    let mut cfg = config(ConvergeCheck::Off);
    cfg.hotswap.monitor_every = 1;
    let a = run(&cfg, &mut Disagreeing::new(None));
    cfg.hotswap.converge_check = ConvergeCheck::Record;
    let b = run(&cfg, &mut Disagreeing::new(None));
    assert_eq!(reach_rows(&a), reach_rows(&b), "no step more");
    let c = b.summary.converge_checks[0];
    // The monitor's own pass of that step is the one read: its row carries the same value.
    let last = &b.trace[reach_rows(&b) - 1];
    assert_eq!(Some(c.value_global), last.value_global);
    assert_eq!(b.summary.converge_checks.len(), 1);
}

#[test]
fn the_check_is_read_from_the_config_and_unknown_modes_are_refused() {
    let path = std::path::Path::new("servo.toml");
    let cfg = ServoConfig::from_toml_str("[hotswap]\nconverge_check = \"refuse\"\n", path).unwrap();
    assert_eq!(cfg.hotswap.converge_check, ConvergeCheck::Refuse);
    assert_eq!(
        ServoConfig::default().hotswap.converge_check,
        ConvergeCheck::Off
    );
    let err = ServoConfig::from_toml_str("[hotswap]\nconverge_check = \"veto\"\n", path)
        .unwrap_err()
        .to_string();
    for part in [
        "servo.toml",
        "converge_check",
        "veto",
        "off",
        "record",
        "refuse",
    ] {
        assert!(err.contains(part), "{part} missing from: {err}");
    }
}
