//! `clf-torch`, the whole `clf` command line: parses the arguments and dispatches to one
//! function per subcommand family in `cli/`. Users run `clf` (src/front.rs), which runs the
//! commands that need no network itself and hands every other one to this binary.

mod cli;

use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "clf", version, about = cli::common::ABOUT)]
struct Cli {
    #[command(flatten)]
    globals: cli::common::Globals,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    #[command(flatten)]
    Core(cli::common::CoreCommand),
    /// Closed-loop descent on the exact cLf from a scene (kinematics only: no rendering, no networks).
    Demo(cli::demo::DemoArgs),
    /// Scene files.
    Scene(cli::scene::SceneArgs),
    /// Generate a dataset (section IV-A): sampled scenes and poses, rendered views, cLf labels,
    /// sharded safetensors files and a manifest.
    GenDataset(cli::dataset::GenDatasetArgs),
    /// Datasets: inspect, merge slices, verify.
    Dataset(cli::dataset::DatasetArgs),
    /// Train one cLf regressor (global or local, as the dataset says) on libtorch.
    Train(cli::train::TrainArgs),
    /// Evaluate: `--table1` (learning results on the held-out 10 %) and `--table2` (the
    /// grasping trials in simulation: Siamese vs vanilla, the oracle as upper bound).
    Eval(cli::eval::EvalArgs),
    /// Closed-loop reaching and grasping: θ̇ = −μ ∂V̂ (eq. 3) with the global → local hot swap.
    /// Writes trace.jsonl, summary.json, clf.png, servo.gif and scene.toml to --out.
    Servo(cli::servo::ServoArgs),
    /// UR controller tools.
    Ur(cli::ur::UrArgs),
    /// Fit the camera extrinsics to (θ, tool pixel) pairs with the robot's forward kinematics
    /// and write a calibration file; prints the reprojection error.
    Calibrate(cli::calibrate::CalibrateArgs),
    /// Measure ζ, ρ and the convergence value of a network pair on validation episodes
    /// (never Table II's seed) and write them beside the local checkpoint
    /// (`<local>.thresholds.json`), where `clf servo` and `clf eval --table2` find them.
    Thresholds(cli::eval::ThresholdsArgs),
    /// Copy a checkpoint (weights + JSON) for shipping, optionally as f16 (`--half`).
    Export(cli::export::ExportArgs),
    /// Quick in-process benchmark of the hot paths.
    Bench(cli::bench::BenchArgs),
    /// What libtorch this build links, and which devices it sees.
    Info,
}

fn main() -> ExitCode {
    clf::alloc::keep_frame_buffers();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    clf::device::set(cli.globals.device)?;
    clf::infer::set(cli.globals.backend)?;
    let model = cli.globals.model()?;
    match cli.command {
        Command::Core(c) => c.run(model),
        Command::Demo(a) => cli::demo::run(&model, a),
        Command::Scene(a) => cli::scene::run(a),
        Command::GenDataset(a) => cli::dataset::gen_dataset(a),
        Command::Dataset(a) => cli::dataset::run(a),
        Command::Train(a) => cli::train::run(a),
        Command::Eval(a) => cli::eval::run(a),
        Command::Servo(a) => cli::servo::run(a),
        Command::Ur(a) => cli::ur::run(a),
        Command::Calibrate(a) => cli::calibrate::run(a),
        Command::Thresholds(a) => cli::eval::thresholds(a),
        Command::Export(a) => cli::export::run(a),
        Command::Bench(a) => cli::bench::run(&model, a),
        Command::Info => cli::info::run(),
    }
}
