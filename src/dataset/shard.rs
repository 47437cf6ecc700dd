//! Shards (safetensors) and the manifest (JSON).
//!
//! A shard holds `n` samples as tensors: `images` u8 [n, N, N, 3] (RGB, HWC), `theta` f32
//! [n, 6] (rad), `V` f32 [n], `V_eta` f32 [n], `dV` f32 [n, 6], `goal` i32 [n] (index of the
//! nearest grasp frame, 4 per cube with symmetric goals), `cube` i32 [n] (its cube),
//! `target_cube` i32 [n] (the cube the pose was sampled around), `cubes` f32 [n, C, 4]
//! (x m, y m, yaw rad, present 1/0, C = max cubes), `tool_pixel` f32 [n, 2] (where the tool
//! frame projects in the view's pixels), `sample_index` i64 [n], `scene_index` i64 [n],
//! `lighting` u8 [n] (0 day, 1 night), `appearance_seed` u64 [n]. Its metadata key `clf`
//! holds JSON naming the format, the view and the config hash.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use safetensors::tensor::{Dtype, TensorView};
use safetensors::SafeTensors;
use serde::{Deserialize, Serialize};

use crate::io::sha256_hex;
use crate::render::ViewKind;
use crate::{Error, Result};

/// Format tag in shard metadata and manifests.
pub const FORMAT: &str = "clf-dataset-1";

/// One generated sample.
#[derive(Debug, Clone)]
pub struct Sample {
    pub image: Vec<u8>,
    pub theta: [f32; 6],
    pub value: f32,
    pub value_weighted: f32,
    pub gradient: [f32; 6],
    pub goal: i32,
    pub cube: i32,
    pub target_cube: i32,
    /// (x, y, yaw, present) per cube slot.
    pub cubes: Vec<[f32; 4]>,
    pub tool_pixel: [f32; 2],
    pub sample_index: i64,
    pub scene_index: i64,
    pub lighting: u8,
    pub appearance_seed: u64,
}

/// A shard's samples in columns, as read back.
#[derive(Debug, Clone, Default)]
pub struct ShardData {
    pub len: usize,
    pub image_size: usize,
    pub max_cubes: usize,
    pub images: Vec<u8>,
    pub theta: Vec<f32>,
    pub value: Vec<f32>,
    pub value_weighted: Vec<f32>,
    pub gradient: Vec<f32>,
    pub goal: Vec<i32>,
    pub cube: Vec<i32>,
    pub target_cube: Vec<i32>,
    pub cubes: Vec<f32>,
    pub tool_pixel: Vec<f32>,
    pub sample_index: Vec<i64>,
    pub scene_index: Vec<i64>,
    pub lighting: Vec<u8>,
    pub appearance_seed: Vec<u64>,
}

impl ShardData {
    /// Image k as a slice of N·N·3 bytes.
    pub fn image(&self, k: usize) -> &[u8] {
        let n = self.image_size * self.image_size * 3;
        &self.images[k * n..(k + 1) * n]
    }
    /// θ of sample k.
    pub fn theta(&self, k: usize) -> [f32; 6] {
        self.theta[6 * k..6 * k + 6].try_into().expect("6 values")
    }
    /// ∂V of sample k.
    pub fn gradient(&self, k: usize) -> [f32; 6] {
        self.gradient[6 * k..6 * k + 6]
            .try_into()
            .expect("6 values")
    }
    /// The cubes present in sample k: (x, y, yaw).
    pub fn cubes(&self, k: usize) -> Vec<[f32; 3]> {
        (0..self.max_cubes)
            .map(|c| &self.cubes[4 * (k * self.max_cubes + c)..4 * (k * self.max_cubes + c) + 4])
            .filter(|v| v[3] > 0.5)
            .map(|v| [v[0], v[1], v[2]])
            .collect()
    }
}

fn bytes_of<T: bytemuck::Pod>(v: &[T]) -> Vec<u8> {
    // Little-endian plain-old-data: the safetensors byte layout on every supported target.
    bytemuck::cast_slice(v).to_vec()
}

/// Serialises samples into safetensors bytes.
pub fn encode_shard(
    samples: &[Sample],
    image_size: usize,
    max_cubes: usize,
    view: ViewKind,
    config_hash: &str,
) -> Result<Vec<u8>> {
    let n = samples.len();
    let flat = |f: &dyn Fn(&Sample) -> Vec<f32>| samples.iter().flat_map(f).collect::<Vec<f32>>();
    let images: Vec<u8> = samples
        .iter()
        .flat_map(|s| s.image.iter().copied())
        .collect();
    let theta = bytes_of(&flat(&|s| s.theta.to_vec()));
    let value = bytes_of(&flat(&|s| vec![s.value]));
    let value_w = bytes_of(&flat(&|s| vec![s.value_weighted]));
    let grad = bytes_of(&flat(&|s| s.gradient.to_vec()));
    let cubes = bytes_of(&flat(&|s| s.cubes.iter().flatten().copied().collect()));
    let tool_px = bytes_of(&flat(&|s| s.tool_pixel.to_vec()));
    let goal = bytes_of(&samples.iter().map(|s| s.goal).collect::<Vec<_>>());
    let cube = bytes_of(&samples.iter().map(|s| s.cube).collect::<Vec<_>>());
    let target = bytes_of(&samples.iter().map(|s| s.target_cube).collect::<Vec<_>>());
    let sidx = bytes_of(&samples.iter().map(|s| s.sample_index).collect::<Vec<_>>());
    let scidx = bytes_of(&samples.iter().map(|s| s.scene_index).collect::<Vec<_>>());
    let light: Vec<u8> = samples.iter().map(|s| s.lighting).collect();
    let aseed = bytes_of(
        &samples
            .iter()
            .map(|s| s.appearance_seed)
            .collect::<Vec<_>>(),
    );
    let views: Vec<(&str, Dtype, Vec<usize>, &[u8])> = vec![
        (
            "images",
            Dtype::U8,
            vec![n, image_size, image_size, 3],
            &images,
        ),
        ("theta", Dtype::F32, vec![n, 6], &theta),
        ("V", Dtype::F32, vec![n], &value),
        ("V_eta", Dtype::F32, vec![n], &value_w),
        ("dV", Dtype::F32, vec![n, 6], &grad),
        ("goal", Dtype::I32, vec![n], &goal),
        ("cube", Dtype::I32, vec![n], &cube),
        ("target_cube", Dtype::I32, vec![n], &target),
        ("cubes", Dtype::F32, vec![n, max_cubes, 4], &cubes),
        ("tool_pixel", Dtype::F32, vec![n, 2], &tool_px),
        ("sample_index", Dtype::I64, vec![n], &sidx),
        ("scene_index", Dtype::I64, vec![n], &scidx),
        ("lighting", Dtype::U8, vec![n], &light),
        ("appearance_seed", Dtype::U64, vec![n], &aseed),
    ];
    let mut tensors = Vec::new();
    for (name, dtype, shape, data) in views {
        let t = TensorView::new(dtype, shape, data)
            .map_err(|e| Error::Torch(format!("safetensors: {name}: {e}")))?;
        tensors.push((name, t));
    }
    // One metadata key: safetensors keeps metadata in a HashMap, whose order (and so the
    // file's bytes) would vary between runs with several keys.
    let info = serde_json::json!({"format": FORMAT, "view": format!("{view:?}").to_lowercase(), "config_hash": config_hash});
    let meta: HashMap<String, String> = [("clf".to_string(), info.to_string())].into();
    safetensors::serialize(tensors, Some(meta))
        .map_err(|e| Error::Torch(format!("safetensors: {e}")))
}

fn corrupt(path: &Path, message: String) -> Error {
    Error::InvalidFile {
        path: path.to_path_buf(),
        field: "shard".into(),
        message,
    }
}

fn read_vec<T: bytemuck::Pod>(
    st: &SafeTensors,
    name: &str,
    dtype: Dtype,
    path: &Path,
) -> Result<Vec<T>> {
    let t = st
        .tensor(name)
        .map_err(|e| corrupt(path, format!("tensor '{name}': {e}")))?;
    if t.dtype() != dtype {
        return Err(corrupt(
            path,
            format!(
                "tensor '{name}' has dtype {:?}, expected {dtype:?}",
                t.dtype()
            ),
        ));
    }
    // Copies into aligned storage (the shard's bytes need not be aligned for T).
    let out: Vec<T> = bytemuck::pod_collect_to_vec(t.data());
    Ok(out)
}

/// Reads a shard file, checking its SHA-256 when `sha256` is given.
pub fn read_shard(path: &Path, sha256: Option<&str>) -> Result<ShardData> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    if let Some(want) = sha256 {
        let got = sha256_hex(&bytes);
        if got != want {
            return Err(corrupt(path, format!("checksum mismatch (file truncated or corrupted): sha256 {got}, manifest says {want}")));
        }
    }
    decode_shard(&bytes, path)
}

/// Decodes shard bytes.
pub fn decode_shard(bytes: &[u8], path: &Path) -> Result<ShardData> {
    let st = SafeTensors::deserialize(bytes)
        .map_err(|e| corrupt(path, format!("not a safetensors file: {e}")))?;
    let images_t = st
        .tensor("images")
        .map_err(|e| corrupt(path, format!("tensor 'images': {e}")))?;
    let shape = images_t.shape().to_vec();
    if shape.len() != 4 || shape[3] != 3 || shape[1] != shape[2] {
        return Err(corrupt(
            path,
            format!("images have shape {shape:?}, expected [n, N, N, 3]"),
        ));
    }
    let cubes_t = st
        .tensor("cubes")
        .map_err(|e| corrupt(path, format!("tensor 'cubes': {e}")))?;
    let max_cubes = cubes_t.shape().get(1).copied().unwrap_or(0);
    let d = ShardData {
        len: shape[0],
        image_size: shape[1],
        max_cubes,
        images: images_t.data().to_vec(),
        theta: read_vec(&st, "theta", Dtype::F32, path)?,
        value: read_vec(&st, "V", Dtype::F32, path)?,
        value_weighted: read_vec(&st, "V_eta", Dtype::F32, path)?,
        gradient: read_vec(&st, "dV", Dtype::F32, path)?,
        goal: read_vec(&st, "goal", Dtype::I32, path)?,
        cube: read_vec(&st, "cube", Dtype::I32, path)?,
        target_cube: read_vec(&st, "target_cube", Dtype::I32, path)?,
        cubes: read_vec(&st, "cubes", Dtype::F32, path)?,
        tool_pixel: read_vec(&st, "tool_pixel", Dtype::F32, path)?,
        sample_index: read_vec(&st, "sample_index", Dtype::I64, path)?,
        scene_index: read_vec(&st, "scene_index", Dtype::I64, path)?,
        lighting: read_vec(&st, "lighting", Dtype::U8, path)?,
        appearance_seed: read_vec(&st, "appearance_seed", Dtype::U64, path)?,
    };
    let n = d.len;
    let checks = [
        ("theta", d.theta.len(), 6 * n),
        ("V", d.value.len(), n),
        ("dV", d.gradient.len(), 6 * n),
        ("goal", d.goal.len(), n),
        ("sample_index", d.sample_index.len(), n),
    ];
    for (name, got, want) in checks {
        if got != want {
            return Err(corrupt(
                path,
                format!("tensor '{name}' has {got} values for {n} samples, expected {want}"),
            ));
        }
    }
    Ok(d)
}

/// One shard's entry in the manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardEntry {
    pub index: usize,
    pub file: String,
    pub samples: usize,
    pub first_sample: u64,
    pub bytes: u64,
    pub sha256: String,
    /// Pose draws rejected while making this shard (absent in manifests written before it
    /// was recorded), so that a resumed run that keeps the shard still counts them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ik_rejections: Option<u64>,
}

/// The manifest: what a dataset folder holds. Written last.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: String,
    pub crate_version: String,
    pub view: ViewKind,
    pub seed: u64,
    pub samples: usize,
    pub shard_size: usize,
    pub image_size: usize,
    pub max_cubes: usize,
    pub config_hash: String,
    pub config: serde_json::Value,
    pub shards: Vec<ShardEntry>,
    /// Pose draws rejected by the IK / above-table check and redrawn (a lower bound when a
    /// resumed run kept shards of a run killed before it wrote its manifest: their counts
    /// are not known).
    pub ik_rejections: u64,
    /// For a slice made with `--shard k/n`: (k, n); absent for a whole dataset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slice: Option<(usize, usize)>,
}

/// The file name of shard `index`.
pub fn shard_file_name(index: usize) -> String {
    format!("shard-{index:05}.safetensors")
}

/// The manifest's path in a dataset folder (whole dataset, or a slice).
pub fn manifest_path(dir: &Path, slice: Option<(usize, usize)>) -> PathBuf {
    match slice {
        None => dir.join("manifest.json"),
        Some((k, n)) => dir.join(format!("manifest.slice-{k}-of-{n}.json")),
    }
}

impl Manifest {
    /// Reads a manifest file.
    pub fn from_file(path: &Path) -> Result<Self> {
        crate::io::read_tagged_json(path, "manifest", FORMAT, |m: &Manifest| &m.format)
    }
}

/// Writes a complete dataset folder from samples already in memory, one shard per element
/// of `shards` (files first, the manifest last, each atomically): for datasets made outside
/// `clf gen-dataset`, such as recorded robot data or synthetic test sets. `config` is kept
/// in the manifest as provenance; `config_hash` ties checkpoints to this dataset.
pub fn write_dataset(
    dir: &Path,
    view: ViewKind,
    image_size: usize,
    max_cubes: usize,
    config_hash: &str,
    config: serde_json::Value,
    shards: &[Vec<Sample>],
) -> Result<Manifest> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut entries = Vec::new();
    let mut first_sample = 0u64;
    for (index, samples) in shards.iter().enumerate() {
        if let Some(s) = samples
            .iter()
            .find(|s| s.image.len() != image_size * image_size * 3 || s.cubes.len() != max_cubes)
        {
            return Err(Error::InvalidFile {
                path: dir.join(shard_file_name(index)),
                field: format!("sample {}", s.sample_index),
                message: format!(
                    "image of {} bytes and {} cubes; expected {image_size}×{image_size}×3 and {max_cubes}",
                    s.image.len(),
                    s.cubes.len()
                ),
            });
        }
        let bytes = encode_shard(samples, image_size, max_cubes, view, config_hash)?;
        let file = shard_file_name(index);
        crate::io::write_atomic(&dir.join(&file), &bytes)?;
        entries.push(ShardEntry {
            index,
            file,
            samples: samples.len(),
            first_sample,
            bytes: bytes.len() as u64,
            sha256: sha256_hex(&bytes),
            ik_rejections: None,
        });
        first_sample += samples.len() as u64;
    }
    let manifest = Manifest {
        format: FORMAT.to_string(),
        crate_version: env!("CARGO_PKG_VERSION").to_string(),
        view,
        seed: 0,
        samples: first_sample as usize,
        shard_size: shards.iter().map(Vec::len).max().unwrap_or(0),
        image_size,
        max_cubes,
        config_hash: config_hash.to_string(),
        config,
        shards: entries,
        ik_rejections: 0,
        slice: None,
    };
    crate::io::write_atomic(
        &manifest_path(dir, None),
        serde_json::to_string_pretty(&manifest)
            .expect("json")
            .as_bytes(),
    )?;
    Ok(manifest)
}
