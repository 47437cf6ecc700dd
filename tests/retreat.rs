//! Retreat and retry (`hotswap.retreat_s`, src/servo/retreat.rs): a global stage without
//! progress sends the arm home through the safety filter, then the reach starts again.

mod common;

use clf::estimator::Estimate;
use clf::robot::JointAngles;
use clf::servo::{
    Network, Observation, OraclePolicy, Outcome, Period, Phase, ServoConfig, ServoPolicy,
};

/// A global network stuck where it starts: V̂ = 1 and a gradient that presses the tool
/// straight down into the table (the stall the retreat is for: the safety filter holds the
/// arm, V̂ does not move), until the arm has once been within 0.05 rad of home on every joint;
/// from then on, and for the local network, the exact cLf.
struct StuckUntilHome {
    oracle: OraclePolicy,
    been_home: bool,
}

impl ServoPolicy for StuckUntilHome {
    fn name(&self) -> &str {
        "stuck until home"
    }
    fn estimate(&mut self, n: Network, obs: &Observation) -> clf::Result<Estimate> {
        let home = JointAngles::from(clf::HOME_THETA);
        self.been_home |= (home - obs.theta).amax() < 0.05;
        if self.been_home || n == Network::Local {
            return self.oracle.estimate(n, obs);
        }
        // θ̇ = −μ ∂V̂: the shoulder and elbow pushed so the tool goes down.
        Ok(Estimate {
            value: 1.0,
            gradient: [0.0, -1.0, -1.0, 0.0, 0.0, 0.0],
        })
    }
}

fn run(cfg: &ServoConfig, policy: &mut dyn ServoPolicy) -> clf::servo::Episode {
    // Away from home, the tool over the table.
    let start = JointAngles::new(0.3, -1.3, 1.6, -1.9, -1.57, 0.0);
    common::one_cube_episode(cfg, start, policy)
}

fn stuck_until_home() -> StuckUntilHome {
    StuckUntilHome {
        oracle: OraclePolicy::ur5(),
        been_home: false,
    }
}

fn config(retreat_s: f64) -> ServoConfig {
    let mut cfg = ServoConfig::default();
    cfg.control.period_s = Period::Fixed(0.02);
    cfg.control.timeout_s = 16.0;
    cfg.hotswap.retreat_s = retreat_s;
    cfg
}

#[test]
fn without_the_retreat_a_stalled_global_stage_times_out() {
    let ep = run(&config(0.0), &mut stuck_until_home());
    assert_eq!(
        ep.summary.outcome,
        Outcome::Timeout,
        "{}",
        ep.summary.reason
    );
    assert!(ep.trace.iter().all(|r| r.phase != Phase::Retreat));
}

#[test]
fn the_retreat_goes_home_above_the_table_and_the_reach_then_grasps() {
    let retreat_s = 3.0;
    let ep = run(&config(retreat_s), &mut stuck_until_home());
    let s = &ep.summary;
    assert_eq!(s.outcome, Outcome::Grasped, "{}", s.reason);
    let retreat: Vec<_> = ep
        .trace
        .iter()
        .filter(|r| r.phase == Phase::Retreat)
        .collect();
    assert!(!retreat.is_empty(), "a retreat ran");
    // It began after `retreat_s` without progress: the stuck V̂ never falls, so `retreat_s`
    // after the start at the earliest.
    assert!(retreat[0].t >= retreat_s, "began at {}", retreat[0].t);
    // One retreat, in one piece: its rows are consecutive.
    let first = ep
        .trace
        .iter()
        .position(|r| r.phase == Phase::Retreat)
        .unwrap();
    assert!(ep.trace[first..first + retreat.len()]
        .iter()
        .all(|r| r.phase == Phase::Retreat));
    // It ended at home, and the reach after it ran under the global network first.
    let after = &ep.trace[first + retreat.len()];
    let home = JointAngles::from(clf::HOME_THETA);
    assert!((home - JointAngles::from(after.theta)).amax() < 0.03);
    assert_eq!(after.phase, Phase::Reach);
    assert_eq!(after.network, Network::Global);
    // The safety filter acted throughout: the fingertips never went below the table top.
    assert!(ep.trace.iter().all(|r| r.table_clearance_m >= -1e-6));
}

#[test]
fn at_most_the_configured_number_of_retreats() {
    // A policy that stays stuck after home too: with two allowed, two retreats, then the
    // time limit.
    struct AlwaysStuck;
    impl ServoPolicy for AlwaysStuck {
        fn name(&self) -> &str {
            "always stuck"
        }
        fn estimate(&mut self, _: Network, _: &Observation) -> clf::Result<Estimate> {
            Ok(Estimate {
                value: 1.0,
                gradient: [0.0, -1.0, -1.0, 0.0, 0.0, 0.0],
            })
        }
    }
    let mut cfg = config(2.0);
    cfg.control.timeout_s = 30.0;
    cfg.hotswap.retreats = 2;
    let ep = run(&cfg, &mut AlwaysStuck);
    assert_eq!(
        ep.summary.outcome,
        Outcome::Timeout,
        "{}",
        ep.summary.reason
    );
    let starts = ep
        .trace
        .windows(2)
        .filter(|w| w[0].phase != Phase::Retreat && w[1].phase == Phase::Retreat)
        .count();
    assert_eq!(starts, 2);
}
