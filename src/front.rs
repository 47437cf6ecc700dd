//! `clf`, the command users run. The commands that need no network (`--version`, `kin`,
//! `label`, `render`) run here, in a binary that links only the torch-free core (`clf-core`)
//! and so starts in milliseconds; every other command is handed, with the same arguments, to
//! `clf-torch` beside this binary (src/main.rs, the whole command line on libtorch) by
//! `exec`: same process, same signals, same exit status. libtorch's loading and static
//! initialisation (≈ 0.3 s, ≈ 1 s with its CUDA libraries) is paid only by commands that
//! use a network (docs/architecture.md "Two binaries").

mod cli {
    pub mod common;
    pub mod kin;
    pub mod label;
    pub mod render;
    pub use common::{clf_params, joint_angles, load_sim, print_json, LightingArg};
}

use std::ffi::OsString;
use std::process::ExitCode;

use clap::Parser;

/// The front's command line: the global flags and the commands that need no network, with
/// the whole command line's name, version and help texts.
#[derive(Parser)]
#[command(name = "clf", version, about = cli::common::ABOUT)]
struct Front {
    #[command(flatten)]
    globals: cli::common::Globals,
    #[command(subcommand)]
    command: cli::common::CoreCommand,
}

/// The global flags that take a value (`--flag value`; `--flag=value` is one argument).
const VALUED_GLOBALS: [&str; 3] = ["--urdf", "--device", "--backend"];

/// Whether the front runs these arguments itself: `--version` / `-V` before any command, or a
/// command it has. Everything else (no command, `--help`, a network command) goes on.
fn runs_here(args: &[OsString]) -> bool {
    let mut it = args.iter().map(|a| a.to_string_lossy());
    while let Some(a) = it.next() {
        if VALUED_GLOBALS.contains(&a.as_ref()) {
            it.next();
        } else if a == "--version" || a == "-V" {
            return true;
        } else if !a.starts_with('-') {
            return matches!(a.as_ref(), "kin" | "label" | "render");
        }
    }
    false
}

/// Replaces this process with `clf-torch` (beside this binary) on the same arguments.
fn hand_over(args: &[OsString]) -> ExitCode {
    use std::os::unix::process::CommandExt;
    let exe = std::env::current_exe().ok();
    let full = exe
        .as_ref()
        .and_then(|e| e.parent())
        .map(|d| d.join("clf-torch"));
    let Some(full) = full.filter(|p| p.is_file()) else {
        eprintln!(
            "error: clf-torch not found beside {} (the commands that use networks live there; `cargo build --release` builds both binaries)",
            exe.map_or_else(|| "clf".into(), |e| e.display().to_string())
        );
        return ExitCode::FAILURE;
    };
    let e = std::process::Command::new(&full)
        .arg0("clf")
        .args(args)
        .exec();
    eprintln!("error: {}: {e}", full.display());
    ExitCode::FAILURE
}

fn main() -> ExitCode {
    let args: Vec<OsString> = std::env::args_os().skip(1).collect();
    if !runs_here(&args) {
        return hand_over(&args);
    }
    clf::alloc::keep_frame_buffers();
    let front = Front::parse();
    let run = || -> anyhow::Result<()> {
        let model = front.globals.model()?;
        front.command.run(model)
    };
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
