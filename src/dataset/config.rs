//! Dataset configs (`configs/paper.toml`, `configs/cpu.toml`, `configs/tiny.toml`).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::clf::ClfParams;
use crate::render::ViewKind;
use crate::render::{CameraConfig, SimConfig, ViewConfig};
use crate::scene::{Lighting, WorldConfig};
use crate::{Error, Result};

/// End-effector pose sampling around a target cube (section IV-A).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSampling {
    /// σ (m) of the zero-mean normal whose absolute value gives half of the radii.
    pub sigma: f64,
    /// Upper bound (m) of the uniform distribution that gives the other half of the radii.
    pub r_max: f64,
    /// Fraction of radii drawn from |N(0, σ)| (the paper: one half).
    pub normal_fraction: f64,
    /// Bounds (degrees) of the uniform roll and pitch of the tool frame about the
    /// straight-down orientation; below 90° the gripper always points downward.
    pub roll_max_deg: f64,
    pub pitch_max_deg: f64,
    /// Bound (degrees) of the uniform yaw about the vertical.
    pub yaw_max_deg: f64,
    /// Fraction of the poses drawn instead close to one of the target's grasp frames
    /// ([`super::sampling::draw_goal_pose`]): offsets N(0, `goal_sigma`) on each axis (above
    /// the cube's centre), roll, pitch and yaw off the grasp N(0, `goal_angle_deg`). The
    /// paper's radii put 2 % of the local samples below V_η = 0.1, where the servo must stop
    /// on the cube. 0 (the paper): none; left out of the file (and of the config hash) when 0.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub goal_fraction: f64,
    #[serde(
        default = "default_goal_sigma",
        skip_serializing_if = "is_default_goal_sigma"
    )]
    pub goal_sigma: f64,
    #[serde(
        default = "default_goal_angle_deg",
        skip_serializing_if = "is_default_goal_angle_deg"
    )]
    pub goal_angle_deg: f64,
    /// Fraction of the poses drawn instead low and beyond the target as seen from the base
    /// ([`super::sampling::draw_far_pose`]): the tool `far_radius` (m) from the cube's centre
    /// across the table, within 60° of the direction from the base to the cube, `far_height`
    /// (m) above the table top, tilted as the other poses. Where the arm nears its reach with
    /// the tool near the table, which the half-spheres about a cube rarely draw (the global
    /// network's timeouts of probe 29ak). Drawn from a stream of its own; 0 (the paper; left
    /// out of the file and of the config hash, as are the two ranges at their defaults): none.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub far_fraction: f64,
    #[serde(
        default = "default_far_radius",
        skip_serializing_if = "is_default_far_radius"
    )]
    pub far_radius: [f64; 2],
    #[serde(
        default = "default_far_height",
        skip_serializing_if = "is_default_far_height"
    )]
    pub far_height: [f64; 2],
}

/// 10–30 cm: where the shipped global network stalls beyond a cube (probe 29ak).
pub fn default_far_radius() -> [f64; 2] {
    [0.10, 0.30]
}

fn is_default_far_radius(x: &[f64; 2]) -> bool {
    *x == default_far_radius()
}

/// 3–10 cm above the table top: the tool is 3.2–3.7 cm above it where those stalls end.
pub fn default_far_height() -> [f64; 2] {
    [0.03, 0.10]
}

fn is_default_far_height(x: &[f64; 2]) -> bool {
    *x == default_far_height()
}

/// 2 cm: the stalls and failed grasps of the learned servo lie 1–7 cm from the goal.
pub fn default_goal_sigma() -> f64 {
    0.02
}

fn is_default_goal_sigma(x: &f64) -> bool {
    *x == default_goal_sigma()
}

/// 10°: V_η ≈ 0.06 for a yaw error of 10° at η = 20.
pub fn default_goal_angle_deg() -> f64 {
    10.0
}

fn is_default_goal_angle_deg(x: &f64) -> bool {
    *x == default_goal_angle_deg()
}

/// What to generate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetSection {
    /// Samples of the global and of the local dataset.
    pub global_samples: usize,
    pub local_samples: usize,
    /// Samples per shard file.
    pub shard_size: usize,
    /// Poses per scenario (each targets the scenario's cubes in turn).
    pub poses_per_scene: usize,
    pub seed: u64,
    /// Lighting presets drawn uniformly per scene.
    pub lighting: Vec<Lighting>,
    /// Randomise the appearance per sample (light, colours, noise, camera jitter).
    pub randomize: bool,
    /// Gripper opening per finger while reaching (m).
    pub gripper_opening: f64,
    /// Minimum height (m) above the table top of every joint frame origin.
    pub min_joint_height: f64,
    /// Use each cube's four yaw-symmetric grasp frames in the labels.
    pub symmetric_goals: bool,
    /// Fraction of the scenes with two or more cubes whose second cube is moved next to the
    /// first, at a centre distance uniform in `close_pair_radius` (m): scenes where the local
    /// crop around one cube also holds another (0, the paper: cubes independent). Left out
    /// of the file (and of the config hash) when 0.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub close_pair_fraction: f64,
    /// Up to this many distractors per scene (objects that are not goals, placed as
    /// `clf eval --shift distractors=N` places them: [`crate::scene::place_distractors`]),
    /// a count uniform in 0..=max per scene; the labels do not change (a distractor is no
    /// goal). 0 (the paper; left out of the file and of the config hash): none. At most 8.
    #[serde(default, skip_serializing_if = "is_zero_count")]
    pub max_distractors: usize,
    /// A fraction of the samples (`shift_fraction`, drawn per sample) is drawn through the
    /// image side of `shift`, a `clf eval --shift` SPEC (`"realistic"`, `"key=value,…"`):
    /// the true camera off its calibration, the intrinsics and the lens, the sensor's gains,
    /// JPEG and extra noise, the light turned, each drawn per sample as `clf eval` draws it
    /// per trial, while the local crop is placed through the calibrated camera and the
    /// labels are the true ones. A still sample has no time: the timing, arm, encoder and
    /// cube-size families of the SPEC do not apply, and its distractors are
    /// `max_distractors`'. 0 (the paper; left out of the file and of the config hash): none.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub shift_fraction: f64,
    #[serde(default = "default_shift", skip_serializing_if = "is_default_shift")]
    pub shift: String,
    #[serde(
        default = "default_close_pair_radius",
        skip_serializing_if = "is_default_close_pair_radius"
    )]
    #[serde(with = "crate::io::exact")]
    pub close_pair_radius: [f64; 2],
    /// When > 0, a close pair's second cube lies along the camera's depth axis on the table
    /// (the optical axis's heading, toward or away from the camera, either way at even odds),
    /// turned from it by an angle uniform within ± this (degrees, at most 90): pairs where one
    /// cube is behind the other as the camera sees them, the scenes of the local network's
    /// stops short of the nearer cube (reports/cpu/reality-gap/probes/README.md, "Where the
    /// local network stops"). 0 (the default; left out of the file and of the config hash): a
    /// uniform direction.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub close_pair_depth_deg: f64,
    /// Fraction of the poses whose target cube has another cube within
    /// `close_pair_radius[1]` that are drawn around a point uniform on the segment between
    /// the two cubes instead of around the target ([`super::sampling::draw_pose`]): samples
    /// of the ridge of eq. 5's minimum over goals, where a second cube in the local crop
    /// misleads the network (0, the paper: around the target only). Left out of the file
    /// (and of the config hash) when 0.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub between_fraction: f64,
    /// Fraction of the poses of scenes with distractors (`max_distractors`) drawn around one
    /// of them (uniform) as if it were the target cube: its footprint's centre and yaw at the
    /// cube's height, through the view's pose sampling (goal poses included), so the tool is
    /// above an object that is no goal, about to grasp it ([`super::sampling::draw_pose`]).
    /// The labels are eq. (5) over the cubes, as always: samples that teach the local
    /// network a distractor under the tool is not a goal (the stops over a distractor in
    /// reports/cpu/reality-gap/analysis.md). Drawn from a stream of its own; 0 (the paper;
    /// left out of the file and of the config hash): none.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub distractor_pose_fraction: f64,
    /// When > 0, the distractors' colours are hard negatives
    /// ([`crate::scene::DistractorColours::Hues`]): at even odds a palette colour, else any
    /// hue at least this many degrees (at most 150) from the cubes' red. 0 (the default;
    /// left out of the file and of the config hash): the evaluation's palette only.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub distractor_hue_gap_deg: f64,
    /// When > 0 (with `distractor_hue_gap_deg` > 0), the drawn hues lie within the gap plus
    /// this many degrees of the cubes' red, on either side at even odds: the band where the
    /// networks take an object for a cube (at most 180° with the gap). 0 (the default; left
    /// out of the file and of the config hash): any hue beyond the gap.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub distractor_hue_band_deg: f64,
    /// A folder of servo episodes (each a folder with `scene.toml` and `trace.jsonl`, at any
    /// depth: what `clf servo --sim --out` and `clf eval --table2`'s `failures/` write) whose
    /// visited states become a fraction `visit_fraction` of the poses, each drawn uniformly
    /// from the visits, in the episode's scene, rendered with this config's appearance and
    /// labelled by eq. (5) ([`super::visits`]: on-policy data, as DAgger). "" (the paper;
    /// left out of the file and of the config hash, as are the two fields below at their
    /// defaults): none. The hash covers the visits themselves, not the folder's name.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub visits: String,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub visit_fraction: f64,
    /// A visit every `visit_every` steps of an episode under the view's network, and its
    /// last step (default 10: 0.29 s at 35 Hz).
    #[serde(
        default = "default_visit_every",
        skip_serializing_if = "is_default_visit_every"
    )]
    pub visit_every: usize,
    /// A fraction `motion_fraction` of the samples (drawn per sample) shows the arm as the
    /// servo loop sees it through a late frame and a lagging arm: drawn at θ − τθ̇, τ uniform
    /// in [0, `motion_s`] (s), θ̇ the loop's command at θ on the exact cLf (eq. 3, the speed
    /// limits and the stopping-distance limit of the default servo config at 35 Hz), while the
    /// local crop and the labels take θ, as `render_placed` draws a frame under
    /// `--shift latency_ms`. 0 (the paper; left out of the file and of the config hash, as is
    /// the fraction at 0): none.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub motion_s: f64,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub motion_fraction: f64,
}

fn default_visit_every() -> usize {
    10
}

fn is_default_visit_every(x: &usize) -> bool {
    *x == default_visit_every()
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

fn is_zero_count(x: &usize) -> bool {
    *x == 0
}

fn default_shift() -> String {
    "none".into()
}

fn is_default_shift(x: &String) -> bool {
    x == "none"
}

/// A second cube 6–16 cm from the first: never overlapping, always inside the 130 px crop.
pub fn default_close_pair_radius() -> [f64; 2] {
    [0.06, 0.16]
}

fn is_default_close_pair_radius(r: &[f64; 2]) -> bool {
    *r == default_close_pair_radius()
}

/// A whole dataset config.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetConfig {
    pub dataset: DatasetSection,
    pub global: PoseSampling,
    pub local: PoseSampling,
    #[serde(default)]
    pub clf: ClfSection,
    #[serde(default)]
    pub world: WorldConfig,
    #[serde(default)]
    pub camera: CameraConfig,
    #[serde(default)]
    pub views: ViewConfig,
}

/// cLf parameters of the labels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClfSection {
    pub eta: f64,
}

impl Default for ClfSection {
    fn default() -> Self {
        ClfSection {
            eta: ClfParams::DEFAULT_ETA,
        }
    }
}

impl DatasetConfig {
    /// The simulated set-up the dataset is drawn in: its world, camera and views.
    pub fn sim(&self) -> SimConfig {
        SimConfig {
            world: self.world.clone(),
            camera: self.camera.clone(),
            views: self.views.clone(),
        }
    }

    /// Reads and validates a config file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::from_toml_str(&text, path)
    }

    /// Reads a config with `KEY=VALUE` overrides applied first (`clf gen-dataset --set`, as
    /// [`crate::io::read_toml_with`]), then validates it.
    pub fn from_file_with(path: impl AsRef<Path>, overrides: &[String]) -> Result<Self> {
        let path = path.as_ref();
        let table = crate::io::read_toml_with(path, overrides)?;
        Self::from_toml_str(&table.to_string(), path)
    }

    /// Parses and validates config TOML; `path` names it in errors.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Self> {
        let cfg: DatasetConfig = crate::io::parse_toml(text, path)?;
        cfg.validate(path)?;
        Ok(cfg)
    }

    fn validate(&self, path: &Path) -> Result<()> {
        let eta = self.clf.eta;
        self.dataset
            .check()
            .and_then(|()| self.global.check("global"))
            .and_then(|()| self.local.check("local"))
            .and_then(|()| match eta.is_finite() && eta > 0.0 {
                true => Ok(()),
                false => Err(("clf.eta".into(), format!("{eta} must be positive"))),
            })
            .map_err(|(field, message)| Error::InvalidFile {
                path: path.to_path_buf(),
                field,
                message,
            })
    }

    /// Sample count of a view.
    pub fn samples(&self, view: ViewKind) -> usize {
        match view {
            ViewKind::Global => self.dataset.global_samples,
            ViewKind::Local => self.dataset.local_samples,
        }
    }

    /// Pose sampling of a view.
    pub fn sampling(&self, view: ViewKind) -> &PoseSampling {
        match view {
            ViewKind::Global => &self.global,
            ViewKind::Local => &self.local,
        }
    }

    /// The config as canonical JSON (what the manifest stores and the hash covers).
    pub fn canonical_json(&self) -> serde_json::Value {
        serde_json::to_value(self).expect("configs serialise")
    }
}

/// A field out of range and why.
type Invalid = (String, String);

/// `x` as a fraction in [0, 1], or the field `field` refused.
fn fraction(field: &str, x: f64) -> std::result::Result<(), Invalid> {
    if (0.0..=1.0).contains(&x) {
        Ok(())
    } else {
        Err((field.into(), format!("{x} is not in [0, 1]")))
    }
}

impl DatasetSection {
    /// Counts, fractions and distances in range.
    fn check(&self) -> std::result::Result<(), Invalid> {
        let d = self;
        if d.global_samples == 0 && d.local_samples == 0 {
            return Err((
                "dataset.global_samples".into(),
                "both sample counts are zero".into(),
            ));
        }
        if d.shard_size == 0 {
            return Err(("dataset.shard_size".into(), "must be at least 1".into()));
        }
        if d.poses_per_scene == 0 {
            return Err((
                "dataset.poses_per_scene".into(),
                "must be at least 1".into(),
            ));
        }
        if d.lighting.is_empty() {
            return Err(("dataset.lighting".into(), "name at least one preset".into()));
        }
        if !(0.0..=0.07).contains(&d.gripper_opening) {
            return Err((
                "dataset.gripper_opening".into(),
                format!("{} m is not in [0, 0.07]", d.gripper_opening),
            ));
        }
        d.check_distractors()?;
        fraction("dataset.shift_fraction", d.shift_fraction)?;
        let spec = crate::servo::ShiftSpec::parse(&d.shift, "dataset.shift").map_err(|e| {
            let message = match e {
                Error::InvalidArgument { field, message, .. } => format!("{field}: {message}"),
                e => e.to_string(),
            };
            ("dataset.shift".to_string(), message)
        })?;
        if d.shift_fraction > 0.0 && spec.is_none() {
            return Err((
                "dataset.shift".into(),
                format!(
                    "is \"{}\" while dataset.shift_fraction is {}: name the shift to draw \
                     (e.g. \"realistic\") or set the fraction to 0",
                    d.shift, d.shift_fraction
                ),
            ));
        }
        fraction("dataset.close_pair_fraction", d.close_pair_fraction)?;
        if !(0.0..=90.0).contains(&d.close_pair_depth_deg) {
            return Err((
                "dataset.close_pair_depth_deg".into(),
                format!("{} is outside [0, 90] degrees", d.close_pair_depth_deg),
            ));
        }
        fraction("dataset.between_fraction", d.between_fraction)?;
        d.check_added_states()?;
        let [r0, r1] = d.close_pair_radius;
        if !(r0 > 0.0 && r1 >= r0 && r1.is_finite()) {
            return Err((
                "dataset.close_pair_radius".into(),
                format!("[{r0}, {r1}] is not an interval of positive distances (m)"),
            ));
        }
        if !d.min_joint_height.is_finite() {
            return Err(("dataset.min_joint_height".into(), "must be finite".into()));
        }
        Ok(())
    }
}

impl DatasetSection {
    /// The distractors' count, pose fraction and hue gap in range and consistent.
    fn check_distractors(&self) -> std::result::Result<(), Invalid> {
        let d = self;
        if d.max_distractors > 8 {
            return Err((
                "dataset.max_distractors".into(),
                format!("{} is more than 8", d.max_distractors),
            ));
        }
        fraction(
            "dataset.distractor_pose_fraction",
            d.distractor_pose_fraction,
        )?;
        if d.distractor_pose_fraction > 0.0 && d.max_distractors == 0 {
            return Err((
                "dataset.distractor_pose_fraction".into(),
                format!(
                    "is {} while dataset.max_distractors is 0: there is no distractor to draw \
                         poses around (set max_distractors, e.g. 2, or the fraction to 0)",
                    d.distractor_pose_fraction
                ),
            ));
        }
        if !(0.0..=150.0).contains(&d.distractor_hue_gap_deg) {
            return Err((
                "dataset.distractor_hue_gap_deg".into(),
                format!("{} is outside [0, 150] degrees", d.distractor_hue_gap_deg),
            ));
        }
        if d.distractor_hue_gap_deg > 0.0 && d.max_distractors == 0 {
            return Err((
                "dataset.distractor_hue_gap_deg".into(),
                format!(
                    "is {} while dataset.max_distractors is 0: there is no distractor to \
                         colour (set max_distractors, e.g. 2, or the gap to 0)",
                    d.distractor_hue_gap_deg
                ),
            ));
        }
        let band = d.distractor_hue_band_deg;
        if band < 0.0 || (band > 0.0 && d.distractor_hue_gap_deg + band > 180.0) || band.is_nan() {
            return Err((
                "dataset.distractor_hue_band_deg".into(),
                format!(
                    "{band} is outside [0, {}] degrees (180 less dataset.distractor_hue_gap_deg)",
                    180.0 - d.distractor_hue_gap_deg
                ),
            ));
        }
        if band > 0.0 && d.distractor_hue_gap_deg == 0.0 {
            return Err((
                "dataset.distractor_hue_band_deg".into(),
                format!(
                    "is {band} while dataset.distractor_hue_gap_deg is 0: the band lies beyond \
                         the gap (set the gap, e.g. 30, or the band to 0)"
                ),
            ));
        }
        Ok(())
    }

    /// The visited states' and the late frames' settings in range ([`Self::check`]'s tail).
    fn check_added_states(&self) -> std::result::Result<(), Invalid> {
        let d = self;
        fraction("dataset.visit_fraction", d.visit_fraction)?;
        if d.visit_fraction > 0.0 && d.visits.is_empty() {
            return Err((
                "dataset.visits".into(),
                format!(
                    "is empty while dataset.visit_fraction is {}: name a folder of servo \
                     episodes or set the fraction to 0",
                    d.visit_fraction
                ),
            ));
        }
        if d.visit_every == 0 {
            return Err(("dataset.visit_every".into(), "must be at least 1".into()));
        }
        fraction("dataset.motion_fraction", d.motion_fraction)?;
        if !(0.0..=0.5).contains(&d.motion_s) {
            return Err((
                "dataset.motion_s".into(),
                format!("{} s is not in [0, 0.5]", d.motion_s),
            ));
        }
        if d.motion_fraction > 0.0 && d.motion_s == 0.0 {
            return Err((
                "dataset.motion_s".into(),
                format!(
                    "is 0 while dataset.motion_fraction is {}: give the frame's largest age \
                     (e.g. 0.09 s) or set the fraction to 0",
                    d.motion_fraction
                ),
            ));
        }
        Ok(())
    }
}

impl PoseSampling {
    /// Spreads, fractions and angles in range; `name` is the section (`global`, `local`).
    fn check(&self, name: &str) -> std::result::Result<(), Invalid> {
        let s = self;
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !pos(s.sigma) {
            return Err((
                format!("{name}.sigma"),
                format!("{} m must be positive", s.sigma),
            ));
        }
        if !pos(s.r_max) {
            return Err((
                format!("{name}.r_max"),
                format!("{} m must be positive", s.r_max),
            ));
        }
        fraction(&format!("{name}.normal_fraction"), s.normal_fraction)?;
        for (f, v) in [
            ("roll_max_deg", s.roll_max_deg),
            ("pitch_max_deg", s.pitch_max_deg),
        ] {
            if !(0.0..90.0).contains(&v) {
                return Err((
                    format!("{name}.{f}"),
                    format!("{v}° is not in [0, 90): the gripper must point downward"),
                ));
            }
        }
        fraction(&format!("{name}.goal_fraction"), s.goal_fraction)?;
        if !pos(s.goal_sigma) {
            return Err((
                format!("{name}.goal_sigma"),
                format!("{} m must be positive", s.goal_sigma),
            ));
        }
        if !(s.goal_angle_deg.is_finite() && s.goal_angle_deg >= 0.0) {
            return Err((
                format!("{name}.goal_angle_deg"),
                format!("{}° must be a finite angle, 0 or more", s.goal_angle_deg),
            ));
        }
        if !(0.0..=180.0).contains(&s.yaw_max_deg) {
            return Err((
                format!("{name}.yaw_max_deg"),
                format!("{}° is not in [0, 180]", s.yaw_max_deg),
            ));
        }
        fraction(&format!("{name}.far_fraction"), s.far_fraction)?;
        for (f, [lo, hi]) in [("far_radius", s.far_radius), ("far_height", s.far_height)] {
            if !(lo > 0.0 && hi >= lo && hi <= 1.0) {
                return Err((
                    format!("{name}.{f}"),
                    format!("[{lo}, {hi}] is not an interval of distances in (0, 1] m"),
                ));
            }
        }
        Ok(())
    }
}
