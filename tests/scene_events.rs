//! Dynamic scenes in the servo loop (section III-E): a removed, moved or added cube is followed
//! by the oracle; the last cube removed stops the arm; with the safety filter a goal moved
//! under the fingers is reached over the table, not through it.

mod common;

use clf::servo::{OraclePolicy, Outcome};
use common::sim_rig::{fixed_config, home, scene_of, Rig};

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
