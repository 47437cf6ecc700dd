//! `clf thresholds`: ζ, ρ and the convergence value of a trained network pair, measured on
//! validation episodes ([`crate::servo::Thresholds`] holds the result and the evidence).
//!
//! The episodes are Table II's kind of trial (1–3 cubes, random starts above the workspace,
//! day and night alternating) from a seed that is not Table II's. Along the exact-cLf
//! descent from each start, until 1.5 s after it reaches the goal (the path a good policy
//! takes, through the region where the hot swap and the convergence test act), both networks are queried on their rendered views, and
//! each state is labelled with the true V_η and whether the goal cube lies wholly inside the
//! local crop. Then:
//! - ζ lies halfway between the global network's V̂ at the goal (q95; the swap must fire) and
//!   its V̂ while the cube is outside the local crop (q05; the local network must see the cube);
//! - ρ = max(q95 of the local V̂ after a hand-over with the cube in the crop − ζ, 0.02), so the
//!   local network keeps control while it sees the cube;
//! - the convergence value is the q95 of the local V̂ at the goal: a bound it actually reaches.
//!
//! Then the same episodes run in closed loop under the networks with these ζ and ρ and no
//! convergence test, for `rest_s` seconds; an episode whose last `REST_WINDOW_S` lie under the
//! local network at the goal (true V_η < `goal_band` throughout) is "at rest", and there the
//! settle test's statistic is measured: how far the tool strays from where it is over the
//! trailing `settle_s` window (the learned ∂V̂ does not vanish exactly at the goal, so the
//! arm creeps around it). `settle_mm` / `settle_deg` are the q95 of that excursion (never
//! below the servo config's values): the arm at rest at the goal counts as settled. The local
//! V̂ there is measured too: where the closed loop comes to rest, the learned ∂V̂ vanishes,
//! not necessarily V̂, so the convergence value is the larger of the two q95s (at the goal
//! along the descents, at rest in closed loop) — a bound the local network reaches where it
//! actually stops. Last, the rest rule (`termination.rest_converge_s`): in the rest episodes
//! whose arm reaches the goal under the local network, the monitor's "no progress" time from
//! the hand-over to that arrival is measured; its q95 (never below two monitor windows) is
//! how long the local network may stall on its way to a goal it then reaches, so an episode
//! stalled longer than that has come to rest and converges there.

use std::path::PathBuf;

use crate::checkpoint::CheckpointMeta;
use crate::clf::{descend, grasp_goals, ClfParams, Cube, DescentOptions};
use crate::render::{Appearance, SceneRenderer, SimConfig};
use crate::robot::{JointAngles, RobotModel};
use crate::scene::{Lighting, SceneSpec};
use crate::se3::Pose;
use crate::servo::{
    file_sha256, run_episode, tool_excursion, CheckpointRef, EpisodeSetup, FineSpec,
    GripperGeometry, Network, NetworkPolicy, Observation, Period, Quantiles, RestMotion,
    ServoConfig, ServoPolicy, ThresholdEvidence, Thresholds, TraceRow, THRESHOLDS_FORMAT,
};
use crate::{Error, Result};

use super::table2::{progress_bar, trial_setup, TrialSpec};

/// Table II's seed: never used for calibration.
pub const TABLE2_SEED: u64 = 2019;

/// What to calibrate on.
#[derive(Debug, Clone)]
pub struct CalibrateOptions {
    pub global: PathBuf,
    pub local: PathBuf,
    pub episodes: usize,
    pub seed: u64,
    pub sim: SimConfig,
    /// `sim` states its view sizes: they must then match the checkpoints'.
    pub sim_views_binding: bool,
    /// Control period of the descent (s).
    pub period: f64,
    /// Query the networks every `stride`-th state of the descent.
    pub stride: usize,
    /// True V_η below this is "at the goal".
    pub goal_band: f64,
    /// Simulated seconds of each closed-loop rest episode (0: skip the stage; the settle
    /// tolerances stay the servo config's).
    pub rest_s: f64,
    /// The servo settings the closed-loop episodes run with (their settle window and
    /// tolerances are the floor of the calibrated ones).
    pub servo: ServoConfig,
    /// A fine local stage below the local network ([`crate::servo::FineSpec`]): the local
    /// V̂ of every state is then the staged one (the fine network's, or with `blend` the
    /// mean), so the file measures the pair and its stage as one local estimator.
    pub fine: Option<FineSpec>,
    pub progress: bool,
}

/// The trailing part of a rest episode that must lie at the goal under the local network (s).
pub const REST_WINDOW_S: f64 = 3.0;

/// One queried state.
struct State {
    value: f64,
    global: f64,
    local: f64,
    in_crop: bool,
}

/// Runs the validation episodes and derives the thresholds.
pub fn calibrate_thresholds(opts: &CalibrateOptions) -> Result<Thresholds> {
    if opts.seed == TABLE2_SEED {
        return Err(Error::InvalidArgument {
            flag: "--seed".into(),
            field: opts.seed.to_string(),
            message: format!("{TABLE2_SEED} is Table II's seed; calibrate on another"),
        });
    }
    let model = RobotModel::ur5();
    let renderer = SceneRenderer::new(model.clone(), opts.sim.clone())?;
    let mut policy = NetworkPolicy::load(
        &opts.global,
        &opts.local,
        &model,
        &opts.sim,
        opts.sim_views_binding,
    )?;
    if let Some(spec) = &opts.fine {
        policy = policy.with_fine(spec, &model, &opts.sim, opts.sim_views_binding)?;
    }
    let opening = GripperGeometry::from_model(&model)?.max_opening;
    let params = ClfParams::default();
    let descent = DescentOptions {
        dt: opts.period,
        max_steps: (12.0 / opts.period) as usize,
        value_tolerance: 1e-5,
        clamp_velocity: true,
    };
    let bar = progress_bar(
        opts.progress,
        opts.episodes as u64,
        "thresholds [{elapsed_precise}] {wide_bar} {pos}/{len} episodes  ETA {eta}",
    );
    let mut states = Vec::new();
    for k in 0..opts.episodes {
        let (spec, _, appearance) = validation_episode(opts, &model, k)?;
        let cubes = spec.scene.cubes_with_edge(opts.sim.world.cube_edge);
        let goals = grasp_goals(&cubes, true);
        let path = descend(&model.chain, &goals, &params, &spec.start, &descent);
        // Each descent starts the local stages afresh, as a hot swap does.
        policy.on_switch(Network::Global);
        // The approach, and 1.5 s at the goal (the descent then only creeps closer).
        let settled = path
            .iter()
            .position(|s| s.value_weighted < opts.goal_band)
            .map_or(path.len(), |k| {
                (k + (1.5 / opts.period) as usize).min(path.len())
            });
        for step in path[..settled].iter().step_by(opts.stride.max(1)) {
            let obs = Observation {
                t: step.t,
                theta: &step.theta,
                cubes: &cubes,
                appearance: &appearance,
                gripper_opening: opening,
                frame: None,
                seen: None,
            };
            let global = policy.estimate(Network::Global, &obs)?.value;
            let local = policy.estimate(Network::Local, &obs)?.value;
            let cube = &cubes[goals[step.goal].cube];
            states.push(State {
                value: step.value_weighted,
                global,
                local,
                in_crop: cube_in_local_crop(&renderer, &step.theta, cube),
            });
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let mut t = derive(opts, &states)?;
    if opts.rest_s > 0.0 {
        let rest = rest_motion(opts, &mut policy, &model, &renderer, &t)?;
        t.apply_rest(&opts.servo, rest);
    }
    Ok(t)
}

/// Validation episode `k`: Table II's kind of trial, day and night alternating; its spec,
/// scene under that lighting, and look.
fn validation_episode(
    opts: &CalibrateOptions,
    model: &RobotModel,
    k: usize,
) -> Result<(TrialSpec, SceneSpec, Appearance)> {
    let spec = trial_setup(model, &opts.sim, opts.seed, k, opts.episodes)?;
    let lighting = if k % 2 == 0 {
        Lighting::Day
    } else {
        Lighting::Night
    };
    let (scene, look) = spec.under(lighting, opts.seed);
    Ok((spec, scene, look))
}

/// The closed-loop stage (module doc): the tool's excursion over the settle window while the
/// arm rests at the goal under the local network.
fn rest_motion(
    opts: &CalibrateOptions,
    policy: &mut NetworkPolicy,
    model: &RobotModel,
    renderer: &SceneRenderer,
    t: &Thresholds,
) -> Result<RestMotion> {
    let mut cfg = t.apply(&opts.servo);
    cfg.control.period_s = Period::Fixed(opts.period);
    cfg.control.timeout_s = opts.rest_s;
    cfg.termination.converge_value = f64::NEG_INFINITY;
    cfg.termination.rest_converge_s = 0.0;
    let bar = progress_bar(
        opts.progress,
        opts.episodes as u64,
        "rest      [{elapsed_precise}] {wide_bar} {pos}/{len} episodes  ETA {eta}",
    );
    let (mut mm, mut deg, mut values, mut at_rest) = (Vec::new(), Vec::new(), Vec::new(), 0);
    let mut stalled_before_goal = Vec::new();
    for k in 0..opts.episodes {
        let (spec, scene, appearance) = validation_episode(opts, model, k)?;
        let setup = EpisodeSetup {
            model,
            world: &opts.sim.world,
            camera: &renderer.camera,
            scene: &scene,
            start: spec.start,
            appearance,
            config: &cfg,
            shift: None,
        };
        let trace = run_episode(&setup, policy, &mut ())?.trace;
        stalled_before_goal.extend(local_stall_before_goal(&trace, opts.goal_band));
        let end = trace.last().map_or(0.0, |r| r.t);
        let tail = trace.partition_point(|r| r.t < end - REST_WINDOW_S);
        let rows = &trace[tail..];
        let resting = end >= opts.rest_s - opts.period
            && rows
                .iter()
                .all(|r| r.network == Network::Local && r.value_true_eta < opts.goal_band);
        if resting {
            at_rest += 1;
            let tools: Vec<_> = rows
                .iter()
                .map(|r| (r.t, model.chain.tool_in_base(&JointAngles::from(r.theta))))
                .collect();
            let (m, d) = window_excursions(&tools, opts.servo.termination.settle_s);
            mm.extend(m);
            deg.extend(d);
            values.extend(rows.iter().map(|r| r.value_local.unwrap_or(r.value_hat)));
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(RestMotion {
        rest_s: opts.rest_s,
        episodes_at_rest: at_rest,
        settle_s: opts.servo.termination.settle_s,
        excursion_mm: Quantiles::of(&mm),
        excursion_deg: Quantiles::of(&deg),
        local_value: Quantiles::of(&values),
        local_stall_before_goal_s: Quantiles::of(&stalled_before_goal),
    })
}

/// The time (s) the monitor flagged "no progress" under the local network between its latest
/// take-over and the first step at the goal (true V_η below `goal_band`) under it; `None` when
/// the episode never gets there under the local network.
pub fn local_stall_before_goal(trace: &[TraceRow], goal_band: f64) -> Option<f64> {
    let mut stalled = 0.0;
    let mut previous_t = None;
    for r in trace {
        let dt = previous_t.map_or(0.0, |p| r.t - p);
        previous_t = Some(r.t);
        match r.network {
            Network::Global => stalled = 0.0,
            Network::Local => {
                if r.no_progress {
                    stalled += dt;
                }
                if r.value_true_eta < goal_band {
                    return Some(stalled);
                }
            }
        }
    }
    None
}

/// For each tool pose (t in s, pose in the base frame) at least `settle_s` after the first:
/// the largest distance (mm) and rotation (°) over the trailing `settle_s` from that pose
/// (the statistic of the servo's settle test).
pub fn window_excursions(tools: &[(f64, Pose)], settle_s: f64) -> (Vec<f64>, Vec<f64>) {
    let (mut mm, mut deg) = (Vec::new(), Vec::new());
    let Some(t0) = tools.first().map(|r| r.0) else {
        return (mm, deg);
    };
    // As the settle test: from the last pose at or before t − settle_s (1 ns of slack for
    // sums of periods).
    let eps = 1e-9;
    for (i, (t, now)) in tools
        .iter()
        .enumerate()
        .filter(|(_, r)| r.0 >= t0 + settle_s - eps)
    {
        let k = tools.partition_point(|q| q.0 <= t - settle_s + eps) - 1;
        let (m, d) = tool_excursion(tools[k..=i].iter().map(|(_, p)| p), now);
        mm.push(m);
        deg.push(d);
    }
    (mm, deg)
}

/// Whether all 8 corners of the cube project inside the local crop of θ (nominal camera).
pub fn cube_in_local_crop(renderer: &SceneRenderer, theta: &JointAngles, cube: &Cube) -> bool {
    let Some(o) = renderer.local_crop_origin(theta) else {
        return false;
    };
    let side = renderer.config.views.local_crop as f64;
    let (c, s) = (cube.yaw.cos(), cube.yaw.sin());
    let h = 0.5 * cube.edge;
    [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)]
        .iter()
        .flat_map(|&(a, b)| [0.0, cube.edge].map(move |z| (a, b, z)))
        .all(|(a, b, z)| {
            let (dx, dy) = (a * h, b * h);
            let p = nalgebra::Point3::new(
                cube.position_xy[0] + c * dx - s * dy,
                cube.position_xy[1] + s * dx + c * dy,
                z,
            );
            renderer.camera.project(&p).is_some_and(|uv| {
                let (u, v) = (uv[0] - o[0] as f64, uv[1] - o[1] as f64);
                (0.0..side).contains(&u) && (0.0..side).contains(&v)
            })
        })
}

fn checkpoint_ref(path: &std::path::Path) -> Result<CheckpointRef> {
    let meta = CheckpointMeta::for_weights(path)?;
    Ok(CheckpointRef {
        path: path.display().to_string(),
        sha256: file_sha256(path)?,
        view: format!("{:?}", meta.view).to_lowercase(),
        input_size: meta.input_size,
    })
}

/// The thresholds from the queried states (see the module doc).
fn derive(opts: &CalibrateOptions, states: &[State]) -> Result<Thresholds> {
    let pick = |f: &dyn Fn(&State) -> bool, v: &dyn Fn(&State) -> f64| {
        Quantiles::of(&states.iter().filter(|s| f(s)).map(v).collect::<Vec<_>>())
    };
    let band = opts.goal_band;
    let global_at_goal = pick(&|s| s.value < band, &|s| s.global);
    let global_out = pick(&|s| !s.in_crop, &|s| s.global);
    let local_at_goal = pick(&|s| s.value < band, &|s| s.local);
    let local_out = pick(&|s| !s.in_crop, &|s| s.local);
    if global_at_goal.samples == 0 || global_out.samples == 0 {
        return Err(Error::InvalidFile {
            path: opts.local.clone(),
            field: "thresholds".into(),
            message: format!(
                "{} states at the goal and {} with the cube outside the crop: too few episodes",
                global_at_goal.samples, global_out.samples
            ),
        });
    }
    let mut warnings = Vec::new();
    let (floor, exit) = (global_at_goal.q95, global_out.q05);
    if floor >= exit {
        warnings.push(format!(
            "the global V̂ at the goal (q95 {floor:.3}) is not below its V̂ with the cube outside the local crop (q05 {exit:.3}): no ζ separates them; ζ is their midpoint"
        ));
    }
    let zeta = 0.5 * (floor + exit);
    let local_after = pick(&|s| s.in_crop && s.global < zeta, &|s| s.local);
    let rho = if local_after.samples > 0 {
        (local_after.q95 - zeta).max(0.02)
    } else {
        warnings.push("no state with the cube in the crop after a hand-over".into());
        0.02
    };
    if local_out.samples > 0 && zeta + rho > local_out.q05 {
        warnings.push(format!(
            "ζ + ρ = {:.3} is above the local V̂ with the cube outside the crop (q05 {:.3}): the local network may keep control of a cube it does not see",
            zeta + rho,
            local_out.q05
        ));
    }
    Ok(Thresholds {
        format: THRESHOLDS_FORMAT.into(),
        global: checkpoint_ref(&opts.global)?,
        local: checkpoint_ref(&opts.local)?,
        seed: opts.seed,
        episodes: opts.episodes,
        states: states.len(),
        zeta,
        rho,
        converge_value: local_at_goal.q95,
        settle_mm: None,
        settle_deg: None,
        rest_converge_s: None,
        evidence: ThresholdEvidence {
            goal_band: band,
            global_at_goal,
            global_cube_outside_crop: global_out,
            local_after_handover: local_after,
            local_cube_outside_crop: local_out,
            local_at_goal,
            rest: None,
        },
        warnings,
    })
}
