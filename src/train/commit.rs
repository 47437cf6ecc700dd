//! An epoch's checkpoint committed as one unit, so that a kill at any point of its write
//! leaves a run that `clf train --resume` continues exactly, or refuses by name.
//!
//! The weights (`last`, and `best` when the epoch is the best) and the optimizer state are
//! written first under `next-*` names. Then `last.json` is replaced atomically: it is the
//! commit point, and it names the SHA-256 of the files it belongs to. Then the `next-*`
//! files are renamed into place and `best.json` is written. Before the commit the previous
//! epoch is intact; after it, [`recover`] finishes the renames from what `last.json` names.
//! A file that matches neither the name nor its `next-*` is a torn checkpoint, refused by
//! name.

use std::path::{Path, PathBuf};

use tch::nn;

use super::adam::Adam;
use crate::checkpoint::{meta_path, CheckpointFiles, CheckpointMeta};
use crate::io::file_sha256 as sha_of;
use crate::{Error, Result};

/// Where an epoch's files go.
pub(super) struct EpochPaths<'a> {
    pub last: &'a Path,
    pub best: &'a Path,
    pub adam: &'a Path,
}

/// The staging name of `path`: `next-<name>` beside it.
fn next(path: &Path) -> PathBuf {
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("file");
    path.with_file_name(format!("next-{name}"))
}

fn rename(from: &Path, to: &Path) -> Result<()> {
    std::fs::rename(from, to).map_err(|e| Error::io(to, e))
}

/// `CLF_TEST_CHECKPOINT_CRASH=EPOCH:STEP` aborts the process (no destructors, like kill -9)
/// after step STEP of epoch EPOCH's commit: the test of every point of the write.
fn crash_point(epoch: usize, step: usize) {
    if let Ok(v) = std::env::var("CLF_TEST_CHECKPOINT_CRASH") {
        if v == format!("{epoch}:{step}") {
            eprintln!("clf: CLF_TEST_CHECKPOINT_CRASH={v}: aborting");
            std::process::abort();
        }
    }
}

/// Writes and commits the epoch's checkpoint (see the module docs).
pub(super) fn commit_epoch(
    vs: &nn::VarStore,
    adam: &Adam,
    paths: &EpochPaths,
    meta: &CheckpointMeta,
    is_best: bool,
) -> Result<()> {
    let epoch = meta.state.epoch;
    let save = |p: &Path| -> Result<String> {
        let staged = next(p);
        vs.save(&staged)
            .map_err(|e| Error::Torch(format!("{}: {e}", staged.display())))?;
        sha_of(&staged)
    };
    let weights = save(paths.last)?;
    crash_point(epoch, 0);
    let staged_adam = next(paths.adam);
    adam.save(&staged_adam)?;
    let adam_sha = sha_of(&staged_adam)?;
    crash_point(epoch, 1);
    if is_best {
        std::fs::copy(next(paths.last), next(paths.best)).map_err(|e| Error::io(paths.best, e))?;
        crash_point(epoch, 2);
    }
    let mut last_meta = meta.clone();
    last_meta.files = Some(CheckpointFiles {
        weights_sha256: weights.clone(),
        adam_sha256: Some(adam_sha),
    });
    let json = serde_json::to_string_pretty(&last_meta).expect("checkpoint meta serialises");
    crate::io::write_atomic(&meta_path(paths.last), json.as_bytes())?;
    crash_point(epoch, 3);
    rename(&next(paths.last), paths.last)?;
    crash_point(epoch, 4);
    rename(&staged_adam, paths.adam)?;
    crash_point(epoch, 5);
    if is_best {
        rename(&next(paths.best), paths.best)?;
        crash_point(epoch, 6);
        write_best_json(paths.best, meta, &weights)?;
        crash_point(epoch, 7);
    }
    Ok(())
}

fn write_best_json(best: &Path, meta: &CheckpointMeta, weights: &str) -> Result<()> {
    let mut best_meta = meta.clone();
    best_meta.files = Some(CheckpointFiles {
        weights_sha256: weights.to_string(),
        adam_sha256: None,
    });
    let json = serde_json::to_string_pretty(&best_meta).expect("checkpoint meta serialises");
    crate::io::write_atomic(&meta_path(best), json.as_bytes())
}

/// Brings `path` to the file of SHA-256 `want`: already there, or its staged `next-*`
/// renamed into place (finishing an interrupted commit). Anything else is a torn
/// checkpoint, refused naming the file and the JSON that names it.
fn settle(path: &Path, want: &str, json: &Path) -> Result<()> {
    if path.is_file() && sha_of(path)? == want {
        return Ok(());
    }
    let staged = next(path);
    if staged.is_file() && sha_of(&staged)? == want {
        return rename(&staged, path);
    }
    Err(Error::InvalidFile {
        path: path.to_path_buf(),
        field: "weights_sha256".into(),
        message: format!(
            "does not match {} (a checkpoint write was interrupted and cannot be completed); \
             restart the run in a new --out, or without --resume after removing this folder",
            json.display()
        ),
    })
}

/// Finishes an interrupted commit before a resume (see the module docs) and removes the
/// staged files of a commit that never happened. A checkpoint without file hashes (written
/// before they existed) is taken as it is.
pub(super) fn recover(paths: &EpochPaths) -> Result<()> {
    let last_json = meta_path(paths.last);
    let meta = CheckpointMeta::for_weights(paths.last)?;
    if let Some(files) = &meta.files {
        settle(paths.last, &files.weights_sha256, &last_json)?;
        if let Some(adam) = &files.adam_sha256 {
            settle(paths.adam, adam, &last_json)?;
        }
        // The best checkpoint of this epoch has last's weights; one that still matches its
        // own JSON (committed before) is whole too.
        if meta.state.best_epoch == meta.state.epoch {
            let own = CheckpointMeta::for_weights(paths.best)
                .ok()
                .and_then(|m| m.files)
                .map(|f| f.weights_sha256);
            let have = if paths.best.is_file() {
                Some(sha_of(paths.best)?)
            } else {
                None
            };
            let staged = next(paths.best);
            if have.as_ref() != Some(&files.weights_sha256) {
                // Roll forward to this epoch's staged best; else keep a best that matches its
                // own committed JSON; else it is torn.
                let rolls = staged.is_file() && sha_of(&staged)? == files.weights_sha256;
                if rolls || have.is_none() || have != own {
                    settle(paths.best, &files.weights_sha256, &last_json)?;
                }
            }
            if sha_of(paths.best)? == files.weights_sha256
                && own.as_ref() != Some(&files.weights_sha256)
            {
                write_best_json(paths.best, &meta, &files.weights_sha256)?;
            }
        }
    }
    for p in [paths.last, paths.adam, paths.best] {
        let staged = next(p);
        if staged.is_file() {
            std::fs::remove_file(&staged).map_err(|e| Error::io(&staged, e))?;
        }
    }
    Ok(())
}
