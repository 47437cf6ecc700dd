//! Reading a dataset: the manifest, then shards one at a time (streaming: a paper-scale
//! dataset of ~21 GB is never held in memory whole).

use std::path::{Path, PathBuf};

use super::shard::{manifest_path, read_shard, Manifest, ShardData};
use crate::{Error, Result};

/// An opened dataset folder.
#[derive(Debug, Clone)]
pub struct Dataset {
    pub dir: PathBuf,
    pub manifest: Manifest,
}

impl Dataset {
    /// Opens `dir/manifest.json` and checks that it is consistent and every shard exists
    /// with the recorded size.
    pub fn open(dir: impl AsRef<Path>) -> Result<Self> {
        let dir = dir.as_ref().to_path_buf();
        let mpath = manifest_path(&dir, None);
        if !dir.is_dir() {
            return Err(Error::InvalidFile {
                path: dir,
                field: "dataset".into(),
                message: "no such folder (clf gen-dataset --out DIR makes one)".into(),
            });
        }
        if !mpath.exists() {
            return Err(Error::InvalidFile {
                path: mpath,
                field: "manifest".into(),
                message: "missing: the dataset is incomplete (resume it with --resume, or merge slices with `clf dataset merge`)".into(),
            });
        }
        let manifest = Manifest::from_file(&mpath)?;
        let bad = |message: String| Error::InvalidFile {
            path: mpath.clone(),
            field: "shards".into(),
            message,
        };
        let count: usize = manifest.shards.iter().map(|s| s.samples).sum();
        if count != manifest.samples {
            return Err(bad(format!(
                "shards hold {count} samples, the manifest says {}",
                manifest.samples
            )));
        }
        for s in &manifest.shards {
            let p = dir.join(&s.file);
            let len = std::fs::metadata(&p).map_err(|e| Error::io(&p, e))?.len();
            if len != s.bytes {
                return Err(bad(format!(
                    "{} has {len} bytes, the manifest says {} (truncated?)",
                    s.file, s.bytes
                )));
            }
        }
        Ok(Dataset { dir, manifest })
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.manifest.samples
    }

    pub fn is_empty(&self) -> bool {
        self.manifest.samples == 0
    }

    /// Reads shard `k`, verifying its checksum.
    pub fn shard(&self, k: usize) -> Result<ShardData> {
        let e = &self.manifest.shards[k];
        read_shard(&self.dir.join(&e.file), Some(&e.sha256))
    }

    /// Reads shard `k` without computing its checksum (sizes were checked at open); for
    /// repeated passes after a verified one.
    pub fn shard_unverified(&self, k: usize) -> Result<ShardData> {
        let e = &self.manifest.shards[k];
        read_shard(&self.dir.join(&e.file), None)
    }

    /// Streams the shards in order.
    pub fn shards(&self) -> impl Iterator<Item = Result<ShardData>> + '_ {
        (0..self.manifest.shards.len()).map(|k| self.shard(k))
    }
}
