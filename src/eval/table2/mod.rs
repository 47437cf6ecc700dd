//! The paper's Table II in simulation: 60 grasping trials (20 scenes with one cube, 20 with
//! two, 20 with three) from random start poses, one grasp attempt each with the hot swap,
//! for the Siamese and the vanilla networks and the oracle, under day and night lighting.
//!
//! Trial k of seed S is fixed by (S, k) alone: its cube count is 1 + ⌊3k / n⌋ for n trials,
//! its cubes are placed uniformly in the workspace without overlap, and its start pose is
//! drawn as `clf servo --random-start` does. Every method and lighting gets the same trials.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::placement::{Placement, Stop, BETWEEN_ALONG, BETWEEN_OFF_AXIS, NEAR_CM};
use super::stats::{binomial_sd, mean_sd, welch_t_test, TTest};
use crate::chart::{draw_text, line, put, text_width};
use crate::clf::PoseError;
use crate::render::{Appearance, RgbImage, SceneRenderer, SimConfig};
use crate::robot::{JointAngles, RobotModel};
use crate::scene::{CubeSpec, Lighting, SceneSpec};
use crate::servo::{
    random_start_in, resolve_thresholds, run_episode, write_episode, EpisodeSetup, FineSpec,
    NetworkPolicy, OraclePolicy, Outcome, ServoConfig, ServoPolicy, ShiftSpec, StartDistribution,
    ThresholdChoice, TrialShift,
};
use crate::{Error, Result};

mod figure;
mod journal;
mod markdown;
mod runner;

pub use journal::JOURNAL;

pub use figure::table2_figure;
pub use markdown::table2_markdown;
pub use runner::over_distractor;
pub(crate) use runner::progress_bar;
use runner::{check_protocol, method_set, run_jobs, summarise};

/// What to run.
#[derive(Debug, Clone)]
pub struct Table2Options {
    /// (global, local) checkpoints trained with `--siamese`.
    pub siamese: Option<(PathBuf, PathBuf)>,
    /// (global, local) checkpoints trained without it (γ = 0).
    pub vanilla: Option<(PathBuf, PathBuf)>,
    /// A fine local stage for each pair ([`crate::servo::FineSpec`]); `None`: the paper's
    /// one local network.
    pub siamese_fine: Option<FineSpec>,
    pub vanilla_fine: Option<FineSpec>,
    /// Number of trials; a multiple of 3 (a third each with 1, 2, 3 cubes).
    pub trials: usize,
    pub lighting: Vec<Lighting>,
    pub seed: u64,
    /// Where the trials start: the paper's distribution or low starts.
    pub starts: StartDistribution,
    /// Servo settings; the period must be fixed (deterministic trials).
    pub config: ServoConfig,
    pub sim: SimConfig,
    /// `sim` came from a file that states the view sizes: they must match the checkpoints'.
    pub sim_views_binding: bool,
    /// Output folder (table2.json, table2.md, table2.png, failures/).
    pub out: PathBuf,
    /// Worker threads (trials run in parallel; libtorch gets one thread each).
    pub threads: usize,
    pub progress: bool,
    /// Where each network pair's ζ, ρ and convergence value come from (the oracle always
    /// uses `config`'s).
    pub thresholds: ThresholdChoice,
    /// The world of the trials against the one the networks were trained in (`--shift`);
    /// each trial's draw depends on `seed` and its index only, so it is the same for every
    /// method and lighting.
    pub shift: ShiftSpec,
    /// Finish an interrupted table in `out` (its `trials.jsonl`, same protocol only).
    pub resume: bool,
    /// Start over an interrupted table in `out` (its `trials.jsonl` is removed).
    pub force: bool,
}

/// One trial's scene and start.
#[derive(Debug, Clone)]
pub struct TrialSpec {
    pub index: usize,
    pub cubes: usize,
    /// The scene (with `start_theta`), lighting unset.
    pub scene: SceneSpec,
    pub start: JointAngles,
}

impl TrialSpec {
    /// The trial under `lighting`: its scene with the lighting set, and its look (the noise
    /// seeded by the protocol's `seed` and the trial's index).
    pub fn under(&self, lighting: Lighting, seed: u64) -> (SceneSpec, Appearance) {
        let mut scene = self.scene.clone();
        scene.lighting = Some(lighting);
        let look = Appearance::preset_seeded(lighting, trial_noise_seed(seed, self.index));
        (scene, look)
    }
}

/// Table II's control period (s): the paper's 35 Hz (`clf eval --table2 --period`'s default,
/// and the period `clf servo --trial` replays a trial at).
pub const TABLE2_PERIOD_S: f64 = crate::servo::PAPER_PERIOD_S;

/// The camera-noise seed of trial `index` of the protocol of `seed` (`clf servo --trial
/// SEED/INDEX` draws the same).
pub fn trial_noise_seed(seed: u64, index: usize) -> u64 {
    seed ^ ((index as u64) << 8)
}

/// The scene and start pose of trial `index` of `trials` for `seed`, with the paper's starts.
pub fn trial_setup(
    model: &RobotModel,
    sim: &SimConfig,
    seed: u64,
    index: usize,
    trials: usize,
) -> Result<TrialSpec> {
    trial_setup_with(model, sim, seed, index, trials, StartDistribution::Paper)
}

/// [`trial_setup`] with starts drawn from `starts`.
pub fn trial_setup_with(
    model: &RobotModel,
    sim: &SimConfig,
    seed: u64,
    index: usize,
    trials: usize,
    starts: StartDistribution,
) -> Result<TrialSpec> {
    let count = 1 + (3 * index) / trials.max(1);
    let mut rng =
        ChaCha8Rng::seed_from_u64(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ index as u64);
    let cubes = sim.world.place_cubes(&mut rng, count.min(3));
    let start = random_start_in(model, &sim.world, starts, &mut rng)?;
    let scene = SceneSpec {
        cubes: cubes
            .iter()
            .map(|c| CubeSpec {
                position: c.position_xy,
                yaw_deg: c.yaw.to_degrees(),
            })
            .collect(),
        start_theta: Some(start.into()),
        cube_edge: Some(sim.world.cube_edge),
        ..Default::default()
    };
    Ok(TrialSpec {
        index,
        cubes: count,
        scene,
        start,
    })
}

/// One trial's result.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct TrialResult {
    pub trial: usize,
    pub cubes: usize,
    pub outcome: Outcome,
    pub reason: String,
    pub pose_error: Option<PoseError>,
    pub sim_time_s: f64,
    pub steps: usize,
    pub switches: usize,
    pub no_progress_s: f64,
    /// Converged by the rest rule (no progress under the local network), not the settle test.
    pub at_rest: bool,
    pub rate_hz: f64,
    /// Steps on which the safety filter changed θ̇, and the least room of the table
    /// barriers over the trial (m above their margins).
    pub barrier_steps: usize,
    pub min_table_clearance_m: f64,
    /// Where the tool ended among the cubes (table plane).
    pub placement: Option<Placement>,
    /// The run ended with the tool over a distractor (`--shift distractors=N`): nearer to one
    /// than to any cube, within its footprint plus 2 cm.
    pub at_distractor: bool,
    /// The convergence checks' global V̂ (`hotswap.converge_check`), in order, and how many
    /// of them refused the convergence.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub converge_checks: Vec<f64>,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub refusals: usize,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// Mean and sample standard deviation of each pose-error component over converged trials
/// (grasped or failed grasp), as `[mean, sd]`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PoseErrorStats {
    pub x_cm: [f64; 2],
    pub y_cm: [f64; 2],
    pub z_cm: [f64; 2],
    pub roll_deg: [f64; 2],
    pub pitch_deg: [f64; 2],
    pub yaw_deg: [f64; 2],
}

/// One method under one lighting (or `all` lightings together).
#[derive(Debug, Clone, Serialize)]
pub struct MethodResult {
    pub method: String,
    pub lighting: String,
    pub trials: usize,
    pub grasped: usize,
    pub failed_grasps: usize,
    pub diverged: usize,
    pub timeouts: usize,
    pub stopped: usize,
    pub success_rate: f64,
    pub success_sd: f64,
    /// Converged trials (grasped + failed grasps), over which `pose_error` is computed.
    pub converged: usize,
    pub pose_error: PoseErrorStats,
    pub mean_sim_time_s: f64,
    /// Trials that ended over a distractor.
    pub at_distractor: usize,
    /// The trials that did not grasp, by where the tool stopped (see [`Stop`]).
    pub stops: StopCounts,
    pub results: Vec<TrialResult>,
}

/// Trials that did not grasp, counted by where the tool stopped.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct StopCounts {
    pub between_cubes: usize,
    pub beside_cube: usize,
    pub away: usize,
}

impl StopCounts {
    fn of(results: &[TrialResult]) -> Self {
        let mut c = StopCounts::default();
        for r in results.iter().filter(|r| r.outcome != Outcome::Grasped) {
            match r.placement.map(|p| p.stop()) {
                Some(Stop::BetweenCubes) => c.between_cubes += 1,
                Some(Stop::BesideCube) => c.beside_cube += 1,
                Some(Stop::Away) | None => c.away += 1,
            }
        }
        c
    }
}

impl MethodResult {
    fn from_results(method: &str, lighting: &str, results: Vec<TrialResult>) -> Self {
        let count = |o: Outcome| results.iter().filter(|r| r.outcome == o).count();
        let (grasped, failed) = (count(Outcome::Grasped), count(Outcome::FailedGrasp));
        let converged: Vec<&PoseError> = results
            .iter()
            .filter(|r| matches!(r.outcome, Outcome::Grasped | Outcome::FailedGrasp))
            .filter_map(|r| r.pose_error.as_ref())
            .collect();
        let stat = |f: &dyn Fn(&PoseError) -> f64| {
            let v: Vec<f64> = converged.iter().map(|e| f(e)).collect();
            let (m, s) = mean_sd(&v);
            [m, s]
        };
        let n = results.len();
        MethodResult {
            method: method.into(),
            lighting: lighting.into(),
            trials: n,
            grasped,
            failed_grasps: failed,
            diverged: count(Outcome::Diverged),
            timeouts: count(Outcome::Timeout),
            stopped: count(Outcome::Stopped),
            success_rate: if n > 0 {
                grasped as f64 / n as f64
            } else {
                f64::NAN
            },
            success_sd: binomial_sd(grasped, n),
            converged: converged.len(),
            pose_error: PoseErrorStats {
                x_cm: stat(&|e| e.x_cm),
                y_cm: stat(&|e| e.y_cm),
                z_cm: stat(&|e| e.z_cm),
                roll_deg: stat(&|e| e.roll_deg),
                pitch_deg: stat(&|e| e.pitch_deg),
                yaw_deg: stat(&|e| e.yaw_deg),
            },
            mean_sim_time_s: mean_sd(&results.iter().map(|r| r.sim_time_s).collect::<Vec<_>>()).0,
            at_distractor: results.iter().filter(|r| r.at_distractor).count(),
            stops: StopCounts::of(&results),
            results,
        }
    }

    /// 1 per grasped trial, 0 otherwise (the samples of the t-test).
    fn successes(&self) -> Vec<f64> {
        self.results
            .iter()
            .map(|r| f64::from(u8::from(r.outcome == Outcome::Grasped)))
            .collect()
    }
}

/// A Siamese-vs-vanilla comparison of success rates under one lighting (or `all`).
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    pub lighting: String,
    pub siamese_rate: f64,
    pub vanilla_rate: f64,
    pub t_test: TTest,
}

/// table2.json.
#[derive(Debug, Clone, Serialize)]
pub struct Table2 {
    pub seed: u64,
    pub starts: StartDistribution,
    /// Whether the safety filter acted (`barrier.enabled`).
    pub barrier: bool,
    pub trials: usize,
    pub period_s: f64,
    pub lighting: Vec<Lighting>,
    /// Per method and lighting, then per method over all lightings (`lighting = "all"`).
    pub methods: Vec<MethodResult>,
    pub t_tests: Vec<Comparison>,
    pub models: Vec<(String, String, String)>,
    /// Per method: where its thresholds came from, and their values.
    pub thresholds: Vec<(String, String)>,
    /// The shift of the trials (`none`, or `key=value,…`) and its magnitudes.
    pub shift: String,
    pub shift_spec: ShiftSpec,
    /// What ran the networks: "onnxruntime" or "torch" (`--backend`, `crate::infer`).
    pub inference_backend: String,
    pub wall_time_s: f64,
}

enum MethodKind {
    Oracle,
    Network(PathBuf, PathBuf, Option<FineSpec>),
}

/// Runs the protocol and writes table2.json, table2.md, table2.png and the failures' traces.
pub fn table2(opts: &Table2Options) -> Result<Table2> {
    let period = check_protocol(opts)?;
    let model = RobotModel::ur5();
    let set = method_set(opts, &model)?;
    let specs: Vec<TrialSpec> = (0..opts.trials)
        .map(|k| trial_setup_with(&model, &opts.sim, opts.seed, k, opts.trials, opts.starts))
        .collect::<Result<_>>()?;
    let jobs: Vec<Job> = (0..set.methods.len())
        .flat_map(|m| {
            opts.lighting
                .iter()
                .flat_map(move |&l| (0..opts.trials).map(move |k| (m, l, k)))
        })
        .collect();
    std::fs::create_dir_all(&opts.out).map_err(|e| Error::io(&opts.out, e))?;
    let key = journal::protocol_key(opts, &set)?;
    let (journal, done) =
        journal::Journal::open(&opts.out, &key, jobs.len(), opts.resume, opts.force)?;
    // The failures of an earlier run into the same folder are not this run's (those of
    // the run being resumed are).
    let failures = opts.out.join("failures");
    if failures.is_dir() && done.iter().all(Option::is_none) {
        std::fs::remove_dir_all(&failures).map_err(|e| Error::io(&failures, e))?;
    }
    let wall0 = std::time::Instant::now();
    let results = run_jobs(&jobs, &set, &specs, &model, opts, done, &journal)?;
    let (rows, t_tests) = summarise(&jobs, &results, &set.methods, opts);
    let table = Table2 {
        seed: opts.seed,
        starts: opts.starts,
        barrier: opts.config.barrier.enabled,
        trials: opts.trials,
        period_s: period,
        lighting: opts.lighting.clone(),
        methods: rows,
        t_tests,
        models: set.models,
        thresholds: set.thresholds,
        shift: opts.shift.to_string(),
        shift_spec: opts.shift,
        inference_backend: crate::infer::backend_name(crate::device::device()).into(),
        wall_time_s: wall0.elapsed().as_secs_f64(),
    };
    let json = serde_json::to_string_pretty(&table).expect("table serialises");
    crate::io::write_atomic(&opts.out.join("table2.json"), json.as_bytes())?;
    crate::io::write_atomic(
        &opts.out.join("table2.md"),
        table2_markdown(&table).as_bytes(),
    )?;
    table2_figure(&table).save_png(opts.out.join("table2.png"))?;
    journal.finish()?;
    Ok(table)
}

/// One trial to run: (method, lighting, trial index).
type Job = (usize, Lighting, usize);
