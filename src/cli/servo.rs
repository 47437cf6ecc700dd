//! `clf servo`: closed-loop reaching and grasping, in simulation or on the hardware
//! interfaces.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};

use super::{load_sim, threshold_choice, views_binding, LightingArg};

#[derive(Args)]
pub struct ServoArgs {
    /// Run in simulation (the rendered camera and a simulated arm).
    // The hardware path's flags are refused with it by name: their `requires = "robot"`
    // alone let `--sim --calib FILE` through.
    #[arg(
        long,
        required_unless_present = "robot",
        conflicts_with_all = ["robot", "calib", "dry_run", "record", "fake_stall"]
    )]
    pub sim: bool,
    /// Run on the hardware interfaces: `ur://HOST` (a UR controller), `fake` / `fake:e-series`
    /// (a fake UR controller in-process on a free loopback address), or `sim`.
    #[arg(long)]
    pub robot: Option<clf::servo::RobotChoice>,
    /// Frames for --robot: a video file (replay), rtsp://..., http://... (MJPEG),
    /// /dev/videoN, or `sim` (rendered at the arm's θ; needs --scene).
    #[arg(long, requires = "robot", default_value = "sim")]
    pub camera: String,
    /// Camera calibration (TOML, see configs/calib.toml); default: the simulated camera.
    #[arg(long, requires = "robot")]
    pub calib: Option<PathBuf>,
    /// Connect, stream state and frames and run the networks without moving the arm.
    #[arg(long, requires = "robot")]
    pub dry_run: bool,
    /// With --robot fake: stall the fake controller's state stream for MS milliseconds every
    /// EVERY_MS (`MS/EVERY_MS`, e.g. `150/500`), while its arm follows the last command: late
    /// steps on demand, for testing the safety layer. The fake also watches the fingertips
    /// at every controller cycle and writes what it saw to fake.json.
    #[arg(long, value_name = "MS/EVERY_MS", requires = "robot")]
    pub fake_stall: Option<clf::hw::fake::Stall>,
    /// Record the camera frames the loop used to this video (.avi: MJPEG, .mp4: H.264),
    /// for replay with --camera FILE.
    #[arg(long, requires = "robot")]
    pub record: Option<PathBuf>,
    /// `network` (needs --global and --local) or `oracle` (the exact cLf).
    #[arg(long, value_enum, default_value_t = PolicyArg::Network)]
    pub policy: PolicyArg,
    /// Global network checkpoint (best.safetensors of `clf train` on global views).
    #[arg(long)]
    pub global: Option<PathBuf>,
    /// Local network checkpoint.
    #[arg(long)]
    pub local: Option<PathBuf>,
    /// A fine local stage: a local network on a tighter crop (`--fine-crop`) that takes the
    /// local estimate below its calibrated ζ, `<fine stem>.thresholds.json`
    /// (docs/servo.md "The fine local stage").
    #[arg(long, requires_all = ["local", "fine_crop"])]
    pub fine: Option<PathBuf>,
    /// The side (raw pixels) of the fine stage's crop, as its training data's
    /// `views.local_crop`.
    #[arg(long, value_name = "PX", requires = "fine")]
    pub fine_crop: Option<usize>,
    /// Below ζ_f the fine stage joins the local estimate instead of taking it over: the
    /// mean of both networks' V̂ and ∂V̂.
    #[arg(long, requires = "fine")]
    pub fine_blend: bool,
    /// Scene file (TOML, may hold [[events]]).
    #[arg(long, conflicts_with = "scene_seed")]
    pub scene: Option<PathBuf>,
    /// A random scene (1–3 cubes as in the paper) from this seed.
    #[arg(long = "seed")]
    pub scene_seed: Option<u64>,
    /// Start from a random pose above the workspace instead of the scene's start_theta.
    #[arg(long)]
    pub random_start: bool,
    /// ζ, ρ and the convergence value for the networks: `auto` (the calibrated
    /// `<local>.thresholds.json` of `clf thresholds` when there is one, else the config's),
    /// `config`, or a thresholds file.
    #[arg(long, default_value = "auto")]
    pub thresholds: String,
    /// Servo settings (default: built in, as configs/servo.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Simulation config (world, camera, views).
    #[arg(long)]
    pub sim_config: Option<PathBuf>,
    /// Control period in seconds, or `auto` (simulated time follows the loop's wall time).
    #[arg(long)]
    pub period: Option<String>,
    /// Timeout (simulated s).
    #[arg(long)]
    pub timeout: Option<f64>,
    #[arg(long, value_enum)]
    pub lighting: Option<LightingArg>,
    /// Seed of the camera noise (and of the random start).
    #[arg(long, default_value_t = 0)]
    pub noise_seed: u64,
    /// Draw the camera noise and the --shift as trial INDEX of `clf eval --table2 --seed
    /// SEED` draws them (`SEED/INDEX`), at Table II's period, 0.02857142857142857 s, unless
    /// --period says otherwise (a table run with its own `--period`: give the same): with that
    /// trial's scene (its `failures/*/scene.toml`, or `clf scene trial`) the trial replays
    /// step for step.
    #[arg(long, value_name = "SEED/INDEX", conflicts_with_all = ["noise_seed", "robot"])]
    pub trial: Option<String>,
    /// Simulation only: shift the world away from the one the networks were trained in:
    /// `realistic`, or `key=value,…` (camera_mm, camera_deg, focal_pct, principal_px,
    /// distortion_k1, latency_ms, lag_ms, jitter_ms, noise, blur, jpeg, exposure,
    /// white_balance, light, distractors, encoder_deg, cube_mm, shadows, texture, specular,
    /// raw_pixels; docs/reality-gap.md), drawn from --noise-seed (or as --trial draws it).
    #[arg(long, conflicts_with = "robot")]
    pub shift: Option<String>,
    /// libtorch's intra-op threads for the networks (default: 1 with --robot, libtorch's own,
    /// one per core, in simulation). With more than one, a step waits for every worker, and
    /// on a machine shared with other work one the scheduler has parked makes the step miss
    /// its deadline (docs/hardware.md "Under load").
    #[arg(long, value_parser = clap::value_parser!(i32).range(1..=256))]
    pub threads: Option<i32>,
    /// Skip servo.gif.
    #[arg(long)]
    pub no_animation: bool,
    /// Replace an earlier run in --out (its files are removed first; without it such a
    /// folder is refused).
    #[arg(long)]
    pub force: bool,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PolicyArg {
    Network,
    Oracle,
}

/// What `clf servo` prints once its SIGINT / SIGTERM handler is installed.
pub const INTERRUPT_HINT: &str =
    "clf servo: Ctrl-C stops the run at its next step (the arm held, the run written)";

pub fn run(args: ServoArgs) -> Result<()> {
    super::claim_run_folder(&args.out, &super::SERVO_RUN_FILES, args.force)?;
    let shift = match &args.shift {
        Some(spec) => clf::servo::ShiftSpec::parse(spec, "--shift")?,
        None => clf::servo::ShiftSpec::none(),
    };
    // Ctrl-C / SIGTERM end the run at its next step: the arm stopped, trace and summary
    // written (outcome "stopped"), exit non-zero. The line below is printed once the handler
    // is in place, so a signal after it is always answered (tests wait for it).
    clf::interrupt::install()?;
    eprintln!("{INTERRUPT_HINT}");
    if let Some(n) = args.threads.or(args.robot.is_some().then_some(1)) {
        tch::set_num_threads(n);
    }
    let mut cfg = servo_config(&args)?;
    let policy = policy_choice(&args)?;
    if let clf::servo::PolicyChoice::Network {
        global,
        local,
        fine,
    } = &policy
    {
        let choice = threshold_choice(&args.thresholds);
        let (c, line) = clf::servo::resolve_thresholds(&choice, &cfg, global, local)?;
        eprintln!("clf servo: {line}");
        cfg = c;
        if let Some(fine) = fine {
            eprintln!("clf servo: {}", fine.describe());
            cfg = fine.apply(&cfg);
        }
    }
    let (noise_seed, shift_draw) = match &args.trial {
        Some(t) => {
            let (seed, index) = parse_trial(t)?;
            (clf::eval::trial_noise_seed(seed, index), (seed, index))
        }
        None => (args.noise_seed, (args.noise_seed, 0)),
    };
    let scene = match (&args.scene, args.scene_seed) {
        (Some(p), _) => clf::servo::SceneChoice::File(p.clone()),
        (None, Some(s)) => clf::servo::SceneChoice::Seed(s),
        (None, None) if args.robot.is_some() => clf::servo::SceneChoice::Unknown,
        (None, None) => anyhow::bail!("give a scene: --scene FILE or --seed N"),
    };
    let opts = clf::servo::ServoOptions {
        policy,
        scene,
        random_start: args.random_start,
        lighting: args.lighting.map(Into::into),
        seed: noise_seed,
        config: cfg,
        sim: load_sim(&args.sim_config)?,
        sim_views_binding: views_binding(&args.sim_config)?,
        shift,
        shift_draw,
        out: args.out.clone(),
        animate: !args.no_animation,
        progress: std::io::IsTerminal::is_terminal(&std::io::stderr()),
    };
    let summary = match args.robot {
        Some(robot) => {
            let hw = clf::servo::HardwareOptions {
                robot,
                camera: clf::servo::CameraChoice::parse(&args.camera),
                calib: args.calib,
                dry_run: args.dry_run,
                record: args.record,
                fake_stall: args.fake_stall,
            };
            let episode = clf::servo::run_hardware(&opts, &hw)?;
            println!("{}", serde_json::to_string_pretty(&episode.summary)?);
            eprintln!(
                "wrote trace.jsonl, summary.json, clf.png, final.png to {}",
                args.out.display()
            );
            episode.summary
        }
        None => {
            let (episode, files) = clf::servo::run_servo(&opts)?;
            println!("{}", serde_json::to_string_pretty(&episode.summary)?);
            let animation = files.animation.map(|p| format!(", {}", p.display()));
            eprintln!(
                "wrote {}, {}, {}{}",
                files.trace.display(),
                files.summary.display(),
                files.plot.display(),
                animation.unwrap_or_default()
            );
            episode.summary
        }
    };
    exit_if_interrupted();
    anyhow::ensure!(!summary.error, "{}", summary.reason);
    Ok(())
}

/// The servo config: `--config` (or the built-in one) with `--period` (with `--trial` and no
/// `--period`, Table II's) and `--timeout`;
/// an out-of-range value is refused naming the flag or the file's field.
fn servo_config(args: &ServoArgs) -> Result<clf::servo::ServoConfig> {
    let mut cfg = match &args.config {
        Some(p) => clf::servo::ServoConfig::from_file(p)?,
        None => clf::servo::ServoConfig::default(),
    };
    if let Some(p) = &args.period {
        cfg.control.period_s = match p.as_str() {
            "auto" => clf::servo::Period::Auto(clf::servo::AutoPeriod::Auto),
            s => clf::servo::Period::Fixed(
                s.parse()
                    .with_context(|| format!("--period: '{s}' is not a number or 'auto'"))?,
            ),
        };
    } else if args.trial.is_some() {
        // A replay of a Table II trial steps as the table did.
        cfg.control.period_s = clf::servo::Period::Fixed(clf::eval::TABLE2_PERIOD_S);
    }
    if let Some(t) = args.timeout {
        cfg.control.timeout_s = t;
    }
    cfg.check().map_err(|(field, message)| {
        let flag = match field {
            "control.period_s" if args.period.is_some() => Some("--period"),
            "control.timeout_s" if args.timeout.is_some() => Some("--timeout"),
            _ => None,
        };
        super::servo_config_error(flag, &args.config, field, message)
    })?;
    Ok(cfg)
}

/// `--policy` with the checkpoints it needs (and none it does not use).
fn policy_choice(args: &ServoArgs) -> Result<clf::servo::PolicyChoice> {
    let (global, local) = (&args.global, &args.local);
    Ok(match args.policy {
        PolicyArg::Oracle => {
            anyhow::ensure!(
                global.is_none() && local.is_none(),
                "--global and --local are the network policy's checkpoints; --policy oracle uses none (drop them, or use --policy network)"
            );
            clf::servo::PolicyChoice::Oracle
        }
        PolicyArg::Network => clf::servo::PolicyChoice::Network {
            global: global
                .clone()
                .context("--policy network needs --global CHECKPOINT")?,
            local: local
                .clone()
                .context("--policy network needs --local CHECKPOINT")?,
            fine: clf::servo::FineSpec::from_flags(
                args.fine.as_deref(),
                args.fine_crop,
                global.as_deref(),
                "--fine",
                args.fine_blend,
            )?,
        },
    })
}

/// After an interrupted run has written its outputs: exit 130, as a shell expects of SIGINT.
fn exit_if_interrupted() {
    if clf::interrupt::requested() {
        eprintln!("clf servo: interrupted; the arm was stopped and the run's outputs written");
        std::process::exit(130);
    }
}

/// `--trial SEED/INDEX`.
fn parse_trial(s: &str) -> Result<(u64, usize)> {
    let parsed = s
        .split_once('/')
        .and_then(|(a, b)| Some((a.trim().parse().ok()?, b.trim().parse().ok()?)));
    parsed.ok_or_else(|| {
        anyhow::anyhow!(
            "--trial: '{s}' is not SEED/INDEX (two non-negative integers, e.g. 2019/34: trial 34 of `clf eval --table2 --seed 2019`)"
        )
    })
}
