//! `clf eval` (Table I and Table II) and `clf thresholds` (ζ, ρ and the convergence value
//! of a network pair, measured on validation episodes).

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};

use super::{threshold_choice, LightingArg};
use clf::eval::REST_WINDOW_S;

#[derive(Args)]
pub struct EvalArgs {
    /// Table I: RMSE and mean relative error of V̂ and ∂V̂.
    #[arg(long)]
    pub table1: bool,
    /// Table II: grasp success and pose error over the trial protocol.
    #[arg(long)]
    pub table2: bool,
    /// Grasp success against each reality-gap family's magnitude (a Table II per point,
    /// under --out/points/): robustness.{json,md,png} in --out.
    #[arg(long, conflicts_with_all = ["table1", "table2", "shift"])]
    pub robustness: bool,
    /// --robustness: the quick sweep (6 trials per lighting and point instead of --trials).
    #[arg(long, requires = "robustness", conflicts_with = "trials")]
    pub quick: bool,
    /// --robustness: only these families (comma-separated keys; default all, and `realistic`).
    #[arg(long, requires = "robustness", value_delimiter = ',')]
    pub families: Vec<String>,
    /// --robustness: run only shard K of N (points K, K + N, …), e.g. a job array's index.
    #[arg(long, requires = "robustness", value_name = "K/N")]
    pub shard: Option<String>,
    /// --robustness: run nothing; aggregate the points the shards wrote.
    #[arg(long, requires = "robustness", conflicts_with = "shard")]
    pub merge: bool,
    /// Dataset folder (Table I).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Checkpoints for Table I (`best.safetensors` of a training run); repeat for several.
    #[arg(long = "model")]
    pub models: Vec<PathBuf>,
    /// Table I: the near-goal subset holds the held-out samples with true V_η below this.
    #[arg(long, default_value_t = clf::eval::Table1Options::default().near_goal)]
    pub near_goal: f64,
    /// Table I: the neighbour subset holds the held-out samples whose goal cube has another
    /// cube nearer than this (m, on the table): the multi-goal case the local crop sees.
    #[arg(long, default_value_t = clf::eval::Table1Options::default().neighbour)]
    pub neighbour: f64,
    /// Table I: seed of the image permutation of the vision diagnostic.
    #[arg(long, default_value_t = clf::eval::Table1Options::default().permute_seed)]
    pub permute_seed: u64,
    /// Table II: the Siamese global and local checkpoints.
    #[arg(long, requires = "siamese_local")]
    pub siamese_global: Option<PathBuf>,
    #[arg(long, requires = "siamese_global")]
    pub siamese_local: Option<PathBuf>,
    /// Table II: the vanilla (γ = 0) global and local checkpoints.
    #[arg(long, requires = "vanilla_local")]
    pub vanilla_global: Option<PathBuf>,
    #[arg(long, requires = "vanilla_global")]
    pub vanilla_local: Option<PathBuf>,
    /// Table II: a fine local stage for the Siamese pair: a local network on a tighter crop
    /// (`--fine-crop`) that takes the local estimate below its calibrated ζ
    /// (docs/servo.md "The fine local stage").
    #[arg(long, requires_all = ["siamese_local", "fine_crop"])]
    pub siamese_fine: Option<PathBuf>,
    /// Table II: the same for the vanilla pair.
    #[arg(long, requires_all = ["vanilla_local", "fine_crop"])]
    pub vanilla_fine: Option<PathBuf>,
    /// Table II: the side (raw pixels) of the fine stages' crop, as their training data's
    /// `views.local_crop`; their calibration is `<fine stem>.thresholds.json`.
    #[arg(long, value_name = "PX")]
    pub fine_crop: Option<usize>,
    /// Table II: below ζ_f the fine stages join the local estimate instead of taking it
    /// over: the mean of both networks' V̂ and ∂V̂ (docs/servo.md "The fine local stage").
    #[arg(long, requires = "fine_crop")]
    pub fine_blend: bool,
    /// Table II: number of trials per condition (a multiple of 3; default 60).
    #[arg(long)]
    pub trials: Option<usize>,
    /// Table II: lighting conditions, each a set of the same trials.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "day,night")]
    pub lighting: Vec<LightingArg>,
    /// Table II: seed of the trials (scenes and start poses).
    #[arg(long, default_value_t = 2019)]
    pub seed: u64,
    /// Table II: where the trials start: `paper` (the tool 20–45 cm above the table over
    /// the workspace's middle) or `low` (5–15 cm above the table anywhere over the
    /// workspace, where the safety filter acts).
    #[arg(long, value_enum, default_value = "paper")]
    pub starts: StartsArg,
    /// Table II: control period (s).
    #[arg(long, default_value_t = clf::eval::TABLE2_PERIOD_S)]
    pub period: f64,
    /// Table II: servo settings (default: built in).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Table II: worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Table II: ζ, ρ and the convergence value of each network pair: `auto` (the
    /// calibrated `<local>.thresholds.json` of `clf thresholds` when there is one, else
    /// the servo config's), `config`, or a thresholds file.
    #[arg(long, default_value = "auto")]
    pub thresholds: String,
    /// Table II: shift the world away from the one the networks were trained in, the same
    /// draw per trial for every method and lighting: `realistic`, or `key=value,…`
    /// (docs/reality-gap.md lists the keys).
    #[arg(long)]
    pub shift: Option<String>,
    /// Table II: a simulation config (camera, world, views); its view sizes, if it states
    /// them, must match the checkpoints'.
    #[arg(long)]
    pub sim_config: Option<PathBuf>,
    /// Where to write table1.{json,md} / table2.{json,md,png} and failures/.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Table II: finish the table interrupted in --out (Ctrl-C, SIGTERM, a kill): the trials
    /// in its trials.jsonl are kept, only the rest run (the same protocol only).
    #[arg(long, conflicts_with = "force")]
    pub resume: bool,
    /// Table II: replace a finished table (table2.json) or an interrupted one in --out.
    #[arg(long)]
    pub force: bool,
}

#[derive(Args)]
pub struct ThresholdsArgs {
    /// The global and local checkpoints.
    #[arg(long)]
    pub global: PathBuf,
    #[arg(long)]
    pub local: PathBuf,
    /// Validation episodes (Table II's kind of trial: 1-3 cubes, day and night alternating).
    #[arg(long, default_value_t = 30)]
    pub episodes: usize,
    /// Seed of the validation episodes (2019, Table II's, is refused).
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// Control period of the exact-cLf descent the states are taken from (s).
    #[arg(long, default_value_t = clf::servo::PAPER_PERIOD_S)]
    pub period: f64,
    /// Query the networks at every this-many-th state.
    #[arg(long, default_value_t = 2)]
    pub stride: usize,
    /// True V_η below this counts as "at the goal".
    #[arg(long, default_value_t = 0.02)]
    pub goal_band: f64,
    /// Simulated seconds of each closed-loop episode that measures the arm's residual motion
    /// at rest at the goal, from which the settle tolerances come (0: skip).
    #[arg(long, default_value_t = 10.0)]
    pub rest_s: f64,
    /// Servo settings of the closed-loop episodes (default: built in); their settle
    /// tolerances are the floor of the calibrated ones.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// A simulation config (camera, world, views: the local crop the network was trained
    /// with), as Table II's `--sim-config`; its view sizes, if it states them, must match the
    /// checkpoints'.
    #[arg(long)]
    pub sim_config: Option<PathBuf>,
    /// Where to write (default: beside the local checkpoint).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Calibrate the local network with a fine local stage below it (its own calibration
    /// beside it, as for `clf servo --fine`): every state's local V̂ is the staged one.
    #[arg(long, requires_all = ["fine_crop", "out"])]
    pub fine: Option<PathBuf>,
    /// The fine stage's crop (raw pixels).
    #[arg(long, value_name = "PX", requires = "fine")]
    pub fine_crop: Option<usize>,
    /// The fine stage blended with the local network (`--fine-blend` of `clf servo`).
    #[arg(long, requires = "fine")]
    pub fine_blend: bool,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum StartsArg {
    Paper,
    Low,
}

impl From<StartsArg> for clf::servo::StartDistribution {
    fn from(s: StartsArg) -> Self {
        match s {
            StartsArg::Paper => clf::servo::StartDistribution::Paper,
            StartsArg::Low => clf::servo::StartDistribution::Low,
        }
    }
}

pub fn run(args: EvalArgs) -> Result<()> {
    anyhow::ensure!(
        args.table2 || args.robustness || (args.shift.is_none() && args.sim_config.is_none()),
        "--shift and --sim-config apply to --table2 (and --sim-config to --robustness) only"
    );
    anyhow::ensure!(
        args.table1 || args.table2 || args.robustness,
        "choose a table: --table1 and/or --table2, or --robustness"
    );
    if args.table1 {
        run_table1(&args)?;
    }
    if args.robustness {
        clf::interrupt::install()?;
        exit_if_interrupted(run_robustness(&args))?;
    } else if args.table2 {
        let opts = table2_options(&args, "--table2")?;
        let done = opts.out.join("table2.json");
        anyhow::ensure!(
            !done.is_file() || args.force,
            "{}: a finished Table II is there; give --force to replace it, or another --out",
            done.display()
        );
        clf::interrupt::install()?;
        let t = exit_if_interrupted(clf::eval::table2(&opts).map_err(anyhow::Error::from))?;
        for (method, line) in &t.thresholds {
            eprintln!("{method}: {line}");
        }
        println!("{}", clf::eval::table2_markdown(&t));
        eprintln!(
            "wrote {}/table2.json, table2.md, table2.png ({:.0} s)",
            opts.out.display(),
            t.wall_time_s
        );
    }
    Ok(())
}

/// Ctrl-C / SIGTERM ended a table (`Error::Interrupted`): say what is kept and exit 130, as
/// a shell expects of SIGINT; the finished trials stay in trials.jsonl for `--resume`.
fn exit_if_interrupted<T>(r: Result<T>) -> Result<T> {
    if let Some(e @ clf::Error::Interrupted { .. }) = r
        .as_ref()
        .err()
        .and_then(|e| e.downcast_ref::<clf::Error>())
    {
        eprintln!("clf eval: {e}");
        std::process::exit(130);
    }
    r
}

/// `--table1`: each checkpoint on the dataset's held-out split, as it is and permuted.
fn run_table1(args: &EvalArgs) -> Result<()> {
    let (near_goal, neighbour) = (args.near_goal, args.neighbour);
    let data = args
        .data
        .as_ref()
        .context("--table1 needs --data DATASET")?;
    anyhow::ensure!(
        !args.models.is_empty(),
        "--table1 needs --model CHECKPOINT (repeatable)"
    );
    anyhow::ensure!(
        near_goal > 0.0 && near_goal.is_finite(),
        "--near-goal {near_goal}: must be a positive V_η"
    );
    anyhow::ensure!(
        neighbour > 0.0 && neighbour.is_finite(),
        "--neighbour {neighbour}: must be a positive distance in metres"
    );
    let opts = clf::eval::Table1Options {
        near_goal,
        neighbour,
        permute_seed: args.permute_seed,
    };
    let rows = clf::eval::table1(data, &args.models, &opts)?;
    let table = clf::eval::table1_markdown(&rows);
    // Files first: printing to a closed pipe (`| head`) must not lose them.
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("{}", dir.display()))?;
        let json = serde_json::to_string_pretty(&rows)?;
        clf::io::write_atomic(&dir.join("table1.json"), json.as_bytes())?;
        clf::io::write_atomic(&dir.join("table1.md"), table.as_bytes())?;
    }
    println!("{table}");
    Ok(())
}

/// The servo config of the trials: the file's (or the built-in) at the fixed `--period`.
fn trial_config(args: &EvalArgs) -> Result<clf::servo::ServoConfig> {
    let (period, config) = (args.period, &args.config);
    let mut cfg = match config {
        Some(p) => clf::servo::ServoConfig::from_file(p)?,
        None => clf::servo::ServoConfig::default(),
    };
    cfg.control.period_s = clf::servo::Period::Fixed(period);
    cfg.check().map_err(|(field, message)| {
        let flag = (field == "control.period_s").then_some("--period");
        super::servo_config_error(flag, config, field, message)
    })?;
    Ok(cfg)
}

/// The Table II protocol the flags describe (`flag` names the table in errors).
fn table2_options(args: &EvalArgs, flag: &str) -> Result<clf::eval::Table2Options> {
    let out = args
        .out
        .clone()
        .with_context(|| format!("{flag} needs --out DIR"))?;
    let trials = if args.quick {
        clf::eval::QUICK_TRIALS
    } else {
        args.trials.unwrap_or(60)
    };
    let pair = |g: &Option<PathBuf>, l: &Option<PathBuf>| g.clone().zip(l.clone());
    let fine = |f: &Option<PathBuf>, g: &Option<PathBuf>, flag: &str| {
        clf::servo::FineSpec::from_flags(
            f.as_deref(),
            args.fine_crop,
            g.as_deref(),
            flag,
            args.fine_blend,
        )
    };
    Ok(clf::eval::Table2Options {
        siamese: pair(&args.siamese_global, &args.siamese_local),
        vanilla: pair(&args.vanilla_global, &args.vanilla_local),
        siamese_fine: fine(&args.siamese_fine, &args.siamese_global, "--siamese-fine")?,
        vanilla_fine: fine(&args.vanilla_fine, &args.vanilla_global, "--vanilla-fine")?,
        trials,
        lighting: args.lighting.iter().copied().map(Into::into).collect(),
        seed: args.seed,
        starts: args.starts.into(),
        config: trial_config(args)?,
        sim: super::load_sim(&args.sim_config)?,
        sim_views_binding: super::views_binding(&args.sim_config)?,
        shift: match &args.shift {
            Some(spec) => clf::servo::ShiftSpec::parse(spec, "--shift")?,
            None => clf::servo::ShiftSpec::none(),
        },
        out,
        threads: args
            .threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
        progress: std::io::IsTerminal::is_terminal(&std::io::stderr()),
        thresholds: threshold_choice(&args.thresholds),
        resume: args.resume,
        force: args.force,
    })
}

/// `--robustness`: a Table II per point of the sweep (or one shard of it, or the merge).
fn run_robustness(args: &EvalArgs) -> Result<()> {
    let base = table2_options(args, "--robustness")?;
    let out = base.out.clone();
    let opts = clf::eval::RobustnessOptions {
        base,
        families: args.families.clone(),
        shard: args.shard.as_deref().map(parse_shard).transpose()?,
        merge_only: args.merge,
    };
    match clf::eval::robustness(&opts)? {
        Some(r) => {
            println!("{}", clf::eval::robustness_markdown(&r));
            eprintln!(
                "wrote {0}/robustness.json, robustness.md, robustness.png",
                out.display()
            );
        }
        None => eprintln!(
            "shard done; when every shard is, aggregate with the same command, --merge instead of --shard"
        ),
    }
    Ok(())
}

pub fn thresholds(args: ThresholdsArgs) -> Result<()> {
    let ThresholdsArgs {
        global,
        local,
        episodes,
        seed,
        period,
        stride,
        goal_band,
        rest_s,
        config,
        sim_config,
        out,
        fine,
        fine_crop,
        fine_blend,
    } = args;
    anyhow::ensure!(episodes >= 3, "--episodes {episodes}: at least 3");
    anyhow::ensure!(
        period > 0.0 && goal_band > 0.0,
        "--period and --goal-band must be positive"
    );
    anyhow::ensure!(
        rest_s == 0.0 || rest_s > REST_WINDOW_S,
        "--rest-s {rest_s}: 0 or more than the {REST_WINDOW_S} s rest window"
    );
    let servo = match &config {
        Some(p) => clf::servo::ServoConfig::from_file(p)?,
        None => clf::servo::ServoConfig::default(),
    };
    let fine = clf::servo::FineSpec::from_flags(
        fine.as_deref(),
        fine_crop,
        Some(&global),
        "--fine",
        fine_blend,
    )?;
    let opts = clf::eval::CalibrateOptions {
        global,
        local: local.clone(),
        episodes,
        seed,
        sim: super::load_sim(&sim_config)?,
        sim_views_binding: super::views_binding(&sim_config)?,
        period,
        stride,
        goal_band,
        rest_s,
        servo,
        fine,
        progress: std::io::IsTerminal::is_terminal(&std::io::stderr()),
    };
    let t = clf::eval::calibrate_thresholds(&opts)?;
    let path = out.unwrap_or_else(|| clf::servo::thresholds_path(&local));
    let json = serde_json::to_string_pretty(&t)?;
    clf::io::write_atomic(&path, json.as_bytes())?;
    for w in &t.warnings {
        eprintln!("warning: {w}");
    }
    println!("{json}");
    eprintln!("wrote {}", path.display());
    Ok(())
}

/// `K/N` with 1 ≤ K ≤ N.
fn parse_shard(text: &str) -> Result<(usize, usize)> {
    let parsed = text
        .split_once('/')
        .and_then(|(k, n)| Some((k.trim().parse().ok()?, n.trim().parse().ok()?)));
    match parsed {
        Some((k, n)) if k >= 1 && k <= n => Ok((k, n)),
        _ => anyhow::bail!("--shard: '{text}' is not K/N with 1 <= K <= N (e.g. 3/8)"),
    }
}
