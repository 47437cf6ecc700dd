//! The network policy in the servo loop, end to end on tiny checkpoints trained in seconds:
//! the loop runs and writes its files, bad checkpoints and sim configs are refused by name,
//! `period auto` warms the policy up and reports a late step, and a global network trained on
//! workspace bands is served that view.

mod common;

use std::path::{Path, PathBuf};

use clf::clf::Cube;
use clf::estimator::Estimate;
use clf::render::{Appearance, SceneRenderer, SimConfig};
use clf::robot::{JointAngles, RobotModel};
use clf::scene::Lighting;
use clf::servo::{Network, Observation, OraclePolicy, ServoConfig, ServoPolicy};
use common::sim_rig::{fixed_config, home, scene_of, Rig};

#[test]
fn the_network_policy_runs_the_loop_and_bad_checkpoints_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (global, local) = common::tiny_checkpoints(dir.path(), true);
    let scene_path = dir.path().join("scene.toml");
    std::fs::write(
        &scene_path,
        "[[cubes]]\nposition = [0.45, 0.1]\nyaw_deg = 10.0\n",
    )
    .unwrap();
    let mut cfg = fixed_config();
    cfg.control.timeout_s = 1.0;
    let opts =
        |global: &Path, local: &Path, sim: SimConfig, binding: bool| clf::servo::ServoOptions {
            policy: clf::servo::PolicyChoice::Network {
                global: global.to_path_buf(),
                local: local.to_path_buf(),
                fine: None,
            },
            scene: clf::servo::SceneChoice::File(scene_path.clone()),
            random_start: false,
            lighting: None,
            seed: 0,
            config: cfg.clone(),
            sim,
            sim_views_binding: binding,
            shift: clf::servo::ShiftSpec::none(),
            shift_draw: (0, 0),
            out: dir.path().join("servo"),
            animate: true,
            progress: false,
        };
    let (ep, files) =
        clf::servo::run_servo(&opts(&global, &local, SimConfig::default(), false)).unwrap();
    let s = &ep.summary;
    assert_eq!(s.policy, "network");
    assert!(s.steps > 10 && s.rate_hz > 0.0);
    let timing = s.timing.unwrap();
    assert!(timing.global_infer_ms > 0.0 && timing.global_render_ms > 0.0);
    assert!(ep.trace.iter().all(|r| r
        .value_global
        .map_or(r.network == Network::Local, f64::is_finite)));
    for f in [&files.trace, &files.summary, &files.plot] {
        assert!(std::fs::metadata(f).unwrap().len() > 0, "{}", f.display());
    }
    let gif = std::fs::read(files.animation.unwrap()).unwrap();
    assert_eq!(&gif[..6], b"GIF89a");
    let lines = std::fs::read_to_string(&files.trace).unwrap();
    assert_eq!(lines.lines().count(), ep.trace.len());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&files.summary).unwrap()).unwrap();
    for k in [
        "outcome",
        "pose_error",
        "steps",
        "sim_time_s",
        "wall_time_s",
        "rate_hz",
    ] {
        assert!(!summary[k].is_null(), "{k}");
    }

    let fail = |o: clf::servo::ServoOptions| clf::servo::run_servo(&o).unwrap_err().to_string();
    let missing = dir.path().join("nope.safetensors");
    let e = fail(opts(&missing, &local, SimConfig::default(), false));
    assert!(
        e.contains("nope.safetensors") && e.contains("not found"),
        "{e}"
    );
    let e = fail(opts(&local, &global, SimConfig::default(), false));
    assert!(
        e.contains("view") && e.contains("trained on local views"),
        "{e}"
    );
    // A sim config that asks for 224 px views refuses the 32 px checkpoints.
    let e = fail(opts(&global, &local, SimConfig::default(), true));
    assert!(e.contains("input_size") && e.contains("32 x 32"), "{e}");
    let mut bad = opts(&global, &local, SimConfig::default(), false);
    let bad_scene = dir.path().join("bad.toml");
    std::fs::write(&bad_scene, "[[cubes]]\nposition = [0.45, 9.0]\n").unwrap();
    bad.scene = clf::servo::SceneChoice::File(bad_scene);
    let e = fail(bad);
    assert!(e.contains("bad.toml") && e.contains("off the table"), "{e}");
    let _ = SceneRenderer::ur5_default().unwrap();
}

/// The oracle, sleeping on the calls listed (1-based): a slow first network call, a
/// descheduled step.
struct SlowOracle {
    inner: OraclePolicy,
    calls: usize,
    slow: Vec<usize>,
}

impl ServoPolicy for SlowOracle {
    fn name(&self) -> &str {
        "slow-oracle"
    }

    fn estimate(&mut self, n: Network, obs: &Observation) -> clf::Result<Estimate> {
        self.calls += 1;
        if self.slow.contains(&self.calls) {
            std::thread::sleep(std::time::Duration::from_millis(300));
        }
        self.inner.estimate(n, obs)
    }
}

#[test]
fn with_period_auto_the_policy_is_warmed_up_and_a_late_step_is_reported_not_integrated() {
    let rig = Rig::new();
    let mut cfg = ServoConfig::default();
    cfg.control.timeout_s = 0.4;
    let scene = scene_of(&[([0.45, 0.1], 0.0)], "");
    // Calls 1 and 2: the warm-up of both networks; call 9: a step in the run.
    let mut policy = SlowOracle {
        inner: OraclePolicy::ur5(),
        calls: 0,
        slow: vec![1, 9],
    };
    let e = rig.run(&scene, home(), &cfg, &mut policy);
    assert_eq!(e.summary.late_steps, 1, "{:?}", e.summary);
    let longest = e
        .trace
        .windows(2)
        .map(|w| w[1].t - w[0].t)
        .fold(0.0, f64::max);
    assert!(
        longest <= cfg.safety.deadline_s + 1e-9,
        "a step of {longest} s was integrated"
    );
    assert!(
        longest > 0.5 * cfg.safety.deadline_s,
        "the late step was integrated as the deadline"
    );
}

/// A tiny Siamese global network trained for one epoch on the tiny config's views framed in
/// two workspace bands, and that config.
fn workspace_global(dir: &Path) -> (PathBuf, clf::dataset::DatasetConfig) {
    use clf::checkpoint::TrainConfig;
    use clf::dataset::{generate, DatasetConfig, GenerateOptions};
    use clf::render::{GlobalFrame, ViewKind};
    use clf::train::{train, TrainOptions};
    let mut cfg =
        DatasetConfig::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/tiny.toml"))
            .unwrap();
    cfg.views.global = GlobalFrame::Workspace;
    cfg.views.global_bands = 2;
    let data = dir.join("data-ws");
    let gen = GenerateOptions {
        view: ViewKind::Global,
        out: data.clone(),
        resume: false,
        slice: None,
        progress: false,
        max_new_shards: None,
    };
    generate(&cfg, &gen).unwrap();
    let tcfg = TrainConfig::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/configs/train_tiny.toml"
    ))
    .unwrap();
    let run = dir.join("run-ws");
    let topts = TrainOptions {
        data,
        out: run.clone(),
        siamese: true,
        resume: false,
        pretrained: None,
        init: None,
        epochs: Some(1),
        progress: false,
    };
    train(&tcfg, &topts).unwrap();
    (run.join("best.safetensors"), cfg)
}

#[test]
fn a_global_network_trained_on_workspace_bands_is_served_that_view_and_mismatches_are_refused() {
    use clf::checkpoint::CheckpointMeta;
    use clf::render::{global_bands, global_view_of_frame, GlobalFrame, SceneState, View};
    use clf::servo::NetworkPolicy;
    let dir = tempfile::tempdir().unwrap();
    let (frame_global, local) = common::tiny_checkpoints(dir.path(), true);
    let (ws_global, cfg) = workspace_global(dir.path());
    let spec = CheckpointMeta::for_weights(&ws_global)
        .unwrap()
        .global_view
        .expect("the checkpoint records its global view");
    assert_eq!(
        (spec.global, spec.global_bands),
        (GlobalFrame::Workspace, 2)
    );
    assert_eq!(spec.workspace_x, cfg.world.workspace_x);
    assert!(CheckpointMeta::for_weights(&frame_global)
        .unwrap()
        .global_view
        .is_none());

    // A raw frame of the default world; the views the servo cuts from it.
    let model = RobotModel::ur5();
    let raw_renderer = SceneRenderer::new(model.clone(), SimConfig::default()).unwrap();
    let theta = JointAngles::from(clf::HOME_THETA);
    let app = Appearance::preset(Lighting::Day);
    let cubes = [Cube {
        position_xy: [0.45, 0.2],
        yaw: 0.4,
        edge: 0.05,
    }];
    let state = SceneState {
        theta: &theta,
        cubes: &cubes,
        gripper_opening: 0.07,
        appearance: &app,
        distractors: &[],
    };
    let frame = raw_renderer.render(&state, View::Raw).image;
    let n = CheckpointMeta::for_weights(&ws_global).unwrap().input_size;
    let mut ws_views = SimConfig::default().views;
    ws_views.size = n;
    ws_views.global = GlobalFrame::Workspace;
    ws_views.global_bands = 2;
    let want_ws = global_view_of_frame(
        &frame,
        &global_bands(&raw_renderer.camera, &raw_renderer.config.world, &ws_views),
        n,
    );
    let want_frame = frame.resize_area(n, n);
    // An unbound sim config that asks for the workspace view does not change a frame-trained
    // network's view; the workspace-trained one gets its bands from its checkpoint.
    let mut ws_sim = SimConfig::default();
    ws_sim.views.size = n;
    ws_sim.views.global = GlobalFrame::Workspace;
    ws_sim.views.global_bands = 2;
    for (global, sim, want) in [
        (&ws_global, SimConfig::default(), &want_ws),
        (&frame_global, ws_sim.clone(), &want_frame),
    ] {
        let p = NetworkPolicy::load(global, &local, &model, &sim, false).unwrap();
        let got = p.views_of_frame(Network::Global, &frame, &theta).unwrap();
        assert_eq!(got.data, want.data, "{}", global.display());
    }
    // Refused by name: a sim config file asking for another global view, or a world whose
    // workspace is another part of the table.
    let e = NetworkPolicy::load(&frame_global, &local, &model, &ws_sim, true)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("global_view") && e.contains("best.safetensors"),
        "{e}"
    );
    // A bound sim config's views.global_size sizes the global view: the checkpoint's size
    // loads, another is refused naming the key.
    let mut sized = ws_sim.clone();
    sized.views.global_size = Some(n);
    assert!(NetworkPolicy::load(&ws_global, &local, &model, &sized, true).is_ok());
    sized.views.global_size = Some(n + 8);
    let e = NetworkPolicy::load(&ws_global, &local, &model, &sized, true)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("views.global_size"), "{e}");
    let mut moved = SimConfig::default();
    moved.world.workspace_x = [0.3, 0.6];
    let e = NetworkPolicy::load(&ws_global, &local, &model, &moved, false)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("global_view.workspace"), "{e}");
}
