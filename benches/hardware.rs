//! Criterion benches of the hardware path: the RTDE codec on clf's own recipes, the
//! network views cut from a raw 1280 × 768 camera frame (what `clf servo --robot` does per
//! step instead of rendering), the lens projection, and one step of the robot loop's
//! machinery on the simulated arm (oracle policy, a fixed frame: no rendering, no network).
//!
//! `cargo bench --bench hardware`

use std::hint::black_box;

use clf::hw::calib::Calibration;
use clf::hw::rtde::protocol::{
    decode, decode_values, encode, encode_values, Direction, Message, Value,
};
use clf::hw::rtde::VarType;
use clf::hw::sim::{SimClock, SimRobot};
use clf::hw::{Frame, FrameSource};
use clf::net::ModelConfig;
use clf::render::{Appearance, Camera, CameraConfig, SceneRenderer, SceneState, SimConfig, View};
use clf::robot::RobotModel;
use clf::scene::{Lighting, SceneSpec, WorldConfig};
use clf::servo::{run_robot, Network, NetworkPolicy, OraclePolicy, RobotRun, ServoConfig};
use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Point3;

/// The same frame over and over, as fast as asked.
struct Still(Frame);

impl FrameSource for Still {
    fn describe(&self) -> String {
        "still".into()
    }
    fn next_frame(&mut self) -> clf::Result<Option<Frame>> {
        Ok(Some(self.0.clone()))
    }
}

fn benches(c: &mut Criterion) {
    tch::set_num_threads(1);
    // RTDE: clf's state package (6 outputs) and command package (8 inputs).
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
        Value::Vector6d(clf::HOME_THETA),
        Value::Vector6d([0.1; 6]),
        Value::Int32(7),
        Value::Int32(1),
        Value::Uint32(2),
    ];
    let bytes = encode(&Message::Data {
        recipe_id: 1,
        payload: encode_values(&state),
    });
    c.bench_function("rtde_decode_state_package", |b| {
        b.iter(|| {
            let Message::Data { payload, .. } =
                decode(black_box(&bytes), Direction::FromController).unwrap()
            else {
                unreachable!()
            };
            black_box(decode_values(&out_types, &payload).unwrap())
        })
    });
    let mut command = vec![Value::Int32(1), Value::Int32(1)];
    command.extend([0.1; 6].map(Value::Double));
    c.bench_function("rtde_encode_command_package", |b| {
        b.iter(|| {
            black_box(encode(&Message::Data {
                recipe_id: 101,
                payload: encode_values(black_box(&command)),
            }))
        })
    });

    // Views from a raw frame (CPU config: 128 px).
    let model = RobotModel::ur5();
    let scene = SceneSpec::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/configs/scenes/demo.toml"
    ))
    .unwrap();
    let world = WorldConfig::default();
    let cubes = scene.cubes_with_edge(world.cube_edge);
    let theta = scene.start_theta().unwrap();
    let renderer = SceneRenderer::new(model.clone(), SimConfig::default()).unwrap();
    let appearance = Appearance::preset(Lighting::Day);
    let raw = renderer
        .render(
            &SceneState {
                theta: &theta,
                cubes: &cubes,
                gripper_opening: 0.04,
                appearance: &appearance,
                distractors: &[],
            },
            View::Raw,
        )
        .image;
    let calibration = Calibration::pinhole(Camera::from_config(&CameraConfig::default()));
    let net = ModelConfig {
        width: 0.25,
        hidden: [2048, 1024],
        ..Default::default()
    };
    let policy = NetworkPolicy::untrained(&model, &net, 128, tch::Device::Cpu)
        .unwrap()
        .with_frame_camera(calibration.clone());
    for (name, n) in [
        ("views_of_frame_global_128", Network::Global),
        ("views_of_frame_local_128", Network::Local),
    ] {
        c.bench_function(name, |b| {
            b.iter(|| black_box(policy.views_of_frame(n, &raw, &theta).unwrap()))
        });
    }
    let mut cal = calibration.clone();
    cal.dist = [-0.1, 0.02, 0.001, 0.001, 0.0];
    let p = Point3::new(0.45, 0.1, 0.05);
    c.bench_function("calibrated_projection_with_distortion", |b| {
        b.iter(|| black_box(cal.project(black_box(&p))))
    });

    // The loop's machinery per step: state, frame clone, oracle, clamps, monitors, trace.
    let mut cfg = ServoConfig::default();
    cfg.control.timeout_s = 0.4; // 50 steps of 8 ms
    let frame = Frame {
        image: raw.clone(),
        t: 0.0,
        index: 0,
    };
    c.bench_function("robot_loop_50_steps_oracle_sim_arm", |b| {
        b.iter(|| {
            let run = RobotRun {
                model: &model,
                world: &world,
                calibration: &calibration,
                config: &cfg,
                cubes: &cubes,
                dry_run: false,
            };
            let mut robot = SimRobot::new(theta, SimClock::Fixed(0.008));
            let e = run_robot(
                &run,
                &mut robot,
                &mut Still(frame.clone()),
                &mut OraclePolicy::ur5(),
                &mut (),
            )
            .unwrap();
            black_box(e.trace.len())
        })
    });
}

criterion_group! {
    name = hardware;
    config = Criterion::default().sample_size(20);
    targets = benches
}
criterion_main!(hardware);
