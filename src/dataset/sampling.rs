//! The paper's sampling of scenarios and end-effector poses (section IV-A).
//!
//! A dataset is a sequence of samples; sample i belongs to scenario s = i / poses_per_scene
//! and is the j = i mod poses_per_scene-th pose of it, targeting cube j mod (cubes in s).
//! Every random draw comes from a ChaCha8 stream seeded by (seed, view, s) or (seed, view,
//! i), so a sample's content depends only on the config, the seed and its index: byte-
//! identical whatever the number of threads or shards.

use std::f64::consts::{PI, TAU};

use nalgebra::{Rotation3, Translation3, Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::config::{DatasetConfig, PoseSampling};
use crate::clf::Cube;
use crate::render::ViewKind;
use crate::robot::{Chain, JointAngles, UrGeometry};
use crate::scene::Lighting;
use crate::se3::Pose;

/// One scenario: the cubes and the lighting preset.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub index: u64,
    pub cubes: Vec<Cube>,
    pub lighting: Lighting,
}

/// One sampled arm configuration.
#[derive(Debug, Clone, Copy)]
pub struct PoseDraw {
    pub tool_in_base: Pose,
    pub theta: JointAngles,
    /// The cube the pose was sampled around.
    pub target_cube: usize,
    /// Draws rejected (no IK solution within limits, or the arm too low) before this one.
    pub rejected: u32,
}

/// A deterministic RNG for a (seed, stream, index) triple.
pub fn stream_rng(seed: u64, stream: u64, index: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng.set_word_pos(u128::from(index) << 20);
    rng
}

const SCENE_STREAM: u64 = 1;
const POSE_STREAM: u64 = 2;
const LOOK_STREAM: u64 = 3;
const DISTRACTOR_STREAM: u64 = 4;
const SHIFT_STREAM: u64 = 5;
const VISIT_STREAM: u64 = 6;
const MOTION_STREAM: u64 = 7;
const DECOY_STREAM: u64 = 8;
const FAR_STREAM: u64 = 9;

/// The distractors of scene `s` ([`super::config::DatasetSection::max_distractors`]): a
/// count uniform in 0..=max and their placement, from the seed, the view and `s` alone, so
/// every pose of the scene sees the same ones.
pub fn scene_distractors(
    cfg: &DatasetConfig,
    view: ViewKind,
    s: u64,
    cubes: &[Cube],
) -> Vec<crate::scene::Distractor> {
    let max = cfg.dataset.max_distractors;
    if max == 0 {
        return Vec::new();
    }
    let mut rng = stream_rng(cfg.dataset.seed, DISTRACTOR_STREAM | view_tag(view), s);
    let n = rng.random_range(0..=max);
    let gap = cfg.dataset.distractor_hue_gap_deg;
    let colours = if gap > 0.0 {
        crate::scene::DistractorColours::Hues {
            min_gap_deg: gap,
            band_deg: cfg.dataset.distractor_hue_band_deg,
        }
    } else {
        crate::scene::DistractorColours::Palette
    };
    crate::scene::place_distractors_in(&cfg.world, cubes, n, colours, &mut rng)
}

fn view_tag(view: ViewKind) -> u64 {
    match view {
        ViewKind::Global => 0,
        ViewKind::Local => 1 << 32,
    }
}

/// The scenario of index `s` (cubes as in the paper, lighting uniform over the presets).
pub fn scenario(cfg: &DatasetConfig, view: ViewKind, s: u64) -> Scenario {
    let mut rng = stream_rng(cfg.dataset.seed, SCENE_STREAM | view_tag(view), s);
    let mut cubes = cfg.world.sample_cubes(&mut rng);
    let lighting = cfg.dataset.lighting[rng.random_range(0..cfg.dataset.lighting.len())];
    let d = &cfg.dataset;
    if cubes.len() >= 2 && d.close_pair_fraction > 0.0 && rng.random_bool(d.close_pair_fraction) {
        let depth = (d.close_pair_depth_deg > 0.0).then(|| {
            let spread = d.close_pair_depth_deg.to_radians();
            (cfg.camera.heading_deg.to_radians(), spread)
        });
        move_next_to_first(&cfg.world, &mut cubes, d.close_pair_radius, depth, &mut rng);
    }
    Scenario {
        index: s,
        cubes,
        lighting,
    }
}

/// Moves `cubes[1]` to a centre distance uniform in `radius` (m) from `cubes[0]`, in a
/// uniform direction or, with `depth` = (heading, spread) (rad), along the heading either way
/// turned by at most the spread, inside the workspace and overlapping no other cube; left
/// where it was if 100 draws find no such place.
pub fn move_next_to_first(
    world: &crate::scene::WorldConfig,
    cubes: &mut [Cube],
    radius: [f64; 2],
    depth: Option<(f64, f64)>,
    rng: &mut impl Rng,
) {
    let inside = |v: f64, r: [f64; 2]| (r[0]..=r[1]).contains(&v);
    for _ in 0..100 {
        let d = rng.random_range(radius[0]..=radius[1]);
        let a = match depth {
            None => rng.random_range(0.0..TAU),
            Some((heading, spread)) => {
                let away = if rng.random_bool(0.5) { 0.0 } else { PI };
                heading + away + rng.random_range(-spread..=spread)
            }
        };
        let c = Cube {
            position_xy: [
                cubes[0].position_xy[0] + d * a.cos(),
                cubes[0].position_xy[1] + d * a.sin(),
            ],
            ..cubes[1]
        };
        let free = cubes
            .iter()
            .enumerate()
            .all(|(k, o)| k == 1 || !crate::scene::cubes_overlap(&c, o));
        if free
            && inside(c.position_xy[0], world.workspace_x)
            && inside(c.position_xy[1], world.workspace_y)
        {
            cubes[1] = c;
            return;
        }
    }
}

/// The RNG of sample `i`'s appearance randomisation.
pub fn appearance_rng(cfg: &DatasetConfig, view: ViewKind, i: u64) -> ChaCha8Rng {
    stream_rng(cfg.dataset.seed, LOOK_STREAM | view_tag(view), i)
}

/// Sample `i`'s draw of `dataset.shift` (its own stream, so datasets without one are as
/// before), or `None` for the samples outside `dataset.shift_fraction`.
pub fn sample_shift(
    cfg: &DatasetConfig,
    spec: &crate::servo::ShiftSpec,
    view: ViewKind,
    i: u64,
) -> Option<crate::servo::TrialShift> {
    let fraction = cfg.dataset.shift_fraction;
    if fraction <= 0.0 {
        return None;
    }
    let mut rng = stream_rng(cfg.dataset.seed, SHIFT_STREAM | view_tag(view), i);
    // The arm's dynamics are not used by a still sample: any acceleration limit will do.
    rng.random_bool(fraction)
        .then(|| crate::servo::TrialShift::draw(spec, rng.random(), 0, 1.0))
}

/// Which of `n` visits sample `i` takes (its own stream, so datasets without visits are as
/// before), or `None` for the samples outside `dataset.visit_fraction`.
pub fn sample_visit(cfg: &DatasetConfig, view: ViewKind, i: u64, n: usize) -> Option<usize> {
    let fraction = cfg.dataset.visit_fraction;
    if fraction <= 0.0 || n == 0 {
        return None;
    }
    let mut rng = stream_rng(cfg.dataset.seed, VISIT_STREAM | view_tag(view), i);
    rng.random_bool(fraction).then(|| rng.random_range(0..n))
}

/// How long ago sample `i`'s arm is drawn (s, [`DatasetConfig`]'s `motion_s`; its own
/// stream, so datasets without it are as before), or `None` for the samples outside
/// `dataset.motion_fraction`.
pub fn sample_motion(cfg: &DatasetConfig, view: ViewKind, i: u64) -> Option<f64> {
    let fraction = cfg.dataset.motion_fraction;
    if fraction <= 0.0 {
        return None;
    }
    let mut rng = stream_rng(cfg.dataset.seed, MOTION_STREAM | view_tag(view), i);
    rng.random_bool(fraction)
        .then(|| rng.random_range(0.0..=cfg.dataset.motion_s))
}

/// The servo loop's command at θ on the exact cLf of value `value` and gradient `gradient`
/// (eq. 3), through the default servo config's speed limits and its stopping-distance limit
/// at Table II's 35 Hz (rad/s): the motion a late frame's arm lags behind.
pub fn loop_command(chain: &Chain, value: f64, gradient: &Vector6<f64>) -> Vector6<f64> {
    let servo = crate::servo::ServoConfig::default();
    let limits = chain.velocity_limits() * servo.control.velocity_scale;
    let command = crate::clf::velocity_command(value, gradient);
    let period = crate::servo::PAPER_PERIOD_S;
    crate::servo::limit_speed(&command, &limits, value, gradient, &servo, period)
}

/// A tool pose around `cube`: position uniform on the upper half-sphere of a radius drawn
/// from |N(0, σ)| (with probability `normal_fraction`) or U[0, r_max]; orientation
/// Rz(yaw) Ry(pitch) Rx(roll) · Rx(π) (straight down, tilted), each angle uniform within its
/// bound. With probability `goal_fraction` (no draw when 0) a pose near one of the cube's
/// grasp frames instead ([`draw_goal_pose`]).
pub fn draw_tool_pose(s: &PoseSampling, cube: &Cube, rng: &mut impl Rng) -> Pose {
    if s.goal_fraction > 0.0 && rng.random_bool(s.goal_fraction) {
        return draw_goal_pose(s, cube, rng);
    }
    let r = if rng.random_bool(s.normal_fraction) {
        Normal::new(0.0, s.sigma)
            .expect("σ > 0 validated")
            .sample(rng)
            .abs()
    } else {
        rng.random_range(0.0..=s.r_max)
    };
    let z: f64 = rng.random_range(0.0..=1.0);
    let phi: f64 = rng.random_range(0.0..TAU);
    let rho = (1.0 - z * z).max(0.0).sqrt();
    let dir = Vector3::new(rho * phi.cos(), rho * phi.sin(), z);
    let c = Vector3::from(cube.centre());
    let p = c + dir * r;
    Pose::from_parts(Translation3::from(p), tilted_down(s, rng))
}

/// Rz(yaw) Ry(pitch) Rx(roll) · Rx(π): straight down, tilted by angles each uniform within
/// the sampler's bound.
fn tilted_down(s: &PoseSampling, rng: &mut impl Rng) -> Rotation3<f64> {
    let mut uniform = |max_deg: f64| {
        let m = max_deg.to_radians();
        if m > 0.0 {
            rng.random_range(-m..=m)
        } else {
            0.0
        }
    };
    let roll = uniform(s.roll_max_deg);
    let pitch = uniform(s.pitch_max_deg);
    let yaw = uniform(s.yaw_max_deg);
    Rotation3::from_euler_angles(roll, pitch, yaw)
        * Rotation3::from_axis_angle(&Vector3::x_axis(), PI)
}

/// How far (rad) a far pose's direction from the cube turns from the base-to-cube direction.
const FAR_SPREAD: f64 = PI / 3.0;

/// A tool pose low and beyond `cube` as seen from the base (`far_fraction`): its centre a
/// horizontal distance uniform in `far_radius` (m) from the cube's, in the direction from the
/// base's z axis to the cube turned by at most 60° either way, at a height uniform in
/// `far_height` (m) above the table top (z = 0); tilted as [`draw_tool_pose`]'s poses.
pub fn draw_far_pose(s: &PoseSampling, cube: &Cube, rng: &mut impl Rng) -> Pose {
    let [x, y] = cube.position_xy;
    let a = y.atan2(x) + rng.random_range(-FAR_SPREAD..=FAR_SPREAD);
    let d = rng.random_range(s.far_radius[0]..=s.far_radius[1]);
    let z = rng.random_range(s.far_height[0]..=s.far_height[1]);
    let p = Vector3::new(x + d * a.cos(), y + d * a.sin(), z);
    Pose::from_parts(Translation3::from(p), tilted_down(s, rng))
}

/// Sample `i`'s RNG for a far pose ([`draw_far_pose`]; its own stream, so datasets without
/// them are as before), or `None` for the samples outside the view's `far_fraction`.
fn far_rng(cfg: &DatasetConfig, view: ViewKind, i: u64) -> Option<ChaCha8Rng> {
    let fraction = cfg.sampling(view).far_fraction;
    if fraction <= 0.0 {
        return None;
    }
    let mut rng = stream_rng(cfg.dataset.seed, FAR_STREAM | view_tag(view), i);
    rng.random_bool(fraction).then_some(rng)
}

/// A tool pose near one of `cube`'s four grasp frames G_k = Rz(yaw + kπ/2) Rx(π) (k uniform;
/// docs/architecture.md "Frames and conventions"): the tool at the cube's centre offset by N(0, σ) along x
/// and y and |N(0, σ)| up (σ = `goal_sigma`), turned off G_k by roll, pitch and yaw each
/// N(0, `goal_angle_deg`), roll and pitch clamped to their bounds so the gripper points down.
pub fn draw_goal_pose(s: &PoseSampling, cube: &Cube, rng: &mut impl Rng) -> Pose {
    let offset = Normal::new(0.0, s.goal_sigma).expect("σ > 0 validated");
    let p = Vector3::from(cube.centre())
        + Vector3::new(
            offset.sample(rng),
            offset.sample(rng),
            offset.sample(rng).abs(),
        );
    let angle = Normal::new(0.0, s.goal_angle_deg.to_radians()).expect("angle ≥ 0 validated");
    let mut tilt = |max_deg: f64| {
        let m = max_deg.to_radians();
        angle.sample(rng).clamp(-m, m)
    };
    let roll = tilt(s.roll_max_deg);
    let pitch = tilt(s.pitch_max_deg);
    let k = f64::from(rng.random_range(0..4u8));
    let yaw = cube.yaw + k * PI / 2.0 + angle.sample(rng);
    let r = Rotation3::from_euler_angles(roll, pitch, yaw)
        * Rotation3::from_axis_angle(&Vector3::x_axis(), PI);
    Pose::from_parts(Translation3::from(p), r)
}

/// With probability `dataset.distractor_pose_fraction` in a scene with distractors, one of
/// them (uniform) as a cube to draw sample `sample_index`'s pose around: its footprint's
/// centre and yaw, the scene's cube edge (so the cube's height). From a stream of its own:
/// datasets without the fraction draw as before.
pub fn distractor_centre(
    cfg: &DatasetConfig,
    view: ViewKind,
    scene: &Scenario,
    sample_index: u64,
) -> Option<Cube> {
    let fraction = cfg.dataset.distractor_pose_fraction;
    if fraction <= 0.0 {
        return None;
    }
    let distractors = scene_distractors(cfg, view, scene.index, &scene.cubes);
    if distractors.is_empty() {
        return None;
    }
    let mut rng = stream_rng(
        cfg.dataset.seed,
        DECOY_STREAM | view_tag(view),
        sample_index,
    );
    if !rng.random_bool(fraction) {
        return None;
    }
    let d = distractors[rng.random_range(0..distractors.len())];
    Some(Cube {
        position_xy: d.position_xy,
        yaw: d.yaw,
        ..scene.cubes[0]
    })
}

/// What sample poses are drawn around: the target cube, or, with probability
/// `dataset.between_fraction` when another cube lies within `close_pair_radius[1]` of it, a
/// cube-shaped point uniform on the segment from the target to its nearest such neighbour.
/// Draws nothing from `rng` when the fraction is 0 (the paper's datasets stay as they were).
pub fn between_centre(
    cfg: &DatasetConfig,
    scene: &Scenario,
    target: usize,
    rng: &mut impl Rng,
) -> Cube {
    let (d, a) = (&cfg.dataset, scene.cubes[target]);
    if d.between_fraction == 0.0 {
        return a;
    }
    let dist =
        |c: &Cube| (c.position_xy[0] - a.position_xy[0]).hypot(c.position_xy[1] - a.position_xy[1]);
    let neighbour = scene
        .cubes
        .iter()
        .enumerate()
        .filter(|&(k, c)| k != target && dist(c) <= d.close_pair_radius[1])
        .min_by(|x, y| dist(x.1).total_cmp(&dist(y.1)));
    match neighbour {
        Some((_, b)) if rng.random_bool(d.between_fraction) => {
            let t: f64 = rng.random_range(0.0..=1.0);
            let lerp = |k: usize| a.position_xy[k] + t * (b.position_xy[k] - a.position_xy[k]);
            Cube {
                position_xy: [lerp(0), lerp(1)],
                ..a
            }
        }
        _ => a,
    }
}

/// Whether θ keeps every joint frame origin at least `min_height` above the table top and the
/// tool above it.
pub fn arm_above_table(chain: &Chain, theta: &JointAngles, min_height: f64) -> bool {
    let f = chain.forward_kinematics(theta);
    f.joints_in_base[1..]
        .iter()
        .all(|x| x.translation.z >= min_height)
        && f.tool_in_base.translation.z > 0.0
}

/// Sample `j` of scenario `scene`: draws tool poses around the target cube (or, for the
/// view's `far_fraction` of the samples, beyond it: [`draw_far_pose`]) until one has an IK
/// solution within the joint limits with the arm above the table; θ is the solution nearest
/// the home pose. Gives up after 10 000 draws (`None`; the config is unusable).
pub fn draw_pose(
    cfg: &DatasetConfig,
    view: ViewKind,
    chain: &Chain,
    ur: &UrGeometry,
    scene: &Scenario,
    sample_index: u64,
    j: usize,
) -> Option<PoseDraw> {
    let target_cube = j % scene.cubes.len();
    let mut rng = stream_rng(cfg.dataset.seed, POSE_STREAM | view_tag(view), sample_index);
    let home = JointAngles::from(crate::HOME_THETA);
    let centre = between_centre(cfg, scene, target_cube, &mut rng);
    let centre = distractor_centre(cfg, view, scene, sample_index).unwrap_or(centre);
    let mut far = far_rng(cfg, view, sample_index);
    for rejected in 0..10_000u32 {
        let tool_in_base = match far.as_mut() {
            Some(far) => draw_far_pose(cfg.sampling(view), &centre, far),
            None => draw_tool_pose(cfg.sampling(view), &centre, &mut rng),
        };
        let Some(theta) = ur.solve_tool(&tool_in_base).nearest(&home) else {
            continue;
        };
        if !arm_above_table(chain, &theta, cfg.dataset.min_joint_height) {
            continue;
        }
        return Some(PoseDraw {
            tool_in_base,
            theta,
            target_cube,
            rejected,
        });
    }
    None
}
