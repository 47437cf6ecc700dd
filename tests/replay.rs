//! Replay and interrupts on the hardware path: a recorded session replays on the fake
//! controller, and an interrupt stops the fake arm by clf before the watchdog and keeps the run.

mod common;

use std::process::Command;
use std::time::Duration;

use clf::hw::camera::FfmpegSource;
use clf::hw::FrameSource;
use clf::servo::Outcome;
use common::hw_rig::{low_start, shared_machine_config, PushDown, Rig};

#[test]
fn a_recorded_session_replays_on_the_fake_controller() {
    let _one_at_a_time = common::real_time();
    common::ffmpeg_available();
    let dir = tempfile::tempdir().unwrap();
    // Record 20 frames of the simulated camera at the scene's start pose.
    let rig = Rig::new();
    let start = rig.scene.start_theta().unwrap();
    let mut cam = rig.camera(std::sync::Arc::new(move || start));
    for k in 0..20 {
        let f = cam.next_frame().unwrap().unwrap();
        f.image
            .save_png(dir.path().join(format!("f{k:03}.png")))
            .unwrap();
    }
    let video = dir.path().join("session.avi");
    let st = Command::new("ffmpeg")
        .args([
            "-hide_banner",
            "-loglevel",
            "error",
            "-y",
            "-framerate",
            "10",
            "-i",
        ])
        .arg(dir.path().join("f%03d.png"))
        .args(["-c:v", "mjpeg", "-q:v", "2"])
        .arg(&video)
        .status()
        .unwrap();
    assert!(st.success());
    let models = concat!(env!("CARGO_MANIFEST_DIR"), "/models/cpu");
    let replay = |name: &str, extra: &[&str]| -> (serde_json::Value, Vec<serde_json::Value>) {
        let out = dir.path().join(name);
        // A shared CI machine: the child competes with the test harness, so allow a 0.4 s
        // step under a 2 Hz watchdog (the defaults are 0.1 s and 5 Hz).
        let cfg = dir.path().join("servo.toml");
        std::fs::write(&cfg, "[safety]\ndeadline_s = 0.4\nwatchdog_hz = 2.0\n").unwrap();
        let o = Command::new(env!("CARGO_BIN_EXE_clf"))
            .args(["servo", "--robot", "fake", "--camera"])
            .arg(&video)
            .args(["--policy", "network", "--global"])
            .arg(format!("{models}/global-siamese.safetensors"))
            .arg("--local")
            .arg(format!("{models}/local-siamese.safetensors"))
            .arg("--scene")
            .arg(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/configs/scenes/demo.toml"
            ))
            .arg("--config")
            .arg(&cfg)
            // The replay mechanics, whatever thresholds the shipped pair was calibrated with.
            .args(["--thresholds", "config"])
            .arg("--out")
            .arg(&out)
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(out.join("clf.png").exists() && out.join("final.png").exists());
        let s = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
            .unwrap();
        let rows = std::fs::read_to_string(out.join("trace.jsonl"))
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        (s, rows)
    };
    // Dry run: every recorded frame through the networks, the fake arm still.
    let (s, rows) = replay("dry", &["--dry-run"]);
    assert_eq!(s["outcome"], "stopped", "{s}");
    assert_eq!(s["reason"], "the camera stream ended");
    assert!(rows.len() >= 10, "{} rows", rows.len());
    assert!(rows
        .iter()
        .all(|r| r["value_hat"].as_f64().unwrap().is_finite()));
    assert!(rows.iter().all(|r| r["theta"] == rows[0]["theta"]));
    // Live: the fake arm follows the commands until the recording ends or the safety layer
    // stops it (the recorded frames do not follow the fake arm), never with an error.
    let recording = dir.path().join("again.avi");
    let (s, rows) = replay("live", &["--record", recording.to_str().unwrap()]);
    let outcome = s["outcome"].as_str().unwrap();
    assert!(outcome == "stopped" || outcome == "diverged", "{s}");
    assert_eq!(s["error"], false, "{s}");
    assert!(rows.len() >= 5, "{} rows", rows.len());
    assert_ne!(rows.last().unwrap()["theta"], rows[0]["theta"]);
    // --record wrote the frames the loop used (the warm-up frame and one per step).
    let mut back = FfmpegSource::open(recording.to_str().unwrap(), 1280, 768).unwrap();
    let mut n = 0;
    while back.next_frame().unwrap().is_some() {
        n += 1;
    }
    assert!(
        n >= rows.len() / 2 && n <= rows.len() + 1,
        "{n} frames for {} steps",
        rows.len()
    );
}

#[test]
fn an_interrupt_stops_the_fake_arm_by_clf_before_the_watchdog_and_keeps_the_run() {
    let _one_at_a_time = common::real_time();
    let rig = Rig::new();
    let start = low_start(&rig.model);
    let mut cfg = shared_machine_config();
    cfg.control.timeout_s = 30.0;
    let (fake, mut ur, mut cam) = rig.fake_controller(start, &cfg);
    clf::interrupt::clear();
    // SIGINT's handler does exactly this; the push-down policy keeps the arm busy.
    let signal = std::thread::spawn(|| {
        std::thread::sleep(std::time::Duration::from_millis(800));
        clf::interrupt::request();
    });
    let e = rig.run(
        &cfg,
        &mut ur,
        &mut cam,
        &mut PushDown(rig.model.clone()),
        false,
    );
    signal.join().unwrap();
    clf::interrupt::clear();
    let e = e.unwrap();
    // At rest when the run returns: clf held the arm (speedj to zero) before anything else.
    assert!(fake.state().qd.iter().all(|v| v.abs() < 1e-3));
    drop(ur);
    assert_eq!(e.summary.outcome, Outcome::Stopped, "{}", e.summary.reason);
    assert!(
        e.summary.reason.contains("interrupted"),
        "{}",
        e.summary.reason
    );
    assert!(e.summary.error, "an interrupted run exits non-zero");
    assert!(e.trace.len() > 5 && e.summary.sim_time_s < 5.0);
    // clf stopped the arm and ended its program itself; the watchdog never had to.
    // The client's exit ends the program within a few controller cycles (waited for, not slept
    // for: a loaded machine can hold the fake's thread past a fixed sleep).
    let exited = |log: &[String]| log.iter().any(|l| l.contains("program exited"));
    assert!(
        common::wait_until(Duration::from_secs(5), || exited(&fake.log())),
        "{:#?}",
        fake.log()
    );
    let log = fake.log();
    assert!(
        !log.iter().any(|l| l.contains("RTDE input watchdog")),
        "{log:#?}"
    );
}
