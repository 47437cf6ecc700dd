//! The `clf` command line: parses arguments and wires library calls together.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use serde_json::json;

use clf::clf::{descend, ClfParams, DescentOptions, LabelJson, Labeller, PoseError};
use clf::robot::{check_joint_angles, RobotModel, UrGeometry};
use clf::scene::SceneSpec;
use clf::se3::{pose_from_row_major, to_rows};

#[derive(Parser)]
#[command(
    name = "clf",
    version,
    about = "Learned control Lyapunov functions for visual reaching (Zhuang, Leitner, Mahony)"
)]
struct Cli {
    /// Robot URDF (default: the shipped models/ur5.urdf, embedded in the binary).
    #[arg(long, global = true)]
    urdf: Option<PathBuf>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Kinematics of the arm, printed as JSON (metres, radians, row-major 4x4 matrices).
    Kin {
        #[command(subcommand)]
        command: KinCommand,
    },
    /// cLf label (V, dV, nearest goal) of a scene at a joint configuration, as JSON.
    Label {
        /// Scene file (TOML) with [[cubes]].
        #[arg(long)]
        scene: PathBuf,
        /// Joint angles, 6 comma-separated radians.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        theta: Vec<f64>,
        /// η of the metric M = diag(1, η) (eq. 4).
        #[arg(long, default_value_t = ClfParams::DEFAULT_ETA)]
        eta: f64,
        /// Use one grasp frame per cube instead of its four yaw-symmetric frames.
        #[arg(long)]
        no_symmetry: bool,
    },
    /// Main job until the servo exists: closed-loop descent on the exact cLf from a scene.
    Demo {
        /// Scene file (default: configs/scenes/demo.toml, embedded).
        #[arg(long)]
        scene: Option<PathBuf>,
        #[arg(long, default_value_t = ClfParams::DEFAULT_ETA)]
        eta: f64,
        /// Control period (s).
        #[arg(long, default_value_t = 0.02)]
        dt: f64,
        /// Simulated duration (s).
        #[arg(long, default_value_t = 8.0)]
        duration: f64,
    },
    /// Render a scene from the paper's camera: raw.png, global.png, local.png.
    Render {
        /// Scene file (TOML).
        #[arg(long)]
        scene: PathBuf,
        /// Joint angles (default: the scene's start_theta, else home).
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        theta: Option<Vec<f64>>,
        /// Output folder (created).
        #[arg(long)]
        out: PathBuf,
        /// Simulation config (world, camera, views); default: built in.
        #[arg(long)]
        sim: Option<PathBuf>,
        /// Lighting preset (default: the scene's, else day).
        #[arg(long, value_enum)]
        lighting: Option<LightingArg>,
        /// Randomise the appearance (training mode) with this seed; otherwise the preset.
        #[arg(long)]
        randomize: bool,
        /// Seed of the noise and randomisation.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Scene files.
    Scene {
        #[command(subcommand)]
        command: SceneCommand,
    },
    /// Generate a dataset (section IV-A): sampled scenes and poses, rendered views, cLf labels,
    /// sharded safetensors files and a manifest.
    GenDataset {
        /// Dataset config (configs/paper.toml, configs/cpu.toml, configs/tiny.toml).
        #[arg(long)]
        config: PathBuf,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        #[arg(long, value_enum, default_value_t = ViewArg::Global)]
        view: ViewArg,
        /// Finish an interrupted run: keep its complete shards, redo the partial one.
        #[arg(long)]
        resume: bool,
        /// Generate only the slice k/n of the shards (k in 0..n), for cluster job arrays;
        /// merge with `clf dataset merge`.
        #[arg(long)]
        shard: Option<String>,
        /// Override the config's seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Override the number of samples of the chosen view.
        #[arg(long)]
        samples: Option<usize>,
        /// Stop after writing this many new shards, without a manifest (to test resuming).
        #[arg(long, hide = true)]
        max_new_shards: Option<usize>,
    },
    /// Datasets: inspect, merge slices, verify.
    Dataset {
        #[command(subcommand)]
        command: DatasetCommand,
    },
    /// Train one cLf regressor (global or local, as the dataset says) on libtorch.
    Train {
        /// Training config (configs/train_cpu.toml, configs/train_paper.toml, ...).
        #[arg(long)]
        config: PathBuf,
        /// Dataset folder (from `clf gen-dataset`).
        #[arg(long)]
        data: PathBuf,
        /// Output folder: last/best checkpoints, metrics.jsonl, loss.png.
        #[arg(long)]
        out: PathBuf,
        /// Siamese regression: L = ℓ_D + γ ℓ_C (eq. 10); without it γ = 0 (vanilla).
        #[arg(long)]
        siamese: bool,
        /// Continue the run in --out exactly where it stopped.
        #[arg(long)]
        resume: bool,
        /// Torchvision-named ResNet18 weights (safetensors or .ot) for the trunk.
        #[arg(long)]
        pretrained: Option<PathBuf>,
        /// Override the config's maximum number of epochs.
        #[arg(long)]
        epochs: Option<usize>,
        /// Override a config value: `--set model.coord_channels=true --set train.lr=5e-4`
        /// (dotted key, TOML value; repeatable). Recorded in the checkpoint's config.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
    },
    /// Evaluate: `--table1` (learning results on the held-out 10 %) and `--table2` (the
    /// grasping trials in simulation: Siamese vs vanilla, the oracle as upper bound).
    Eval {
        /// Table I: RMSE and mean relative error of V̂ and ∂V̂.
        #[arg(long)]
        table1: bool,
        /// Table II: grasp success and pose error over the trial protocol.
        #[arg(long)]
        table2: bool,
        /// Dataset folder (Table I).
        #[arg(long)]
        data: Option<PathBuf>,
        /// Checkpoints for Table I (`best.safetensors` of a training run); repeat for several.
        #[arg(long = "model")]
        models: Vec<PathBuf>,
        /// Table I: the near-goal subset holds the held-out samples with true V_η below this.
        #[arg(long, default_value_t = clf::eval::Table1Options::default().near_goal)]
        near_goal: f64,
        /// Table I: seed of the image permutation of the vision diagnostic.
        #[arg(long, default_value_t = clf::eval::Table1Options::default().permute_seed)]
        permute_seed: u64,
        /// Table II: the Siamese global and local checkpoints.
        #[arg(long, requires = "siamese_local")]
        siamese_global: Option<PathBuf>,
        #[arg(long, requires = "siamese_global")]
        siamese_local: Option<PathBuf>,
        /// Table II: the vanilla (γ = 0) global and local checkpoints.
        #[arg(long, requires = "vanilla_local")]
        vanilla_global: Option<PathBuf>,
        #[arg(long, requires = "vanilla_global")]
        vanilla_local: Option<PathBuf>,
        /// Table II: number of trials per condition (a multiple of 3).
        #[arg(long, default_value_t = 60)]
        trials: usize,
        /// Table II: lighting conditions, each a set of the same trials.
        #[arg(long, value_enum, value_delimiter = ',', default_value = "day,night")]
        lighting: Vec<LightingArg>,
        /// Table II: seed of the trials (scenes and start poses).
        #[arg(long, default_value_t = 2019)]
        seed: u64,
        /// Table II: where the trials start: `paper` (the tool 20–45 cm above the table over
        /// the workspace's middle) or `low` (5–15 cm above the table anywhere over the
        /// workspace, where the safety filter acts).
        #[arg(long, value_enum, default_value = "paper")]
        starts: StartsArg,
        /// Table II: control period (s).
        #[arg(long, default_value_t = 1.0 / 35.0)]
        period: f64,
        /// Table II: servo settings (default: built in).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Table II: worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Table II: ζ, ρ and the convergence value of each network pair: `auto` (the
        /// calibrated `<local>.thresholds.json` of `clf thresholds` when there is one, else
        /// the servo config's), `config`, or a thresholds file.
        #[arg(long, default_value = "auto")]
        thresholds: String,
        /// Where to write table1.{json,md} / table2.{json,md,png} and failures/.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Closed-loop reaching and grasping: θ̇ = −μ ∂V̂ (eq. 3) with the global → local hot swap.
    /// Writes trace.jsonl, summary.json, clf.png, servo.gif and scene.toml to --out.
    Servo {
        /// Run in simulation (the rendered camera and a simulated arm).
        #[arg(long, required_unless_present = "robot", conflicts_with = "robot")]
        sim: bool,
        /// Run on the hardware interfaces: `ur://HOST` (a UR controller), `fake` / `fake:e-series`
        /// (a fake UR controller in-process on a free loopback address), or `sim`.
        #[arg(long)]
        robot: Option<clf::servo::RobotChoice>,
        /// Frames for --robot: a video file (replay), rtsp://..., http://... (MJPEG),
        /// /dev/videoN, or `sim` (rendered at the arm's θ; needs --scene).
        #[arg(long, requires = "robot", default_value = "sim")]
        camera: String,
        /// Camera calibration (TOML, see configs/calib.toml); default: the simulated camera.
        #[arg(long, requires = "robot")]
        calib: Option<PathBuf>,
        /// Connect, stream state and frames and run the networks without moving the arm.
        #[arg(long, requires = "robot")]
        dry_run: bool,
        /// Record the camera frames the loop used to this video (.avi: MJPEG, .mp4: H.264),
        /// for replay with --camera FILE.
        #[arg(long, requires = "robot")]
        record: Option<PathBuf>,
        /// `network` (needs --global and --local) or `oracle` (the exact cLf).
        #[arg(long, value_enum, default_value_t = PolicyArg::Network)]
        policy: PolicyArg,
        /// Global network checkpoint (best.safetensors of `clf train` on global views).
        #[arg(long)]
        global: Option<PathBuf>,
        /// Local network checkpoint.
        #[arg(long)]
        local: Option<PathBuf>,
        /// Scene file (TOML, may hold [[events]]).
        #[arg(long, conflicts_with = "scene_seed")]
        scene: Option<PathBuf>,
        /// A random scene (1–3 cubes as in the paper) from this seed.
        #[arg(long = "seed")]
        scene_seed: Option<u64>,
        /// Start from a random pose above the workspace instead of the scene's start_theta.
        #[arg(long)]
        random_start: bool,
        /// ζ, ρ and the convergence value for the networks: `auto` (the calibrated
        /// `<local>.thresholds.json` of `clf thresholds` when there is one, else the config's),
        /// `config`, or a thresholds file.
        #[arg(long, default_value = "auto")]
        thresholds: String,
        /// Servo settings (default: built in, as configs/servo.toml).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Simulation config (world, camera, views).
        #[arg(long)]
        sim_config: Option<PathBuf>,
        /// Control period in seconds, or `auto` (simulated time follows the loop's wall time).
        #[arg(long)]
        period: Option<String>,
        /// Timeout (simulated s).
        #[arg(long)]
        timeout: Option<f64>,
        #[arg(long, value_enum)]
        lighting: Option<LightingArg>,
        /// Seed of the camera noise (and of the random start).
        #[arg(long, default_value_t = 0)]
        noise_seed: u64,
        /// Skip servo.gif.
        #[arg(long)]
        no_animation: bool,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
    },
    /// UR controller tools.
    Ur {
        #[command(subcommand)]
        command: UrCommand,
    },
    /// Fit the camera extrinsics to (θ, tool pixel) pairs with the robot's forward kinematics
    /// and write a calibration file; prints the reprojection error.
    Calibrate {
        /// CSV, one pair per line: θ1..θ6 (rad), u, v (px); '#' comments.
        #[arg(long)]
        pairs: PathBuf,
        /// Intrinsics (camera_matrix, dist_coeffs, image_size): clf's TOML, or OpenCV / ROS
        /// camera_info YAML (.yaml); extrinsics in it are ignored. Default: the simulated camera.
        #[arg(long)]
        intrinsics: Option<PathBuf>,
        /// Where to write the calibration.
        #[arg(long)]
        out: PathBuf,
    },
    /// Measure ζ, ρ and the convergence value of a network pair on validation episodes
    /// (never Table II's seed) and write them beside the local checkpoint
    /// (`<local>.thresholds.json`), where `clf servo` and `clf eval --table2` find them.
    Thresholds {
        /// The global and local checkpoints.
        #[arg(long)]
        global: PathBuf,
        #[arg(long)]
        local: PathBuf,
        /// Validation episodes (Table II's kind of trial: 1-3 cubes, day and night alternating).
        #[arg(long, default_value_t = 30)]
        episodes: usize,
        /// Seed of the validation episodes (2019, Table II's, is refused).
        #[arg(long, default_value_t = 7)]
        seed: u64,
        /// Control period of the exact-cLf descent the states are taken from (s).
        #[arg(long, default_value_t = 1.0 / 35.0)]
        period: f64,
        /// Query the networks at every this-many-th state.
        #[arg(long, default_value_t = 2)]
        stride: usize,
        /// True V_η below this counts as "at the goal".
        #[arg(long, default_value_t = 0.02)]
        goal_band: f64,
        /// Where to write (default: beside the local checkpoint).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Copy a checkpoint (weights + JSON) for shipping, optionally as f16 (`--half`).
    Export {
        /// The checkpoint's weights (e.g. runs/cpu/global-siamese/best.safetensors).
        #[arg(long)]
        checkpoint: PathBuf,
        /// Destination weights file; the JSON goes beside it.
        #[arg(long)]
        out: PathBuf,
        /// Store the weights as f16 (half the size; loaded back as f32).
        #[arg(long)]
        half: bool,
    },
    /// Quick in-process benchmark of the hot paths.
    Bench {
        /// Print JSON: name -> nanoseconds per call, plus the thread count.
        #[arg(long)]
        json: bool,
        /// Milliseconds per timing round.
        #[arg(long, default_value_t = 40)]
        round_ms: u64,
        /// libtorch CPU threads for the network benchmarks (0 = libtorch's default).
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Which groups to run.
        #[arg(
            long,
            value_enum,
            value_delimiter = ',',
            default_value = "kinematics,render,network,servo,barrier"
        )]
        suite: Vec<BenchSuite>,
    },
    /// What libtorch this build links, and which devices it sees.
    Info,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum PolicyArg {
    Network,
    Oracle,
}

#[derive(Subcommand)]
enum SceneCommand {
    /// Sample a random scene as in the paper (cubes present with p = 0.7, uniform
    /// positions and yaws, no overlap) and write it as TOML.
    Sample {
        #[arg(long)]
        seed: u64,
        /// Output file (default: stdout).
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long, value_enum, default_value_t = LightingArg::Day)]
        lighting: LightingArg,
        #[arg(long)]
        sim: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum DatasetCommand {
    /// Counts and label statistics as JSON, and a preview grid PNG of random samples.
    Inspect {
        dir: PathBuf,
        /// Preview image (default: DIR/preview.png).
        #[arg(long)]
        preview: Option<PathBuf>,
        /// Samples in the preview grid.
        #[arg(long, default_value_t = 16)]
        count: usize,
    },
    /// Merge the slice manifests of `--shard k/n` runs into manifest.json.
    Merge { dir: PathBuf },
    /// Check every shard against the manifest's checksums.
    Verify { dir: PathBuf },
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum StartsArg {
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

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum BenchSuite {
    Kinematics,
    Render,
    Network,
    Servo,
    /// The control-barrier safety filter per control step.
    Barrier,
}

#[derive(Clone, Copy, ValueEnum)]
enum ViewArg {
    Global,
    Local,
}

#[derive(Clone, Copy, ValueEnum)]
enum LightingArg {
    Day,
    Night,
}

impl From<LightingArg> for clf::scene::Lighting {
    fn from(l: LightingArg) -> Self {
        match l {
            LightingArg::Day => clf::scene::Lighting::Day,
            LightingArg::Night => clf::scene::Lighting::Night,
        }
    }
}

#[derive(Subcommand)]
enum UrCommand {
    /// A fake UR controller: RTDE (30004), dashboard (29999) and script ports (30001-30003)
    /// on HOST, joints integrating the commanded velocities. Runs until interrupted.
    Fake {
        /// Address to bind (a loopback address of its own, e.g. 127.0.0.7).
        #[arg(long, default_value = "127.0.0.1")]
        host: std::net::IpAddr,
        /// `cb3` (125 Hz) or `e-series` (500 Hz).
        #[arg(long, default_value = "cb3")]
        series: clf::hw::fake::Series,
        /// Joint angles at power-up, 6 comma-separated radians (default: home).
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        start_theta: Option<Vec<f64>>,
    },
    /// Measure the controller: the timing of its RTDE state stream (period, jitter, missed
    /// cycles) and, with --move, the latency from a velocity command to the first state that
    /// shows it (joint 6 stepped back and forth at --speed). Prints JSON.
    Probe {
        #[arg(long)]
        host: String,
        /// How long to record the state stream (s).
        #[arg(long, default_value_t = 10.0)]
        seconds: f64,
        /// Also time command responses (moves joint 6 by ±speed × 0.3 s per trial).
        #[arg(long = "move")]
        move_wrist: bool,
        /// rad/s (at most 0.25).
        #[arg(long, default_value_t = 0.05)]
        speed: f64,
        #[arg(long, default_value_t = 10)]
        trials: usize,
    },
    /// Move one joint at a constant speed through clf's speedj program, then stop: checks the
    /// connection, the program and the direction of a joint. Speed at most 0.25 rad/s.
    Jog {
        /// The controller's address.
        #[arg(long)]
        host: String,
        /// Joint 1-6.
        #[arg(long)]
        joint: usize,
        /// rad/s (|speed| <= 0.25).
        #[arg(long, allow_hyphen_values = true)]
        speed: f64,
        /// How long (s).
        #[arg(long, default_value_t = 1.0)]
        seconds: f64,
    },
}

#[derive(Subcommand)]
enum KinCommand {
    /// Forward kinematics: {"joints": [six 4x4], "flange": 4x4, "tool": 4x4}.
    Fk {
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        theta: Vec<f64>,
    },
    /// Velocity Jacobian of the tool frame {H}, rows (Ω, V): {"jacobian": 6x6}.
    Jacobian {
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        theta: Vec<f64>,
        #[arg(long, value_enum, default_value_t = JacobianFrame::Body)]
        frame: JacobianFrame,
    },
    /// Analytic inverse kinematics: {"solutions": [[6 angles], ...]} within joint limits.
    Ik {
        /// 16 comma-separated numbers: the target pose as a row-major 4x4 matrix.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        pose: Vec<f64>,
        #[arg(long, value_enum, default_value_t = IkFrame::Tool)]
        frame: IkFrame,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum JacobianFrame {
    /// J(θ) of the paper: twist of X_H expressed in {H}.
    Body,
    /// Angular velocity and tool-origin velocity in the base frame.
    Base,
}

#[derive(Clone, Copy, ValueEnum)]
enum IkFrame {
    /// The pose is the tool frame {H}.
    Tool,
    /// The pose is UR's flange (tool0).
    Flange,
}

const DEMO_SCENE: &str = include_str!("../configs/scenes/demo.toml");

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn load_model(urdf: &Option<PathBuf>) -> Result<RobotModel> {
    Ok(match urdf {
        Some(p) => RobotModel::from_urdf_file(p)?,
        None => RobotModel::ur5(),
    })
}

fn print_json(v: &serde_json::Value) {
    println!(
        "{}",
        serde_json::to_string(v).expect("JSON values serialise")
    );
}

fn run(cli: Cli) -> Result<()> {
    let model = load_model(&cli.urdf)?;
    let chain = &model.chain.clone();
    match cli.command {
        Command::Kin { command } => match command {
            KinCommand::Fk { theta } => {
                let theta = check_joint_angles(&theta, "--theta")?;
                let f = chain.forward_kinematics(&theta);
                let joints: Vec<_> = f.joints_in_base.iter().map(to_rows).collect();
                print_json(&json!({
                    "joints": joints,
                    "flange": to_rows(&f.flange_in_base),
                    "tool": to_rows(&f.tool_in_base),
                }));
            }
            KinCommand::Jacobian { theta, frame } => {
                let theta = check_joint_angles(&theta, "--theta")?;
                let j = match frame {
                    JacobianFrame::Body => chain.jacobian_body(&theta),
                    JacobianFrame::Base => chain.jacobian_base(&theta),
                };
                let rows: Vec<Vec<f64>> =
                    j.row_iter().map(|r| r.iter().copied().collect()).collect();
                print_json(&json!({ "jacobian": rows }));
            }
            KinCommand::Ik { pose, frame } => {
                let pose = pose_from_row_major(&pose).context("--pose")?;
                let ur = UrGeometry::from_chain(chain)?;
                let sols = match frame {
                    IkFrame::Tool => ur.solve_tool(&pose),
                    IkFrame::Flange => ur.solve_flange(&pose),
                };
                let sols: Vec<Vec<f64>> =
                    sols.iter().map(|q| q.iter().copied().collect()).collect();
                print_json(&json!({ "solutions": sols }));
            }
        },
        Command::Label {
            scene,
            theta,
            eta,
            no_symmetry,
        } => {
            let theta = check_joint_angles(&theta, "--theta")?;
            let params = clf_params(eta)?;
            let spec = SceneSpec::from_file(&scene)?;
            let labeller = Labeller::new(chain.clone(), params, !no_symmetry);
            let label = labeller
                .label(&spec.cubes(), &theta)
                .with_context(|| format!("{}", scene.display()))?;
            print_json(&serde_json::to_value(LabelJson::from(&label))?);
        }
        Command::Demo {
            scene,
            eta,
            dt,
            duration,
        } => demo(&model, scene, clf_params(eta)?, dt, duration)?,
        Command::Bench {
            json,
            round_ms,
            threads: threads_arg,
            suite,
        } => {
            let round = Duration::from_millis(round_ms);
            let mut results = Vec::new();
            if suite.contains(&BenchSuite::Kinematics) {
                results.extend(clf::bench::run_kinematics(&model, round));
            }
            if suite.contains(&BenchSuite::Render) {
                let sim = clf::render::SimConfig::default();
                let renderer = clf::render::SceneRenderer::new(model.clone(), sim)?;
                results.extend(clf::bench::run_render(&renderer, round));
            }
            if suite.contains(&BenchSuite::Network) {
                if threads_arg > 0 {
                    tch::set_num_threads(threads_arg as i32);
                }
                results.extend(clf::bench::run_network(round));
            }
            if suite.contains(&BenchSuite::Servo) {
                if threads_arg > 0 {
                    tch::set_num_threads(threads_arg as i32);
                }
                results.extend(clf::bench::run_servo(round)?);
            }
            if suite.contains(&BenchSuite::Barrier) {
                results.extend(clf::bench::run_barrier(round)?);
            }
            let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
            if json {
                let mut m = serde_json::Map::new();
                for r in &results {
                    m.insert(r.name.clone(), json!(r.ns_per_call));
                }
                m.insert("threads".into(), json!(threads));
                print_json(&serde_json::Value::Object(m));
            } else {
                println!(
                    "{:<24} {:>14} {:>14}",
                    "benchmark", "ns per call", "calls per s"
                );
                for r in &results {
                    println!(
                        "{:<24} {:>14.1} {:>14.1}",
                        r.name,
                        r.ns_per_call,
                        1e9 / r.ns_per_call
                    );
                }
                println!("({threads} threads available)");
            }
        }
        Command::Render {
            scene,
            theta,
            out,
            sim,
            lighting,
            randomize,
            seed,
        } => render(model, &scene, theta, &out, sim, lighting, randomize, seed)?,
        Command::Scene { command } => match command {
            SceneCommand::Sample {
                seed,
                out,
                lighting,
                sim,
            } => {
                let cfg = load_sim(&sim)?;
                let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(seed);
                let spec = cfg.world.sample_scene(&mut rng, lighting.into());
                let text = format!(
                    "# clf scene sample --seed {seed}\n{}",
                    spec.to_toml_string()
                );
                match out {
                    Some(p) => clf::io::write_atomic(&p, text.as_bytes())?,
                    None => print!("{text}"),
                }
            }
        },
        Command::GenDataset {
            config,
            out,
            view,
            resume,
            shard,
            seed,
            samples,
            max_new_shards,
        } => {
            use clf::dataset::{generate, DatasetConfig, GenerateOptions, ViewKind};
            let mut cfg = DatasetConfig::from_file(&config)?;
            let view = match view {
                ViewArg::Global => ViewKind::Global,
                ViewArg::Local => ViewKind::Local,
            };
            if let Some(s) = seed {
                cfg.dataset.seed = s;
            }
            if let Some(n) = samples {
                anyhow::ensure!(n > 0, "--samples: must be at least 1");
                match view {
                    ViewKind::Global => cfg.dataset.global_samples = n,
                    ViewKind::Local => cfg.dataset.local_samples = n,
                }
            }
            let slice = shard.map(|s| parse_slice(&s)).transpose()?;
            let opts = GenerateOptions {
                view,
                out: out.clone(),
                resume,
                slice,
                progress: true,
                max_new_shards,
            };
            let report = generate(&cfg, &opts)?;
            let rate = report.new_samples as f64 / report.seconds.max(1e-9);
            eprintln!(
                "{}: {} new shards ({} samples, {rate:.1} samples/s on {} threads), {} kept from an earlier run, {:.1} s",
                out.display(),
                report.new_shards,
                report.new_samples,
                rayon::current_num_threads(),
                report.reused_shards,
                report.seconds
            );
            if let Some(m) = &report.manifest {
                print_json(&json!({
                    "out": out.display().to_string(),
                    "view": format!("{:?}", m.view).to_lowercase(),
                    "samples": m.samples,
                    "shards": m.shards.len(),
                    "ik_rejections": m.ik_rejections,
                    "new_samples": report.new_samples,
                    "seconds": report.seconds,
                    "samples_per_second": rate,
                    "slice": m.slice,
                }));
            }
        }
        Command::Dataset { command } => match command {
            DatasetCommand::Inspect {
                dir,
                preview,
                count,
            } => {
                let preview = preview.unwrap_or_else(|| dir.join("preview.png"));
                let r = clf::dataset::inspect(&dir, Some(&preview), count)?;
                print_json(&serde_json::to_value(&r)?);
                eprintln!("preview: {}", preview.display());
            }
            DatasetCommand::Merge { dir } => {
                let m = clf::dataset::merge_slices(&dir)?;
                print_json(&json!({"samples": m.samples, "shards": m.shards.len()}));
            }
            DatasetCommand::Verify { dir } => {
                let ds = clf::dataset::Dataset::open(&dir)?;
                for k in 0..ds.manifest.shards.len() {
                    ds.shard(k)?;
                }
                print_json(
                    &json!({"samples": ds.len(), "shards": ds.manifest.shards.len(), "ok": true}),
                );
            }
        },
        Command::Train {
            config,
            data,
            out,
            siamese,
            resume,
            pretrained,
            epochs,
            overrides,
        } => {
            let cfg = clf::train::TrainConfig::from_file_with(&config, &overrides)?;
            let opts = clf::train::TrainOptions {
                data,
                out: out.clone(),
                siamese,
                resume,
                pretrained,
                epochs,
                progress: true,
            };
            let r = clf::train::train(&cfg, &opts)?;
            print_json(&json!({
                "out": out.display().to_string(),
                "epochs": r.state.epoch,
                "best_epoch": r.state.best_epoch,
                "best_eval_loss": r.state.best_eval_loss,
                "stopped_early": r.state.stopped_early,
                "best": r.best.display().to_string(),
                "last_epoch": r.history.last(),
            }));
        }
        Command::Eval {
            table1,
            table2,
            data,
            models,
            near_goal,
            permute_seed,
            siamese_global,
            siamese_local,
            vanilla_global,
            vanilla_local,
            trials,
            lighting,
            seed,
            starts,
            period,
            config,
            threads,
            thresholds,
            out,
        } => {
            anyhow::ensure!(table1 || table2, "choose a table: --table1 and/or --table2");
            if table1 {
                let data = data.context("--table1 needs --data DATASET")?;
                anyhow::ensure!(
                    !models.is_empty(),
                    "--table1 needs --model CHECKPOINT (repeatable)"
                );
                anyhow::ensure!(
                    near_goal > 0.0 && near_goal.is_finite(),
                    "--near-goal {near_goal}: must be a positive V_η"
                );
                let opts = clf::eval::Table1Options {
                    near_goal,
                    permute_seed,
                };
                let rows = clf::eval::table1(&data, &models, &opts)?;
                let table = clf::eval::table1_markdown(&rows);
                // Files first: printing to a closed pipe (`| head`) must not lose them.
                if let Some(dir) = &out {
                    std::fs::create_dir_all(dir).with_context(|| format!("{}", dir.display()))?;
                    let json = serde_json::to_string_pretty(&rows)?;
                    clf::io::write_atomic(&dir.join("table1.json"), json.as_bytes())?;
                    clf::io::write_atomic(&dir.join("table1.md"), table.as_bytes())?;
                }
                println!("{table}");
            }
            if table2 {
                let out = out.context("--table2 needs --out DIR")?;
                let mut cfg = match &config {
                    Some(p) => clf::servo::ServoConfig::from_file(p)?,
                    None => clf::servo::ServoConfig::default(),
                };
                cfg.control.period_s = clf::servo::Period::Fixed(period);
                cfg.validate(std::path::Path::new("--period"))?;
                let opts = clf::eval::Table2Options {
                    siamese: siamese_global.zip(siamese_local),
                    vanilla: vanilla_global.zip(vanilla_local),
                    trials,
                    lighting: lighting.into_iter().map(Into::into).collect(),
                    seed,
                    starts: starts.into(),
                    config: cfg,
                    sim: clf::render::SimConfig::default(),
                    out: out.clone(),
                    threads: threads.unwrap_or_else(|| {
                        std::thread::available_parallelism().map_or(1, |n| n.get())
                    }),
                    progress: std::io::IsTerminal::is_terminal(&std::io::stderr()),
                    thresholds: threshold_choice(&thresholds),
                };
                let t = clf::eval::table2(&opts)?;
                for (method, line) in &t.thresholds {
                    eprintln!("{method}: {line}");
                }
                println!("{}", clf::eval::table2_markdown(&t));
                eprintln!(
                    "wrote {}/table2.json, table2.md, table2.png ({:.0} s)",
                    out.display(),
                    t.wall_time_s
                );
            }
        }
        Command::Servo {
            sim: _,
            robot,
            camera,
            calib,
            dry_run,
            record,
            policy,
            global,
            local,
            scene,
            scene_seed,
            random_start,
            thresholds,
            config,
            sim_config,
            period,
            timeout,
            lighting,
            noise_seed,
            no_animation,
            out,
        } => {
            let mut cfg = match &config {
                Some(p) => clf::servo::ServoConfig::from_file(p)?,
                None => clf::servo::ServoConfig::default(),
            };
            if let Some(p) = period {
                cfg.control.period_s =
                    match p.as_str() {
                        "auto" => clf::servo::Period::Auto(clf::servo::AutoPeriod::Auto),
                        s => clf::servo::Period::Fixed(s.parse().with_context(|| {
                            format!("--period: '{s}' is not a number or 'auto'")
                        })?),
                    };
            }
            if let Some(t) = timeout {
                cfg.control.timeout_s = t;
            }
            cfg.validate(std::path::Path::new("command line (--period, --timeout)"))?;
            let policy = match policy {
                PolicyArg::Oracle => clf::servo::PolicyChoice::Oracle,
                PolicyArg::Network => clf::servo::PolicyChoice::Network {
                    global: global.context("--policy network needs --global CHECKPOINT")?,
                    local: local.context("--policy network needs --local CHECKPOINT")?,
                },
            };
            if let clf::servo::PolicyChoice::Network { global, local } = &policy {
                let (c, line) = clf::servo::resolve_thresholds(
                    &threshold_choice(&thresholds),
                    &cfg,
                    global,
                    local,
                )?;
                eprintln!("clf servo: {line}");
                cfg = c;
            }
            let scene = match (scene, scene_seed) {
                (Some(p), _) => clf::servo::SceneChoice::File(p),
                (None, Some(s)) => clf::servo::SceneChoice::Seed(s),
                (None, None) if robot.is_some() => clf::servo::SceneChoice::Unknown,
                (None, None) => anyhow::bail!("give a scene: --scene FILE or --seed N"),
            };
            let opts = clf::servo::ServoOptions {
                policy,
                scene,
                random_start,
                lighting: lighting.map(Into::into),
                seed: noise_seed,
                config: cfg,
                sim: load_sim(&sim_config)?,
                sim_views_binding: sim_config.is_some(),
                out: out.clone(),
                animate: !no_animation,
                progress: std::io::IsTerminal::is_terminal(&std::io::stderr()),
            };
            if let Some(robot) = robot {
                let hw = clf::servo::HardwareOptions {
                    robot,
                    camera: clf::servo::CameraChoice::parse(&camera),
                    calib,
                    dry_run,
                    record,
                };
                let episode = clf::servo::run_hardware(&opts, &hw)?;
                let s = &episode.summary;
                println!("{}", serde_json::to_string_pretty(s)?);
                eprintln!(
                    "wrote trace.jsonl, summary.json, clf.png, final.png to {}",
                    out.display()
                );
                anyhow::ensure!(!s.error, "{}", s.reason);
                return Ok(());
            }
            let (episode, files) = clf::servo::run_servo(&opts)?;
            let s = &episode.summary;
            println!("{}", serde_json::to_string_pretty(s)?);
            eprintln!(
                "wrote {}, {}, {}{}",
                files.trace.display(),
                files.summary.display(),
                files.plot.display(),
                files
                    .animation
                    .map(|p| format!(", {}", p.display()))
                    .unwrap_or_default()
            );
            anyhow::ensure!(!s.error, "{}", s.reason);
        }
        Command::Thresholds {
            global,
            local,
            episodes,
            seed,
            period,
            stride,
            goal_band,
            out,
        } => {
            anyhow::ensure!(episodes >= 3, "--episodes {episodes}: at least 3");
            anyhow::ensure!(
                period > 0.0 && goal_band > 0.0,
                "--period and --goal-band must be positive"
            );
            let opts = clf::eval::CalibrateOptions {
                global,
                local: local.clone(),
                episodes,
                seed,
                sim: clf::render::SimConfig::default(),
                period,
                stride,
                goal_band,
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
        }
        Command::Export {
            checkpoint,
            out,
            half,
        } => {
            let bytes = clf::train::export_checkpoint(&checkpoint, &out, half)?;
            print_json(&json!({"out": out, "bytes": bytes, "half": half}));
        }
        Command::Ur {
            command:
                UrCommand::Fake {
                    host,
                    series,
                    start_theta,
                },
        } => {
            let start = match start_theta {
                Some(t) => check_joint_angles(&t, "--start-theta")?,
                None => clf::robot::JointAngles::from(clf::HOME_THETA),
            };
            let fake = clf::hw::fake::FakeController::start(&clf::hw::fake::FakeConfig {
                host,
                series,
                start_theta: start.into(),
            })?;
            println!(
                "fake UR5 controller ({series:?}, {} Hz) on {host}: RTDE 30004, dashboard 29999, scripts 30001-30003; Ctrl-C to stop",
                series.rate_hz()
            );
            let mut shown = 0;
            loop {
                std::thread::sleep(std::time::Duration::from_millis(100));
                let log = fake.log();
                for line in &log[shown..] {
                    println!("{line}");
                }
                shown = log.len();
            }
        }
        Command::Ur {
            command:
                UrCommand::Jog {
                    host,
                    joint,
                    speed,
                    seconds,
                },
        } => {
            use clf::hw::Robot;
            anyhow::ensure!((1..=6).contains(&joint), "--joint {joint}: give 1 to 6");
            anyhow::ensure!(
                speed.is_finite() && speed.abs() <= 0.25,
                "--speed {speed}: |speed| must be at most 0.25 rad/s"
            );
            anyhow::ensure!(
                seconds.is_finite() && seconds > 0.0 && seconds <= 60.0,
                "--seconds {seconds}: give (0, 60]"
            );
            let mut robot = clf::hw::ur::UrRobot::connect(&clf::hw::ur::UrOptions::new(&host))?;
            println!("connected: {}", robot.describe());
            let start = robot.read_state()?;
            let mut qd = nalgebra::Vector6::zeros();
            qd[joint - 1] = speed;
            let mut last = start;
            while last.t - start.t < seconds {
                robot.command_velocity(&qd)?;
                last = robot.read_state()?;
            }
            robot.stop()?;
            let end = robot.read_state()?;
            print_json(&json!({
                "joint": joint,
                "moved_rad": end.theta[joint - 1] - start.theta[joint - 1],
                "seconds": end.t - start.t,
            }));
        }
        Command::Ur {
            command:
                UrCommand::Probe {
                    host,
                    seconds,
                    move_wrist,
                    speed,
                    trials,
                },
        } => {
            let report = clf::hw::probe::probe(
                &clf::hw::ur::UrOptions::new(&host),
                seconds,
                move_wrist,
                speed,
                trials,
            )?;
            println!("{}", serde_json::to_string_pretty(&report)?);
        }
        Command::Calibrate {
            pairs,
            intrinsics,
            out,
        } => calibrate(&pairs, intrinsics.as_deref(), &out)?,
        Command::Info => print_json(&serde_json::to_value(clf::torch_info::torch_info())?),
    }
    Ok(())
}

/// `clf calibrate`.
fn calibrate(
    pairs: &std::path::Path,
    intrinsics: Option<&std::path::Path>,
    out: &std::path::Path,
) -> Result<()> {
    use clf::hw::calib::{fit_extrinsics, Calibration, Correspondence};
    let model = RobotModel::ur5();
    let intr = match intrinsics {
        Some(p) => Calibration::intrinsics_from_file(p)?,
        None => Calibration::pinhole(clf::render::Camera::from_config(&Default::default())),
    };
    let text = std::fs::read_to_string(pairs).with_context(|| format!("{}", pairs.display()))?;
    let mut corr = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let at = || format!("{}: line {}", pairs.display(), i + 1);
        let v: Vec<f64> = line
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .with_context(|| format!("{}: not a list of numbers", at()))?;
        anyhow::ensure!(
            v.len() == 8,
            "{}: {} values; need θ1..θ6, u, v",
            at(),
            v.len()
        );
        anyhow::ensure!(
            v.iter().all(|x| x.is_finite()),
            "{}: a value is not finite",
            at()
        );
        let theta = check_joint_angles(&v[..6], &at())?;
        let p = model.chain.tool_in_base(&theta).translation.vector;
        corr.push(Correspondence {
            point_in_base: p.into(),
            pixel: [v[6], v[7]],
        });
    }
    let fit = fit_extrinsics(&intr, &corr)?;
    fit.calibration
        .save(out, Some(fit.rms_px), Some(corr.len()))?;
    let c = fit.calibration.camera.camera_in_base;
    print_json(&json!({
        "pairs": corr.len(),
        "rms_px": fit.rms_px,
        "max_px": fit.max_px,
        "iterations": fit.iterations,
        "camera_in_base_xyz_m": [c.translation.x, c.translation.y, c.translation.z],
        "out": out,
    }));
    Ok(())
}

/// `--thresholds auto|config|FILE`.
fn threshold_choice(arg: &str) -> clf::servo::ThresholdChoice {
    match arg {
        "auto" => clf::servo::ThresholdChoice::Auto,
        "config" => clf::servo::ThresholdChoice::Config,
        file => clf::servo::ThresholdChoice::File(PathBuf::from(file)),
    }
}

fn load_sim(sim: &Option<PathBuf>) -> Result<clf::render::SimConfig> {
    Ok(match sim {
        Some(p) => clf::render::SimConfig::from_file(p)?,
        None => clf::render::SimConfig::default(),
    })
}

#[allow(clippy::too_many_arguments)]
fn render(
    model: RobotModel,
    scene: &std::path::Path,
    theta: Option<Vec<f64>>,
    out: &std::path::Path,
    sim: Option<PathBuf>,
    lighting: Option<LightingArg>,
    randomize: bool,
    seed: u64,
) -> Result<()> {
    use clf::render::{Appearance, SceneRenderer, SceneState, View};
    let cfg = load_sim(&sim)?;
    let spec = SceneSpec::from_file(scene)?;
    let source = scene.display().to_string();
    cfg.world.check_scene(&spec, &source)?;
    let theta = match theta {
        Some(t) => check_joint_angles(&t, "--theta")?,
        None => spec
            .start_theta()
            .unwrap_or_else(|| clf::robot::JointAngles::from(clf::HOME_THETA)),
    };
    let lighting: clf::scene::Lighting = lighting
        .map(Into::into)
        .or(spec.lighting)
        .unwrap_or_default();
    let mut appearance = if randomize {
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(seed);
        Appearance::randomized(lighting, &mut rng)
    } else {
        Appearance::preset_seeded(lighting, seed)
    };
    if let Some(c) = spec.cube_color {
        appearance.cube = c.map(|v| v as f32);
    }
    let renderer = SceneRenderer::new(model, cfg)?;
    let cubes = spec.cubes_with_edge(renderer.config.world.cube_edge);
    let state = SceneState {
        theta: &theta,
        cubes: &cubes,
        gripper_opening: spec.gripper_opening.unwrap_or(0.07),
        appearance: &appearance,
    };
    std::fs::create_dir_all(out).with_context(|| format!("{}", out.display()))?;
    let mut files = Vec::new();
    for (view, name) in [
        (View::Raw, "raw.png"),
        (View::Global, "global.png"),
        (View::Local, "local.png"),
    ] {
        let path = out.join(name);
        renderer.render(&state, view).image.save_png(&path)?;
        files.push(path.display().to_string());
    }
    let cam = &renderer.camera;
    let project = |p: [f64; 3]| {
        cam.project(&nalgebra::Point3::from(p))
            .map(|uv| uv.to_vec())
    };
    let tool = chain_tool(&renderer.model, &theta);
    print_json(&json!({
        "tool_pixel": project(tool),
        "cubes": cubes.iter().map(|c| project(c.centre())).collect::<Vec<_>>(),
        "local_crop": renderer.local_crop_origin(&theta).map(|o| [o[0], o[1], renderer.config.views.local_crop as i64]),
        "lighting": format!("{lighting:?}").to_lowercase(),
        "files": files,
    }));
    Ok(())
}

fn chain_tool(model: &RobotModel, theta: &clf::robot::JointAngles) -> [f64; 3] {
    let t = model.chain.tool_in_base(theta).translation.vector;
    [t.x, t.y, t.z]
}

fn parse_slice(s: &str) -> Result<(usize, usize)> {
    let (k, n) = s
        .split_once('/')
        .with_context(|| format!("--shard: '{s}' is not k/n"))?;
    let k: usize = k
        .trim()
        .parse()
        .with_context(|| format!("--shard: '{k}' is not a number"))?;
    let n: usize = n
        .trim()
        .parse()
        .with_context(|| format!("--shard: '{n}' is not a number"))?;
    anyhow::ensure!(n > 0 && k < n, "--shard: {k}/{n} needs 0 <= k < n");
    Ok((k, n))
}

fn clf_params(eta: f64) -> Result<ClfParams> {
    anyhow::ensure!(
        eta.is_finite() && eta > 0.0,
        "--eta: {eta} must be a positive number"
    );
    Ok(ClfParams { eta })
}

fn demo(
    model: &RobotModel,
    scene: Option<PathBuf>,
    params: ClfParams,
    dt: f64,
    duration: f64,
) -> Result<()> {
    anyhow::ensure!(dt > 0.0 && dt.is_finite(), "--dt: {dt} must be positive");
    anyhow::ensure!(
        duration > 0.0 && duration.is_finite(),
        "--duration: {duration} must be positive"
    );
    let (spec, name) = match &scene {
        Some(p) => (SceneSpec::from_file(p)?, p.display().to_string()),
        None => (
            SceneSpec::from_toml_str(DEMO_SCENE, std::path::Path::new("configs/scenes/demo.toml"))?,
            "configs/scenes/demo.toml (built in)".to_string(),
        ),
    };
    let chain = &model.chain;
    let theta0 = spec
        .start_theta()
        .unwrap_or_else(|| clf::robot::JointAngles::from(clf::HOME_THETA));
    let labeller = Labeller::new(chain.clone(), params, true);
    let cubes = spec.cubes();
    let goals = labeller.goals(&cubes);
    anyhow::ensure!(!goals.is_empty(), "{name}: the scene has no cube");
    let home = chain.forward_kinematics(&theta0).tool_in_base;
    println!("clf demo: closed-loop descent on the exact multi-goal cLf (eq. 2, 3, 5)");
    println!(
        "robot {} ({} joints), scene {name}: {} cubes, η = {}",
        model.name,
        6,
        cubes.len(),
        params.eta
    );
    println!(
        "start θ = {:.3?} rad, tool at ({:.3}, {:.3}, {:.3}) m",
        theta0.as_slice(),
        home.translation.x,
        home.translation.y,
        home.translation.z
    );
    let opts = DescentOptions {
        dt,
        max_steps: (duration / dt).ceil() as usize,
        value_tolerance: 1e-8,
        clamp_velocity: true,
    };
    let steps = descend(chain, &goals, &params, &theta0, &opts);
    println!(
        "{:>7} {:>11} {:>11} {:>9} {:>9} {:>9} {:>5}",
        "t (s)", "V", "V_eta", "mu", "|θ̇| r/s", "err cm", "cube"
    );
    let every = (steps.len() / 20).max(1);
    for (k, s) in steps.iter().enumerate() {
        if k % every != 0 && k + 1 != steps.len() {
            continue;
        }
        let l = labeller.label_goals(&goals, &s.theta)?;
        let e = PoseError::from_tool_in_goal(&l.tool_in_goal);
        println!(
            "{:>7.2} {:>11.3e} {:>11.3e} {:>9.3} {:>9.3} {:>9.3} {:>5}",
            s.t,
            s.value,
            s.value_weighted,
            clf::clf::mu(s.value),
            s.theta_dot.norm(),
            e.distance_cm(),
            goals[s.goal].cube
        );
    }
    let last = steps.last().context("descent produced no step")?;
    let l = labeller.label_goals(&goals, &last.theta)?;
    let e = PoseError::from_tool_in_goal(&l.tool_in_goal);
    // V_η descends monotonically while the nearest goal stays the same (eq. 3); where the
    // min of eq. (2) switches goal, the function being descended changes.
    let switches = steps.windows(2).filter(|w| w[0].goal != w[1].goal).count();
    let monotone = steps
        .windows(2)
        .filter(|w| w[0].goal == w[1].goal)
        .all(|w| w[1].value_weighted <= w[0].value_weighted + 1e-12);
    println!(
        "final: cube {} reached, pose error x {:.3} y {:.3} z {:.3} cm, roll {:.3} pitch {:.3} yaw {:.3} deg",
        l.cube, e.x_cm, e.y_cm, e.z_cm, e.roll_deg, e.pitch_deg, e.yaw_deg
    );
    println!("V_eta decreased at every step with the same nearest goal: {monotone}; nearest-goal switches: {switches}");
    println!("final θ = {:.4?} rad", last.theta.as_slice());
    Ok(())
}
