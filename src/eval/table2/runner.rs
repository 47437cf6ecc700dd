//! Table II's runner: the methods, the trials on worker threads, and each trial's episode.

use super::*;

/// The methods of a table: each network pair given and the oracle, with their servo
/// configs (thresholds resolved), where the thresholds came from, and the checkpoints.
pub(super) struct MethodSet {
    pub(super) methods: Vec<(String, MethodKind)>,
    pub(super) configs: Vec<ServoConfig>,
    pub(super) thresholds: Vec<(String, String)>,
    pub(super) models: Vec<(String, String, String)>,
}

/// The protocol's fixed period; refuses an automatic one and a trial count that is not a
/// positive multiple of 3.
pub(super) fn check_protocol(opts: &Table2Options) -> Result<f64> {
    let period = match opts.config.control.period_s {
        crate::servo::Period::Fixed(p) => p,
        crate::servo::Period::Auto(_) => {
            return Err(Error::InvalidSetting {
                what: "Table II options".into(),
                field: "control.period_s".into(),
                message: "Table II needs a fixed period (deterministic trials)".into(),
            })
        }
    };
    if opts.trials == 0 || opts.trials % 3 != 0 {
        return Err(Error::InvalidArgument {
            flag: "--trials".into(),
            field: opts.trials.to_string(),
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
pub(super) fn method_set(opts: &Table2Options, model: &RobotModel) -> Result<MethodSet> {
    let mut set = MethodSet {
        methods: Vec::new(),
        configs: Vec::new(),
        thresholds: Vec::new(),
        models: Vec::new(),
    };
    let pairs = [
        ("Siam.", &opts.siamese, &opts.siamese_fine),
        ("Vanilla", &opts.vanilla, &opts.vanilla_fine),
    ];
    for (name, pair, fine) in pairs {
        if let Some((g, l)) = pair {
            let kind = MethodKind::Network(g.clone(), l.clone(), fine.clone());
            network_policy(&kind, model, opts)?;
            let (mut cfg, mut line) = resolve_thresholds(&opts.thresholds, &opts.config, g, l)?;
            let mut local = l.display().to_string();
            if let Some(fine) = fine {
                cfg = fine.apply(&cfg);
                line = format!("{line}; {}", fine.describe());
                local = format!("{local} + fine {}", fine.checkpoint.display());
            }
            set.configs.push(cfg);
            set.thresholds.push((name.to_string(), line));
            set.methods.push((name.into(), kind));
            set.models
                .push((name.into(), g.display().to_string(), local));
        }
    }
    set.methods.push(("Oracle".into(), MethodKind::Oracle));
    set.configs.push(opts.config.clone());
    Ok(set)
}

/// The network policy of a method (with its fine stage, if any).
fn network_policy(
    kind: &MethodKind,
    model: &RobotModel,
    opts: &Table2Options,
) -> Result<NetworkPolicy> {
    let MethodKind::Network(g, l, fine) = kind else {
        unreachable!("the oracle has no networks")
    };
    let policy = NetworkPolicy::load(g, l, model, &opts.sim, opts.sim_views_binding)?;
    match fine {
        Some(spec) => policy.with_fine(spec, model, &opts.sim, opts.sim_views_binding),
        None => Ok(policy),
    }
}

/// Runs every job not `done` on `opts.threads` workers (each with its own renderer and
/// policies), recording each in the journal as it finishes, and returns the results in job
/// order; the first error stops them all, and so does SIGINT / SIGTERM (the trial it cut
/// short is not recorded).
pub(super) fn run_jobs(
    jobs: &[Job],
    set: &MethodSet,
    specs: &[TrialSpec],
    model: &RobotModel,
    opts: &Table2Options,
    done: Vec<Option<TrialResult>>,
    journal: &super::journal::Journal,
) -> Result<Vec<TrialResult>> {
    let methods = &set.methods;
    let bar = progress_bar(
        opts.progress,
        jobs.len() as u64,
        "table2 [{elapsed_precise}] {wide_bar} {pos}/{len} trials  ETA {eta}  {msg}",
    );
    let threads = opts.threads.max(1);
    // One libtorch thread per worker, whatever the worker count: the networks' arithmetic,
    // and so every trial, is then the same for any --threads (a resumed table may run with
    // another count than the run it finishes).
    tch::set_num_threads(1);
    bar.inc(done.iter().filter(|d| d.is_some()).count() as u64);
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<TrialResult>>> = Mutex::new(done);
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
                    if j >= jobs.len()
                        || first_error.lock().expect("lock").is_some()
                        || crate::interrupt::requested()
                    {
                        break;
                    }
                    if results.lock().expect("lock")[j].is_some() {
                        continue;
                    }
                    let (m, lighting, _) = jobs[j];
                    let run = run_job(jobs[j], set, specs, model, &renderer, opts, &mut policies);
                    match run {
                        // A trial cut short by an interrupt is not a result.
                        Ok(_) if crate::interrupt::requested() => break,
                        Ok(r) => {
                            bar.set_message(format!(
                                "{} {:?}: {:?}",
                                methods[m].0, lighting, r.outcome
                            ));
                            if let Err(e) = journal.record(j, &r) {
                                first_error.lock().expect("lock").get_or_insert(e);
                            }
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
    let results = results.into_inner().expect("lock");
    let finished = results.iter().filter(|r| r.is_some()).count();
    if finished < jobs.len() {
        return Err(Error::Interrupted {
            done: finished,
            total: jobs.len(),
            path: opts.out.join(super::JOURNAL),
        });
    }
    Ok(results
        .into_iter()
        .map(|r| r.expect("every job ran"))
        .collect())
}

/// Job `(method, lighting, trial)` on a worker's renderer, with the worker's policy of that
/// method (loaded on first use).
fn run_job(
    (m, lighting, k): Job,
    set: &MethodSet,
    specs: &[TrialSpec],
    model: &RobotModel,
    renderer: &SceneRenderer,
    opts: &Table2Options,
    policies: &mut [Option<Box<dyn ServoPolicy>>],
) -> Result<TrialResult> {
    if policies[m].is_none() {
        policies[m] = Some(match &set.methods[m].1 {
            MethodKind::Oracle => Box::new(OraclePolicy::ur5()),
            kind @ MethodKind::Network(..) => Box::new(network_policy(kind, model, opts)?),
        });
    }
    let policy = policies[m].as_mut().expect("just made");
    run_trial(
        &specs[k],
        lighting,
        (&set.methods[m].0, &set.configs[m]),
        policy.as_mut(),
        model,
        renderer,
        opts,
    )
}

/// Per method a row for each lighting and one over all, and the Welch tests of Siamese
/// against vanilla per condition.
pub(super) fn summarise(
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
/// `failures/` for replay with `clf servo --scene … --trial SEED/INDEX`.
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
        converge_checks: s.converge_checks.iter().map(|c| c.value_global).collect(),
        refusals: s.converge_checks.iter().filter(|c| c.refused).count(),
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
pub(crate) fn progress_bar(show: bool, total: u64, template: &str) -> indicatif::ProgressBar {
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
