//! The hardware path: the RTDE codec on clf's own recipes, the network views cut from a raw
//! 1280 × 768 camera frame (what `clf servo --robot` does per step instead of rendering), the
//! lens projection, and the robot loop's machinery on the simulated arm (oracle policy, a
//! fixed frame: no rendering, no network).

use std::hint::black_box;
use std::time::Duration;

use nalgebra::Point3;

use super::{time_ns, BenchResult};
use crate::hw::calib::Calibration;
use crate::hw::rtde::protocol::{
    decode, decode_values, encode, encode_values, Direction, Message, Value,
};
use crate::hw::rtde::VarType;
use crate::hw::sim::{SimClock, SimRobot};
use crate::hw::{Frame, FrameSource};
use crate::net::ModelConfig;
use crate::render::{Appearance, Camera, CameraConfig, SceneRenderer, SceneState, SimConfig, View};
use crate::robot::RobotModel;
use crate::scene::{Lighting, SceneSpec, WorldConfig};
use crate::servo::{run_robot, Network, NetworkPolicy, OraclePolicy, RobotRun, ServoConfig};

/// The same frame over and over, as fast as asked.
struct Still(Frame);

impl FrameSource for Still {
    fn describe(&self) -> String {
        "still".into()
    }
    fn next_frame(&mut self) -> crate::Result<Option<Frame>> {
        Ok(Some(self.0.clone()))
    }
}

pub fn run_hardware(round: Duration) -> crate::Result<Vec<BenchResult>> {
    let mut out = rtde_codec(round);
    let push = |out: &mut Vec<BenchResult>, name: &str, ns: f64| {
        out.push(BenchResult {
            name: name.into(),
            ns_per_call: ns,
            gflop: None,
        })
    };
    // Views cut from a raw frame as the hardware path cuts them, in the shipped networks' set-up
    // (configs/cpu.toml: the global view in two workspace bands at 192 px, the local view at
    // 160 px; an untrained quarter-width net).
    let model = RobotModel::ur5();
    let shipped = crate::dataset::DatasetConfig::from_toml_str(
        include_str!("../../configs/cpu.toml"),
        std::path::Path::new("configs/cpu.toml (built in)"),
    )?
    .sim();
    let scene = SceneSpec::from_toml_str(
        include_str!("../../configs/scenes/demo.toml"),
        std::path::Path::new("configs/scenes/demo.toml (built in)"),
    )?;
    let world = WorldConfig::default();
    let cubes = scene.cubes_with_edge(world.cube_edge);
    let theta = scene.start_theta().expect("the demo scene has a start");
    let renderer = SceneRenderer::new(model.clone(), SimConfig::default())?;
    let appearance = Appearance::preset(Lighting::Day);
    let state = SceneState {
        theta: &theta,
        cubes: &cubes,
        gripper_opening: 0.04,
        appearance: &appearance,
        distractors: &[],
    };
    let raw = renderer.render(&state, View::Raw).image;
    let calibration = Calibration::pinhole(Camera::from_config(&CameraConfig::default()));
    let net = ModelConfig {
        width: 0.25,
        hidden: [2048, 1024],
        ..Default::default()
    };
    let policy = NetworkPolicy::untrained_in(&model, &net, &shipped, tch::Device::Cpu)?
        .with_frame_camera(calibration.clone());
    for (name, n) in [
        ("views_of_frame_global", Network::Global),
        ("views_of_frame_local", Network::Local),
    ] {
        let ns = time_ns(round, |_| {
            black_box(policy.views_of_frame(n, &raw, &theta).ok());
        });
        push(&mut out, name, ns);
    }
    let mut cal = calibration.clone();
    cal.dist = [-0.1, 0.02, 0.001, 0.001, 0.0];
    let p = Point3::new(0.45, 0.1, 0.05);
    let ns = time_ns(round, |_| {
        black_box(cal.project(black_box(&p)));
    });
    push(&mut out, "calibrated_projection_with_distortion", ns);
    // The loop's machinery per step: state, frame clone, oracle, clamps, monitors, trace.
    let mut cfg = ServoConfig::default();
    cfg.control.timeout_s = 0.4; // 50 steps of 8 ms
    let frame = Frame {
        image: raw,
        t: 0.0,
        index: 0,
    };
    let run = RobotRun {
        model: &model,
        world: &world,
        calibration: &calibration,
        config: &cfg,
        cubes: &cubes,
        dry_run: false,
    };
    let ns = time_ns(round, |_| {
        let mut robot = SimRobot::new(theta, SimClock::Fixed(0.008));
        let mut still = Still(frame.clone());
        let e = run_robot(
            &run,
            &mut robot,
            &mut still,
            &mut OraclePolicy::ur5(),
            &mut (),
        );
        black_box(e.map(|e| e.trace.len()).ok());
    });
    push(&mut out, "robot_loop_50_steps_oracle_sim_arm", ns);
    Ok(out)
}

/// clf's state package (6 outputs) decoded, and its command package (8 inputs) encoded.
fn rtde_codec(round: Duration) -> Vec<BenchResult> {
    let out_types = [
        VarType::Double,
        VarType::Vector6d,
        VarType::Vector6d,
        VarType::Int32,
        VarType::Int32,
        VarType::Uint32,
    ];
    let state = [
        Value::Double(12.5),
        Value::Vector6d(crate::HOME_THETA),
        Value::Vector6d([0.1; 6]),
        Value::Int32(7),
        Value::Int32(1),
        Value::Uint32(2),
    ];
    let bytes = encode(&Message::Data {
        recipe_id: 1,
        payload: encode_values(&state),
    });
    let decode_ns = time_ns(round, |_| {
        if let Ok(Message::Data { payload, .. }) =
            decode(black_box(&bytes), Direction::FromController)
        {
            black_box(decode_values(&out_types, &payload).ok());
        }
    });
    let mut command = vec![Value::Int32(1), Value::Int32(1)];
    command.extend([0.1; 6].map(Value::Double));
    let encode_ns = time_ns(round, |_| {
        black_box(encode(&Message::Data {
            recipe_id: 101,
            payload: encode_values(black_box(&command)),
        }));
    });
    vec![
        BenchResult {
            name: "rtde_decode_state_package".into(),
            ns_per_call: decode_ns,
            gflop: None,
        },
        BenchResult {
            name: "rtde_encode_command_package".into(),
            ns_per_call: encode_ns,
            gflop: None,
        },
    ]
}
