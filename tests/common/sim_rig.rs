//! The simulated rig of the servo tests: the UR5, the default world and camera, scenes from a
//! list of cubes, and one episode run from a start under a config and a policy.

use std::path::Path;

use clf::clf::Cube;
use clf::render::{Appearance, Camera, CameraConfig};
use clf::robot::{JointAngles, RobotModel};
use clf::scene::{Lighting, SceneSpec, WorldConfig};
use clf::servo::{run_episode, EpisodeSetup, Period, ServoConfig, ServoPolicy, TrialShift};

/// The defaults at a fixed 20 ms period (no wall clock in the loop).
pub fn fixed_config() -> ServoConfig {
    let mut cfg = ServoConfig::default();
    cfg.control.period_s = Period::Fixed(0.02);
    cfg
}

pub struct Rig {
    pub model: RobotModel,
    pub world: WorldConfig,
    pub camera: Camera,
}

impl Rig {
    pub fn new() -> Self {
        Rig {
            model: RobotModel::ur5(),
            world: WorldConfig::default(),
            camera: Camera::from_config(&CameraConfig::default()),
        }
    }

    pub fn run(
        &self,
        scene: &SceneSpec,
        start: JointAngles,
        cfg: &ServoConfig,
        policy: &mut dyn ServoPolicy,
    ) -> clf::servo::Episode {
        self.run_shifted(scene, start, cfg, policy, None)
    }

    pub fn run_shifted(
        &self,
        scene: &SceneSpec,
        start: JointAngles,
        cfg: &ServoConfig,
        policy: &mut dyn ServoPolicy,
        shift: Option<&TrialShift>,
    ) -> clf::servo::Episode {
        let setup = EpisodeSetup {
            model: &self.model,
            world: &self.world,
            camera: &self.camera,
            scene,
            start,
            appearance: Appearance::preset(Lighting::Day),
            config: cfg,
            shift,
        };
        run_episode(&setup, policy, &mut ()).unwrap()
    }
}

/// A scene of these (position, yaw in degrees) cubes, followed by `events` (TOML).
pub fn scene_of(cubes: &[([f64; 2], f64)], events: &str) -> SceneSpec {
    let mut text = String::new();
    for (p, yaw) in cubes {
        text += &format!(
            "[[cubes]]\nposition = [{}, {}]\nyaw_deg = {yaw}\n",
            p[0], p[1]
        );
    }
    text += events;
    SceneSpec::from_toml_str(&text, Path::new("test.toml")).unwrap()
}

/// A scene of these cubes and no events.
pub fn scene_with(cubes: &[Cube]) -> SceneSpec {
    let spec: Vec<([f64; 2], f64)> = cubes
        .iter()
        .map(|c| (c.position_xy, c.yaw.to_degrees()))
        .collect();
    scene_of(&spec, "")
}

/// The UR5's home pose.
pub fn home() -> JointAngles {
    JointAngles::from(clf::HOME_THETA)
}
