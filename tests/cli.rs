//! The `clf` binary: JSON outputs a script can consume, each subcommand end to end. Bad input,
//! a user's files and signals are tests/cli_errors.rs.

mod common;

use common::cli::{clf, fails_with, matrix, ok_json, scene_file, HOME};
use serde_json::Value;

#[test]
fn fk_prints_joints_flange_and_tool() {
    let v = ok_json(&["kin", "fk", "--theta", "0,0,0,0,0,0"]);
    assert_eq!(v["joints"].as_array().unwrap().len(), 6);
    let flange = matrix(&v["flange"]);
    assert_eq!(flange.len(), 4);
    assert!((flange[0][3] - 0.81725).abs() < 1e-12 && (flange[1][3] - 0.19145).abs() < 1e-12);
    let tool = matrix(&v["tool"]);
    assert!((tool[1][3] - (0.19145 + 0.225)).abs() < 1e-12);
}

#[test]
fn jacobian_in_both_frames() {
    for frame in ["body", "base"] {
        let v = ok_json(&["kin", "jacobian", "--theta", HOME, "--frame", frame]);
        let j = matrix(&v["jacobian"]);
        assert_eq!((j.len(), j[0].len()), (6, 6));
    }
}

#[test]
fn ik_of_fk_contains_the_start() {
    let fk = ok_json(&["kin", "fk", "--theta", "0.3,-1.1,1.2,-1.7,-1.5,0.4"]);
    let pose: Vec<String> = matrix(&fk["tool"])
        .iter()
        .flatten()
        .map(|x| format!("{x:.17}"))
        .collect();
    let pose = pose.join(",");
    let v = ok_json(&["kin", "ik", "--pose", &pose]);
    let sols = v["solutions"].as_array().unwrap();
    assert!(!sols.is_empty() && sols.len() <= 8);
    let start = [0.3, -1.1, 1.2, -1.7, -1.5, 0.4];
    assert!(sols.iter().any(|s| {
        s.as_array()
            .unwrap()
            .iter()
            .zip(start)
            .all(|(a, b)| (a.as_f64().unwrap() - b).abs() < 1e-6)
    }));
    let flange: Vec<String> = matrix(&fk["flange"])
        .iter()
        .flatten()
        .map(|x| format!("{x:.17}"))
        .collect();
    let v = ok_json(&[
        "kin",
        "ik",
        "--pose",
        &flange.join(","),
        "--frame",
        "flange",
    ]);
    assert_eq!(v["solutions"].as_array().unwrap().len(), sols.len());
}

#[test]
fn label_prints_v_gradient_goal_and_pose() {
    let f = scene_file(
        "[[cubes]]\nposition = [0.45, 0.1]\nyaw_deg = 30\n\n[[cubes]]\nposition = [0.3, -0.3]\n",
    );
    let path = f.path().to_str().unwrap();
    let v = ok_json(&["label", "--scene", path, "--theta", HOME]);
    assert!(v["V"].as_f64().unwrap() > 0.0);
    assert_eq!(v["dV"].as_array().unwrap().len(), 6);
    assert!(v["goal"].as_u64().unwrap() < 8);
    assert_eq!(matrix(&v["goal_pose"]).len(), 4);
    let single = ok_json(&[
        "label",
        "--scene",
        path,
        "--theta",
        HOME,
        "--no-symmetry",
        "--eta",
        "1",
    ]);
    assert!(single["goal"].as_u64().unwrap() < 2);
    assert_eq!(single["V"], single["V_eta"]);
}

#[test]
fn bench_json_names_every_hot_path() {
    let v = ok_json(&[
        "bench",
        "--json",
        "--round-ms",
        "2",
        "--suite",
        "kinematics,render",
    ]);
    for k in [
        "fk",
        "jacobian_body",
        "ik_all",
        "g_theta",
        "label",
        "render_raw",
        "render_global",
        "render_global_bands",
        "render_local",
        "render_global_surfaces",
        "render_local_surfaces",
        "render_local_raw_pixels",
        "render_global_layered",
        "render_global_bands_layered",
        "render_global_plain",
        "render_global_plain_448",
        "render_global_plain_layered",
        "render_local_layered",
    ] {
        assert!(v[k].as_f64().unwrap() > 0.0, "{k}");
    }
    assert!(v["threads"].as_u64().unwrap() >= 1);
}

#[test]
fn demo_converges_and_runs_without_ld_library_path() {
    let out = clf(&["demo", "--duration", "6"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("final: cube"), "{text}");
}

#[test]
fn info_reports_a_working_libtorch() {
    let v = ok_json(&["info"]);
    // The version clf reports is read from the library it loaded; the one scripts/setup
    // installed is read here from the project's own link to the wheel: they must agree.
    let installed = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/.deps/libtorch/version.py"
    ))
    .expect("scripts/setup links the torch wheel at .deps/libtorch");
    let want = installed
        .lines()
        .find_map(|l| l.strip_prefix("__version__ = "))
        .map(|v| v.trim().trim_matches('\'').to_string())
        .unwrap();
    assert_eq!(v["torch_version"], want.as_str(), "{v}");
    assert_eq!(v["smoke_sum"].as_f64().unwrap(), 6.5);
}

#[test]
fn render_writes_three_views_and_prints_projections() {
    let dir = tempfile::tempdir().unwrap();
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/scenes/demo.toml");
    let sim = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/sim.toml");
    let out = dir.path().to_str().unwrap();
    let v = ok_json(&[
        "render",
        "--scene",
        scene,
        "--sim",
        sim,
        "--out",
        out,
        "--seed",
        "3",
        "--randomize",
    ]);
    let tool = v["tool_pixel"].as_array().unwrap();
    assert!(tool[0].as_f64().unwrap() > 0.0 && tool[0].as_f64().unwrap() < 1280.0);
    assert_eq!(v["cubes"].as_array().unwrap().len(), 3);
    for (name, w, h) in [
        ("raw.png", 1280, 768),
        ("global.png", 224, 224),
        ("local.png", 224, 224),
    ] {
        let img = image::open(dir.path().join(name)).unwrap();
        assert_eq!((img.width(), img.height()), (w, h), "{name}");
    }
    let f = scene_file("[[cubes]]\nposition = [2.0, 0.0]\n");
    fails_with(
        &[
            "render",
            "--scene",
            f.path().to_str().unwrap(),
            "--out",
            out,
        ],
        "off the table",
    );
}

#[test]
fn scene_sample_is_deterministic_and_valid() {
    let a = clf(&["scene", "sample", "--seed", "11"]);
    let b = clf(&["scene", "sample", "--seed", "11"]);
    assert!(a.status.success());
    assert_eq!(a.stdout, b.stdout);
    let text = String::from_utf8(a.stdout).unwrap();
    let spec =
        clf::scene::SceneSpec::from_toml_str(&text, std::path::Path::new("sampled.toml")).unwrap();
    assert!(!spec.cubes.is_empty() && spec.cubes.len() <= 3);
    clf::scene::WorldConfig::default()
        .check_scene(&spec, "sampled.toml")
        .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.toml");
    let out = clf(&[
        "scene",
        "sample",
        "--seed",
        "11",
        "--out",
        path.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    assert_eq!(std::fs::read_to_string(path).unwrap(), text);
}

#[test]
fn scene_trial_writes_the_table2_trial_it_names() {
    let text = String::from_utf8(
        clf(&[
            "scene",
            "trial",
            "--seed",
            "4711",
            "--index",
            "7",
            "--trials",
            "50",
            "--starts",
            "low",
            "--lighting",
            "night",
        ])
        .stdout,
    )
    .unwrap();
    let spec = clf::scene::SceneSpec::from_toml_str(&text, std::path::Path::new("t.toml")).unwrap();
    // The same trial through the library, as `clf eval --table2` draws it.
    let want = clf::eval::trial_setup_with(
        &clf::robot::RobotModel::ur5(),
        &clf::render::SimConfig::default(),
        4711,
        7,
        50,
        clf::servo::StartDistribution::Low,
    )
    .unwrap();
    assert_eq!(spec.start_theta, want.scene.start_theta);
    assert_eq!(spec.cubes.len(), want.scene.cubes.len());
    for (a, b) in spec.cubes.iter().zip(&want.scene.cubes) {
        assert_eq!((a.position, a.yaw_deg), (b.position, b.yaw_deg));
    }
    assert_eq!(spec.lighting, Some(clf::scene::Lighting::Night));
    fails_with(
        &[
            "scene", "trial", "--seed", "1", "--index", "60", "--trials", "60",
        ],
        "--index: 60 must be below --trials 60",
    );
}

#[test]
fn gen_dataset_resume_slices_inspect_and_verify() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/tiny.toml");
    let out = dir.path().join("g");
    let o = out.to_str().unwrap();
    let gen = |extra: &[&'static str]| -> Vec<&str> {
        let mut a = vec![
            "gen-dataset",
            "--config",
            cfg,
            "--out",
            o,
            "--samples",
            "20",
        ];
        a.extend_from_slice(extra);
        a
    };
    let v = ok_json(&gen(&["--seed", "4"]));
    assert_eq!(
        (v["samples"].as_u64(), v["shards"].as_u64()),
        (Some(20), Some(2))
    );
    fails_with(&gen(&["--seed", "4"]), "--resume");
    let v = ok_json(&gen(&["--seed", "4", "--resume"]));
    assert_eq!(v["new_samples"].as_u64(), Some(0));
    fails_with(&gen(&["--seed", "5", "--resume"]), "another dataset");
    let v = ok_json(&["dataset", "inspect", o]);
    assert_eq!(v["samples"].as_u64(), Some(20));
    assert!(out.join("preview.png").exists());
    ok_json(&["dataset", "verify", o]);
    // Two slices into one folder, then merge.
    let s = dir.path().join("s");
    let so = s.to_str().unwrap();
    for k in ["0/2", "1/2"] {
        ok_json(&[
            "gen-dataset",
            "--config",
            cfg,
            "--out",
            so,
            "--view",
            "local",
            "--shard",
            k,
        ]);
    }
    let v = ok_json(&["dataset", "merge", so]);
    assert_eq!(v["samples"].as_u64(), Some(24));
    fails_with(
        &[
            "gen-dataset",
            "--config",
            cfg,
            "--out",
            so,
            "--shard",
            "2/2",
        ],
        "0 <= k < n",
    );
    fails_with(
        &["gen-dataset", "--config", cfg, "--out", so, "--shard", "x"],
        "is not k/n",
    );
    fails_with(
        &["gen-dataset", "--config", "/no/such.toml", "--out", so],
        "/no/such.toml",
    );
}

#[test]
fn train_then_eval_table1() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("d");
    let run = dir.path().join("r");
    let report = dir.path().join("rep");
    let cfg = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/tiny.toml");
    let tcfg = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/train_tiny.toml");
    let (d, r, o) = (
        data.to_str().unwrap(),
        run.to_str().unwrap(),
        report.to_str().unwrap(),
    );
    ok_json(&[
        "gen-dataset",
        "--config",
        cfg,
        "--out",
        d,
        "--samples",
        "64",
    ]);
    let v = ok_json(&[
        "train",
        "--config",
        tcfg,
        "--data",
        d,
        "--out",
        r,
        "--siamese",
        "--epochs",
        "2",
    ]);
    assert_eq!(v["epochs"].as_u64(), Some(2));
    let best = run.join("best.safetensors");
    let out = clf(&[
        "eval",
        "--table1",
        "--data",
        d,
        "--model",
        best.to_str().unwrap(),
        "--out",
        o,
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("| global | Siam. |"), "{text}");
    let rows: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(report.join("table1.json")).unwrap())
            .unwrap();
    assert!(rows[0]["metrics"]["rmse_v"].as_f64().unwrap() > 0.0);
    fails_with(
        &["train", "--config", tcfg, "--data", d, "--out", r],
        "--resume",
    );
    fails_with(
        &["eval", "--data", d, "--model", best.to_str().unwrap()],
        "--table1",
    );
}

#[test]
fn servo_with_the_oracle_grasps_and_writes_its_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("servo");
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/scenes/demo.toml");
    let v = ok_json(&[
        "servo",
        "--sim",
        "--policy",
        "oracle",
        "--scene",
        scene,
        "--period",
        "0.02",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(v["outcome"], "grasped");
    assert!(v["pose_error"]["x_cm"].as_f64().unwrap().abs() < 1.0);
    for f in [
        "trace.jsonl",
        "summary.json",
        "clf.png",
        "servo.gif",
        "final.png",
        "scene.toml",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    // The written scene replays to the same result.
    let again = ok_json(&[
        "servo",
        "--sim",
        "--policy",
        "oracle",
        "--scene",
        out.join("scene.toml").to_str().unwrap(),
        "--period",
        "0.02",
        "--no-animation",
        "--out",
        dir.path().join("again").to_str().unwrap(),
    ]);
    assert_eq!(again["steps"], v["steps"]);
}

#[test]
fn a_table2_trial_replays_step_for_step_under_servo_trial() {
    // Table II draws each trial's camera noise and shift from (its seed, the trial's index);
    // `clf servo --trial SEED/INDEX` draws the same, so the trial's scene run alone repeats
    // it. The oracle feels the timing and kinematic families (encoder offsets, period jitter,
    // arm lag), so a different draw moves its steps and pose error (without --trial, trial 2
    // below takes 92 steps instead of 94). --trial steps at Table II's period without being
    // told (the servo's own default is `auto`, which no replay matches).
    let dir = tempfile::tempdir().unwrap();
    let d = |f: &str| dir.path().join(f).to_str().unwrap().to_string();
    let shift = "encoder_deg=1,jitter_ms=5,lag_ms=30";
    let table = d("t2");
    let base = [
        "--trials",
        "3",
        "--seed",
        "5",
        "--lighting",
        "day",
        "--shift",
        shift,
    ];
    let mut args = vec!["eval", "--table2", "--out", &table];
    args.extend(base);
    assert!(clf(&args).status.success());
    let t: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("t2/table2.json")).unwrap())
            .unwrap();
    let results = t["methods"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["method"] == "Oracle" && m["lighting"] == "day")
        .unwrap()["results"]
        .clone();
    for k in 0..3 {
        let (scene, out, index) = (d(&format!("s{k}.toml")), d(&format!("r{k}")), k.to_string());
        let s = [
            "scene",
            "trial",
            "--seed",
            "5",
            "--index",
            &index,
            "--trials",
            "3",
            "--lighting",
            "day",
            "--out",
            &scene,
        ];
        assert!(clf(&s).status.success());
        let trial = format!("5/{k}");
        let v = ok_json(&[
            "servo",
            "--sim",
            "--policy",
            "oracle",
            "--scene",
            &scene,
            "--shift",
            shift,
            "--trial",
            &trial,
            "--no-animation",
            "--out",
            &out,
        ]);
        let r = &results[k];
        assert_eq!(r["trial"], k);
        assert_eq!(v["steps"], r["steps"], "trial {k}");
        assert_eq!(v["outcome"], r["outcome"], "trial {k}");
        assert_eq!(
            v["pose_error"]["x_cm"], r["pose_error"]["x_cm"],
            "trial {k}"
        );
    }
    fails_with(
        &[
            "servo",
            "--sim",
            "--policy",
            "oracle",
            "--scene",
            &d("s0.toml"),
            "--trial",
            "5",
            "--out",
            &d("bad"),
        ],
        "--trial: '5' is not SEED/INDEX",
    );
}
