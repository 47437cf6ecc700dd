//! Shared fixtures for the integration tests: the shipped model, random joint angles, and an
//! independent UR5 forward kinematics written straight from the published DH table.
#![allow(dead_code)]

pub mod cli;
pub mod dataset;
pub mod hw_rig;
pub mod sim_rig;
pub mod train;

use clf::robot::{JointAngles, RobotModel};
use nalgebra::Matrix4;
use rand::{Rng, SeedableRng};

/// The scene of `configs/scenes/demo.toml`.
pub fn demo_scene() -> clf::scene::SceneSpec {
    clf::scene::SceneSpec::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/configs/scenes/demo.toml"
    ))
    .unwrap()
}

pub fn ur5() -> RobotModel {
    RobotModel::ur5()
}

pub fn rng(seed: u64) -> rand_chacha::ChaCha8Rng {
    rand_chacha::ChaCha8Rng::seed_from_u64(seed)
}

/// Uniform θ in [−π, π]⁶ (inside every UR5 limit; the elbow's is ±π).
pub fn random_theta(rng: &mut impl Rng) -> JointAngles {
    JointAngles::from_fn(|_, _| rng.random_range(-std::f64::consts::PI..std::f64::consts::PI))
}

/// Published UR5 DH parameters (Universal Robots, "DH parameters for calculations of
/// kinematics and dynamics").
pub const D: [f64; 6] = [0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823];
pub const A: [f64; 6] = [0.0, -0.425, -0.39225, 0.0, 0.0, 0.0];
pub const ALPHA: [f64; 6] = [
    std::f64::consts::FRAC_PI_2,
    0.0,
    0.0,
    std::f64::consts::FRAC_PI_2,
    -std::f64::consts::FRAC_PI_2,
    0.0,
];

/// Flange (tool0) in ROS base_link from the DH product: Rz(π) · Π Rz(θ) Tz(d) Tx(a) Rx(α),
/// with 4×4 matrices and no code shared with the crate.
pub fn dh_flange_in_base_link(theta: &JointAngles) -> Matrix4<f64> {
    let mut t = Matrix4::new(
        -1.0, 0.0, 0.0, 0.0, //
        0.0, -1.0, 0.0, 0.0, //
        0.0, 0.0, 1.0, 0.0, //
        0.0, 0.0, 0.0, 1.0,
    );
    for i in 0..6 {
        let (st, ct) = theta[i].sin_cos();
        let (sa, ca) = ALPHA[i].sin_cos();
        let link = Matrix4::new(
            ct,
            -st * ca,
            st * sa,
            A[i] * ct, //
            st,
            ct * ca,
            -ct * sa,
            A[i] * st, //
            0.0,
            sa,
            ca,
            D[i], //
            0.0,
            0.0,
            0.0,
            1.0,
        );
        t *= link;
    }
    t
}

/// The se(3) vee of a 4×4 matrix [[Ω]× V; 0 0] → (Ω, V).
pub fn vee(m: &Matrix4<f64>) -> nalgebra::Vector6<f64> {
    nalgebra::Vector6::new(
        m[(2, 1)],
        m[(0, 2)],
        m[(1, 0)],
        m[(0, 3)],
        m[(1, 3)],
        m[(2, 3)],
    )
}

/// Global and local checkpoints of the tiny config, trained for one epoch on tiny datasets
/// (seconds): for end-to-end tests of the network policy.
pub fn tiny_checkpoints(
    dir: &std::path::Path,
    siamese: bool,
) -> (std::path::PathBuf, std::path::PathBuf) {
    use clf::dataset::{generate, DatasetConfig, GenerateOptions};
    use clf::render::ViewKind;
    use clf::train::{train, TrainOptions};
    let data_cfg = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/tiny.toml");
    let train_cfg = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/train_tiny.toml");
    let mut out = Vec::new();
    for (view, name) in [(ViewKind::Global, "global"), (ViewKind::Local, "local")] {
        let cfg = DatasetConfig::from_file(data_cfg).unwrap();
        let data = dir.join(format!("data-{name}"));
        let tag = if siamese { "siamese" } else { "vanilla" };
        if !data.join("manifest.json").exists() {
            generate(
                &cfg,
                &GenerateOptions {
                    view,
                    out: data.clone(),
                    resume: false,
                    slice: None,
                    progress: false,
                    max_new_shards: None,
                },
            )
            .unwrap();
        }
        let run = dir.join(format!("run-{name}-{tag}"));
        let tcfg = clf::checkpoint::TrainConfig::from_file(train_cfg).unwrap();
        train(
            &tcfg,
            &TrainOptions {
                data,
                out: run.clone(),
                siamese,
                resume: false,
                pretrained: None,
                init: None,
                epochs: Some(1),
                progress: false,
            },
        )
        .unwrap();
        out.push(run.join("best.safetensors"));
    }
    (out[0].clone(), out[1].clone())
}

/// Tests that run against the clock take turns: on a 2-core machine, two of them at once
/// (each rendering, decoding or integrating in real time) can starve each other past the
/// 100 ms step deadline and the controller's 5 Hz watchdog, which is what those tests check.
pub fn real_time() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|p| p.into_inner())
}

/// Polls `f` every 5 ms until it holds or `timeout` has passed (then one last try): for what
/// another thread does "soon", without a fixed sleep that a loaded machine can outlast.
pub fn wait_until(timeout: std::time::Duration, mut f: impl FnMut() -> bool) -> bool {
    let end = std::time::Instant::now() + timeout;
    while std::time::Instant::now() < end {
        if f() {
            return true;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    f()
}

/// Fails with the install hint when ffmpeg (the camera sources' decoder) is missing.
pub fn ffmpeg_available() {
    assert!(
        std::process::Command::new("ffmpeg")
            .arg("-version")
            .output()
            .is_ok(),
        "ffmpeg is not installed: scripts/setup installs it (Debian: apt-get install ffmpeg)"
    );
}

/// One simulated episode on a one-cube scene (the cube at (0.45, 0.1) m on the table, yaw
/// 20°), the default world and camera, by day, unshifted, from `start`.
pub fn one_cube_episode(
    cfg: &clf::servo::ServoConfig,
    start: JointAngles,
    policy: &mut dyn clf::servo::ServoPolicy,
) -> clf::servo::Episode {
    use clf::render::{Appearance, Camera, CameraConfig};
    use clf::scene::{Lighting, SceneSpec, WorldConfig};
    let model = ur5();
    let world = WorldConfig::default();
    let camera = Camera::from_config(&CameraConfig::default());
    let text = "[[cubes]]\nposition = [0.45, 0.1]\nyaw_deg = 20\n";
    let scene = SceneSpec::from_toml_str(text, std::path::Path::new("test.toml")).unwrap();
    let setup = clf::servo::EpisodeSetup {
        model: &model,
        world: &world,
        camera: &camera,
        scene: &scene,
        start,
        appearance: Appearance::preset(Lighting::Day),
        config: cfg,
        shift: None,
    };
    clf::servo::run_episode(&setup, policy, &mut ()).unwrap()
}
