//! `trials.jsonl`: Table II's finished trials, one line each as it finishes, so that an
//! interrupted table (Ctrl-C, SIGTERM, a kill, the end of a session) keeps what it did and
//! `--resume` runs only the rest. The first line names the protocol (a SHA-256 of the seed,
//! trial count, lightings, starts, shift, servo configs with their resolved thresholds, the
//! simulation config and each network's weights); a journal of another protocol is never
//! mixed in. A line torn by a kill is dropped (its trial runs again). The file goes once
//! table2.json is written.

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};

use serde::{Deserialize, Serialize};

use super::runner::MethodSet;
use super::*;

/// The journal's file name in the output folder.
pub const JOURNAL: &str = "trials.jsonl";

#[derive(Serialize, Deserialize)]
struct Header {
    protocol: String,
    jobs: usize,
}

#[derive(Serialize, Deserialize)]
struct Line {
    job: usize,
    result: TrialResult,
}

/// The open journal of a run.
pub(super) struct Journal {
    path: PathBuf,
    file: Mutex<File>,
}

/// The protocol's fingerprint: everything a trial's result depends on (the inference
/// backend too: libtorch and ONNX Runtime round differently).
pub(super) fn protocol_key(opts: &Table2Options, set: &MethodSet) -> Result<String> {
    let backend = crate::infer::use_onnxruntime(crate::device::device());
    let mut text = format!(
        "{}|{}|{:?}|{:?}|{:?}|{:?}|{:?}|ort {backend}",
        opts.seed, opts.trials, opts.lighting, opts.starts, opts.shift, set.configs, opts.sim
    );
    for (_, kind) in &set.methods {
        if let MethodKind::Network(g, l, fine) = kind {
            for p in [g, l] {
                text += &format!("|{}", crate::io::file_sha256(p)?);
            }
            if let Some(f) = fine {
                let sha = crate::io::file_sha256(&f.checkpoint)?;
                let t = &f.thresholds;
                text += &format!("|fine {sha} {} {} {}", f.crop, t.zeta, t.rho);
                if f.blend {
                    text += " blend";
                }
            }
        }
    }
    Ok(crate::io::sha256_hex(text.as_bytes()))
}

impl Journal {
    /// Opens `out/trials.jsonl` for a run of `jobs` jobs of protocol `key`, and returns the
    /// results already in it (by job). An existing journal needs `resume` and the same
    /// protocol; without `resume` it is refused by name (or, with `restart`, removed).
    pub(super) fn open(
        out: &Path,
        key: &str,
        jobs: usize,
        resume: bool,
        restart: bool,
    ) -> Result<(Journal, Vec<Option<TrialResult>>)> {
        let path = out.join(JOURNAL);
        let mut done = vec![None; jobs];
        if path.is_file() && restart {
            std::fs::remove_file(&path).map_err(|e| Error::io(&path, e))?;
        }
        if path.is_file() {
            let (same, kept) = read(&path, key, &mut done)?;
            end_torn_line(&path)?;
            let what = |s: &str| Error::InvalidFile {
                path: path.clone(),
                field: "protocol".into(),
                message: s.to_string(),
            };
            if !same {
                return Err(what("an interrupted Table II of another protocol (seed, trials, methods, weights, shift or config differ): give --force to start this one over it"));
            }
            if !resume {
                return Err(what(&format!(
                    "an interrupted Table II of this protocol with {kept} of {jobs} trials done: give --resume to finish it, or --force to start over"
                )));
            }
        } else {
            let header = serde_json::to_string(&Header {
                protocol: key.into(),
                jobs,
            })
            .expect("a header serialises");
            let mut f = append(&path)?;
            writeln!(f, "{header}").map_err(|e| Error::io(&path, e))?;
        }
        let file = Mutex::new(append(&path)?);
        Ok((Journal { path, file }, done))
    }

    /// Appends job `job`'s result (one line, flushed to the OS before it returns).
    pub(super) fn record(&self, job: usize, result: &TrialResult) -> Result<()> {
        let line = serde_json::to_string(&Line {
            job,
            result: result.clone(),
        })
        .expect("a trial serialises");
        let mut f = self.file.lock().unwrap_or_else(|p| p.into_inner());
        f.write_all(format!("{line}\n").as_bytes())
            .and_then(|()| f.flush())
            .map_err(|e| Error::io(&self.path, e))
    }

    /// Removes the journal (the table is written).
    pub(super) fn finish(self) -> Result<()> {
        std::fs::remove_file(&self.path).map_err(|e| Error::io(&self.path, e))
    }
}

/// Ends a line torn by a kill, so that the next result starts a line of its own.
fn end_torn_line(path: &Path) -> Result<()> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    if bytes.last().is_some_and(|&b| b != b'\n') {
        append(path)?
            .write_all(b"\n")
            .map_err(|e| Error::io(path, e))?;
    }
    Ok(())
}

fn append(path: &Path) -> Result<File> {
    OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| Error::io(path, e))
}

/// Reads a journal: whether its protocol is `key`, and how many results it put in `done`.
fn read(path: &Path, key: &str, done: &mut [Option<TrialResult>]) -> Result<(bool, usize)> {
    let f = File::open(path).map_err(|e| Error::io(path, e))?;
    let mut lines = BufReader::new(f).lines();
    let header: Option<Header> = lines
        .next()
        .and_then(|l| l.ok())
        .and_then(|l| serde_json::from_str(&l).ok());
    match header {
        Some(h) if h.protocol == key && h.jobs == done.len() => {}
        _ => return Ok((false, 0)),
    }
    let mut kept = 0;
    for l in lines.map_while(|l| l.ok()) {
        // A torn last line (a kill mid-write) does not parse: that trial runs again.
        if let Ok(Line { job, result }) = serde_json::from_str::<Line>(&l) {
            if job < done.len() && done[job].is_none() {
                done[job] = Some(result);
                kept += 1;
            }
        }
    }
    Ok((true, kept))
}
