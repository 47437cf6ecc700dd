//! The Table II harness: statistics against hand-computed values, the trial protocol, and the
//! oracle's 100 % on a shortened protocol (the full 60 trials run in `scripts/reproduce`).

mod common;

use std::path::Path;

use approx::assert_relative_eq;
use clf::eval::{binomial_sd, mean_sd, table2, trial_setup, welch_t_test, Table2Options};
use clf::render::SimConfig;
use clf::robot::RobotModel;
use clf::scene::Lighting;
use clf::servo::{Period, ServoConfig};

#[test]
fn binomial_sd_matches_the_papers_figures() {
    // 24/30 → 80 ± 7.3 %; 47/60 → 78.3 ± 5.3 %; 27/60 → 45 ± 6.4 % (the paper's rounding).
    assert_relative_eq!(
        binomial_sd(24, 30),
        (0.8f64 * 0.2 / 30.0).sqrt(),
        epsilon = 1e-15
    );
    assert!((binomial_sd(24, 30) - 0.0730).abs() < 5e-5);
    assert!((binomial_sd(27, 60) - 0.0642).abs() < 5e-5);
    assert_eq!(binomial_sd(60, 60), 0.0);
    assert!(binomial_sd(0, 0).is_nan());
}

#[test]
fn mean_and_sample_sd() {
    let (m, s) = mean_sd(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
    assert_relative_eq!(m, 5.0);
    assert_relative_eq!(s, (32.0f64 / 7.0).sqrt(), epsilon = 1e-12);
    assert!(mean_sd(&[]).0.is_nan());
    assert!(mean_sd(&[1.0]).1.is_nan());
}

#[test]
fn welch_t_test_matches_hand_computed_values() {
    // [1,1,1,0] vs [1,0,0,0]: t = 0.5 / √(0.25/4 + 0.25/4) = √2, df = 6, p = 0.20703
    // (numerical integration of the t density).
    let r = welch_t_test(&[1.0, 1.0, 1.0, 0.0], &[1.0, 0.0, 0.0, 0.0]);
    assert_relative_eq!(r.t, 2f64.sqrt(), epsilon = 1e-12);
    assert_relative_eq!(r.df, 6.0, epsilon = 1e-12);
    assert!((r.p_value - 0.207_031).abs() < 1e-5, "{}", r.p_value);
    // 57/60 vs 45/60 (the paper's simulation rates): t = 3.1690, df = 87.09, p = 0.002111.
    let ones =
        |k: usize, n: usize| -> Vec<f64> { (0..n).map(|i| f64::from(u8::from(i < k))).collect() };
    let r = welch_t_test(&ones(57, 60), &ones(45, 60));
    assert!((r.t - 3.168_999).abs() < 1e-5, "{}", r.t);
    assert!((r.df - 87.090_54).abs() < 1e-4, "{}", r.df);
    assert!((r.p_value - 0.002_110_8).abs() < 2e-6, "{}", r.p_value);
    // Symmetric, and the degenerate cases.
    let s = welch_t_test(&ones(45, 60), &ones(57, 60));
    assert_relative_eq!(s.t, -r.t, epsilon = 1e-12);
    assert_eq!(welch_t_test(&ones(5, 5), &ones(5, 5)).p_value, 1.0);
    assert_eq!(welch_t_test(&ones(5, 5), &ones(0, 5)).p_value, 0.0);
}

#[test]
fn trials_are_fixed_by_the_seed_with_a_third_per_cube_count() {
    let model = RobotModel::ur5();
    let sim = SimConfig::default();
    let counts: Vec<usize> = (0..60)
        .map(|k| trial_setup(&model, &sim, 2019, k, 60).unwrap().cubes)
        .collect();
    for n in 1..=3 {
        assert_eq!(counts.iter().filter(|&&c| c == n).count(), 20);
    }
    let a = trial_setup(&model, &sim, 2019, 17, 60).unwrap();
    let b = trial_setup(&model, &sim, 2019, 17, 60).unwrap();
    assert_eq!(a.scene, b.scene);
    assert_eq!(a.scene.cubes.len(), a.cubes);
    let c = trial_setup(&model, &sim, 2020, 17, 60).unwrap();
    assert_ne!(a.scene, c.scene);
    sim.world.check_scene(&a.scene, "trial 17").unwrap();
    assert!(model.chain.within_limits(&a.start));
}

#[test]
fn the_oracle_grasps_every_trial_of_a_shortened_protocol() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = ServoConfig::default();
    cfg.control.period_s = Period::Fixed(1.0 / 35.0);
    let opts = Table2Options {
        siamese: None,
        vanilla: None,
        siamese_fine: None,
        vanilla_fine: None,
        trials: 12,
        lighting: vec![Lighting::Day, Lighting::Night],
        seed: 2019,
        starts: clf::servo::StartDistribution::Paper,
        config: cfg,
        sim: SimConfig::default(),
        sim_views_binding: false,
        out: dir.path().to_path_buf(),
        threads: 2,
        progress: false,
        thresholds: clf::servo::ThresholdChoice::Config,
        shift: clf::servo::ShiftSpec::none(),
        resume: false,
        force: false,
    };
    let t = table2(&opts).unwrap();
    let names: Vec<(&str, &str)> = t
        .methods
        .iter()
        .map(|m| (m.method.as_str(), m.lighting.as_str()))
        .collect();
    assert_eq!(
        names,
        [("Oracle", "day"), ("Oracle", "night"), ("Oracle", "all")]
    );
    for m in &t.methods {
        assert_eq!(m.grasped, m.trials, "{}: {:?}", m.lighting, m.results);
        assert_eq!(m.success_rate, 1.0);
        assert_eq!(m.diverged, 0);
        assert!(m.pose_error.x_cm[1].is_finite());
        assert_eq!(
            (m.stops.between_cubes, m.stops.beside_cube, m.stops.away),
            (0, 0, 0)
        );
        assert!(m
            .results
            .iter()
            .all(|r| r.placement.unwrap().nearest_cm < 5.0));
    }
    assert_eq!(t.methods[2].trials, 24);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("table2.json")).unwrap())
            .unwrap();
    let m = &json["methods"][0];
    for k in [
        "trials",
        "grasped",
        "failed_grasps",
        "diverged",
        "success_rate",
        "success_sd",
    ] {
        assert!(m[k].is_number(), "{k}");
    }
    assert_eq!(m["pose_error"]["x_cm"].as_array().unwrap().len(), 2);
    for f in ["table2.md", "table2.png"] {
        assert!(dir.path().join(f).exists(), "{f}");
    }
    assert!(!dir.path().join("failures").exists());
}

#[test]
fn table2_refuses_a_bad_protocol_and_missing_checkpoints() {
    let dir = tempfile::tempdir().unwrap();
    let base = Table2Options {
        siamese: None,
        vanilla: None,
        siamese_fine: None,
        vanilla_fine: None,
        trials: 10,
        lighting: vec![Lighting::Day],
        seed: 1,
        starts: clf::servo::StartDistribution::Paper,
        config: ServoConfig::default(),
        sim: SimConfig::default(),
        sim_views_binding: false,
        out: dir.path().to_path_buf(),
        threads: 1,
        progress: false,
        thresholds: clf::servo::ThresholdChoice::Config,
        shift: clf::servo::ShiftSpec::none(),
        resume: false,
        force: false,
    };
    let e = table2(&base).unwrap_err().to_string();
    assert!(e.contains("period"), "{e}");
    let mut o = base.clone();
    o.config.control.period_s = Period::Fixed(0.02);
    let e = table2(&o).unwrap_err().to_string();
    assert!(e.contains("--trials") && e.contains("multiple of 3"), "{e}");
    o.trials = 3;
    o.siamese = Some((
        Path::new("g.safetensors").into(),
        Path::new("l.safetensors").into(),
    ));
    let e = table2(&o).unwrap_err().to_string();
    assert!(e.contains("g.safetensors"), "{e}");
}

#[test]
fn table2_with_networks_compares_them_and_keeps_failed_trials_for_replay() {
    let dir = tempfile::tempdir().unwrap();
    let siamese = common::tiny_checkpoints(dir.path(), true);
    let vanilla = common::tiny_checkpoints(dir.path(), false);
    let mut cfg = ServoConfig::default();
    cfg.control.period_s = Period::Fixed(0.05);
    cfg.control.timeout_s = 1.0;
    let out = dir.path().join("table2");
    let t = table2(&Table2Options {
        siamese: Some(siamese),
        vanilla: Some(vanilla),
        siamese_fine: None,
        vanilla_fine: None,
        trials: 3,
        lighting: vec![Lighting::Day],
        seed: 5,
        starts: clf::servo::StartDistribution::Paper,
        config: cfg,
        sim: SimConfig::default(),
        sim_views_binding: false,
        out: out.clone(),
        threads: 2,
        progress: false,
        thresholds: clf::servo::ThresholdChoice::Config,
        shift: clf::servo::ShiftSpec::none(),
        resume: false,
        force: false,
    })
    .unwrap();
    let names: Vec<&str> = t.methods.iter().map(|m| m.method.as_str()).collect();
    assert_eq!(names, ["Siam.", "Vanilla", "Oracle"]);
    assert_eq!(t.t_tests.len(), 1);
    assert!(t.t_tests[0].t_test.p_value <= 1.0);
    // Untrained networks do not grasp in 1 s: each such trial keeps its scene and trace.
    for m in &t.methods[..2] {
        let tag = m.method.trim_end_matches('.').to_lowercase();
        for r in m
            .results
            .iter()
            .filter(|r| r.outcome != clf::servo::Outcome::Grasped)
        {
            let d = out
                .join("failures")
                .join(format!("{tag}-day-{:02}", r.trial));
            for f in ["scene.toml", "trace.jsonl", "summary.json", "clf.png"] {
                assert!(d.join(f).exists(), "{}", d.join(f).display());
            }
            let scene = clf::scene::SceneSpec::from_file(d.join("scene.toml")).unwrap();
            assert!(scene.start_theta.is_some() && scene.lighting == Some(Lighting::Day));
            // Where it stopped: the kept trace's last tool position against the scene's cubes.
            let trace = std::fs::read_to_string(d.join("trace.jsonl")).unwrap();
            let last: serde_json::Value =
                serde_json::from_str(trace.lines().last().unwrap()).unwrap();
            let tool: Vec<f64> = serde_json::from_value(last["tool_xyz"].clone()).unwrap();
            let nearest = scene
                .cubes
                .iter()
                .map(|c| (tool[0] - c.position[0]).hypot(tool[1] - c.position[1]))
                .fold(f64::INFINITY, f64::min);
            let p = r.placement.expect("a placement for every trial");
            assert!(
                (p.nearest_cm - 100.0 * nearest).abs() < 1e-6,
                "{p:?} vs {nearest}"
            );
            assert_eq!(p.second_cm.is_some(), scene.cubes.len() > 1);
        }
        let c = m.stops;
        assert_eq!(
            c.between_cubes + c.beside_cube + c.away,
            m.trials - m.grasped
        );
    }
    let md = std::fs::read_to_string(out.join("table2.md")).unwrap();
    assert!(
        md.contains("| between two cubes | beside one cube | away |"),
        "{md}"
    );
}

#[test]
fn exported_half_checkpoints_are_half_the_size_and_estimate_the_same() {
    use clf::estimator::ClfEstimator;
    let dir = tempfile::tempdir().unwrap();
    let (g, _) = common::tiny_checkpoints(dir.path(), true);
    let half = dir.path().join("ship").join("global.safetensors");
    let bytes = clf::checkpoint::export_checkpoint(&g, &half, true).unwrap();
    let full = std::fs::metadata(&g).unwrap().len();
    assert!((bytes as f64) < 0.55 * full as f64, "{bytes} vs {full}");
    assert!(half.with_extension("json").exists());
    let (a, b) = (
        ClfEstimator::load(&g).unwrap(),
        ClfEstimator::load(&half).unwrap(),
    );
    // Trained on 180/224 crops, so inference takes the matching centre crop.
    assert_eq!(a.center_crop(), Some(180.0 / 224.0));
    let mut img = clf::render::RgbImage::new(a.input_size, a.input_size);
    for (i, v) in img.data.iter_mut().enumerate() {
        *v = (i * 37 % 251) as u8;
    }
    let theta = clf::robot::JointAngles::from(clf::HOME_THETA);
    let (ea, eb) = (
        a.infer(&img, &theta).unwrap(),
        b.infer(&img, &theta).unwrap(),
    );
    assert!(
        (ea.value - eb.value).abs() < 1e-2 * (1.0 + ea.value.abs()),
        "{ea:?} {eb:?}"
    );
    for k in 0..6 {
        let (x, y) = (ea.gradient[k], eb.gradient[k]);
        assert!((x - y).abs() < 1e-2 * (1.0 + x.abs()), "{k}: {x} {y}");
    }
    let e = clf::checkpoint::export_checkpoint(&dir.path().join("none.safetensors"), &half, true)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("none.safetensors: checkpoint: no such file"),
        "{e}"
    );
}

#[test]
fn wilson_intervals_and_the_exact_sign_test_match_hand_computed_values() {
    use clf::eval::{sign_test, wilson_interval};
    // 8/10: centre (0.8 + 0.19208) / 1.38416, half 1.96 √(0.016 + 0.009604) / 1.38416.
    let (lo, hi) = wilson_interval(8, 10);
    assert!(
        (lo - 0.4902).abs() < 1e-4 && (hi - 0.9433).abs() < 1e-4,
        "{lo} {hi}"
    );
    let (lo, hi) = wilson_interval(0, 10);
    assert_eq!(lo, 0.0);
    assert!((hi - 0.2775).abs() < 1e-4, "{hi}");
    assert_eq!(wilson_interval(0, 0), (0.0, 1.0));
    // 2 P(X ≤ k) for X ~ B(m, ½): (0, 5) → 2/32; (1, 9) → 2 · 11/1024; (3, 3) → 1.
    assert!((sign_test(0, 5) - 0.0625).abs() < 1e-12);
    assert!((sign_test(9, 1) - 22.0 / 1024.0).abs() < 1e-12);
    assert_eq!(sign_test(3, 3), 1.0);
    assert_eq!(sign_test(0, 0), 1.0);
    assert!(sign_test(0, 2000) < 1e-300 || sign_test(0, 2000) == 0.0);
}

fn robustness_opts(out: &Path) -> clf::eval::RobustnessOptions {
    let mut cfg = ServoConfig::default();
    cfg.control.period_s = Period::Fixed(1.0 / 35.0);
    clf::eval::RobustnessOptions {
        base: Table2Options {
            siamese: None,
            vanilla: None,
            siamese_fine: None,
            vanilla_fine: None,
            trials: 3,
            lighting: vec![Lighting::Day],
            seed: 11,
            starts: clf::servo::StartDistribution::Paper,
            config: cfg,
            sim: SimConfig::default(),
            sim_views_binding: false,
            out: out.to_path_buf(),
            threads: 2,
            progress: false,
            thresholds: clf::servo::ThresholdChoice::Config,
            shift: clf::servo::ShiftSpec::none(),
            resume: false,
            force: false,
        },
        families: vec!["lag_ms".into(), "distractors".into()],
        shard: None,
        merge_only: false,
    }
}

#[test]
fn a_sharded_robustness_sweep_merges_to_the_whole_and_is_not_rerun() {
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole");
    let r = clf::eval::robustness(&robustness_opts(&whole))
        .unwrap()
        .expect("unsharded sweeps aggregate");
    // The nominal point and three levels of each family, for the oracle.
    assert_eq!(r.points.len(), 7);
    assert_eq!(r.points[0].shift, "none");
    assert_eq!(r.points[1].shift, "lag_ms=30");
    for f in ["robustness.json", "robustness.md", "robustness.png"] {
        assert!(whole.join(f).is_file(), "{f}");
    }
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(whole.join("points/lag_ms=120/table2.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(json["shift"], "lag_ms=120");
    assert_eq!(json["shift_spec"]["lag_ms"], 120.0);
    // A finished point is not run again.
    let stamp = |p: &Path| std::fs::metadata(p).unwrap().modified().unwrap();
    let t2 = whole.join("points/none/table2.json");
    let before = stamp(&t2);
    clf::eval::robustness(&robustness_opts(&whole)).unwrap();
    assert_eq!(stamp(&t2), before);
    // Two shards into one folder, then the merge: the same points as the whole sweep.
    let split = dir.path().join("split");
    let mut o = robustness_opts(&split);
    o.shard = Some((1, 2));
    assert!(clf::eval::robustness(&o).unwrap().is_none());
    o.shard = None;
    o.merge_only = true;
    let e = clf::eval::robustness(&o).unwrap_err().to_string();
    assert!(e.contains("3 of 7 points have no table2.json"), "{e}");
    o.merge_only = false;
    o.shard = Some((2, 2));
    clf::eval::robustness(&o).unwrap();
    o.shard = None;
    o.merge_only = true;
    let merged = clf::eval::robustness(&o).unwrap().unwrap();
    let key = |r: &clf::eval::Robustness| -> Vec<(String, usize)> {
        r.points
            .iter()
            .map(|p| (p.shift.clone(), p.grasped))
            .collect()
    };
    assert_eq!(key(&merged), key(&r));
    let bad = clf::eval::sweep_points(&["fov".into()])
        .unwrap_err()
        .to_string();
    assert!(bad.contains("--families: fov: not a family"), "{bad}");
}

#[test]
fn table1_shows_a_dash_not_zero_for_a_subset_without_samples() {
    use clf::checkpoint::{EvalMetrics, SubsetMetrics};
    let empty = SubsetMetrics {
        below: 0.5,
        samples: 0,
        rmse_v: 0.0,
        rmse_dv: 0.0,
        mre_v: 0.0,
        mre_dv: 0.0,
    };
    let some = SubsetMetrics {
        samples: 12,
        rmse_v: 0.25,
        rmse_dv: 0.5,
        ..empty.clone()
    };
    let metrics = |near: SubsetMetrics, pair: SubsetMetrics| EvalMetrics {
        samples: 100,
        rmse_v: 0.1,
        rmse_dv: 0.2,
        near_goal: Some(near),
        neighbour: Some(pair),
        ..Default::default()
    };
    let row = |near, pair| clf::eval::Table1Row {
        model: "m".into(),
        focus: "local".into(),
        method: "Siam.".into(),
        metrics: metrics(near, pair),
        permuted: metrics(empty.clone(), empty.clone()),
        permuted_ratio_v: 3.0,
    };
    let md = clf::eval::table1_markdown(&[row(empty.clone(), some.clone())]);
    let line = md.lines().nth(2).unwrap();
    assert!(
        line.contains("| – | – | 0 | 0.250 | 0.500 | 12 |"),
        "{line}"
    );
    assert!(!line.contains("| 0.000 | 0.000 | 0 |"), "{line}");
}

#[test]
fn table2_period_out_of_range_names_the_flag() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_clf"))
        .args([
            "eval",
            "--table2",
            "--period",
            "0",
            "--trials",
            "3",
            "--out",
            "/tmp/never",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--period: control.period_s: 0 s must be"),
        "{err}"
    );
}
