//! States the closed loop visited, as training poses (`dataset.visits`): on-policy data.
//!
//! The paper samples its training poses around the cubes (section IV-A), a distribution the
//! servo loop leaves wherever the learned field has a rest point it never saw, e.g. between
//! two cubes. Episodes that `clf servo --sim --out DIR` and `clf eval --table2` (its
//! `failures/`) write keep their scene (`scene.toml`) and every step (`trace.jsonl`); the
//! steps under the network of the dataset's view become poses of a dataset, rendered with the
//! dataset's own appearance randomisation and labelled with the exact cLf of their scene, as
//! DAgger (Ross et al., 2011) relabels the states its policy reaches with the expert's
//! answer. The expert here is eq. (5) itself.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::clf::Cube;
use crate::io::sha256_hex;
use crate::render::ViewKind;
use crate::robot::JointAngles;
use crate::scene::{Lighting, SceneSpec};
use crate::{Error, Result};

/// One visited state: the episode's scene and the arm's θ (rad).
#[derive(Debug, Clone)]
pub struct Visit {
    pub cubes: Vec<Cube>,
    pub lighting: Lighting,
    pub theta: JointAngles,
}

/// The visits under `root` and their digest (SHA-256 over every visit's scene and θ, what the
/// dataset's config hash then covers, so a changed folder is another dataset).
#[derive(Debug, Clone)]
pub struct Visits {
    pub visits: Vec<Visit>,
    pub digest: String,
}

/// The fields of a trace row that a visit needs.
#[derive(Deserialize)]
struct Row {
    phase: String,
    network: String,
    theta: [f64; 6],
}

impl Visits {
    /// Every `every`-th reach step driven by `view`'s network, and the last one, of each
    /// episode folder (one holding `scene.toml` and `trace.jsonl`) under `root`, in path
    /// order. A scene with scheduled events is refused (its cubes move during the episode).
    pub fn collect(root: &Path, view: ViewKind, every: usize, edge: f64) -> Result<Visits> {
        let mut dirs = Vec::new();
        episode_dirs(root, &mut dirs)?;
        dirs.sort();
        if dirs.is_empty() {
            return Err(Error::InvalidFile {
                path: root.to_path_buf(),
                field: "dataset.visits".into(),
                message: "holds no episode folder (scene.toml with trace.jsonl) at any depth"
                    .into(),
            });
        }
        let network = match view {
            ViewKind::Global => "global",
            ViewKind::Local => "local",
        };
        let mut visits = Vec::new();
        let mut digest = String::new();
        for dir in &dirs {
            let scene = SceneSpec::from_file(dir.join("scene.toml"))?;
            if !scene.events.is_empty() {
                return Err(Error::InvalidFile {
                    path: dir.join("scene.toml"),
                    field: "events".into(),
                    message: "a scene whose cubes move cannot give still training poses".into(),
                });
            }
            let cubes = scene.cubes_with_edge(edge);
            let lighting = scene.lighting.unwrap_or(Lighting::Day);
            let rows = driven_rows(&dir.join("trace.jsonl"), network)?;
            let last = rows.len().saturating_sub(1);
            for (k, theta) in rows.iter().enumerate() {
                if k % every != 0 && k != last {
                    continue;
                }
                digest.push_str(&format!("{:?}{lighting:?}{theta:?};", cubes));
                visits.push(Visit {
                    cubes: cubes.clone(),
                    lighting,
                    theta: JointAngles::from(*theta),
                });
            }
        }
        if visits.is_empty() {
            return Err(Error::InvalidFile {
                path: root.to_path_buf(),
                field: "dataset.visits".into(),
                message: format!(
                    "its {} episodes have no reach step under the {network} network",
                    dirs.len()
                ),
            });
        }
        Ok(Visits {
            visits,
            digest: sha256_hex(digest.as_bytes()),
        })
    }
}

/// θ of the reach rows of `trace` driven by `network`.
fn driven_rows(trace: &Path, network: &str) -> Result<Vec<[f64; 6]>> {
    let text = std::fs::read_to_string(trace).map_err(|e| Error::io(trace, e))?;
    let mut out = Vec::new();
    for (n, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let row: Row = serde_json::from_str(line).map_err(|e| Error::InvalidFile {
            path: trace.to_path_buf(),
            field: format!("line {}", n + 1),
            message: e.to_string(),
        })?;
        if row.phase == "reach" && row.network == network {
            out.push(row.theta);
        }
    }
    Ok(out)
}

/// Folders under `dir` (itself included) that hold an episode.
fn episode_dirs(dir: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
    if dir.join("scene.toml").is_file() && dir.join("trace.jsonl").is_file() {
        out.push(dir.to_path_buf());
    }
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    for e in entries {
        let path = e.map_err(|e| Error::io(dir, e))?.path();
        if path.is_dir() {
            episode_dirs(&path, out)?;
        }
    }
    Ok(())
}
