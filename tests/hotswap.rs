//! The hot swap of section III-D: the hysteresis switches exactly as scripted, the blend
//! weights rise linearly, and in the loop the network that does not drive is not run (the
//! global one only every `hotswap.monitor_every` steps) without changing what the arm does.

mod common;

use clf::estimator::Estimate;
use clf::robot::JointAngles;
use clf::servo::{
    Episode, HotSwap, HotSwapConfig, Network, Observation, OraclePolicy, Period, Phase,
    ServoConfig, ServoPolicy,
};

#[test]
fn hysteresis_switches_exactly_as_scripted() {
    let mut swap = HotSwap::new(&HotSwapConfig {
        zeta: 0.1,
        rho: 0.05,
        blend_s: 0.0,
        enabled: true,
        monitor_every: 0,
        stall_s: 0.0,
        dwell_s: 0.0,
        veto: 0.0,
        veto_s: 0.5,
        ..Default::default()
    });
    // V̂ of the active network at t = 0, 1, 2, …
    let script = [
        0.5, 0.2, 0.11, 0.1, 0.099, 0.12, 0.15, 0.149, 0.151, 0.12, 0.09, 0.2, 0.05,
    ];
    let mut switches = Vec::new();
    let mut active = Vec::new();
    for (k, v) in script.iter().enumerate() {
        if let Some(s) = swap.update(k as f64, *v) {
            switches.push((k, s.to));
        }
        active.push(swap.active());
    }
    // 0.1 is not < ζ; 0.099 is. 0.15 and 0.149 are ≤ ζ + ρ; 0.151 is not. 0.12 on global
    // stays global (not < ζ); 0.09 switches; 0.2 switches back; 0.05 switches again.
    assert_eq!(
        switches,
        vec![
            (4, Network::Local),
            (8, Network::Global),
            (10, Network::Local),
            (11, Network::Global),
            (12, Network::Local),
        ]
    );
    assert_eq!(active[7], Network::Local);
    assert_eq!(active[9], Network::Global);
    let mut off = HotSwap::new(&HotSwapConfig {
        enabled: false,
        ..HotSwapConfig::default()
    });
    assert!(script.iter().all(|v| off.update(0.0, *v).is_none()));
}

#[test]
fn no_switch_follows_another_within_the_dwell_time() {
    let cfg = HotSwapConfig {
        zeta: 0.3,
        rho: 0.02,
        blend_s: 0.2,
        enabled: true,
        monitor_every: 0,
        stall_s: 0.0,
        dwell_s: 0.5,
        veto: 0.0,
        veto_s: 0.5,
        ..Default::default()
    };
    // Chattering: the global V̂ just under ζ, the local one just over ζ + ρ, each step (0.1 s).
    let run = |cfg: &HotSwapConfig| {
        let mut swap = HotSwap::new(cfg);
        let mut switches = Vec::new();
        for k in 0..20 {
            let v = match swap.active() {
                Network::Global => 0.29,
                Network::Local => 0.33,
            };
            if let Some(s) = swap.update(k as f64 / 10.0, v) {
                switches.push((k, s.to));
            }
        }
        switches
    };
    // The paper's hysteresis alone: a switch every step.
    let paper = run(&HotSwapConfig {
        dwell_s: 0.0,
        ..cfg.clone()
    });
    assert_eq!(paper.len(), 20);
    // With the dwell, each network keeps control for 0.5 s (5 steps): switches at steps 0, 5,
    // 10, 15, alternating, starting from the global network.
    let to = |k: usize| {
        if k % 2 == 0 {
            Network::Local
        } else {
            Network::Global
        }
    };
    assert_eq!(
        run(&cfg),
        (0..4).map(|i| (5 * i, to(i))).collect::<Vec<_>>()
    );
    // The first switch is never held back, and the hysteresis still decides after the dwell.
    let mut swap = HotSwap::new(&cfg);
    assert!(swap.update(0.0, 0.29).is_some());
    assert!(swap.update(0.49, 0.9).is_none());
    assert!(
        swap.update(0.5, 0.32).is_none(),
        "0.32 <= zeta + rho: local stays"
    );
    assert_eq!(swap.update(0.6, 0.33).map(|s| s.to), Some(Network::Global));
}

#[test]
fn blend_weights_rise_linearly_over_the_hand_over() {
    let mut swap = HotSwap::new(&HotSwapConfig {
        zeta: 0.1,
        rho: 0.05,
        blend_s: 0.2,
        enabled: true,
        monitor_every: 0,
        stall_s: 0.0,
        dwell_s: 0.0,
        veto: 0.0,
        veto_s: 0.5,
        ..Default::default()
    });
    assert!(swap.blend(0.0).is_none());
    swap.update(1.0, 0.05).unwrap();
    let (from, w) = swap.blend(1.05).unwrap();
    assert_eq!(from, Network::Global);
    assert!((w - 0.25).abs() < 1e-12);
    assert!(swap.blend(1.21).is_none());
}

#[test]
fn a_stalled_global_network_hands_over_only_to_a_local_network_that_sees_a_cube() {
    let mut swap = HotSwap::new(&HotSwapConfig {
        zeta: 0.3,
        rho: 0.02,
        blend_s: 0.0,
        enabled: true,
        monitor_every: 0,
        stall_s: 2.0,
        dwell_s: 0.0,
        veto: 0.0,
        veto_s: 0.5,
        ..Default::default()
    });
    // The global V̂ falls to 0.5 by t = 1 and then sits there, above ζ, lowering its minimum
    // by less than 5 % (0.48 > 0.95 · 0.5).
    let global = |t: f64| if t <= 1.0 { 2.0 - 1.5 * t } else { 0.48 };
    let mut asked = Vec::new();
    for k in 0..=60 {
        let t = k as f64 / 10.0;
        assert!(swap.update(t, global(t)).is_none(), "t = {t}: above ζ");
        if swap.global_stalled(t, global(t)) {
            asked.push(k);
            // The first time the local network does not see a cube (V̂ ≥ ζ), the second it does.
            let local = if asked.len() == 1 { 0.31 } else { 0.12 };
            if let Some(s) = swap.take_over_stalled(t, local) {
                assert!(s.on_stall && s.to == Network::Local && s.value == 0.12);
                break;
            }
        }
    }
    // Stalled 2 s after its last 5 % fall (t = 0.9: 0.65, then 0.5 at 1.0 is < 0.95 · 0.65),
    // so asked at t = 3.0; refused, asked again 2 s later.
    assert_eq!(asked, vec![30, 50]);
    assert_eq!(swap.active(), Network::Local);
    // Under the local network it is never "stalled"; back on the global one, afresh.
    assert!(!swap.global_stalled(9.0, 0.48));
    swap.update(9.0, 0.5).unwrap();
    assert!(!swap.global_stalled(9.1, 0.48));
    assert!(!swap.global_stalled(10.9, 0.48));
    assert!(swap.global_stalled(11.1, 0.48));
    // Off at stall_s = 0 (the paper's rule alone).
    let mut off = HotSwap::new(&HotSwapConfig {
        stall_s: 0.0,
        ..HotSwapConfig::default()
    });
    assert!((0..100).all(|k| !off.global_stalled(k as f64, 0.48)));
}

#[test]
fn the_global_veto_takes_control_back_on_the_mean_of_its_window_only() {
    let cfg = HotSwapConfig {
        zeta: 0.3,
        rho: 0.02,
        blend_s: 0.0,
        enabled: true,
        monitor_every: 1,
        stall_s: 0.0,
        dwell_s: 0.0,
        veto: 0.4,
        veto_s: 0.5,
        ..Default::default()
    };
    let mut swap = HotSwap::new(&cfg);
    swap.update(1.0, 0.2).unwrap();
    // The global V̂ every 1/8 s while the local one drives (times and values exact in binary).
    // Before 1.5 the local network has driven < veto_s: nothing, whatever the values; after
    // it, the mean of the last four (0.5 s) decides, so one spike (0.875) does not.
    let t = |k: u32| 1.0 + k as f64 / 8.0;
    for (k, v) in [(1, 0.875), (2, 0.125), (3, 0.125)] {
        assert!(
            swap.global_veto(t(k), v).is_none(),
            "k = {k}: within veto_s"
        );
    }
    // Means 0.3125 (0.875, 0.125 ×3), 0.3125, 0.375: at or under 0.4.
    for (k, v) in [(4, 0.125), (5, 0.875), (6, 0.375)] {
        assert!(swap.global_veto(t(k), v).is_none(), "k = {k}");
    }
    // 0.125, 0.875, 0.375, 0.625: mean 0.5 > 0.4.
    let s = swap.global_veto(t(7), 0.625).expect("the veto");
    assert!(s.on_veto && !s.on_stall && s.to == Network::Global);
    assert_eq!(s.value, 0.5);
    assert_eq!(swap.active(), Network::Global);
    // Under the global network it is silent; the window starts afresh after the next switch.
    assert!(swap.global_veto(2.0, 5.0).is_none());
    swap.update(2.0, 0.2).unwrap();
    assert!(
        swap.global_veto(2.25, 5.0).is_none(),
        "0.25 s since the switch"
    );
    assert!(
        swap.global_veto(2.5, 5.0).is_some(),
        "0.5 s since the switch, mean 5"
    );
    // Off at veto = 0.
    let mut off = HotSwap::new(&HotSwapConfig { veto: 0.0, ..cfg });
    off.update(0.0, 0.2).unwrap();
    assert!((1..50).all(|k| off.global_veto(k as f64 / 10.0, 9.0).is_none()));
}

#[test]
fn a_veto_without_the_global_monitor_is_refused() {
    let mut cfg = ServoConfig::default();
    cfg.hotswap.veto = 0.4;
    let (field, why) = cfg.check().unwrap_err();
    assert_eq!(field, "hotswap.veto");
    assert!(why.contains("monitor_every"), "{why}");
    cfg.hotswap.monitor_every = 4;
    assert!(cfg.check().is_ok());
    cfg.hotswap.veto_s = 0.0;
    assert_eq!(cfg.check().unwrap_err().0, "hotswap.veto_s");
}

/// The oracle, counting its calls per network and step time; the local network's V̂ raised
/// by `bump` from `bump_from` s on (a local cLf that loses the cube: the hand-back), the
/// global one's by `global_bump` from `global_bump_from` on (a global network that says the
/// cube is not under the tool: the veto).
struct Counting {
    inner: OraclePolicy,
    calls: Vec<(Network, f64)>,
    bump_from: f64,
    bump: f64,
    global_bump_from: f64,
    global_bump: f64,
}

impl Counting {
    fn new(bump_from: f64, bump: f64) -> Self {
        Counting {
            inner: OraclePolicy::ur5(),
            calls: Vec::new(),
            bump_from,
            bump,
            global_bump_from: f64::INFINITY,
            global_bump: 0.0,
        }
    }
}

impl ServoPolicy for Counting {
    fn name(&self) -> &str {
        "counting-oracle"
    }
    fn estimate(&mut self, n: Network, obs: &Observation) -> clf::Result<Estimate> {
        self.calls.push((n, obs.t));
        let mut e = self.inner.estimate(n, obs)?;
        if n == Network::Local && obs.t >= self.bump_from {
            e.value += self.bump;
        }
        if n == Network::Global && obs.t >= self.global_bump_from {
            e.value += self.global_bump;
        }
        // The global network's gradient scaled: if its estimate reached a command while the
        // local network drives, the trajectory would change.
        if n == Network::Global {
            e.gradient = e.gradient.map(|g| 1.5 * g);
        }
        Ok(e)
    }
}

fn episode(cfg: &ServoConfig, policy: &mut Counting) -> Episode {
    common::one_cube_episode(cfg, JointAngles::from(clf::HOME_THETA), policy)
}

fn config(monitor_every: usize) -> ServoConfig {
    let mut cfg = ServoConfig::default();
    cfg.control.period_s = Period::Fixed(0.02);
    cfg.hotswap.zeta = 0.3;
    cfg.hotswap.monitor_every = monitor_every;
    cfg
}

/// The reaching rows driven by the local network alone (not in a hand-over blend).
fn local_only(ep: &Episode) -> impl Iterator<Item = &clf::servo::TraceRow> {
    ep.trace
        .iter()
        .filter(|r| r.phase == Phase::Reach && r.network == Network::Local && r.blend.is_none())
}

#[test]
fn the_global_network_is_not_run_while_the_local_one_drives_and_the_arm_moves_the_same() {
    let (mut off, mut every) = (
        Counting::new(f64::INFINITY, 0.0),
        Counting::new(f64::INFINITY, 0.0),
    );
    let a = episode(&config(0), &mut off);
    let b = episode(&config(1), &mut every);
    assert_eq!(
        a.summary.outcome,
        clf::servo::Outcome::Grasped,
        "{}",
        a.summary.reason
    );
    let local_rows = local_only(&a).count();
    assert!(
        local_rows > 20,
        "{local_rows} rows driven by the local network alone"
    );
    // Same commands, step for step, whether or not the global network also ran.
    assert_eq!(a.trace.len(), b.trace.len());
    for (x, y) in a.trace.iter().zip(&b.trace) {
        assert_eq!(x.theta, y.theta, "t {}", x.t);
        assert_eq!(x.theta_dot, y.theta_dot, "t {}", x.t);
    }
    assert!(local_only(&a).all(|r| r.value_global.is_none()));
    assert!(local_only(&b).all(|r| r.value_global.is_some()));
    assert!(a
        .trace
        .iter()
        .filter(|r| r.network == Network::Global)
        .all(|r| r.value_global.is_some()));
    // The global network ran once per step it was needed for (and twice in the warm-up).
    let global_calls = |p: &Counting| p.calls.iter().filter(|c| c.0 == Network::Global).count();
    assert_eq!(global_calls(&every) - global_calls(&off), local_rows);
    // Every 4th step: a quarter of those rows carry the global V̂.
    let mut fourth = Counting::new(f64::INFINITY, 0.0);
    let c = episode(&config(4), &mut fourth);
    let monitored = local_only(&c).filter(|r| r.value_global.is_some()).count();
    assert!(
        monitored.abs_diff(local_rows / 4) <= 1,
        "{monitored} of {local_rows}"
    );
}

#[test]
fn the_global_network_runs_on_the_step_the_local_one_hands_control_back() {
    // The local V̂ jumps above ζ + ρ at 1.5 s: that step switches to the global network,
    // which must have run on it (its estimate drives the arm from then on).
    let mut p = Counting::new(1.5, 1.0);
    let ep = episode(&config(0), &mut p);
    let back = ep
        .summary
        .switches
        .iter()
        .find(|s| s.to == Network::Global)
        .expect("a hand-back");
    assert!(back.t >= 1.5);
    let row = ep.trace.iter().find(|r| r.t == back.t).unwrap();
    assert_eq!(row.network, Network::Global);
    assert!(row.value_global.is_some());
    assert!(p
        .calls
        .iter()
        .any(|c| c.0 == Network::Global && c.1 == back.t));
}

#[test]
fn in_the_loop_the_veto_hands_control_back_to_a_global_network_that_disagrees() {
    // Where the local network drives, find when it took over; then the global V̂ raised by 2
    // from 0.3 s after that: every monitored value (every 4th step) is above the veto.
    let mut plain = Counting::new(f64::INFINITY, 0.0);
    let a = episode(&config(4), &mut plain);
    let took = a.summary.switches[0];
    assert_eq!(took.to, Network::Local);
    let mut cfg = config(4);
    cfg.hotswap.veto = 0.5;
    let mut p = Counting::new(f64::INFINITY, 0.0);
    p.global_bump_from = took.t + 0.3;
    p.global_bump = 2.0;
    let b = episode(&cfg, &mut p);
    let veto = b.summary.switches[1];
    assert!(veto.on_veto && veto.to == Network::Global, "{veto:?}");
    // Not before the local network has driven veto_s, nor before the mean over the window
    // passes 0.5 (the raised values fill it from 0.3 s on), and soon after.
    assert!(veto.t >= took.t + 0.5, "{} vs {}", veto.t, took.t);
    assert!(veto.t <= took.t + 0.6, "{} vs {}", veto.t, took.t);
    // The arm follows the same commands as without the veto up to that step, the global
    // network's after it.
    let k = b.trace.iter().position(|r| r.t == veto.t).unwrap();
    assert_eq!(a.trace[k].theta, b.trace[k].theta);
    assert_eq!(b.trace[k].network, Network::Global);
    // It keeps control (its V̂ stays above ζ) until the stall rule asks the local one again.
    let next = b.summary.switches.get(2).map_or(f64::INFINITY, |s| {
        assert!(s.on_stall, "{s:?}");
        s.t
    });
    assert!(next >= veto.t + cfg.hotswap.stall_s);
    assert!(b.trace[k..]
        .iter()
        .take_while(|r| r.t < next)
        .all(|r| r.network == Network::Global));
}
