//! Running the `clf` binary from the integration tests (tests/cli.rs, tests/cli_errors.rs).

use std::process::{Command, Output};

use serde_json::Value;

/// `clf ARGS` without LD_LIBRARY_PATH (the binary finds libtorch itself), its output.
pub fn clf(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_clf"))
        .args(args)
        .env_remove("LD_LIBRARY_PATH")
        .output()
        .expect("run clf")
}

/// `clf ARGS`, which must succeed, its standard output parsed as JSON.
pub fn ok_json(args: &[&str]) -> Value {
    let out = clf(args);
    assert!(
        out.status.success(),
        "clf {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

/// `clf ARGS` must fail, and its standard error contain `needle`.
pub fn fails_with(args: &[&str], needle: &str) {
    let out = clf(args);
    assert!(!out.status.success(), "clf {args:?} should fail");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(needle),
        "stderr of clf {args:?} lacks '{needle}':\n{err}"
    );
}

/// The UR5's home pose as `--theta` takes it (rad).
pub const HOME: &str =
    "0,-1.5707963267948966,1.5707963267948966,-1.5707963267948966,-1.5707963267948966,0";

/// A JSON array of arrays of numbers.
pub fn matrix(v: &Value) -> Vec<Vec<f64>> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        })
        .collect()
}

/// A scene file with `text` (a temporary `.toml`).
pub fn scene_file(text: &str) -> tempfile::NamedTempFile {
    let mut f = tempfile::Builder::new().suffix(".toml").tempfile().unwrap();
    std::io::Write::write_all(&mut f, text.as_bytes()).unwrap();
    f
}
