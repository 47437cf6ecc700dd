//! The fine local stage (src/servo/fine.rs) in the network policy: below ζ_f the local
//! estimate is the fine network's, from its own tighter crop, and a hot swap starts the
//! local stages afresh.

use std::path::{Path, PathBuf};

use clf::dataset::DatasetConfig;
use clf::estimator::ClfEstimator;
use clf::render::{Appearance, SceneRenderer, SceneState, SimConfig, View};
use clf::robot::{JointAngles, RobotModel};
use clf::scene::{Lighting, SceneSpec};
use clf::servo::{FineSpec, Network, NetworkPolicy, Observation, ServoPolicy, Thresholds};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn shipped(name: &str) -> PathBuf {
    root().join(format!("models/cpu/{name}-siamese.safetensors"))
}

fn cpu_views() -> SimConfig {
    DatasetConfig::from_file(root().join("configs/cpu.toml"))
        .unwrap()
        .sim()
}

/// The shipped local network as its own fine stage on a 96 px crop, handing over below
/// `zeta` (the shipped calibration's termination values).
fn fine_spec(zeta: f64) -> FineSpec {
    let local = shipped("local");
    let file = root().join("models/cpu/local-siamese.thresholds.json");
    let mut thresholds = Thresholds::for_checkpoints(&file, &shipped("global"), &local).unwrap();
    (thresholds.zeta, thresholds.rho) = (zeta, 0.02);
    FineSpec {
        checkpoint: local,
        crop: 96,
        thresholds: Box::new(thresholds),
        thresholds_file: file,
        blend: false,
    }
}

/// The local estimate of `net` on the view of a renderer with this crop, computed here.
fn direct(crop: usize, state: &SceneState, theta: &JointAngles) -> clf::estimator::Estimate {
    let net = ClfEstimator::load(&shipped("local")).unwrap();
    let mut sim = cpu_views();
    sim.views.local_crop = crop;
    let r = SceneRenderer::new(RobotModel::ur5(), sim).unwrap();
    let view = r.render_view(state, View::Local, theta, None, None).image;
    net.infer(&view, theta).unwrap()
}

/// The demo scene's cubes under `look`, with the arm at one pose near them.
struct Demo {
    cubes: Vec<clf::clf::Cube>,
    app: Appearance,
    theta: JointAngles,
}

impl Demo {
    fn new(look: Appearance) -> Self {
        Demo {
            cubes: SceneSpec::from_file(root().join("configs/scenes/demo.toml"))
                .unwrap()
                .cubes(),
            app: look,
            theta: JointAngles::new(0.2, -1.4, 1.5, -1.7, -1.5, 0.3),
        }
    }

    fn state(&self) -> SceneState<'_> {
        SceneState {
            theta: &self.theta,
            cubes: &self.cubes,
            gripper_opening: 0.04,
            appearance: &self.app,
            distractors: &[],
        }
    }

    /// The observation at t = 0, with a camera frame or without (the policy renders).
    fn obs<'a>(&'a self, frame: Option<&'a clf::render::RgbImage>) -> Observation<'a> {
        Observation {
            t: 0.0,
            theta: &self.theta,
            cubes: &self.cubes,
            appearance: &self.app,
            gripper_opening: 0.04,
            frame,
            seen: None,
        }
    }
}

#[test]
fn below_zeta_f_the_local_estimate_is_the_fine_networks_from_its_own_crop() {
    let model = RobotModel::ur5();
    let sim = cpu_views();
    let demo = Demo::new(Appearance::preset_seeded(Lighting::Day, 3));
    let (state, obs, theta) = (demo.state(), demo.obs(None), demo.theta);
    let (coarse, fine) = (direct(130, &state, &theta), direct(96, &state, &theta));
    assert_ne!(coarse.value, fine.value, "the two crops give one estimate");
    let load = || NetworkPolicy::load(&shipped("global"), &shipped("local"), &model, &sim, false);
    let bits = |e: &clf::estimator::Estimate| (e.value.to_bits(), e.gradient.map(f64::to_bits));

    // ζ_f above any V̂: the first local step hands over and gives the fine estimate.
    let mut p = load()
        .unwrap()
        .with_fine(&fine_spec(1e9), &model, &sim, false)
        .unwrap();
    assert!(!p.fine_active());
    assert_eq!(
        bits(&p.estimate(Network::Local, &obs).unwrap()),
        bits(&fine)
    );
    assert!(p.fine_active());
    assert_eq!(
        p.timing().unwrap()[1].calls,
        2,
        "both ran on the hand-over step"
    );
    // The global network's estimate is its own, and does not touch the stage.
    let g = p.estimate(Network::Global, &obs).unwrap();
    assert!(p.fine_active());
    let mut plain = load().unwrap();
    assert_eq!(
        bits(&g),
        bits(&plain.estimate(Network::Global, &obs).unwrap())
    );
    // A hot swap starts the local stages afresh.
    p.on_switch(Network::Global);
    assert!(!p.fine_active());

    // ζ_f below any V̂: the coarse network keeps the estimate, as without the stage.
    let mut p = load()
        .unwrap()
        .with_fine(&fine_spec(-1.0), &model, &sim, false)
        .unwrap();
    let e = p.estimate(Network::Local, &obs).unwrap();
    assert_eq!(bits(&e), bits(&coarse));
    assert_eq!(
        bits(&e),
        bits(&plain.estimate(Network::Local, &obs).unwrap())
    );
    assert!(!p.fine_active());
}

#[test]
fn a_blended_stage_gives_the_mean_of_both_networks_each_from_its_own_crop() {
    let model = RobotModel::ur5();
    let sim = cpu_views();
    let demo = Demo::new(Appearance::preset_seeded(Lighting::Night, 4));
    let (state, obs, theta) = (demo.state(), demo.obs(None), demo.theta);
    let (coarse, fine) = (direct(130, &state, &theta), direct(96, &state, &theta));
    let load = || NetworkPolicy::load(&shipped("global"), &shipped("local"), &model, &sim, false);
    let mut p = load()
        .unwrap()
        .with_fine(&fine_spec(1e9).blended(true), &model, &sim, false)
        .unwrap();
    for step in 0..2 {
        let e = p.estimate(Network::Local, &obs).unwrap();
        assert_eq!(e.value, 0.5 * (coarse.value + fine.value), "step {step}");
        for i in 0..6 {
            assert_eq!(e.gradient[i], 0.5 * (coarse.gradient[i] + fine.gradient[i]));
        }
        assert!(p.fine_active());
        assert_eq!(
            p.timing().unwrap()[1].calls,
            2 * (step + 1),
            "both, each step"
        );
    }
    // ζ_f below any V̂: the coarse network alone, as without the stage.
    let mut p = load()
        .unwrap()
        .with_fine(&fine_spec(-1.0).blended(true), &model, &sim, false)
        .unwrap();
    let e = p.estimate(Network::Local, &obs).unwrap();
    assert_eq!((e.value, e.gradient), (coarse.value, coarse.gradient));
    assert_eq!(p.timing().unwrap()[1].calls, 1);
}

#[test]
fn a_blended_stage_converges_at_the_mean_of_the_two_calibrations_values() {
    let mut spec = fine_spec(0.2).blended(true);
    spec.thresholds.converge_value = 0.02;
    let mut cfg = clf::servo::ServoConfig::default();
    cfg.termination.converge_value = 0.03;
    cfg.hotswap.zeta = 0.33;
    let c = spec.apply(&cfg);
    assert!((c.termination.converge_value - 0.025).abs() < 1e-15);
    assert_eq!(c.hotswap.zeta, 0.33);
    assert!(spec.describe().contains("blended"), "{}", spec.describe());
}

#[test]
fn the_fine_stage_takes_the_termination_values_of_its_calibration_and_keeps_the_pairs_swap() {
    let mut spec = fine_spec(0.2);
    spec.thresholds.converge_value = 0.0123;
    spec.thresholds.zeta = 0.2;
    let mut cfg = clf::servo::ServoConfig::default();
    cfg.hotswap.zeta = 0.33;
    cfg.hotswap.rho = 0.05;
    let c = spec.apply(&cfg);
    assert_eq!(c.termination.converge_value, 0.0123);
    assert_eq!((c.hotswap.zeta, c.hotswap.rho), (0.33, 0.05));
}

#[test]
fn a_fine_stage_without_its_calibration_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("fine.safetensors");
    std::fs::copy(shipped("local"), &ckpt).unwrap();
    let e = FineSpec::resolve(&ckpt, 96, &shipped("global"), "--siamese-fine")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("--siamese-fine")
            && e.contains("fine.thresholds.json")
            && e.contains("clf thresholds"),
        "{e}"
    );
    let missing = dir.path().join("missing.safetensors");
    let e = FineSpec::resolve(&missing, 96, &shipped("global"), "--fine")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("--fine") && e.contains("missing.safetensors") && e.contains("not found"),
        "{e}"
    );
    let e = FineSpec::resolve(&ckpt, 4, &shipped("global"), "--fine")
        .unwrap_err()
        .to_string();
    assert!(e.contains("--fine-crop") && e.contains('4'), "{e}");
}

#[test]
fn on_hardware_the_fine_view_is_cut_from_the_frame_at_the_fine_crop() {
    use clf::hw::calib::Calibration;
    let model = RobotModel::ur5();
    let sim = cpu_views();
    let demo = Demo::new(Appearance::preset_seeded(Lighting::Night, 5));
    let theta = demo.theta;
    let r = SceneRenderer::new(model.clone(), sim.clone()).unwrap();
    let frame = r.render(&demo.state(), View::Raw).image;
    let obs = demo.obs(Some(&frame));
    let mut p = NetworkPolicy::load(&shipped("global"), &shipped("local"), &model, &sim, false)
        .unwrap()
        .with_fine(&fine_spec(1e9), &model, &sim, false)
        .unwrap()
        .with_frame_camera(Calibration::pinhole(r.camera));
    let e = p.estimate(Network::Local, &obs).unwrap();
    assert!(p.fine_active());
    // By hand: the 96 px square around the projected tool point, upscaled to 160 px.
    let uv = r.camera.project(&nalgebra::Point3::from(
        model.chain.tool_in_base(&theta).translation.vector,
    ));
    let [u, v] = uv.unwrap();
    let view = frame.crop_upscale(
        (u - 48.0).round() as i64,
        (v - 48.0).round() as i64,
        96,
        160,
    );
    let net = ClfEstimator::load(&shipped("local")).unwrap();
    let want = net.infer(&view, &theta).unwrap();
    assert_eq!(e.value.to_bits(), want.value.to_bits());
    // And not the paper's 130 px crop.
    let coarse = frame.crop_upscale(
        (u - 65.0).round() as i64,
        (v - 65.0).round() as i64,
        130,
        160,
    );
    assert_ne!(e.value, net.infer(&coarse, &theta).unwrap().value);
}
