//! Start-up of the command line: a whole `clf` process for a command that needs no network,
//! against the same command in `clf-torch`, which loads libtorch (docs/architecture.md
//! "Two binaries"). Spawned from the binaries beside the running one.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use super::{time_ns, BenchResult};
use crate::{Error, Result};

/// The folder of the running binary, where `clf` and `clf-torch` are built side by side.
fn binaries() -> Result<PathBuf> {
    let exe = std::env::current_exe().map_err(|e| Error::io("the running binary", e))?;
    let dir = exe.parent().map(Path::to_path_buf).unwrap_or_default();
    // `cargo bench` runs from target/release/deps.
    let dir = if dir.ends_with("deps") {
        dir.parent().map(Path::to_path_buf).unwrap_or(dir)
    } else {
        dir
    };
    for b in ["clf", "clf-torch"] {
        if !dir.join(b).is_file() {
            return Err(Error::InvalidSetting {
                what: "clf bench --suite startup".into(),
                field: b.into(),
                message: format!(
                    "{}: no such binary (build both: cargo build --release)",
                    dir.join(b).display()
                ),
            });
        }
    }
    Ok(dir)
}

/// One process start to exit, its output discarded; panics on a failed command.
fn spawn(exe: &Path, args: &[&str]) {
    let status = Command::new(exe)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .expect("the benchmark spawns the binary");
    assert!(status.success(), "{} {args:?} failed", exe.display());
}

/// `startup_version`, `startup_kin_fk`: `clf --version` and `clf kin fk` as whole processes
/// (the front binary, no libtorch); `startup_version_torch`, `startup_kin_fk_torch`: the same
/// commands in `clf-torch`.
pub fn run_startup(round: Duration) -> Result<Vec<BenchResult>> {
    let dir = binaries()?;
    let fk: &[&str] = &["kin", "fk", "--theta", "0.1,-1.2,1.3,-1.6,-1.5,0.2"];
    let cases: [(&str, &str, &[&str]); 4] = [
        ("startup_version", "clf", &["--version"]),
        ("startup_kin_fk", "clf", fk),
        ("startup_version_torch", "clf-torch", &["--version"]),
        ("startup_kin_fk_torch", "clf-torch", fk),
    ];
    Ok(cases
        .iter()
        .map(|(name, bin, args)| {
            let exe = dir.join(bin);
            spawn(&exe, args);
            BenchResult {
                name: (*name).into(),
                ns_per_call: time_ns(round, |_| spawn(&exe, args)),
                gflop: None,
            }
        })
        .collect())
}
