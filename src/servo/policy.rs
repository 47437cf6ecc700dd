//! Where the servo's (V̂, ∂V̂) come from: the trained networks looking at rendered views, or
//! the exact cLf of the true cube poses (the oracle), behind one trait.

use std::path::Path;
use std::time::{Duration, Instant};

use nalgebra::Vector6;

use super::fine::{staged_estimate, FineSpec, FineSwitch};
use super::hotswap::Network;
use super::world_view::Seen;
use crate::checkpoint::ValueTarget;
use crate::clf::{evaluate, grasp_goals, ClfParams, Cube};
use crate::estimator::{ClfEstimator, Estimate};
use crate::hw::calib::Calibration;
use crate::render::ViewKind;
use crate::render::{
    global_bands, global_view_of_frame, Appearance, GlobalViewSpec, RgbImage, SceneRenderer,
    SceneState, SimConfig, View, ViewConfig,
};
use crate::robot::{Chain, JointAngles, RobotModel};
use crate::{Error, Result};

/// What the policy may look at in one control step. The oracle reads the true cubes; a
/// network policy only the rendered camera image and θ.
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    /// Simulated time (s).
    pub t: f64,
    pub theta: &'a JointAngles,
    /// The cubes as they are now (true poses).
    pub cubes: &'a [Cube],
    pub appearance: &'a Appearance,
    /// Per-finger gripper opening (m).
    pub gripper_opening: f64,
    /// A camera frame (hardware, replay): the network's views are cut from it instead of
    /// rendered.
    pub frame: Option<&'a RgbImage>,
    /// What the simulated camera shows when it differs from θ and the cubes (latency,
    /// encoder offsets, motion blur, distractors: `--shift`); `None`: θ and the cubes.
    pub seen: Option<&'a Seen>,
}

/// Time spent per network in a policy (render and inference), for the rate breakdown.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PolicyTiming {
    pub render: Duration,
    pub infer: Duration,
    pub calls: usize,
}

/// A source of cLf estimates for the servo.
pub trait ServoPolicy {
    /// A short name for reports (`oracle`, `network`).
    fn name(&self) -> &str;
    /// V̂ and ∂V̂ (rad⁻¹) at the observation, from the given network's view.
    fn estimate(&mut self, network: Network, obs: &Observation) -> Result<Estimate>;
    /// Accumulated timings of the two networks (global, local), if the policy measures them.
    fn timing(&self) -> Option<[PolicyTiming; 2]> {
        None
    }
    /// Forgets the timings so far (after a warm-up).
    fn reset_timing(&mut self) {}
    /// The hot swap handed control to `to` (and, with `Global`, an episode starts): a policy
    /// with stages of its own below the swap starts them afresh.
    fn on_switch(&mut self, _to: Network) {}
    /// `true` while a fine local stage gives the local estimate ([`super::fine`]).
    fn fine_active(&self) -> bool {
        false
    }
}

/// One untimed estimate of each network at `obs`, before the clock starts: libtorch
/// initialises lazily and a first inference takes ~10× a normal one, which would be one late
/// step in simulation and a missed deadline on hardware. A non-finite output or a scene
/// without goals is left for the loop to report; the policy's timings start afresh.
pub(super) fn warm_up_at(policy: &mut dyn ServoPolicy, obs: &Observation) -> Result<()> {
    for n in [Network::Global, Network::Local] {
        match policy.estimate(n, obs) {
            Ok(_) | Err(Error::NonFinite { .. }) | Err(Error::NoGoals) => {}
            Err(e) => return Err(e),
        }
    }
    policy.reset_timing();
    policy.on_switch(Network::Global);
    Ok(())
}

/// The exact multi-goal cLf of the true cube poses (eqs. 2, 5): the upper bound of what a
/// learned cLf can do, and a test of the loop itself. Both "networks" are the same oracle.
pub struct OraclePolicy {
    pub chain: Chain,
    pub params: ClfParams,
    /// Each cube's four yaw-symmetric grasp frames (as the datasets' labels).
    pub symmetric: bool,
    /// Which value V̂ reports: V_η (what the default networks learn) or V.
    pub value: ValueTarget,
}

impl OraclePolicy {
    /// The UR5 with η = 20, symmetric goals and V̂ = V_η (the datasets' defaults).
    pub fn ur5() -> Self {
        OraclePolicy {
            chain: RobotModel::ur5().chain,
            params: ClfParams::default(),
            symmetric: true,
            value: ValueTarget::VEta,
        }
    }
}

impl ServoPolicy for OraclePolicy {
    fn name(&self) -> &str {
        "oracle"
    }

    fn estimate(&mut self, _network: Network, obs: &Observation) -> Result<Estimate> {
        let goals = grasp_goals(obs.cubes, self.symmetric);
        let e = evaluate(&self.chain, obs.theta, &goals, &self.params).ok_or(Error::NoGoals)?;
        let value = match self.value {
            ValueTarget::VEta | ValueTarget::SqrtVEta => e.value_weighted,
            ValueTarget::V => e.value,
        };
        Ok(Estimate {
            value,
            gradient: e.gradient.into(),
        })
    }
}

/// Gives `sim` the global view the checkpoint at `path` was trained on (`spec`; `None`: the
/// paper's whole frame). `bound`: the sim config came from a file, which must then ask for
/// that view or leave it at the default.
fn set_global_view(
    sim: &mut SimConfig,
    spec: Option<GlobalViewSpec>,
    bound: bool,
    path: &Path,
) -> Result<()> {
    let asked = GlobalViewSpec::of(&sim.views, &sim.world);
    let framing =
        |s: Option<GlobalViewSpec>| s.map(|s| (s.global, s.global_bands, s.global_margin));
    if bound && asked.is_some() && framing(asked) != framing(spec) {
        return Err(Error::InvalidFile {
            path: path.to_path_buf(),
            field: "global_view".into(),
            message: format!(
                "the checkpoint was trained on the global view {:?}; the sim config asks for {:?}",
                framing(spec),
                framing(asked)
            ),
        });
    }
    match spec {
        Some(s) => s.apply(sim, path),
        None => {
            let paper = ViewConfig::default();
            sim.views.global = paper.global;
            sim.views.global_bands = paper.global_bands;
            Ok(())
        }
    }
}

/// Loads one checkpoint trained on `want`'s views and makes its renderer at its input size.
/// Errors when the checkpoint is missing, was trained on the other view, or, when `bound`,
/// at another size than `sim` asks for.
fn open_network(
    path: &Path,
    want: ViewKind,
    model: &RobotModel,
    sim: &SimConfig,
    bound: bool,
) -> Result<(ClfEstimator, SceneRenderer)> {
    if !path.exists() {
        return Err(Error::io(
            path,
            std::io::Error::new(std::io::ErrorKind::NotFound, "checkpoint not found"),
        ));
    }
    // The metadata first: a wrong view or size is refused before the network loads.
    let meta = crate::checkpoint::CheckpointMeta::for_weights(path)?;
    if meta.view != want {
        return Err(Error::InvalidFile {
                path: path.to_path_buf(),
                field: "view".into(),
                message: format!(
                    "checkpoint was trained on {} views; --{want} takes a network trained on {want} views",
                    format!("{:?}", meta.view).to_lowercase(),
                    want = format!("{want:?}").to_lowercase()
                ),
            });
    }
    let asked = sim.views.size_of(want);
    if bound && asked != meta.input_size {
        let key = match (want, sim.views.global_size) {
            (ViewKind::Global, Some(_)) => "views.global_size",
            _ => "views.size",
        };
        return Err(Error::InvalidFile {
            path: path.to_path_buf(),
            field: "input_size".into(),
            message: format!(
                "checkpoint was trained on {0} x {0} images but the sim config's {key} is {asked}",
                meta.input_size
            ),
        });
    }
    let policy = ClfEstimator::load(path)?;
    // This renderer draws only `want`'s view, at the checkpoint's size.
    let mut cfg = sim.clone();
    cfg.views.size = policy.input_size;
    cfg.views.global_size = None;
    if want == ViewKind::Global {
        set_global_view(&mut cfg, policy.global_view, bound, path)?;
    }
    // The loop draws the same scene step after step: the arm over the kept static layer.
    let renderer = SceneRenderer::new(model.clone(), cfg)?.keep_static_layers();
    Ok((policy, renderer))
}

/// Renders averaged over an exposure for motion blur (`--shift blur`).
const BLUR_SAMPLES: usize = 4;

/// The trained global and local networks, each fed its view rendered for the current θ.
pub struct NetworkPolicy {
    global: (ClfEstimator, SceneRenderer),
    local: (ClfEstimator, SceneRenderer),
    /// The fine local stage and its switch ([`super::fine`]), if given.
    fine: Option<((ClfEstimator, SceneRenderer), FineSwitch)>,
    timing: [PolicyTiming; 2],
    /// The calibrated camera of frames given in the observation.
    frame_camera: Option<Calibration>,
}

impl NetworkPolicy {
    /// Loads the two checkpoints and makes a renderer for each at its input size. Errors when
    /// a checkpoint is missing or was trained on the other view, and, when `bound` (the sim
    /// config came from a file), when it was trained at another image size than the one
    /// `sim` asks for its view (`views.global_size` or `views.size` for the global network,
    /// `views.size` for the local one).
    pub fn load(
        global: &Path,
        local: &Path,
        model: &RobotModel,
        sim: &SimConfig,
        bound: bool,
    ) -> Result<Self> {
        Ok(NetworkPolicy {
            global: open_network(global, ViewKind::Global, model, sim, bound)?,
            local: open_network(local, ViewKind::Local, model, sim, bound)?,
            fine: None,
            timing: [PolicyTiming::default(); 2],
            frame_camera: None,
        })
    }

    /// Two already-loaded networks (benchmarks, tests).
    pub fn from_parts(
        global: (ClfEstimator, SceneRenderer),
        local: (ClfEstimator, SceneRenderer),
    ) -> Self {
        NetworkPolicy {
            global,
            local,
            fine: None,
            timing: [PolicyTiming::default(); 2],
            frame_camera: None,
        }
    }

    /// Two untrained networks of one architecture at `size` px, each with its renderer, the
    /// centre crop of a trained checkpoint set: for benchmarks and tests of everything
    /// around the weights.
    pub fn untrained(
        model: &RobotModel,
        net: &crate::net::ModelConfig,
        size: usize,
        device: tch::Device,
    ) -> Result<Self> {
        let mut sim = SimConfig::default();
        sim.views.size = size;
        Self::untrained_in(model, net, &sim, device)
    }

    /// [`NetworkPolicy::untrained`] with the views (size, global framing) of `sim`.
    pub fn untrained_in(
        model: &RobotModel,
        net: &crate::net::ModelConfig,
        sim: &SimConfig,
        device: tch::Device,
    ) -> Result<Self> {
        let part = |view: ViewKind| -> Result<(ClfEstimator, SceneRenderer)> {
            let n = sim.views.size_of(view);
            let mut policy = ClfEstimator::untrained(net, n, device);
            policy.set_center_crop(Some(180.0 / 224.0));
            let mut cfg = sim.clone();
            (cfg.views.size, cfg.views.global_size) = (n, None);
            let renderer = SceneRenderer::new(model.clone(), cfg)?.keep_static_layers();
            Ok((policy, renderer))
        };
        Ok(Self::from_parts(
            part(ViewKind::Global)?,
            part(ViewKind::Local)?,
        ))
    }

    /// Adds the fine local stage of `spec` ([`super::fine`]): its network, with a renderer
    /// whose local crop is the spec's, takes the local estimate below ζ_f.
    pub fn with_fine(
        mut self,
        spec: &FineSpec,
        model: &RobotModel,
        sim: &SimConfig,
        bound: bool,
    ) -> Result<Self> {
        let mut cfg = sim.clone();
        cfg.views.local_crop = spec.crop;
        let part = open_network(&spec.checkpoint, ViewKind::Local, model, &cfg, bound)?;
        self.fine = Some((part, FineSwitch::of(spec)));
        Ok(self)
    }

    /// Cut views from observed frames of this calibrated camera (instead of rendering).
    pub fn with_frame_camera(mut self, calibration: Calibration) -> Self {
        self.frame_camera = Some(calibration);
        self
    }

    /// One network's estimate at `obs` from its view (cut from the observation's frame, or
    /// rendered: only the part of the view the network reads, the same input to it), with
    /// the time spent rendering and inferring.
    fn estimate_of(
        &self,
        part: &(ClfEstimator, SceneRenderer),
        network: Network,
        obs: &Observation,
    ) -> Result<(Estimate, Duration, Duration)> {
        let (policy, renderer) = part;
        let view = match network {
            Network::Global => View::Global,
            Network::Local => View::Local,
        };
        let state = SceneState {
            theta: obs.seen.map_or(obs.theta, |s| &s.theta),
            cubes: obs.seen.map_or(obs.cubes, |s| &s.cubes),
            gripper_opening: obs.gripper_opening,
            appearance: obs.appearance,
            distractors: obs.seen.map_or(&[], |s| &s.distractors),
        };
        let t0 = Instant::now();
        let blur_from = obs.seen.and_then(|s| s.blur_from);
        let region = Some(policy.view_region());
        let image = match (obs.frame, blur_from) {
            (Some(frame), _) => self.view_of_frame(part, network, frame, obs.theta)?,
            (None, exposure) => {
                let exposure = exposure.as_ref().map(|from| (from, BLUR_SAMPLES));
                renderer
                    .render_view(&state, view, obs.theta, exposure, region)
                    .image
            }
        };
        let t1 = Instant::now();
        let estimate = policy.infer(&image, obs.theta).map_err(|e| match e {
            Error::NonFinite { .. } => Error::NonFinite {
                context: format!("{network:?} network output at t = {:.3} s", obs.t),
                field: "V̂ or ∂V̂".into(),
                value: f64::NAN,
            },
            e => e,
        })?;
        Ok((estimate, t1 - t0, t1.elapsed()))
    }

    /// The paper's views of a raw frame: global = the whole frame resized to N × N (or the
    /// bands of the workspace the network was trained on, placed through the calibrated
    /// camera: [`global_bands`]); local =
    /// the square around the tool point projected through the calibrated camera, of the
    /// simulation's `local_crop` side scaled by the focal-length ratio (the same field of
    /// view as in training), upscaled to N × N. With lens distortion in the calibration, both
    /// are sampled from the undistorted image (the networks were trained on pinhole images).
    pub fn views_of_frame(
        &self,
        network: Network,
        frame: &RgbImage,
        theta: &JointAngles,
    ) -> Result<RgbImage> {
        let part = match network {
            Network::Global => &self.global,
            Network::Local => &self.local,
        };
        self.view_of_frame(part, network, frame, theta)
    }

    /// [`NetworkPolicy::views_of_frame`] for one of the networks (`part`).
    fn view_of_frame(
        &self,
        (policy, renderer): &(ClfEstimator, SceneRenderer),
        network: Network,
        frame: &RgbImage,
        theta: &JointAngles,
    ) -> Result<RgbImage> {
        let n = policy.input_size;
        let cal = self
            .frame_camera
            .clone()
            .unwrap_or_else(|| Calibration::pinhole(renderer.camera));
        if (frame.width, frame.height) != (cal.camera.width, cal.camera.height) {
            return Err(Error::Camera {
                source_name: "frame".into(),
                message: format!(
                    "{} x {} frame, but the calibration is for {} x {}",
                    frame.width, frame.height, cal.camera.width, cal.camera.height
                ),
            });
        }
        let side = (renderer.config.views.local_crop as f64 * cal.camera.fy / renderer.camera.fy)
            .round()
            .max(8.0) as usize;
        let half = side as f64 / 2.0;
        let tool = renderer.model.chain.tool_in_base(theta);
        let tool = nalgebra::Point3::from(tool.translation.vector);
        // The global view's bands, placed through this camera (only the global view has them).
        let bands = || global_bands(&cal.camera, &renderer.config.world, &renderer.config.views);
        if cal.has_distortion() {
            // The networks were trained on pinhole images: sample the views from the
            // undistorted image, with the crop placed by the pinhole projection.
            return Ok(match network {
                Network::Global => RgbImage::stack_rows(
                    bands().iter().map(|b| {
                        let [u0, v0, w, h] = b.rect.map(|x| x as f64);
                        cal.undistorted_view(frame, [u0, v0, w, h], (n, b.rows[1] - b.rows[0]), 4)
                    }),
                    n,
                ),
                Network::Local => {
                    let uv = cal.camera.project(&tool).unwrap_or([0.0, 0.0]);
                    let (u0, v0) = ((uv[0] - half).round(), (uv[1] - half).round());
                    cal.undistorted_view(frame, [u0, v0, side as f64, side as f64], (n, n), 1)
                }
            });
        }
        Ok(match network {
            Network::Global => global_view_of_frame(frame, &bands(), n),
            Network::Local => {
                let uv = cal.project(&tool).unwrap_or([0.0, 0.0]);
                frame.crop_upscale(
                    (uv[0] - half).round() as i64,
                    (uv[1] - half).round() as i64,
                    side,
                    n,
                )
            }
        })
    }
}

impl ServoPolicy for NetworkPolicy {
    fn name(&self) -> &str {
        "network"
    }

    fn estimate(&mut self, network: Network, obs: &Observation) -> Result<Estimate> {
        let spent = std::cell::Cell::new((Duration::ZERO, Duration::ZERO, 0));
        let run = |part: &(ClfEstimator, SceneRenderer)| {
            let (e, render, infer) = self.estimate_of(part, network, obs)?;
            let (r, i, n) = spent.get();
            spent.set((r + render, i + infer, n + 1));
            Ok(e)
        };
        let estimate = match (network, &self.fine) {
            (Network::Global, _) => run(&self.global)?,
            (Network::Local, None) => run(&self.local)?,
            (Network::Local, Some((fine, switch))) => {
                let mut switch = *switch;
                let e = staged_estimate(&mut switch, || run(&self.local), || run(fine))?;
                self.fine.as_mut().expect("a fine stage").1 = switch;
                e
            }
        };
        let (render, infer, calls) = spent.get();
        let k = match network {
            Network::Global => 0,
            Network::Local => 1,
        };
        let timing = &mut self.timing[k];
        timing.render += render;
        timing.infer += infer;
        timing.calls += calls;
        Ok(estimate)
    }

    fn on_switch(&mut self, _to: Network) {
        if let Some((_, switch)) = &mut self.fine {
            switch.active = false;
        }
    }

    fn fine_active(&self) -> bool {
        self.fine.as_ref().is_some_and(|(_, s)| s.active)
    }

    fn timing(&self) -> Option<[PolicyTiming; 2]> {
        Some(self.timing)
    }

    fn reset_timing(&mut self) {
        self.timing = [PolicyTiming::default(); 2];
    }
}

/// θ̇ = −μ ∂V̂ with μ = min(1/V̂, 1) (eq. 3), for an estimate.
pub fn command(estimate: &Estimate) -> Vector6<f64> {
    crate::clf::velocity_command(estimate.value, &Vector6::from(estimate.gradient))
}
