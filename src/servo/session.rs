//! `clf servo --sim`: everything between the command line and [`run_episode`] — loading the
//! policy, the scene (file or seed) and the start pose, the live terminal line, and the
//! outputs.

use std::path::PathBuf;

use nalgebra::{Rotation3, Translation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::config::ServoConfig;
use super::episode::{run_episode, EpisodeSetup};
use super::output::{write_episode, OutputFiles};
use super::policy::{NetworkPolicy, OraclePolicy, ServoPolicy};
use super::record::{Episode, Observer, TraceRow};
use super::shift::{ShiftSpec, TrialShift};
use crate::render::{Appearance, SceneRenderer, SimConfig};
use crate::robot::{JointAngles, RobotModel, UrGeometry};
use crate::scene::Lighting;
use crate::se3::Pose;
use crate::{Error, Result};

/// Which policy drives the arm.
#[derive(Debug, Clone)]
pub enum PolicyChoice {
    Oracle,
    /// The two networks of section III-D, and the fine local stage below the local one
    /// ([`super::fine`]) if given.
    Network {
        global: PathBuf,
        local: PathBuf,
        fine: Option<super::fine::FineSpec>,
    },
}

/// Where the scene comes from.
#[derive(Debug, Clone)]
pub enum SceneChoice {
    File(PathBuf),
    /// A random scene as in the paper's trials (1–3 cubes), from this seed.
    Seed(u64),
    /// No scene: on hardware with the networks, where the cubes are only seen.
    Unknown,
}

/// Everything `clf servo --sim` needs.
#[derive(Debug, Clone)]
pub struct ServoOptions {
    pub policy: PolicyChoice,
    pub scene: SceneChoice,
    /// Start from a random pose above the workspace (seeded by `seed`) instead of the
    /// scene's `start_theta` / home.
    pub random_start: bool,
    /// Lighting override (default: the scene's; random scenes draw day or night).
    pub lighting: Option<Lighting>,
    /// Seed of the camera noise, of random scenes and random starts.
    pub seed: u64,
    pub config: ServoConfig,
    pub sim: SimConfig,
    /// `true` when `sim` came from a file: its `views.size` must then match the checkpoints;
    /// otherwise the views follow the checkpoints' input sizes.
    pub sim_views_binding: bool,
    /// The world against the one the networks were trained in (`--shift`).
    pub shift: ShiftSpec,
    /// Which draw of `shift`: (seed, trial index) of [`TrialShift::draw`]; `(seed, 0)` for a
    /// run of its own, Table II's (its seed, the trial) to replay one of its trials.
    pub shift_draw: (u64, usize),
    pub out: PathBuf,
    pub animate: bool,
    /// Show the live terminal line.
    pub progress: bool,
}

/// Runs one episode and writes its outputs (plus scene.toml, the scene it ran on).
pub fn run_servo(opts: &ServoOptions) -> Result<(Episode, OutputFiles)> {
    let model = RobotModel::ur5();
    let renderer = SceneRenderer::new(model.clone(), opts.sim.clone())?;
    let world = &opts.sim.world;
    let mut scene = match &opts.scene {
        SceneChoice::File(p) => world.load_scene(p)?,
        SceneChoice::Seed(s) => {
            let mut rng = ChaCha8Rng::seed_from_u64(*s);
            let lighting = if rng.random_bool(0.5) {
                Lighting::Day
            } else {
                Lighting::Night
            };
            world.sample_scene(&mut rng, lighting)
        }
        SceneChoice::Unknown => {
            return Err(Error::InvalidArgument {
                flag: "--scene".into(),
                field: "scene".into(),
                message: "a simulated episode needs a scene: --scene FILE or --seed N".into(),
            })
        }
    };
    if let Some(l) = opts.lighting {
        scene.lighting = Some(l);
    }
    let start = if opts.random_start {
        random_start(
            &model,
            &mut ChaCha8Rng::seed_from_u64(opts.seed ^ 0x5eed_57a7),
        )?
    } else {
        let s = scene
            .start_theta()
            .unwrap_or_else(|| JointAngles::from(crate::HOME_THETA));
        model.chain.check_limits(&s)?;
        s
    };
    scene.start_theta = Some(start.into());
    let mut policy: Box<dyn ServoPolicy> = match &opts.policy {
        PolicyChoice::Oracle => Box::new(OraclePolicy::ur5()),
        PolicyChoice::Network {
            global,
            local,
            fine,
        } => {
            let bound = opts.sim_views_binding;
            let policy = NetworkPolicy::load(global, local, &model, &opts.sim, bound)?;
            Box::new(match fine {
                Some(spec) => policy.with_fine(spec, &model, &opts.sim, bound)?,
                None => policy,
            })
        }
    };
    let appearance = Appearance::preset_seeded(scene.lighting.unwrap_or_default(), opts.seed);
    let shift = (!opts.shift.is_none()).then(|| {
        TrialShift::draw(
            &opts.shift,
            opts.shift_draw.0,
            opts.shift_draw.1,
            opts.config.safety.max_acceleration,
        )
    });
    let setup = EpisodeSetup {
        model: &model,
        world,
        camera: &renderer.camera,
        scene: &scene,
        start,
        appearance,
        config: &opts.config,
        shift: shift.as_ref(),
    };
    let mut live = LiveLine::new(opts.progress, opts.config.control.timeout_s);
    let episode = run_episode(&setup, policy.as_mut(), &mut live)?;
    live.finish();
    std::fs::create_dir_all(&opts.out).map_err(|e| Error::io(&opts.out, e))?;
    crate::io::write_atomic(
        &opts.out.join("scene.toml"),
        scene.to_toml_string().as_bytes(),
    )?;
    let files = write_episode(
        &opts.out,
        &episode,
        &scene,
        &renderer,
        &appearance,
        &opts.config,
        opts.animate,
    )?;
    Ok((episode, files))
}

/// Where random starts are drawn (`clf servo --random-start`, `clf eval --table2 --starts`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StartDistribution {
    /// The paper's trials: the tool 20–45 cm above the table over the workspace's middle
    /// (x 0.30–0.60 m, y ±0.35 m).
    #[default]
    Paper,
    /// Low starts: the tool 5–15 cm above the table anywhere over the cubes' workspace
    /// (`world.workspace_x`, `workspace_y`), where a descent of the cLf can go down faster
    /// than sideways: what the safety filter is for.
    Low,
}

/// A random start of the paper's distribution ([`StartDistribution::Paper`]).
pub fn random_start(model: &RobotModel, rng: &mut impl Rng) -> Result<JointAngles> {
    random_start_in(
        model,
        &crate::scene::WorldConfig::default(),
        StartDistribution::Paper,
        rng,
    )
}

/// A random start: the tool in the distribution's box, pointing down within 15° with a
/// random yaw, solved by IK (nearest the home pose, inside the joint limits, every joint
/// frame at least 5 cm above the table).
pub fn random_start_in(
    model: &RobotModel,
    world: &crate::scene::WorldConfig,
    starts: StartDistribution,
    rng: &mut impl Rng,
) -> Result<JointAngles> {
    let ur = UrGeometry::from_chain(&model.chain)?;
    let home = JointAngles::from(crate::HOME_THETA);
    let (x, y, z) = match starts {
        StartDistribution::Paper => ([0.30, 0.60], [-0.35, 0.35], [0.20, 0.45]),
        StartDistribution::Low => (world.workspace_x, world.workspace_y, [0.05, 0.15]),
    };
    for _ in 0..10_000 {
        let p = Translation3::new(
            rng.random_range(x[0]..=x[1]),
            rng.random_range(y[0]..=y[1]),
            rng.random_range(z[0]..=z[1]),
        );
        let tilt = |rng: &mut dyn rand::RngCore| rng.random_range(-15f64..=15.0).to_radians();
        let r = Rotation3::from_axis_angle(&Vector3::z_axis(), rng.random_range(-1.6..=1.6))
            * Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI + tilt(rng))
            * Rotation3::from_axis_angle(&Vector3::y_axis(), tilt(rng));
        let Some(theta) = ur.solve_tool(&Pose::from_parts(p, r)).nearest(&home) else {
            continue;
        };
        if model.chain.within_limits(&theta)
            && crate::dataset::arm_above_table(&model.chain, &theta, 0.05)
        {
            return Ok(theta);
        }
    }
    Err(Error::InvalidSetting {
        what: "random start".into(),
        field: "pose".into(),
        message: "no reachable start pose in 10 000 draws".into(),
    })
}

/// The live terminal line: a bar over simulated time with t, V̂, the active network and the
/// achieved rate; notes (switches, events, "no progress") printed above it.
pub(super) struct LiveLine {
    bar: indicatif::ProgressBar,
    steps: usize,
}

impl LiveLine {
    pub(super) fn new(show: bool, timeout_s: f64) -> Self {
        let bar = if show {
            indicatif::ProgressBar::new((timeout_s * 1000.0) as u64)
        } else {
            indicatif::ProgressBar::hidden()
        };
        bar.set_style(
            indicatif::ProgressStyle::with_template("servo [{elapsed_precise}] {wide_bar} {msg}")
                .expect("template"),
        );
        LiveLine { bar, steps: 0 }
    }

    pub(super) fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

impl Observer for LiveLine {
    fn step(&mut self, row: &TraceRow) {
        self.steps += 1;
        self.bar.set_position((row.t * 1000.0) as u64);
        let hz = self.steps as f64 / row.wall_s.max(1e-9);
        self.bar.set_message(format!(
            "t {:6.2} s  V̂ {:8.4}  V {:8.4}  {:?}  {hz:5.0} Hz",
            row.t, row.value_hat, row.value_true, row.network
        ));
    }

    fn note(&mut self, t: f64, message: &str) {
        self.bar.println(format!("[t {t:6.2} s] {message}"));
    }
}
