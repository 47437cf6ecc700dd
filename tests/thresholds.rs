//! `clf thresholds`: calibration on validation episodes, the file beside the local
//! checkpoint, and how `clf servo` / `clf eval --table2` pick it up or refuse it.

mod common;

use clf::clf::{grasp_goals, Cube};
use clf::eval::{calibrate_thresholds, cube_in_local_crop, window_excursions, CalibrateOptions};
use clf::render::{SceneRenderer, SimConfig};
use clf::robot::{RobotModel, UrGeometry};
use clf::se3::Pose;
use clf::servo::{
    resolve_thresholds, thresholds_path, CheckpointRef, FineSpec, Quantiles, RestMotion,
    ServoConfig, ThresholdChoice, Thresholds, THRESHOLDS_FORMAT,
};
use nalgebra::{Rotation3, Translation3, Vector3};

fn options(global: &std::path::Path, local: &std::path::Path, seed: u64) -> CalibrateOptions {
    CalibrateOptions {
        global: global.to_path_buf(),
        local: local.to_path_buf(),
        episodes: 3,
        seed,
        sim: SimConfig::default(),
        sim_views_binding: false,
        period: 1.0 / 35.0,
        stride: 8,
        goal_band: 0.02,
        rest_s: 4.0,
        servo: ServoConfig::default(),
        fine: None,
        progress: false,
    }
}

#[test]
fn window_excursions_are_the_largest_distance_and_rotation_over_the_trailing_window() {
    // The tool moves 10 mm/s along x and turns 2°/s about z, sampled every 0.1 s for 2 s:
    // over a 0.4 s window the excursion from the current pose is 4 mm and 0.8°.
    let tools: Vec<(f64, Pose)> = (0..=20)
        .map(|k| {
            let t = 0.1 * k as f64;
            let pose = Pose::from_parts(
                Translation3::new(0.3 + 0.01 * t, 0.1, 0.2),
                Rotation3::from_euler_angles(std::f64::consts::PI, 0.0, (2.0 * t).to_radians()),
            );
            (t, pose)
        })
        .collect();
    let (mm, deg) = window_excursions(&tools, 0.4);
    assert_eq!(mm.len(), 17, "rows from t = 0.4 s on");
    for (m, d) in mm.iter().zip(&deg) {
        assert!((m - 4.0).abs() < 1e-6, "{m} {mm:?}");
        assert!((d - 0.8).abs() < 1e-6, "{d}");
    }
    // At rest: nothing.
    let still: Vec<_> = tools.iter().map(|&(t, _)| (t, tools[0].1)).collect();
    let (mm, deg) = window_excursions(&still, 0.4);
    assert!(mm.iter().chain(&deg).all(|&x| x.abs() < 1e-9));
}

/// A rest stage of `n` episodes at rest whose q95 excursions are `mm` and `deg`.
fn rest(cfg: &ServoConfig, mm: f64, deg: f64, n: usize) -> RestMotion {
    RestMotion {
        rest_s: 10.0,
        episodes_at_rest: n,
        settle_s: cfg.termination.settle_s,
        excursion_mm: Quantiles {
            samples: 100 * n,
            q05: 0.1,
            q50: 0.5 * mm,
            q95: mm,
        },
        excursion_deg: Quantiles {
            samples: 100 * n,
            q05: 0.1,
            q50: 0.5 * deg,
            q95: deg,
        },
        local_value: Quantiles {
            samples: 100 * n,
            q05: 0.0,
            q50: 0.04,
            q95: 0.08,
        },
        local_stall_before_goal_s: Quantiles {
            samples: n,
            q05: 0.0,
            q50: 0.5,
            q95: 2.5,
        },
    }
}

/// Thresholds of a pair, before any rest stage.
fn base() -> Thresholds {
    Thresholds {
        format: THRESHOLDS_FORMAT.into(),
        global: CheckpointRef {
            path: "g".into(),
            sha256: "0".into(),
            view: "global".into(),
            input_size: 32,
        },
        local: CheckpointRef {
            path: "l".into(),
            sha256: "1".into(),
            view: "local".into(),
            input_size: 32,
        },
        seed: 7,
        episodes: 3,
        states: 10,
        zeta: 0.5,
        rho: 0.02,
        converge_value: 0.05,
        settle_mm: None,
        settle_deg: None,
        rest_converge_s: None,
        evidence: Default::default(),
        warnings: Vec::new(),
    }
}

#[test]
fn the_settle_tolerances_come_from_the_rest_stage_never_below_the_config() {
    let cfg = ServoConfig::default();
    // Creeping at the goal: the measured q95.
    let mut t = base();
    t.apply_rest(&cfg, rest(&cfg, 6.5, 2.5, 5));
    assert_eq!((t.settle_mm, t.settle_deg), (Some(6.5), Some(2.5)));
    assert_eq!(
        t.converge_value, 0.08,
        "raised to the local V̂ at rest (q95)"
    );
    let c = t.apply(&cfg);
    assert_eq!(
        (c.termination.settle_mm, c.termination.settle_deg),
        (6.5, 2.5)
    );
    assert_eq!(c.termination.settle_s, cfg.termination.settle_s);
    // The rest rule: the q95 of the stalled time before arrival, never below two monitor
    // windows.
    assert_eq!(t.rest_converge_s, Some(2.5));
    assert_eq!(c.termination.rest_converge_s, 2.5);
    let mut quick = base();
    let mut r = rest(&cfg, 6.5, 2.5, 5);
    r.local_stall_before_goal_s.q95 = 0.1;
    quick.apply_rest(&cfg, r);
    assert_eq!(quick.rest_converge_s, Some(2.0 * cfg.monitor.window_s));
    // Stiller than the config asks: the config's; a lower V̂ at rest keeps the value.
    let mut t = base();
    t.converge_value = 0.1;
    t.apply_rest(&cfg, rest(&cfg, 0.5, 0.2, 5));
    assert_eq!(t.converge_value, 0.1);
    assert_eq!(
        (t.settle_mm, t.settle_deg),
        (
            Some(cfg.termination.settle_mm),
            Some(cfg.termination.settle_deg)
        )
    );
    // No episode at rest: unchanged, and said.
    let mut t = base();
    let mut r = rest(&cfg, 6.5, 2.5, 0);
    r.excursion_mm = Quantiles::of(&[]);
    r.excursion_deg = Quantiles::of(&[]);
    r.local_value = Quantiles::of(&[]);
    r.local_stall_before_goal_s = Quantiles::of(&[]);
    t.apply_rest(&cfg, r);
    assert_eq!(t.converge_value, 0.05);
    assert_eq!((t.settle_mm, t.settle_deg), (None, None));
    assert_eq!(t.rest_converge_s, None);
    assert_eq!(t.apply(&cfg).termination, cfg.termination);
    assert!(t.warnings[0].contains("came to rest"), "{:?}", t.warnings);
    assert!(t.warnings[1].contains("rest rule"), "{:?}", t.warnings);
    // A file of the format before the rest stage still reads (no settle fields).
    let mut v = serde_json::to_value(base()).unwrap();
    let o = v.as_object_mut().unwrap();
    o.remove("settle_mm");
    o.remove("settle_deg");
    o.remove("rest_converge_s");
    o["evidence"].as_object_mut().unwrap().remove("rest");
    let old: Thresholds = serde_json::from_value(v).unwrap();
    assert_eq!((old.settle_mm, old.rest_converge_s), (None, None));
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
fn a_fine_stage_in_the_calibration_gives_every_state_the_staged_local_estimate() {
    let dir = tempfile::tempdir().unwrap();
    let (global, local) = common::tiny_checkpoints(dir.path(), true);
    let mut opts = options(&global, &local, 7);
    opts.rest_s = 0.0;
    let plain = calibrate_thresholds(&opts).unwrap();
    // The same network on a 96 px crop as the stage, ζ_f above any V̂: every state is in it.
    let mut t = plain.clone();
    (t.zeta, t.rho) = (1e9, 0.0);
    let run = |blend: bool| {
        let mut o = opts.clone();
        o.fine = Some(FineSpec {
            checkpoint: local.clone(),
            crop: 96,
            thresholds: Box::new(t.clone()),
            thresholds_file: dir.path().join("fine.thresholds.json"),
            blend,
        });
        calibrate_thresholds(&o).unwrap()
    };
    let (fine, blended) = (run(false), run(true));
    for c in [&fine, &blended] {
        // The global network's evidence and ζ are the pair's; the local V̂ is the stage's.
        assert_eq!(c.evidence.global_at_goal, plain.evidence.global_at_goal);
        assert_eq!(c.zeta, plain.zeta);
        let (a, b) = (&c.evidence.local_at_goal, &plain.evidence.local_at_goal);
        assert_eq!(a.samples, b.samples);
        assert_ne!(a, b, "the staged local V̂ is not the local network's alone");
    }
    assert_ne!(
        blended.evidence.local_at_goal, fine.evidence.local_at_goal,
        "the blend is not the fine network's alone"
    );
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
    // The rest stage ran; tiny networks may not bring the arm to rest at the goal, and then
    // the settle tolerances stay the config's and a warning says so.
    let rest = e.rest.as_ref().expect("the closed-loop rest stage ran");
    let at_rest = rest.local_value.q95;
    match t.settle_mm {
        Some(mm) => {
            assert!(mm >= cfg.termination.settle_mm && rest.episodes_at_rest > 0);
            assert_eq!(t.converge_value, e.local_at_goal.q95.max(at_rest));
        }
        None => assert!(
            rest.episodes_at_rest == 0
                && t.converge_value == e.local_at_goal.q95
                && t.warnings.iter().any(|w| w.contains("came to rest")),
            "{:?}",
            t.warnings
        ),
    }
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
