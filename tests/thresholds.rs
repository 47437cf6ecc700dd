//! `clf thresholds`: calibration on validation episodes, the file beside the local
//! checkpoint, and how `clf servo` / `clf eval --table2` pick it up or refuse it.

mod common;

use clf::clf::{grasp_goals, Cube};
use clf::eval::{calibrate_thresholds, cube_in_local_crop, CalibrateOptions};
use clf::render::{SceneRenderer, SimConfig};
use clf::robot::{RobotModel, UrGeometry};
use clf::servo::{
    resolve_thresholds, thresholds_path, Quantiles, ServoConfig, ThresholdChoice, Thresholds,
};
use nalgebra::{Translation3, Vector3};

fn options(global: &std::path::Path, local: &std::path::Path, seed: u64) -> CalibrateOptions {
    CalibrateOptions {
        global: global.to_path_buf(),
        local: local.to_path_buf(),
        episodes: 3,
        seed,
        sim: SimConfig::default(),
        period: 1.0 / 35.0,
        stride: 8,
        goal_band: 0.02,
        progress: false,
    }
}

#[test]
fn quantiles_interpolate_between_order_statistics() {
    let q = Quantiles::of(&[4.0, 1.0, 3.0, 2.0, 5.0, f64::NAN]);
    assert_eq!(q.samples, 5);
    assert_eq!(q.q50, 3.0);
    // p (n − 1) = 0.2 and 3.8: 1 + 0.2 (2 − 1), 4 + 0.8 (5 − 4).
    assert!((q.q05 - 1.2).abs() < 1e-12 && (q.q95 - 4.8).abs() < 1e-12);
    assert!(Quantiles::of(&[]).q50.is_nan());
}

#[test]
fn a_cube_under_the_tool_is_in_the_local_crop_and_a_far_one_is_not() {
    let model = RobotModel::ur5();
    let renderer = SceneRenderer::new(model.clone(), SimConfig::default()).unwrap();
    let ur = UrGeometry::from_chain(&model.chain).unwrap();
    let cube = Cube {
        position_xy: [0.45, 0.05],
        yaw: 0.4,
        edge: 0.05,
    };
    let above = Translation3::from(Vector3::new(0.0, 0.0, 0.05))
        * grasp_goals(&[cube], true)[0].goal_in_base;
    let theta = ur.solve_tool(&above).as_slice()[0];
    assert!(cube_in_local_crop(&renderer, &theta, &cube));
    let far = Cube {
        position_xy: [0.45, -0.35],
        ..cube
    };
    assert!(!cube_in_local_crop(&renderer, &theta, &far));
}

#[test]
fn calibration_writes_thresholds_that_servo_and_table2_pick_up_for_those_checkpoints_only() {
    let dir = tempfile::tempdir().unwrap();
    let (global, local) = common::tiny_checkpoints(dir.path(), true);
    // Table II's seed is refused.
    let e = calibrate_thresholds(&options(&global, &local, 2019)).unwrap_err();
    assert!(e.to_string().contains("2019"), "{e}");

    // No file yet: the configuration's values, and a line that says so.
    let cfg = ServoConfig::default();
    let (c, line) = resolve_thresholds(&ThresholdChoice::Auto, &cfg, &global, &local).unwrap();
    assert_eq!(c, cfg);
    assert!(line.contains("no calibrated thresholds"), "{line}");

    let t = calibrate_thresholds(&options(&global, &local, 7)).unwrap();
    assert_eq!((t.seed, t.episodes), (7, 3));
    assert!(t.states > 0 && t.zeta.is_finite() && t.rho >= 0.02 && t.converge_value.is_finite());
    let e = &t.evidence;
    assert!(e.global_at_goal.samples > 0 && e.global_cube_outside_crop.samples > 0);
    assert_eq!(
        t.zeta,
        0.5 * (e.global_at_goal.q95 + e.global_cube_outside_crop.q05)
    );
    assert_eq!(t.converge_value, e.local_at_goal.q95);
    let path = thresholds_path(&local);
    clf::io::write_atomic(&path, serde_json::to_string_pretty(&t).unwrap().as_bytes()).unwrap();

    // Found beside the local checkpoint and applied.
    let (c, line) = resolve_thresholds(&ThresholdChoice::Auto, &cfg, &global, &local).unwrap();
    assert_eq!(c.hotswap.zeta, t.zeta);
    assert_eq!(c.hotswap.rho, t.rho);
    assert_eq!(c.termination.converge_value, t.converge_value);
    assert_eq!(c.grasp, cfg.grasp, "the grasp criterion stays as it is");
    assert!(line.contains("calibrated thresholds"), "{line}");
    // `config` ignores it.
    let (c, _) = resolve_thresholds(&ThresholdChoice::Config, &cfg, &global, &local).unwrap();
    assert_eq!(c, cfg);

    // Other checkpoints: refused by name (the vanilla pair has other weights).
    let (vg, vl) = common::tiny_checkpoints(dir.path(), false);
    let e = Thresholds::for_checkpoints(&path, &vg, &vl)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(path.to_str().unwrap()) && e.contains("sha256"),
        "{e}"
    );
    let e = resolve_thresholds(&ThresholdChoice::File(path.clone()), &cfg, &vg, &vl)
        .unwrap_err()
        .to_string();
    assert!(e.contains("clf thresholds"), "{e}");
    // The global and local swapped: refused by view.
    let e = Thresholds::for_checkpoints(&path, &local, &global)
        .unwrap_err()
        .to_string();
    assert!(e.contains("view"), "{e}");
}
