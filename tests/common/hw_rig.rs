//! The rig of the hardware-path tests: the UR5 and the demo scene under a pinhole calibration,
//! a simulated camera that follows an arm, a fake CB3 controller with a UR client connected to
//! it, a robot that records what the loop asks of it, and the push-down policy the safety
//! filter is tested against.

use clf::estimator::Estimate;
use clf::hw::calib::Calibration;
use clf::hw::fake::{FakeController, Series};
use clf::hw::sim::{SimCamera, SimClock, SimRobot};
use clf::hw::ur::{UrOptions, UrRobot};
use clf::hw::{FrameSource, JointState, Robot};
use clf::render::{Appearance, Camera, CameraConfig, SceneRenderer, SimConfig};
use clf::robot::{JointAngles, RobotModel};
use clf::scene::{Lighting, SceneSpec, WorldConfig};
use clf::servo::{run_robot, Episode, Network, Observation, RobotRun, ServoConfig, ServoPolicy};
use nalgebra::{Rotation3, Translation3, Vector3, Vector6};

pub struct Rig {
    pub model: RobotModel,
    pub world: WorldConfig,
    pub calibration: Calibration,
    pub scene: SceneSpec,
}

impl Rig {
    pub fn new() -> Self {
        Rig {
            model: RobotModel::ur5(),
            world: WorldConfig::default(),
            calibration: Calibration::pinhole(Camera::from_config(&CameraConfig::default())),
            scene: super::demo_scene(),
        }
    }

    pub fn cubes(&self) -> Vec<clf::clf::Cube> {
        self.scene.cubes_with_edge(self.world.cube_edge)
    }

    pub fn camera(&self, theta: clf::hw::sim::ThetaSource) -> SimCamera {
        let r = SceneRenderer::new(self.model.clone(), SimConfig::default()).unwrap();
        SimCamera::new(
            r,
            self.cubes(),
            Appearance::preset(Lighting::Day),
            0.04,
            theta,
        )
    }

    pub fn run(
        &self,
        cfg: &ServoConfig,
        robot: &mut dyn Robot,
        frames: &mut dyn FrameSource,
        policy: &mut dyn ServoPolicy,
        dry_run: bool,
    ) -> clf::Result<Episode> {
        let cubes = self.cubes();
        let run = RobotRun {
            model: &self.model,
            world: &self.world,
            calibration: &self.calibration,
            config: cfg,
            cubes: &cubes,
            dry_run,
        };
        run_robot(&run, robot, frames, policy, &mut ())
    }
}

impl Rig {
    /// A fake CB3 controller at `start`, a UR client connected to it with the config's
    /// watchdog, and a simulated camera that follows the fake arm.
    pub fn fake_controller(
        &self,
        start: JointAngles,
        cfg: &ServoConfig,
    ) -> (std::sync::Arc<FakeController>, UrRobot, SimCamera) {
        let fake = std::sync::Arc::new(
            FakeController::start_on_free_loopback(Series::Cb3, start.into()).unwrap(),
        );
        let mut options = UrOptions::new(&fake.host().to_string());
        options.watchdog_hz = cfg.safety.watchdog_hz;
        let ur = UrRobot::connect(&options).unwrap();
        let f = fake.clone();
        let cam = self.camera(std::sync::Arc::new(move || JointAngles::from(f.state().q)));
        (fake, ur, cam)
    }
}

/// Records what the loop asks of the arm.
pub struct Recording<R> {
    pub inner: R,
    pub calls: Vec<&'static str>,
}

impl<R: Robot> Robot for Recording<R> {
    fn describe(&self) -> String {
        self.inner.describe()
    }
    fn read_state(&mut self) -> clf::Result<JointState> {
        self.inner.read_state()
    }
    fn command_velocity(&mut self, v: &Vector6<f64>) -> clf::Result<()> {
        self.calls.push("command");
        self.inner.command_velocity(v)
    }
    fn stop(&mut self) -> clf::Result<()> {
        self.calls.push("stop");
        self.inner.stop()
    }
    fn period_s(&self) -> f64 {
        self.inner.period_s()
    }
}

pub fn sim_rig_parts(rig: &Rig, start: JointAngles) -> (Recording<SimRobot>, SimCamera) {
    let sim = SimRobot::new(start, SimClock::Fixed(0.008));
    let cam = rig.camera(sim.theta_source());
    (
        Recording {
            inner: sim,
            calls: vec![],
        },
        cam,
    )
}

/// Pushes the tool straight down: V̂ = 1, ∂V̂ = J_z(θ)ᵀ, so eq. (3) commands θ̇ = −J_zᵀ.
pub struct PushDown(pub RobotModel);

impl ServoPolicy for PushDown {
    fn name(&self) -> &str {
        "push-down"
    }

    fn estimate(&mut self, _n: Network, o: &Observation) -> clf::Result<Estimate> {
        let gz: Vector6<f64> = self.0.chain.jacobian_base(o.theta).row(5).transpose();
        Ok(Estimate {
            value: 1.0,
            gradient: gz.into(),
        })
    }
}

/// A start with the tool 8 cm above the table over the demo cubes, pointing down.
pub fn low_start(model: &RobotModel) -> JointAngles {
    let ur = clf::robot::UrGeometry::from_chain(&model.chain).unwrap();
    let r = Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let pose = clf::se3::Pose::from_parts(Translation3::new(0.45, 0.1, 0.08), r);
    ur.solve_tool(&pose)
        .nearest(&JointAngles::from(clf::HOME_THETA))
        .unwrap()
}

/// The defaults but a 0.4 s step deadline under a 2 Hz watchdog: for tests about what the
/// loop does, on a CI machine whose two cores are shared (the deadline has its own test).
pub fn shared_machine_config() -> ServoConfig {
    let mut cfg = ServoConfig::default();
    cfg.safety.deadline_s = 0.4;
    cfg.safety.watchdog_hz = 2.0;
    cfg
}
