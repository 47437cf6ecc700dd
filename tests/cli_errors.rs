//! The `clf` binary on what goes wrong: bad input named by flag, file, field and value with a
//! non-zero exit; missing inputs; the umask; earlier results kept without `--force`; SIGINT
//! on the robot path and in simulation leaving a written, stopped run.

mod common;

use std::process::Command;

use common::cli::{clf, fails_with, ok_json, scene_file, HOME};
use serde_json::Value;

#[test]
fn bad_kinematics_and_label_input_gives_clear_errors_and_a_failing_exit() {
    fails_with(
        &["kin", "fk", "--theta", "0,0,0"],
        "--theta: got 3 values, need 6",
    );
    fails_with(
        &["kin", "fk", "--theta", "0,0,0,nan,0,0"],
        "theta[3] is not finite",
    );
    fails_with(
        &["kin", "fk", "--theta", "0,0,x,0,0,0"],
        "invalid value 'x'",
    );
    fails_with(&["kin", "ik", "--pose", "1,0,0"], "got 3 values, need 16");
    fails_with(
        &["label", "--scene", "/nonexistent.toml", "--theta", HOME],
        "/nonexistent.toml",
    );
    // Scene files that parse as TOML but are not valid scenes.
    for (text, needle) in [
        (
            "[[cubes]]\nposition = [0.45, 0.1]\nyaw = 30\n",
            "unknown field `yaw`",
        ),
        ("[[cubes]]\nposition = [0.45]\n", "position"),
        ("lighting = \"day\"\n", "no cube"),
    ] {
        let f = scene_file(text);
        fails_with(
            &[
                "label",
                "--scene",
                f.path().to_str().unwrap(),
                "--theta",
                HOME,
            ],
            needle,
        );
    }
    fails_with(
        &["kin", "fk", "--urdf", "/nonexistent.urdf", "--theta", HOME],
        "/nonexistent.urdf",
    );
    let bad = scene_file("<robot name='r'><link name='a'>");
    fails_with(
        &[
            "kin",
            "fk",
            "--urdf",
            bad.path().to_str().unwrap(),
            "--theta",
            HOME,
        ],
        "malformed URDF",
    );
    // Joint angles beyond the URDF's limits, as `clf servo` refuses a start beyond them.
    for args in [
        vec!["kin", "fk", "--theta", "0,0,0,0,0,1e6"],
        vec!["kin", "jacobian", "--theta", "0,0,0,0,0,7"],
        vec![
            "label",
            "--scene",
            concat!(env!("CARGO_MANIFEST_DIR"), "/configs/scenes/demo.toml"),
            "--theta",
            "0,0,0,0,0,1e300",
        ],
    ] {
        fails_with(&args, "--theta: joint 'wrist_3_joint' at");
    }
    fails_with(
        &["kin", "fk", "--theta", "0,0,0,0,0,1e300"],
        "at 1.000e300 rad is outside its limits [-6.2832, 6.2832]",
    );
}

#[test]
fn a_checkpoint_of_the_other_view_and_flags_that_cannot_apply_are_refused() {
    // A checkpoint of the other view names both views and the flag.
    let models = concat!(env!("CARGO_MANIFEST_DIR"), "/models/cpu");
    let local = format!("{models}/local-siamese.safetensors");
    fails_with(
        &[
            "servo",
            "--sim",
            "--global",
            &local,
            "--local",
            &local,
            "--thresholds",
            "config",
            "--seed",
            "1",
            "--out",
            "/tmp/never",
        ],
        "trained on local views; --global takes a network trained on global views",
    );
    // Flags that cannot apply are refused, not ignored.
    fails_with(
        &[
            "servo",
            "--sim",
            "--policy",
            "oracle",
            "--global",
            "/nope",
            "--local",
            "/etc/passwd",
            "--seed",
            "1",
            "--out",
            "/tmp/never",
        ],
        "--policy oracle uses none",
    );
    fails_with(
        &[
            "train",
            "--data",
            "/tmp",
            "--out",
            "/tmp/never",
            "--epochs",
            "0",
        ],
        "invalid value '0' for '--epochs",
    );
}

#[test]
fn servo_refuses_missing_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/scenes/demo.toml");
    fails_with(
        &["servo", "--sim", "--scene", scene, "--out", out],
        "--global",
    );
    fails_with(
        &["servo", "--sim", "--policy", "oracle", "--out", out],
        "--scene",
    );
    fails_with(
        &[
            "servo", "--sim", "--policy", "oracle", "--scene", scene, "--period", "x", "--out", out,
        ],
        "--period",
    );
    fails_with(
        &[
            "servo",
            "--sim",
            "--policy",
            "oracle",
            "--scene",
            "nope.toml",
            "--out",
            out,
        ],
        "nope.toml",
    );
    fails_with(
        &[
            "servo",
            "--sim",
            "--global",
            "g.safetensors",
            "--local",
            "l.safetensors",
            "--scene",
            scene,
            "--out",
            out,
        ],
        "g.safetensors",
    );
}

#[test]
fn thresholds_and_train_set_refuse_bad_input_by_name() {
    let root = env!("CARGO_MANIFEST_DIR");
    let g = format!("{root}/models/cpu/global-siamese.safetensors");
    let l = format!("{root}/models/cpu/local-siamese.safetensors");
    let sim = format!("{root}/configs/sim.toml");
    for (flag, value, needle) in [
        // Table II's seed is never used for calibration.
        ("--seed", "2019", "2019 is Table II's seed"),
        // A sim config that states view sizes other than the checkpoints' is refused by field.
        (
            "--sim-config",
            sim.as_str(),
            "the sim config's views.size is 224",
        ),
    ] {
        fails_with(
            &["thresholds", "--global", &g, "--local", &l, flag, value],
            needle,
        );
    }
    // The shipped thresholds belong to the shipped Siamese pair, not to the vanilla one.
    let vg = format!("{root}/models/cpu/global-vanilla.safetensors");
    let vl = format!("{root}/models/cpu/local-vanilla.safetensors");
    let t = format!("{root}/models/cpu/local-siamese.thresholds.json");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s");
    fails_with(
        &[
            "servo",
            "--sim",
            "--global",
            &vg,
            "--local",
            &vl,
            "--seed",
            "3",
            "--thresholds",
            &t,
            "--out",
            out.to_str().unwrap(),
        ],
        "local-siamese.thresholds.json",
    );
    // --set: a key the config format does not have, and a value that is not TOML.
    let cfg = format!("{root}/configs/train_tiny.toml");
    let run = dir.path().join("run");
    let run = run.to_str().unwrap();
    let data = format!("{root}/no-such-data");
    for (set, needle) in [
        ("model.colour=1", "colour"),
        ("train.lr=fast", "--set train.lr=fast"),
    ] {
        let args = [
            "train", "--config", &cfg, "--data", &data, "--out", run, "--set", set,
        ];
        fails_with(&args, needle);
    }
}

#[test]
fn every_subcommand_that_takes_a_scene_refuses_a_cube_off_the_table_by_name() {
    let off = scene_file("[[cubes]]\nposition = [0.4, 9.0]\nyaw_deg = 0.0\n");
    let path = off.path().to_str().unwrap();
    let out = tempfile::tempdir().unwrap();
    let dir = out.path().to_str().unwrap();
    let scene = ["--scene", path];
    for args in [
        vec!["label", "--theta", HOME],
        vec!["render", "--out", dir],
        vec!["demo"],
        vec!["servo", "--sim", "--policy", "oracle", "--out", dir],
        vec![
            "servo", "--robot", "sim", "--policy", "oracle", "--out", dir,
        ],
    ] {
        let args: Vec<&str> = args.iter().chain(&scene).copied().collect();
        fails_with(&args, &format!("{path}: cubes[0].position"));
        fails_with(&args, "off the table");
    }
}

#[test]
fn every_subcommand_that_takes_a_checkpoint_names_one_without_its_json() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.safetensors");
    std::fs::write(&bad, b"weights without metadata").unwrap();
    let bad = bad.to_str().unwrap();
    let out = dir.path().join("out");
    let out = out.to_str().unwrap();
    let demo = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/scenes/demo.toml");
    let data = dir.path().to_str().unwrap();
    for args in [
        vec![
            "servo", "--sim", "--global", bad, "--local", bad, "--scene", demo, "--out", out,
        ],
        vec![
            "eval",
            "--table2",
            "--siamese-global",
            bad,
            "--siamese-local",
            bad,
            "--trials",
            "3",
            "--out",
            out,
        ],
        vec!["thresholds", "--global", bad, "--local", bad],
        vec!["export", "--checkpoint", bad, "--out", out],
    ] {
        let o = clf(&args);
        assert!(!o.status.success(), "clf {args:?} should fail");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains(&format!("{bad}: metadata: the checkpoint has no metadata")),
            "clf {args:?}:\n{err}"
        );
        assert_eq!(err.matches("os error").count(), 0, "clf {args:?}:\n{err}");
    }
    // Table I reads the dataset first: an empty folder is named, then the checkpoint.
    fails_with(&["eval", "--table1", "--data", data, "--model", bad], data);
}

/// Runs `clf servo ARGS --timeout 60 --no-animation --out DIR/run`, sends SIGINT `after` its
/// handler is in place, and checks what every interrupted run must show: exit 130, outcome
/// "stopped" for "interrupted", a trace. Returns the run folder (inside `dir`).
fn interrupted_servo(
    dir: &std::path::Path,
    args: &[&str],
    after: std::time::Duration,
) -> std::path::PathBuf {
    let out = dir.join("run");
    let mut child = Command::new(env!("CARGO_BIN_EXE_clf"))
        .arg("servo")
        .args(args)
        .args(["--timeout", "60", "--no-animation", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The signal goes `after` clf says its handler is in place (its first line), not after a
    // fixed sleep from the start: a busy machine can take longer than any sleep to start the
    // binary, and the default action of SIGINT would then end it unanswered. The loop looks
    // for the request at the top of every step, the first included, so however early it
    // comes the run stops at a step and writes itself.
    let mut lines = std::io::BufRead::lines(std::io::BufReader::new(child.stderr.take().unwrap()));
    let mut stderr = String::new();
    for line in lines.by_ref() {
        let line = line.unwrap();
        stderr += &line;
        stderr.push('\n');
        if line.contains("Ctrl-C stops the run") {
            break;
        }
    }
    std::thread::sleep(after);
    let sent = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    for line in lines {
        stderr += &line.unwrap();
        stderr.push('\n');
    }
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "{stderr}");
    let s: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["outcome"], "stopped", "{s}");
    assert!(s["reason"].as_str().unwrap().contains("interrupted"), "{s}");
    assert!(out.join("trace.jsonl").is_file());
    out
}

#[test]
fn sigint_on_the_robot_path_stops_the_arm_and_writes_the_run_as_stopped() {
    let dir = tempfile::tempdir().unwrap();
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/scenes/low-start.toml");
    // What is tested is the interrupt, not the step deadline (tests/hardware.rs tests that):
    // with the default 100 ms a step that the test binary's other processes delay (seen twice
    // on a busy 2-core machine) stops the run before the signal comes. 0.3 s and a 3 Hz
    // watchdog keep the deadline inside the watchdog's period, as the config requires.
    let config = dir.path().join("slow-deadline.toml");
    std::fs::write(&config, "[safety]\ndeadline_s = 0.3\nwatchdog_hz = 3.0\n").unwrap();
    let out = interrupted_servo(
        dir.path(),
        &[
            "--robot",
            "fake",
            "--camera",
            "sim",
            "--policy",
            "oracle",
            "--scene",
            scene,
            "--config",
            config.to_str().unwrap(),
        ],
        // The fake arm follows in real time: half a second after the handler, it is moving
        // down from the low start (several seconds to the grasp), so the stop is mid-motion.
        std::time::Duration::from_millis(500),
    );
    // The fake's own account: clf ended its program (no watchdog trip), and the fingertips
    // stayed above the table at every controller cycle.
    let f: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("fake.json")).unwrap()).unwrap();
    let log: Vec<&str> = f["log"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l.as_str().unwrap())
        .collect();
    assert!(log.iter().any(|l| l.contains("program exited")), "{log:?}");
    assert!(!log.iter().any(|l| l.contains("watchdog:")), "{log:?}");
    assert!(f["lowest_fingertip_m"].as_f64().unwrap() > 0.0, "{f}");
}

#[test]
fn sigint_in_simulation_writes_the_run_as_stopped() {
    // The shipped networks from a high start. Simulated time runs as fast as the machine, so
    // the signal comes as soon as the handler is in place: the run stops at its first steps,
    // however fast or busy the machine.
    let dir = tempfile::tempdir().unwrap();
    let m = concat!(env!("CARGO_MANIFEST_DIR"), "/models/cpu/");
    let (g, l) = (
        format!("{m}global-siamese.safetensors"),
        format!("{m}local-siamese.safetensors"),
    );
    interrupted_servo(
        dir.path(),
        &[
            "--sim",
            "--seed",
            "3",
            "--random-start",
            "--global",
            &g,
            "--local",
            &l,
        ],
        std::time::Duration::ZERO,
    );
}

#[test]
fn files_clf_writes_respect_the_umask() {
    use std::os::unix::fs::PermissionsExt;
    for (umask, want) in [("022", 0o644), ("077", 0o600), ("002", 0o664)] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("run");
        let o = Command::new("sh")
            .arg("-c")
            .arg(format!(
                "umask {umask} && exec \"$0\" servo --sim --policy oracle --scene \"$1\" --period 0.05 --no-animation --out \"$2\""
            ))
            .arg(env!("CARGO_BIN_EXE_clf"))
            .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/scenes/demo.toml"))
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        // JSON through the atomic writer, the PNG through the image encoder: both alike.
        for f in ["summary.json", "trace.jsonl", "scene.toml", "clf.png"] {
            let mode = std::fs::metadata(out.join(f)).unwrap().permissions().mode() & 0o777;
            assert_eq!(mode, want, "umask {umask}: {f} is {mode:o}");
        }
    }
}

#[test]
fn earlier_results_are_not_overwritten_without_force_and_a_folder_never_mixes_runs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = out.to_str().unwrap();
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/scenes/demo.toml");
    let servo = |extra: &[&str]| {
        let mut a = vec![
            "servo", "--sim", "--policy", "oracle", "--scene", scene, "--period", "0.05", "--out",
            o,
        ];
        a.extend_from_slice(extra);
        clf(&a)
    };
    assert!(servo(&[]).status.success());
    assert!(out.join("servo.gif").exists());
    let again = servo(&["--no-animation"]);
    assert!(!again.status.success());
    let e = String::from_utf8_lossy(&again.stderr);
    assert!(e.contains("summary.json") && e.contains("--force"), "{e}");
    // With --force the earlier run's files go first: no stale animation beside the new run.
    assert!(servo(&["--no-animation", "--force"]).status.success());
    assert!(out.join("summary.json").exists() && !out.join("servo.gif").exists());

    // Export: never onto its input, and an existing file only with --force.
    let models = concat!(env!("CARGO_MANIFEST_DIR"), "/models/cpu");
    let ckpt = dir.path().join("g.safetensors");
    std::fs::copy(format!("{models}/global-siamese.safetensors"), &ckpt).unwrap();
    std::fs::copy(
        format!("{models}/global-siamese.json"),
        dir.path().join("g.json"),
    )
    .unwrap();
    let before = std::fs::read(&ckpt).unwrap();
    let c = ckpt.to_str().unwrap();
    let json = dir.path().join("g.json");
    for target in [c, json.to_str().unwrap()] {
        fails_with(
            &["export", "--checkpoint", c, "--out", target],
            "is the input checkpoint",
        );
    }
    assert_eq!(std::fs::read(&ckpt).unwrap(), before);
    let copy = dir.path().join("copy.safetensors");
    let cp = copy.to_str().unwrap();
    assert!(clf(&["export", "--checkpoint", c, "--out", cp])
        .status
        .success());
    fails_with(&["export", "--checkpoint", c, "--out", cp], "--force");
    assert!(clf(&["export", "--checkpoint", c, "--out", cp, "--force"])
        .status
        .success());
    // The hardware path's flags are refused in simulation, not ignored.
    let demo = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/scenes/demo.toml");
    for flag in [
        &["--calib", "configs/calib.toml"][..],
        &["--dry-run"],
        &["--fake-stall", "10/100"],
        &["--record", "x.avi"],
    ] {
        let mut a = vec![
            "servo", "--sim", "--policy", "oracle", "--scene", demo, "--out", o,
        ];
        a.extend_from_slice(flag);
        fails_with(&a, &format!("'--sim' cannot be used with '{}", flag[0]));
    }
    // A finished Table II is not replaced without --force (refused before any trial runs).
    let t2 = dir.path().join("t2");
    std::fs::create_dir(&t2).unwrap();
    std::fs::write(t2.join("table2.json"), "{}").unwrap();
    let t2s = t2.to_str().unwrap();
    fails_with(
        &["eval", "--table2", "--trials", "3", "--out", t2s],
        "a finished Table II is there; give --force",
    );
    assert_eq!(
        std::fs::read_to_string(t2.join("table2.json")).unwrap(),
        "{}"
    );
}

#[test]
fn one_device_flag_for_every_command() {
    // Parsed in one place (clf::device), refused by name when libtorch cannot give it.
    fails_with(
        &["--device", "gpu", "info"],
        "'gpu' is not a device: auto, cpu, cuda or cuda:N",
    );
    fails_with(&["--device", "cuda:99", "info"], "--device: cuda:99");
    let v = ok_json(&["--device", "cpu", "info"]);
    assert_eq!(v["device"], "Cpu", "{v}");
    // A global flag: after the command too.
    let v = ok_json(&["info", "--device", "cpu"]);
    assert_eq!(v["device"], "Cpu", "{v}");
}

#[test]
fn servo_flags_out_of_range_are_named_as_flags() {
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/scenes/demo.toml");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let out = out.to_str().unwrap();
    let args = [
        "servo", "--sim", "--policy", "oracle", "--scene", scene, "--out", out,
    ];
    let timeout = [&args[..], &["--timeout=-1"]].concat();
    fails_with(&timeout, "--timeout: control.timeout_s: -1 must be");
    let period = [&args[..], &["--period", "0.9"]].concat();
    fails_with(&period, "--period: control.period_s: 0.9 s must be");
}

#[test]
fn missing_inputs_are_named_as_missing() {
    // A checkpoint that does not exist is not "a checkpoint without metadata"; a dataset
    // folder that does not exist is not "an incomplete dataset"; a matrix that is not a pose
    // is not "a number that cannot be parsed".
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/scenes/demo.toml");
    let local = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/models/cpu/local-siamese.safetensors"
    );
    fails_with(
        &[
            "servo",
            "--sim",
            "--global",
            "/nope.safetensors",
            "--local",
            local,
            "--scene",
            scene,
            "--out",
            "/tmp/never",
        ],
        "/nope.safetensors: checkpoint: no such file",
    );
    let cfg = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/train_tiny.toml");
    fails_with(
        &[
            "train",
            "--config",
            cfg,
            "--data",
            "/nonexistent",
            "--out",
            "/tmp/never",
        ],
        "/nonexistent: dataset: no such folder",
    );
    let skewed = "2,0,0,0.5,0,1,0,0.1,0,0,1,0.2,0,0,0,1";
    fails_with(
        &["kin", "ik", "--pose", skewed],
        "rotation block: not a rotation",
    );
    let projective = "1,0,0,0.5,0,1,0,0.1,0,0,1,0.2,0,0,0,2";
    fails_with(
        &["kin", "ik", "--pose", projective],
        "last row: [0.0, 0.0, 0.0, 2.0] must be [0, 0, 0, 1]",
    );
}
