//! RTDE: the codec round-trips and never panics on arbitrary bytes; the client against the
//! fake controller (rates, recipes, NOT_FOUND, IN_USE); ur_rtde, an implementation nobody
//! here wrote, against the fake; clf's URScript program and its emulation; the watchdog
//! stopping the arm when the client hangs or is killed.

mod common;

use std::process::{Command, Stdio};
use std::time::Duration;

use clf::hw::fake::{FakeController, Series};
use clf::hw::rtde::protocol::{
    decode, decode_values, encode, encode_values, Direction, Message, Value,
};
use clf::hw::rtde::variables::{input_type, output_type, VarType};
use clf::hw::rtde::{RtdeClient, RTDE_PORT};
use clf::hw::ur::{upload_script, DashboardClient, UrOptions, UrRobot};
use clf::hw::urscript::SpeedjProgram;
use clf::hw::Robot;
use nalgebra::Vector6;
use proptest::prelude::*;

const HOME: [f64; 6] = clf::HOME_THETA;

fn fake(series: Series) -> FakeController {
    FakeController::start_on_free_loopback(series, HOME).unwrap()
}

// ---- codec ----

#[test]
fn known_bytes_of_the_protocol_version_request_and_a_data_package() {
    // size 5, 'V', version 2 (RTDE guide).
    let m = Message::RequestProtocolVersion { version: 2 };
    assert_eq!(encode(&m), vec![0x00, 0x05, b'V', 0x00, 0x02]);
    assert_eq!(decode(&encode(&m), Direction::ToController).unwrap(), m);
    // A DOUBLE 1.0 and an INT32 -2 in recipe 1: big-endian, back to back.
    let payload = encode_values(&[Value::Double(1.0), Value::Int32(-2)]);
    assert_eq!(
        payload,
        vec![0x3f, 0xf0, 0, 0, 0, 0, 0, 0, 0xff, 0xff, 0xff, 0xfe]
    );
    let bytes = encode(&Message::Data {
        recipe_id: 1,
        payload,
    });
    assert_eq!(&bytes[..4], &[0x00, 16, b'U', 1]);
}

#[test]
fn a_trailing_comma_in_the_variable_list_is_accepted() {
    let mut p = 125.0f64.to_be_bytes().to_vec();
    p.extend(b"timestamp,actual_q,");
    let mut bytes = vec![0, (3 + p.len()) as u8, b'O'];
    bytes.extend(p);
    let m = decode(&bytes, Direction::ToController).unwrap();
    assert_eq!(
        m,
        Message::SetupOutputs {
            frequency_hz: 125.0,
            variables: vec!["timestamp".into(), "actual_q".into()],
        }
    );
}

#[test]
fn truncated_and_oversized_packages_are_refused() {
    let bytes = encode(&Message::UrControlVersion {
        major: 3,
        minor: 15,
        bugfix: 7,
        build: 1,
    });
    for n in 0..bytes.len() {
        assert!(decode(&bytes[..n], Direction::FromController).is_err());
    }
    let mut longer = bytes.clone();
    longer.push(0);
    assert!(decode(&longer, Direction::FromController).is_err());
    assert!(decode(&[0, 2, b'V'], Direction::ToController).is_err());
    assert!(decode(&[0, 3, b'z'], Direction::ToController).is_err());
}

fn name() -> impl Strategy<Value = String> {
    "[a-z_][a-z0-9_]{0,20}"
}

fn message() -> impl Strategy<Value = (Message, Direction)> {
    use Direction::*;
    prop_oneof![
        any::<u16>()
            .prop_map(|version| (Message::RequestProtocolVersion { version }, ToController)),
        any::<bool>()
            .prop_map(|accepted| (Message::ProtocolVersionReply { accepted }, FromController)),
        Just((Message::GetUrControlVersion, ToController)),
        any::<[u32; 4]>().prop_map(|[major, minor, bugfix, build]| (
            Message::UrControlVersion {
                major,
                minor,
                bugfix,
                build
            },
            FromController
        )),
        ("[ -~]{0,60}", "[a-zA-Z]{0,20}", any::<u8>(), any::<bool>()).prop_map(
            |(message, source, level, to)| (
                Message::Text {
                    message,
                    source,
                    level
                },
                if to { ToController } else { FromController }
            )
        ),
        (1.0f64..500.0, prop::collection::vec(name(), 1..30)).prop_map(
            |(frequency_hz, variables)| (
                Message::SetupOutputs {
                    frequency_hz,
                    variables
                },
                ToController
            )
        ),
        prop::collection::vec(name(), 1..30)
            .prop_map(|variables| (Message::SetupInputs { variables }, ToController)),
        (any::<u8>(), prop::collection::vec(name(), 1..30)).prop_map(|(recipe_id, types)| (
            Message::SetupOutputsReply { recipe_id, types },
            FromController
        )),
        (any::<u8>(), prop::collection::vec(name(), 1..30)).prop_map(|(recipe_id, types)| (
            Message::SetupInputsReply { recipe_id, types },
            FromController
        )),
        Just((Message::Start, ToController)),
        any::<bool>().prop_map(|accepted| (Message::StartReply { accepted }, FromController)),
        Just((Message::Pause, ToController)),
        any::<bool>().prop_map(|accepted| (Message::PauseReply { accepted }, FromController)),
        (
            any::<u8>(),
            prop::collection::vec(any::<u8>(), 0..400),
            any::<bool>()
        )
            .prop_map(|(recipe_id, payload, to)| (
                Message::Data { recipe_id, payload },
                if to { ToController } else { FromController }
            )),
    ]
}

fn value() -> impl Strategy<Value = Value> {
    let f = -1e6f64..1e6;
    prop_oneof![
        any::<bool>().prop_map(Value::Bool),
        any::<u8>().prop_map(Value::Uint8),
        any::<u32>().prop_map(Value::Uint32),
        any::<u64>().prop_map(Value::Uint64),
        any::<i32>().prop_map(Value::Int32),
        f.clone().prop_map(Value::Double),
        prop::array::uniform3(f.clone()).prop_map(Value::Vector3d),
        prop::array::uniform6(f).prop_map(Value::Vector6d),
        any::<[i32; 6]>().prop_map(Value::Vector6Int32),
        any::<[u32; 6]>().prop_map(Value::Vector6Uint32),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn every_message_round_trips((m, dir) in message()) {
        let bytes = encode(&m);
        prop_assert_eq!(bytes.len(), u16::from_be_bytes([bytes[0], bytes[1]]) as usize);
        prop_assert_eq!(decode(&bytes, dir).unwrap(), m);
    }

    #[test]
    fn data_values_round_trip(values in prop::collection::vec(value(), 0..40)) {
        let types: Vec<VarType> = values.iter().map(Value::var_type).collect();
        let bytes = encode_values(&values);
        prop_assert_eq!(bytes.len(), types.iter().map(|t| t.size()).sum::<usize>());
        prop_assert_eq!(decode_values(&types, &bytes).unwrap(), values);
        if !bytes.is_empty() {
            prop_assert!(decode_values(&types, &bytes[..bytes.len() - 1]).is_err());
        }
    }

    /// Fuzzing the decoder: arbitrary bytes give a message or an error, never a panic.
    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..300), to in any::<bool>()) {
        let dir = if to { Direction::ToController } else { Direction::FromController };
        let _ = decode(&bytes, dir);
        let mut framed = vec![0u8, 0, 0];
        framed.extend(&bytes);
        let n = framed.len().min(u16::MAX as usize) as u16;
        framed[..2].copy_from_slice(&n.to_be_bytes());
        if let Some(&k) = bytes.first() { framed[2] = k; }
        let _ = decode(&framed, dir);
    }
}

#[test]
fn variable_types_follow_the_rtde_guide() {
    assert_eq!(output_type("actual_q"), Some(VarType::Vector6d));
    assert_eq!(output_type("timestamp"), Some(VarType::Double));
    assert_eq!(output_type("robot_mode"), Some(VarType::Int32));
    assert_eq!(output_type("runtime_state"), Some(VarType::Uint32));
    assert_eq!(output_type("output_int_register_47"), Some(VarType::Int32));
    assert_eq!(output_type("output_int_register_48"), None);
    assert_eq!(output_type("output_int_register_07"), None);
    assert_eq!(
        output_type("input_double_register_3"),
        Some(VarType::Double)
    );
    assert_eq!(input_type("input_double_register_3"), Some(VarType::Double));
    assert_eq!(input_type("input_bit_register_64"), Some(VarType::Bool));
    assert_eq!(input_type("input_bit_register_63"), None);
    assert_eq!(input_type("output_int_register_0"), None);
    assert_eq!(input_type("actual_q"), None);
    assert_eq!(output_type("no_such_variable"), None);
}

// ---- the client against the fake ----

#[test]
fn the_client_negotiates_and_streams_at_the_controller_rate_and_below() {
    let _one_at_a_time = common::real_time();
    for (series, major, rate) in [(Series::Cb3, 3, 125.0), (Series::ESeries, 5, 500.0)] {
        let f = fake(series);
        let host = f.host().to_string();
        let mut c = RtdeClient::connect(&host, RTDE_PORT, Duration::from_secs(2)).unwrap();
        assert_eq!(c.version.major, major);
        assert_eq!(c.version.control_rate_hz(), rate);
        c.setup_outputs(&["timestamp", "actual_q"], rate / 5.0)
            .unwrap();
        c.start().unwrap();
        let (mut reader, _writer) = c.split().unwrap();
        let mut ts = Vec::new();
        for _ in 0..20 {
            let v = reader.next_outputs().unwrap();
            let Value::Double(t) = v[0] else { panic!() };
            assert_eq!(v[1], Value::Vector6d(HOME));
            ts.push(t);
        }
        // Every 5th controller cycle: each step a whole number of cycles, and over the 19
        // steps 95 cycles give or take the one a late wake-up of the fake's stream thread
        // (a loaded machine) moves a package by; the next package is then early by as much.
        for w in ts.windows(2) {
            let cycles = (w[1] - w[0]) * rate;
            assert!(
                (cycles - cycles.round()).abs() < 1e-6 && (1.0..=9.0).contains(&cycles.round()),
                "{series:?}: step of {cycles} cycles"
            );
        }
        let span = (ts[19] - ts[0]) * rate;
        assert!(
            (span - 95.0).abs() <= 1.0 + 1e-6,
            "{series:?}: {span} cycles for 19 steps"
        );
    }
}

#[test]
fn pause_stops_the_stream_and_start_resumes_it() {
    let f = fake(Series::Cb3);
    let mut c =
        RtdeClient::connect(&f.host().to_string(), RTDE_PORT, Duration::from_secs(2)).unwrap();
    c.setup_outputs(&["timestamp"], 125.0).unwrap();
    c.start().unwrap();
    let Message::Data { .. } = c.receive().unwrap() else {
        panic!()
    };
    c.pause().unwrap(); // data packages queued before the reply are skipped by the request
                        // Nothing arrives while paused.
    let (reader, _w) = {
        c.start().unwrap();
        c.pause().unwrap();
        c.split().unwrap()
    };
    reader.set_timeout(Some(Duration::from_millis(150)));
    let mut reader = reader;
    assert!(reader.next_outputs().is_err(), "data while paused");
}

#[test]
fn unknown_variables_and_inputs_in_use_are_refused_by_name() {
    let f = fake(Series::Cb3);
    let host = f.host().to_string();
    let t = Duration::from_secs(2);
    let mut a = RtdeClient::connect(&host, RTDE_PORT, t).unwrap();
    let err = a
        .setup_outputs(&["actual_q", "actual_qq"], 125.0)
        .unwrap_err()
        .to_string();
    assert!(err.contains("actual_qq: not found"), "{err}");
    let err = a
        .setup_outputs(&["actual_q"], 1000.0)
        .unwrap_err()
        .to_string();
    assert!(err.contains("refused"), "{err}");
    a.setup_inputs(&["input_int_register_24", "input_double_register_24"])
        .unwrap();
    let mut b = RtdeClient::connect(&host, RTDE_PORT, t).unwrap();
    let err = b
        .setup_inputs(&["input_double_register_24"])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("input_double_register_24: written by another RTDE client"),
        "{err}"
    );
    // Released when the first client goes away.
    drop(a);
    assert!(common::wait_until(Duration::from_secs(2), || b
        .setup_inputs(&["input_double_register_24"])
        .is_ok()));
}

#[test]
fn the_dashboard_answers_as_a_controller_does() {
    let f = fake(Series::Cb3);
    let mut d = DashboardClient::connect(&f.host().to_string(), Duration::from_secs(2)).unwrap();
    assert_eq!(d.robot_mode().unwrap(), "RUNNING");
    assert_eq!(d.safety_mode().unwrap(), "NORMAL");
    assert_eq!(d.command("programState").unwrap(), "STOPPED <unnamed>");
    assert!(d
        .command("PolyscopeVersion")
        .unwrap()
        .starts_with("URSoftware 3.15"));
    assert_eq!(d.command("stop").unwrap(), "Failed to execute: stop");
    assert!(d
        .command("fly")
        .unwrap()
        .starts_with("could not understand"));
    assert_eq!(d.command("power off").unwrap(), "Powering off");
    assert_eq!(d.robot_mode().unwrap(), "POWER_OFF");
    // A robot that is not running is refused, with what to do.
    let err = UrRobot::connect(&UrOptions::new(&f.host().to_string()))
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("POWER_OFF") && err.contains("power it on"),
        "{err}"
    );
}

// ---- ur_rtde, an independent implementation ----

fn venv_python() -> std::path::PathBuf {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(".deps/venv/bin/python");
    assert!(
        p.exists(),
        "{} missing: run scripts/setup (it installs ur_rtde {})",
        p.display(),
        "1.6.5"
    );
    p
}

/// Runs a Python script using ur_rtde with the host as its argument; its stdout.
fn ur_rtde(script: &str, host: &str) -> String {
    let out = Command::new(venv_python())
        .args(["-c", script, host])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "ur_rtde failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).to_string()
}

#[test]
fn ur_rtde_reads_actual_q_and_robot_mode_from_the_fake() {
    let start = [0.1, -1.2, 1.3, -1.4, -1.5, 0.6];
    let f = FakeController::start_on_free_loopback(Series::ESeries, start).unwrap();
    let script = r#"
import sys, json, time
import rtde_receive, dashboard_client
host = sys.argv[1]
d = dashboard_client.DashboardClient(host)
d.connect()
mode_text = d.robotmode()
r = rtde_receive.RTDEReceiveInterface(host)
time.sleep(0.1)
out = {"connected": r.isConnected(), "q": list(r.getActualQ()), "robot_mode": r.getRobotMode(),
       "safety_mode": r.getSafetyMode(), "t0": r.getTimestamp()}
time.sleep(0.2)
out["t1"] = r.getTimestamp()
out["dashboard"] = mode_text
r.disconnect()
d.disconnect()
print(json.dumps(out))
"#;
    let v: serde_json::Value =
        serde_json::from_str(ur_rtde(script, &f.host().to_string()).trim()).unwrap();
    assert_eq!(v["connected"], true);
    let q: Vec<f64> = serde_json::from_value(v["q"].clone()).unwrap();
    assert_eq!(q, start.to_vec());
    assert_eq!(v["robot_mode"], 7);
    assert_eq!(v["safety_mode"], 1);
    assert_eq!(v["dashboard"], "Robotmode: RUNNING");
    let dt = v["t1"].as_f64().unwrap() - v["t0"].as_f64().unwrap();
    assert!(
        dt > 0.1 && dt < 0.5,
        "controller time advanced {dt} s in 0.2 s"
    );
    // ur_rtde subscribed at the e-Series rate.
    assert!(
        f.log().iter().any(|l| l.contains("at 500 Hz")),
        "{:?}",
        f.log()
    );
}

#[test]
fn ur_rtde_writes_input_registers_and_the_speed_slider_that_the_fake_reads_back() {
    let _one_at_a_time = common::real_time();
    let f = fake(Series::Cb3);
    let host = f.host().to_string();
    let script = r#"
import sys, time
import rtde_io
io = rtde_io.RTDEIOInterface(sys.argv[1])
assert io.setInputDoubleRegister(18, 1.25)
assert io.setInputIntRegister(19, -7)
assert io.setSpeedSlider(0.5)
time.sleep(0.1)
io.disconnect()
"#;
    ur_rtde(script, &host);
    assert!(
        !f.log().iter().any(|l| l.contains("unknown recipe")),
        "{:?}",
        f.log()
    );
    let mut c = RtdeClient::connect(&host, RTDE_PORT, Duration::from_secs(2)).unwrap();
    c.setup_outputs(
        &[
            "input_double_register_18",
            "input_int_register_19",
            "target_speed_fraction",
        ],
        125.0,
    )
    .unwrap();
    c.start().unwrap();
    let (mut r, _w) = c.split().unwrap();
    assert_eq!(
        r.next_outputs().unwrap(),
        vec![Value::Double(1.25), Value::Int32(-7), Value::Double(0.5)]
    );
}

// ---- clf's program and the watchdog ----

#[test]
fn the_speedj_program_parses_back_and_nothing_else_is_run() {
    let p = SpeedjProgram::new(0.002);
    let text = p.script();
    assert!(text.contains("speedj(qd, 1.4, 0.002)"), "{text}");
    assert!(text.contains("rtde_set_watchdog(\"input_int_register_24\", 10.0, \"stop\")"));
    assert_eq!(SpeedjProgram::parse(&text).unwrap(), p);
    let mut q = p;
    q.register_base = 30;
    q.acceleration = 2.5;
    assert_eq!(SpeedjProgram::parse(&q.script()).unwrap(), q);
    let tampered = text.replace(
        "stopj(4.0)\n      sync()",
        "movej([0,0,0,0,0,0])\n      sync()",
    );
    assert!(SpeedjProgram::parse(&tampered).is_err());
    assert!(SpeedjProgram::parse("def other():\n  speedj([0,0,0,0,0,0], 1, 1)\nend\n").is_err());

    let f = fake(Series::Cb3);
    let host = f.host().to_string();
    let t = Duration::from_secs(2);
    upload_script(
        &host,
        30001,
        "def other():\n  movej([0,0,0,0,0,0])\nend\n",
        t,
    )
    .unwrap();
    assert!(common::wait_until(t, || f.scripts().len() == 1));
    let s = &f.scripts()[0];
    assert_eq!((s.port, s.emulated), (30001, false));
    assert!(!f.program_running());
    assert!(f.log().iter().any(|l| l.contains("not run")));
}

#[test]
fn commanded_velocities_move_the_fake_arm_and_stop_brings_it_to_rest() {
    let _one_at_a_time = common::real_time();
    let f = fake(Series::Cb3);
    let mut robot = UrRobot::connect(&UrOptions::new(&f.host().to_string())).unwrap();
    assert!(f.program_running());
    assert_eq!(f.scripts()[0].port, 30002);
    let s0 = robot.read_state().unwrap();
    let qd = Vector6::new(0.2, -0.1, 0.0, 0.0, 0.0, 0.05);
    let mut s = s0;
    while s.t - s0.t < 0.5 {
        robot.command_velocity(&qd).unwrap();
        s = robot.read_state().unwrap();
    }
    // After the 4 rad/s² ramp (0.05 s) the arm moves at the commanded speed.
    assert!((s.theta_dot - qd).amax() < 1e-9, "{:?}", s.theta_dot);
    let moved = s.theta - s0.theta;
    let expect = qd * (s.t - s0.t - 0.2 / 4.0 / 2.0);
    assert!((moved - expect).amax() < 0.003, "{moved:?} vs {expect:?}");
    robot.stop().unwrap();
    assert!(f.state().qd.iter().all(|v| v.abs() < 1e-3));
    let err = robot
        .command_velocity(&Vector6::repeat(f64::NAN))
        .unwrap_err();
    assert!(err.to_string().contains("non-finite"));
    drop(robot);
    assert!(common::wait_until(Duration::from_secs(1), || !f.program_running()));
}

#[test]
fn the_watchdog_stops_the_arm_when_the_client_stops_writing() {
    let _one_at_a_time = common::real_time();
    let f = fake(Series::Cb3);
    let mut robot = UrRobot::connect(&UrOptions::new(&f.host().to_string())).unwrap();
    let s0 = robot.read_state().unwrap();
    let mut s = s0;
    while s.t - s0.t < 0.3 {
        robot
            .command_velocity(&Vector6::new(0.3, 0.0, 0.0, 0.0, 0.0, 0.0))
            .unwrap();
        s = robot.read_state().unwrap();
    }
    assert!(f.state().qd[0] > 0.29);
    // The client hangs: connected, but writes nothing. 5 Hz watchdog → stopped within
    // 0.2 s, then 0.3 rad/s decelerates at 4 rad/s² in 0.075 s.
    assert!(common::wait_until(Duration::from_secs(5), || f.state().qd
        [0]
    .abs()
        < 1e-9));
    assert!(!f.program_running());
    watchdog_tripped_after_its_period(&f.log(), 5.0);
    let err = robot.read_state().unwrap_err().to_string();
    assert!(err.contains("stopped clf's program"), "{err}");
}

#[test]
fn the_watchdog_stops_the_arm_when_the_client_process_is_killed() {
    let _one_at_a_time = common::real_time();
    let f = fake(Series::Cb3);
    let mut child = Command::new(env!("CARGO_BIN_EXE_clf"))
        .args(["ur", "jog", "--host", &f.host().to_string(), "--joint", "2"])
        .args(["--speed", "0.2", "--seconds", "30"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    assert!(
        common::wait_until(Duration::from_secs(20), || f.state().qd[1] > 0.19),
        "the jog never moved the arm: {:?}",
        f.log()
    );
    child.kill().unwrap(); // SIGKILL: no chance to send a stop
    child.wait().unwrap();
    assert!(common::wait_until(Duration::from_secs(5), || f.state().qd
        [1]
    .abs()
        < 1e-9));
    watchdog_tripped_after_its_period(&f.log(), 5.0);
}

#[test]
fn a_dry_run_uploads_nothing_and_refuses_motion() {
    let f = fake(Series::Cb3);
    let mut o = UrOptions::new(&f.host().to_string());
    o.dry_run = true;
    let mut robot = UrRobot::connect(&o).unwrap();
    for _ in 0..10 {
        robot.read_state().unwrap();
    }
    assert!(robot.command_velocity(&Vector6::zeros()).is_err());
    assert!(f.scripts().is_empty());
    assert!(!f.program_running());
    assert!(robot.describe().contains("dry run"));
}

#[test]
fn clf_ur_fake_serves_in_the_foreground_until_stopped() {
    let _one_at_a_time = common::real_time();
    // An address of its own, high in 127/8, away from the in-process fakes (which count up).
    let host = (200..=250u8)
        .map(|k| format!("127.0.0.{k}"))
        .find(|h| std::net::TcpListener::bind((h.as_str(), RTDE_PORT)).is_ok())
        .expect("a free loopback address");
    let mut child = Command::new(env!("CARGO_BIN_EXE_clf"))
        .args(["ur", "fake", "--host", &host, "--series", "e-series"])
        .args(["--start-theta", "0.5,-1.0,1.0,-1.5,-1.5,0.25"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut banner = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(child.stdout.take().unwrap()),
        &mut banner,
    )
    .unwrap();
    assert!(
        banner.contains(&host) && banner.contains("500 Hz"),
        "{banner}"
    );
    let mut c = RtdeClient::connect(&host, RTDE_PORT, Duration::from_secs(2)).unwrap();
    assert_eq!(c.version.major, 5);
    c.setup_outputs(&["actual_q"], 500.0).unwrap();
    c.start().unwrap();
    let (mut r, _w) = c.split().unwrap();
    assert_eq!(
        r.next_outputs().unwrap()[0],
        Value::Vector6d([0.5, -1.0, 1.0, -1.5, -1.5, 0.25])
    );
    let mut d = DashboardClient::connect(&host, Duration::from_secs(2)).unwrap();
    assert_eq!(d.robot_mode().unwrap(), "RUNNING");
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(common::wait_until(Duration::from_secs(2), || {
        RtdeClient::connect(&host, RTDE_PORT, Duration::from_millis(200)).is_err()
    }));
}

#[test]
fn the_probe_measures_the_fake_controller() {
    let _one_at_a_time = common::real_time();
    let f = fake(Series::Cb3);
    let r =
        clf::hw::probe::probe(&UrOptions::new(&f.host().to_string()), 1.0, true, 0.05, 4).unwrap();
    assert_eq!(r.controller_period_ms, 8.0);
    // The fake's clock steps exactly one period; this client may skip a few under load.
    assert!(r.controller_steps.n > 60, "{r:?}");
    assert!((r.controller_steps.mean_ms - 8.0).abs() < 1.0, "{r:?}");
    assert!(r.missed_cycles < r.controller_steps.n / 5, "{r:?}");
    let lat = r.command_latency.unwrap();
    assert_eq!(lat.n, 4);
    // A command reaches the next controller cycle and comes back with the state after it.
    assert!(lat.mean_ms > 0.0 && lat.mean_ms < 40.0, "{lat:?}");
    // Back where it started (alternating directions).
    assert!(
        (f.state().q[5] - HOME[5]).abs() < 0.002,
        "{}",
        f.state().q[5]
    );
    // Bad arguments are refused before connecting.
    assert!(clf::hw::probe::probe(&UrOptions::new("127.0.0.1"), 0.0, false, 0.05, 1).is_err());
    assert!(clf::hw::probe::probe(&UrOptions::new("127.0.0.1"), 1.0, true, 1.0, 1).is_err());
}

#[test]
fn a_package_split_across_reads_and_timeouts_is_not_lost() {
    use std::io::Write;
    let f = fake(Series::Cb3);
    let mut s = std::net::TcpStream::connect((f.host(), RTDE_PORT)).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    let bytes = encode(&Message::RequestProtocolVersion { version: 2 });
    // One byte at a time, slower than the server's 50 ms read timeout.
    for b in &bytes {
        s.write_all(&[*b]).unwrap();
        s.flush().unwrap();
        std::thread::sleep(Duration::from_millis(80));
    }
    let reply = clf::hw::rtde::client::read_message(&mut s, Direction::FromController).unwrap();
    assert_eq!(reply, Message::ProtocolVersionReply { accepted: true });
}

/// The controller's log names the watchdog trip, with the gap it measured since the last
/// write of the register: at least one period of `hz` (a watchdog that trips early would stop
/// a healthy client). How fast the arm then stops is the controller's deceleration, in
/// controller time; wall-clock latencies are measured by `clf ur probe`, not asserted here.
fn watchdog_tripped_after_its_period(log: &[String], hz: f64) {
    let line = log
        .iter()
        .find(|l| l.contains("RTDE input watchdog"))
        .unwrap_or_else(|| panic!("no watchdog trip in the log: {log:?}"));
    let gap_ms: f64 = line
        .split("not written for ")
        .nth(1)
        .and_then(|r| r.split(" ms").next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no gap in '{line}'"));
    assert!(
        gap_ms >= 1e3 / hz - 0.5,
        "tripped after {gap_ms} ms: {line}"
    );
}
