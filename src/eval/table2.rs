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
use crate::clf::PoseError;
use crate::render::{
    draw_text, line, put, text_width, Appearance, RgbImage, SceneRenderer, SimConfig,
};
use crate::robot::{JointAngles, RobotModel};
use crate::scene::{CubeSpec, Lighting, SceneSpec};
use crate::servo::{
    random_start_in, resolve_thresholds, run_episode, write_episode, EpisodeSetup, NetworkPolicy,
    OraclePolicy, Outcome, ServoConfig, ServoPolicy, ShiftSpec, StartDistribution, ThresholdChoice,
    TrialShift,
};
use crate::{Error, Result};

/// What to run.
#[derive(Debug, Clone)]
pub struct Table2Options {
    /// (global, local) checkpoints trained with `--siamese`.
    pub siamese: Option<(PathBuf, PathBuf)>,
    /// (global, local) checkpoints trained without it (γ = 0).
    pub vanilla: Option<(PathBuf, PathBuf)>,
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
        let look = Appearance::preset_seeded(lighting, seed ^ ((self.index as u64) << 8));
        (scene, look)
    }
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
#[derive(Debug, Clone, Serialize)]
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
    pub wall_time_s: f64,
}

enum MethodKind {
    Oracle,
    Network(PathBuf, PathBuf),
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
    // The failures of an earlier run into the same folder are not this run's.
    let failures = opts.out.join("failures");
    if failures.is_dir() {
        std::fs::remove_dir_all(&failures).map_err(|e| Error::io(&failures, e))?;
    }
    let wall0 = std::time::Instant::now();
    let results = run_jobs(&jobs, &set, &specs, &model, opts)?;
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
        wall_time_s: wall0.elapsed().as_secs_f64(),
    };
    let json = serde_json::to_string_pretty(&table).expect("table serialises");
    crate::io::write_atomic(&opts.out.join("table2.json"), json.as_bytes())?;
    crate::io::write_atomic(
        &opts.out.join("table2.md"),
        table2_markdown(&table).as_bytes(),
    )?;
    table2_figure(&table).save_png(opts.out.join("table2.png"))?;
    Ok(table)
}

/// One trial to run: (method, lighting, trial index).
type Job = (usize, Lighting, usize);

/// The methods of a table: each network pair given and the oracle, with their servo
/// configs (thresholds resolved), where the thresholds came from, and the checkpoints.
struct MethodSet {
    methods: Vec<(String, MethodKind)>,
    configs: Vec<ServoConfig>,
    thresholds: Vec<(String, String)>,
    models: Vec<(String, String, String)>,
}

/// The protocol's fixed period; refuses an automatic one and a trial count that is not a
/// positive multiple of 3.
fn check_protocol(opts: &Table2Options) -> Result<f64> {
    let period = match opts.config.control.period_s {
        crate::servo::Period::Fixed(p) => p,
        crate::servo::Period::Auto(_) => {
            return Err(Error::InvalidFile {
                path: "table2".into(),
                field: "control.period_s".into(),
                message: "Table II needs a fixed period (deterministic trials)".into(),
            })
        }
    };
    if opts.trials == 0 || opts.trials % 3 != 0 {
        return Err(Error::InvalidFile {
            path: "table2".into(),
            field: "--trials".into(),
            message: format!(
                "{} is not a positive multiple of 3 (1, 2 and 3 cubes)",
                opts.trials
            ),
        });
    }
    Ok(period)
}

/// Loads each network pair once (failing early, before any trial runs) and resolves its
/// thresholds; the oracle comes last with the config's.
fn method_set(opts: &Table2Options, model: &RobotModel) -> Result<MethodSet> {
    let mut set = MethodSet {
        methods: Vec::new(),
        configs: Vec::new(),
        thresholds: Vec::new(),
        models: Vec::new(),
    };
    for (name, pair) in [("Siam.", &opts.siamese), ("Vanilla", &opts.vanilla)] {
        if let Some((g, l)) = pair {
            NetworkPolicy::load(g, l, model, &opts.sim, opts.sim_views_binding)?;
            let (cfg, line) = resolve_thresholds(&opts.thresholds, &opts.config, g, l)?;
            set.configs.push(cfg);
            set.thresholds.push((name.to_string(), line));
            set.methods
                .push((name.into(), MethodKind::Network(g.clone(), l.clone())));
            set.models.push((
                name.into(),
                g.display().to_string(),
                l.display().to_string(),
            ));
        }
    }
    set.methods.push(("Oracle".into(), MethodKind::Oracle));
    set.configs.push(opts.config.clone());
    Ok(set)
}

/// Runs every job on `opts.threads` workers (each with its own renderer and policies) and
/// returns the results in job order; the first error stops them all.
fn run_jobs(
    jobs: &[Job],
    set: &MethodSet,
    specs: &[TrialSpec],
    model: &RobotModel,
    opts: &Table2Options,
) -> Result<Vec<TrialResult>> {
    let (methods, configs) = (&set.methods, &set.configs);
    let bar = progress_bar(
        opts.progress,
        jobs.len() as u64,
        "table2 [{elapsed_precise}] {wide_bar} {pos}/{len} trials  ETA {eta}  {msg}",
    );
    let threads = opts.threads.max(1);
    if threads > 1 {
        tch::set_num_threads(1);
    }
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<TrialResult>>> = Mutex::new(vec![None; jobs.len()]);
    let first_error: Mutex<Option<Error>> = Mutex::new(None);
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| {
                let renderer = match SceneRenderer::new(model.clone(), opts.sim.clone()) {
                    Ok(r) => r,
                    Err(e) => {
                        first_error.lock().expect("lock").get_or_insert(e);
                        return;
                    }
                };
                let mut policies: Vec<Option<Box<dyn ServoPolicy>>> =
                    (0..methods.len()).map(|_| None).collect();
                loop {
                    let j = next.fetch_add(1, Ordering::Relaxed);
                    if j >= jobs.len() || first_error.lock().expect("lock").is_some() {
                        break;
                    }
                    let (m, lighting, k) = jobs[j];
                    let mut run = || -> Result<TrialResult> {
                        if policies[m].is_none() {
                            policies[m] = Some(match &methods[m].1 {
                                MethodKind::Oracle => Box::new(OraclePolicy::ur5()),
                                MethodKind::Network(g, l) => Box::new(NetworkPolicy::load(
                                    g,
                                    l,
                                    model,
                                    &opts.sim,
                                    opts.sim_views_binding,
                                )?),
                            });
                        }
                        let policy = policies[m].as_mut().expect("just made");
                        run_trial(
                            &specs[k],
                            lighting,
                            (&methods[m].0, &configs[m]),
                            policy.as_mut(),
                            model,
                            &renderer,
                            opts,
                        )
                    };
                    match run() {
                        Ok(r) => {
                            bar.set_message(format!(
                                "{} {:?}: {:?}",
                                methods[m].0, lighting, r.outcome
                            ));
                            results.lock().expect("lock")[j] = Some(r);
                        }
                        Err(e) => {
                            first_error.lock().expect("lock").get_or_insert(e);
                        }
                    }
                    bar.inc(1);
                }
            });
        }
    });
    bar.finish_and_clear();
    if let Some(e) = first_error.into_inner().expect("lock") {
        return Err(e);
    }
    Ok(results
        .into_inner()
        .expect("lock")
        .into_iter()
        .map(|r| r.expect("every job ran"))
        .collect())
}

/// Per method a row for each lighting and one over all, and the Welch tests of Siamese
/// against vanilla per condition.
fn summarise(
    jobs: &[Job],
    results: &[TrialResult],
    methods: &[(String, MethodKind)],
    opts: &Table2Options,
) -> (Vec<MethodResult>, Vec<Comparison>) {
    let mut rows = Vec::new();
    let mut all_rows = Vec::new();
    for (m, (name, _)) in methods.iter().enumerate() {
        let mut all = Vec::new();
        for &l in &opts.lighting {
            let mine: Vec<TrialResult> = jobs
                .iter()
                .zip(results)
                .filter(|((jm, jl, _), _)| *jm == m && *jl == l)
                .map(|(_, r)| r.clone())
                .collect();
            all.extend(mine.iter().cloned());
            rows.push(MethodResult::from_results(name, lighting_name(l), mine));
        }
        if opts.lighting.len() > 1 {
            all_rows.push(MethodResult::from_results(name, "all", all));
        }
    }
    rows.extend(all_rows);
    let mut t_tests = Vec::new();
    let mut conditions: Vec<String> = opts
        .lighting
        .iter()
        .map(|&l| lighting_name(l).to_string())
        .collect();
    if opts.lighting.len() > 1 {
        conditions.push("all".into());
    }
    for c in &conditions {
        let find = |name: &str| rows.iter().find(|r| r.method == name && &r.lighting == c);
        if let (Some(s), Some(v)) = (find("Siam."), find("Vanilla")) {
            t_tests.push(Comparison {
                lighting: c.clone(),
                siamese_rate: s.success_rate,
                vanilla_rate: v.success_rate,
                t_test: welch_t_test(&s.successes(), &v.successes()),
            });
        }
    }
    (rows, t_tests)
}

fn lighting_name(l: Lighting) -> &'static str {
    match l {
        Lighting::Day => "day",
        Lighting::Night => "night",
    }
}

/// Runs one trial; a trial that does not grasp keeps its trace, plot and scene under
/// `failures/` for replay with `clf servo --scene`.
fn run_trial(
    spec: &TrialSpec,
    lighting: Lighting,
    (method, config): (&str, &ServoConfig),
    policy: &mut dyn ServoPolicy,
    model: &RobotModel,
    renderer: &SceneRenderer,
    opts: &Table2Options,
) -> Result<TrialResult> {
    let (scene, appearance) = spec.under(lighting, opts.seed);
    let shift = (!opts.shift.is_none()).then(|| {
        TrialShift::draw(
            &opts.shift,
            opts.seed,
            spec.index,
            config.safety.max_acceleration,
        )
    });
    let setup = EpisodeSetup {
        model,
        world: &opts.sim.world,
        camera: &renderer.camera,
        scene: &scene,
        start: spec.start,
        appearance,
        config,
        shift: shift.as_ref(),
    };
    let ep = run_episode(&setup, policy, &mut ())?;
    let s = &ep.summary;
    if s.outcome != Outcome::Grasped {
        let tag = method.trim_end_matches('.').to_lowercase();
        let dir = failure_dir(&opts.out, &tag, lighting, spec.index);
        crate::io::write_atomic(
            &{
                std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
                dir.join("scene.toml")
            },
            scene.to_toml_string().as_bytes(),
        )?;
        write_episode(&dir, &ep, &scene, renderer, &appearance, config, false)?;
    }
    Ok(TrialResult {
        trial: spec.index,
        cubes: spec.cubes,
        outcome: s.outcome,
        reason: s.reason.clone(),
        pose_error: s.pose_error,
        sim_time_s: s.sim_time_s,
        steps: s.steps,
        switches: s.switches.len(),
        no_progress_s: s.no_progress_s,
        at_rest: s.at_rest,
        rate_hz: s.rate_hz,
        barrier_steps: s.barrier.steps,
        min_table_clearance_m: s.barrier.min_table_clearance_m,
        placement: ep.trace.last().and_then(|r| {
            let centres: Vec<[f64; 2]> = scene.cubes.iter().map(|c| c.position).collect();
            Placement::of(r.tool_xyz, &centres)
        }),
        at_distractor: match (&shift, ep.trace.last()) {
            (Some(shift), Some(last)) => {
                let cubes = scene.cubes_with_edge(opts.sim.world.cube_edge);
                let distractors = shift.distractors(&opts.sim.world, &cubes);
                over_distractor(last.tool_xyz, &cubes, &distractors)
            }
            _ => false,
        },
    })
}

/// `true` when the tool (base frame, m) is over a distractor: within its footprint radius
/// plus 2 cm in the table plane, and nearer to its centre than to any cube's.
pub fn over_distractor(
    tool_xyz: [f64; 3],
    cubes: &[crate::clf::Cube],
    distractors: &[crate::scene::Distractor],
) -> bool {
    let d = |p: [f64; 2]| (tool_xyz[0] - p[0]).hypot(tool_xyz[1] - p[1]);
    let nearest_cube = cubes
        .iter()
        .map(|c| d(c.position_xy))
        .fold(f64::INFINITY, f64::min);
    distractors.iter().any(|o| {
        let r = d(o.position_xy);
        r <= o.footprint_radius() + 0.02 && r < nearest_cube
    })
}

/// A progress bar on stderr drawn with `template`, or a hidden one.
pub(super) fn progress_bar(show: bool, total: u64, template: &str) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(indicatif::ProgressStyle::with_template(template).expect("valid template"));
    bar
}

fn failure_dir(out: &Path, method: &str, lighting: Lighting, trial: usize) -> PathBuf {
    out.join("failures")
        .join(format!("{method}-{}-{trial:02}", lighting_name(lighting)))
}

/// Table II laid out like the paper's (one row per method and condition), with the paper's
/// simulation rows and the t-tests.
pub fn table2_markdown(t: &Table2) -> String {
    let pm = |v: [f64; 2]| {
        if v[0].is_nan() {
            "–".to_string()
        } else if v[1].is_nan() {
            format!("{:.1}", v[0])
        } else {
            format!("{:.1} ± {:.1}", v[0], v[1])
        }
    };
    let mut s = format!(
        "Simulation, {} trials per condition (a third each with 1, 2, 3 cubes), seed {}, {}, control period {:.4} s, hot swap on, safety filter {}. Pose errors ᴳX_H over converged trials only.\n\n",
        t.trials,
        t.seed,
        match t.starts {
            StartDistribution::Paper => "the paper's starts (tool 20–45 cm above the table)",
            StartDistribution::Low => "low starts (tool 5–15 cm above the table)",
        },
        t.period_s,
        if t.barrier { "on" } else { "off" }
    );
    if t.shift != "none" {
        s += &format!(
            "Shift between the world and the policy (docs/reality-gap.md): `{}`.\n\n",
            t.shift
        );
    }
    s += "| Condition | Method | x (cm) | y (cm) | z (cm) | roll (°) | pitch (°) | yaw (°) | # Failed grasps | # Diverge | # Timeout | Grasp success |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
    for r in &t.methods {
        let e = &r.pose_error;
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {}/{} | {}/{} | {}/{} | {:.1} ± {:.1} % |\n",
            r.lighting,
            r.method,
            pm(e.x_cm),
            pm(e.y_cm),
            pm(e.z_cm),
            pm(e.roll_deg),
            pm(e.pitch_deg),
            pm(e.yaw_deg),
            r.failed_grasps,
            r.converged,
            r.diverged,
            r.trials,
            r.timeouts,
            r.trials,
            100.0 * r.success_rate,
            100.0 * r.success_sd
        );
    }
    s += &format!(
        "\nWhere the trials that did not grasp stopped (the tool in the table plane): between two cubes ({:.0}–{:.0} % of the way from the nearest cube's centre to the second's, at most {:.0} % of their separation off the line), beside one cube (within {NEAR_CM:.0} cm of its centre), or away from them:\n\n| Condition | Method | not grasped | between two cubes | beside one cube | away |\n| --- | --- | --- | --- | --- | --- |\n",
        100.0 * BETWEEN_ALONG,
        100.0 * (1.0 - BETWEEN_ALONG),
        100.0 * BETWEEN_OFF_AXIS
    );
    for r in &t.methods {
        let c = &r.stops;
        s += &format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            r.lighting,
            r.method,
            r.trials - r.grasped,
            c.between_cubes,
            c.beside_cube,
            c.away
        );
    }
    s += "\nPaper, Table II (simulation, 60 trials): Siam. x −0.2 ± 1.5, y −1.3 ± 1.6, z 0.7 ± 1.3 cm, roll 7.8 ± 5.3, pitch −0.8 ± 4.2, yaw −1.7 ± 7.9°, 3/60 failed grasps, 0/60 diverged, 95 ± 2.28 % success; Vanilla x −0.3 ± 1.2, y −1.3 ± 1.4, z 0.01 ± 1.06 cm, roll 6.2 ± 4.6, pitch −0.5 ± 4.0, yaw −0.8 ± 6.6°, 7/60 diverged, 75 ± 5.6 % success.\n";
    if !t.t_tests.is_empty() {
        s += "\nWelch's two-sample t-test of the success rates (Siamese vs vanilla, per-trial 0/1 outcomes):\n\n| Condition | Siam. | Vanilla | t | df | p (two-sided) |\n| --- | --- | --- | --- | --- | --- |\n";
        for c in &t.t_tests {
            s += &format!(
                "| {} | {:.1} % | {:.1} % | {:.2} | {:.1} | {:.3e} |\n",
                c.lighting,
                100.0 * c.siamese_rate,
                100.0 * c.vanilla_rate,
                c.t_test.t,
                c.t_test.df,
                c.t_test.p_value
            );
        }
    }
    s
}

/// The figure: grasp success per method and condition with binomial error bars (left), and
/// the converged trials' position error (cm) and |yaw error| (°) per method and condition
/// (right, one dot per trial, the mean as a bar).
pub fn table2_figure(t: &Table2) -> RgbImage {
    const W: usize = 960;
    const H: usize = 400;
    let mut img = RgbImage::new(W, H);
    img.data.fill(255);
    let grey = [60, 60, 60];
    let colour = |m: &str| match m {
        "Siam." => [31, 119, 180],
        "Vanilla" => [255, 127, 14],
        _ => [44, 160, 44],
    };
    let rows: Vec<&MethodResult> = t.methods.iter().collect();
    let panel = |img: &mut RgbImage, x0: f64, x1: f64, title: &str, max: f64, unit: &str| {
        let (y0, y1) = (40.0, (H - 60) as f64);
        draw_text(img, x0 as i64, 12, title, 1, grey);
        for k in 0..=4 {
            let v = max * k as f64 / 4.0;
            let y = y1 - (y1 - y0) * k as f64 / 4.0;
            line(img, (x0, y), (x1, y), [228, 228, 228]);
            let label = if v.fract() == 0.0 {
                format!("{v:.0}{unit}")
            } else {
                format!("{v:.1}{unit}")
            };
            draw_text(
                img,
                x0 as i64 - 6 - text_width(&label, 1),
                y as i64 - 3,
                &label,
                1,
                grey,
            );
        }
        line(img, (x0, y0), (x0, y1), [0, 0, 0]);
        line(img, (x0, y1), (x1, y1), [0, 0, 0]);
        (y0, y1)
    };
    // Left: success rates.
    let (lx0, lx1) = (60.0, 330.0);
    let (y0, y1) = panel(
        &mut img,
        lx0,
        lx1,
        "grasp success (%), +- binomial sd",
        100.0,
        "",
    );
    let slot = (lx1 - lx0) / rows.len().max(1) as f64;
    for (i, r) in rows.iter().enumerate() {
        let cx = lx0 + slot * (i as f64 + 0.5);
        let y_of = |v: f64| y1 - (y1 - y0) * v.clamp(0.0, 1.0);
        let top = y_of(r.success_rate);
        for x in (cx - slot * 0.3) as i64..=(cx + slot * 0.3) as i64 {
            for y in top as i64..y1 as i64 {
                put(&mut img, x, y, colour(&r.method));
            }
        }
        let (a, b) = (
            y_of(r.success_rate - r.success_sd),
            y_of(r.success_rate + r.success_sd),
        );
        line(&mut img, (cx, a), (cx, b), [0, 0, 0]);
        line(&mut img, (cx - 4.0, a), (cx + 4.0, a), [0, 0, 0]);
        line(&mut img, (cx - 4.0, b), (cx + 4.0, b), [0, 0, 0]);
        slot_label(&mut img, cx, y1, &r.lighting);
    }
    // Right: error distributions.
    for (p, (title, max, unit, f)) in [
        (
            "position error (cm), converged trials",
            5.0,
            "",
            &(|e: &PoseError| e.distance_cm()) as &dyn Fn(&PoseError) -> f64,
        ),
        (
            "absolute yaw error (deg), converged trials",
            20.0,
            "",
            &|e: &PoseError| e.yaw_deg.abs(),
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let px0 = 400.0 + p as f64 * 290.0;
        let px1 = px0 + 250.0;
        let (y0, y1) = panel(&mut img, px0, px1, title, max, unit);
        let slot = (px1 - px0) / rows.len().max(1) as f64;
        for (i, r) in rows.iter().enumerate() {
            let cx = px0 + slot * (i as f64 + 0.5);
            let vals: Vec<f64> = r
                .results
                .iter()
                .filter(|t| matches!(t.outcome, Outcome::Grasped | Outcome::FailedGrasp))
                .filter_map(|t| t.pose_error.as_ref().map(f))
                .collect();
            let y_of = |v: f64| y1 - (y1 - y0) * (v / max).clamp(0.0, 1.0);
            for (k, v) in vals.iter().enumerate() {
                let jitter = ((k * 7919) % 11) as f64 - 5.0;
                let (x, y) = (cx + jitter, y_of(*v));
                for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                    put(&mut img, x as i64 + dx, y as i64 + dy, colour(&r.method));
                }
            }
            let (m, _) = mean_sd(&vals);
            if m.is_finite() {
                line(
                    &mut img,
                    (cx - 8.0, y_of(m)),
                    (cx + 8.0, y_of(m)),
                    [0, 0, 0],
                );
            }
            slot_label(&mut img, cx, y1, &r.lighting);
        }
    }
    // Legend.
    let mut lx = 60i64;
    for name in ["Siam.", "Vanilla", "Oracle"] {
        if rows.iter().any(|r| r.method == name) {
            for x in lx..lx + 12 {
                for y in (H - 22) as i64..(H - 12) as i64 {
                    put(&mut img, x, y, colour(name));
                }
            }
            draw_text(&mut img, lx + 16, (H - 21) as i64, name, 1, grey);
            lx += 30 + text_width(name, 1);
        }
    }
    img
}

/// The condition's name centred under a slot of a panel whose axis is at `y_axis`.
fn slot_label(img: &mut RgbImage, cx: f64, y_axis: f64, lighting: &str) {
    let label = &lighting[..lighting.len().min(5)];
    let x = cx as i64 - text_width(label, 1) / 2;
    draw_text(img, x, y_axis as i64 + 6, label, 1, [60, 60, 60]);
}
