//! `clf gen-dataset`: renders and labels samples in parallel, writes shards atomically,
//! resumes, makes disjoint slices for cluster job arrays, and writes the manifest last.

use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;

use super::config::DatasetConfig;
use super::sampling::{
    appearance_rng, draw_pose, loop_command, sample_motion, sample_shift, sample_visit, scenario,
    scene_distractors, Scenario,
};
use super::shard::{
    decode_shard, encode_shard, manifest_path, shard_file_name, Manifest, Sample, ShardEntry,
    FORMAT,
};
use super::visits::Visits;
use crate::clf::{grasp_goals, ClfParams, Labeller};
use crate::io::sha256_hex;
use crate::render::ViewKind;
use crate::render::{Appearance, SceneRenderer, SceneState, View};
use crate::robot::{RobotModel, UrGeometry};
use crate::scene::Lighting;
use crate::{Error, Result};

/// How to run a generation.
#[derive(Debug, Clone)]
pub struct GenerateOptions {
    pub view: ViewKind,
    pub out: PathBuf,
    /// Keep finished shards of an interrupted run with the same config.
    pub resume: bool,
    /// Generate only shards with index ≡ k (mod n).
    pub slice: Option<(usize, usize)>,
    /// Show a progress bar (on a terminal).
    pub progress: bool,
    /// Stop after writing this many new shards (no manifest): for tests of resuming.
    pub max_new_shards: Option<usize>,
}

/// What a generation did.
#[derive(Debug, Clone)]
pub struct GenerateReport {
    pub manifest: Option<Manifest>,
    pub new_shards: usize,
    pub reused_shards: usize,
    pub new_samples: usize,
    pub seconds: f64,
}

/// Everything shared by the sample workers.
pub struct SampleContext {
    pub cfg: DatasetConfig,
    /// `dataset.shift`, parsed.
    pub shift: crate::servo::ShiftSpec,
    pub view: ViewKind,
    pub renderer: SceneRenderer,
    pub labeller: Labeller,
    pub ur: UrGeometry,
    /// `dataset.visits`, collected (`None` when the config names none).
    pub visits: Option<Visits>,
}

impl SampleContext {
    /// Builds the renderer, labeller and IK for a config.
    pub fn new(cfg: DatasetConfig, view: ViewKind) -> Result<Self> {
        let model = RobotModel::ur5();
        let ur = UrGeometry::from_chain(&model.chain)?;
        let labeller = Labeller::new(
            model.chain.clone(),
            ClfParams { eta: cfg.clf.eta },
            cfg.dataset.symmetric_goals,
        );
        let renderer = SceneRenderer::new(model, cfg.sim())?;
        let shift = crate::servo::ShiftSpec::parse(&cfg.dataset.shift, "dataset.shift")?;
        let visits = if cfg.dataset.visit_fraction > 0.0 {
            let root = Path::new(&cfg.dataset.visits);
            let edge = cfg.world.cube_edge;
            let v = Visits::collect(root, view, cfg.dataset.visit_every, edge)?;
            let most = v.visits.iter().map(|v| v.cubes.len()).max().unwrap_or(0);
            if most > cfg.world.max_cubes {
                return Err(Error::InvalidFile {
                    path: root.to_path_buf(),
                    field: "dataset.visits".into(),
                    message: format!(
                        "an episode has {most} cubes, more than world.max_cubes = {}",
                        cfg.world.max_cubes
                    ),
                });
            }
            Some(v)
        } else {
            None
        };
        Ok(SampleContext {
            visits,
            shift,
            cfg,
            view,
            renderer,
            labeller,
            ur,
        })
    }

    /// Sample `i` (deterministic in the config, the seed and `i`) and its IK rejections.
    pub fn sample(&self, i: u64) -> Result<(Sample, u32)> {
        let cfg = &self.cfg;
        let (scene, theta, target_cube, rejected) = self.scene_and_pose(i)?;
        let s = scene.index;
        let goals = grasp_goals(&scene.cubes, cfg.dataset.symmetric_goals);
        let label = self.labeller.label_goals(&goals, &theta)?;
        // A visit's target is the cube its label descends to.
        let target_cube = target_cube.unwrap_or(label.cube);
        let mut rng = appearance_rng(cfg, self.view, i);
        let appearance = if cfg.dataset.randomize {
            Appearance::randomized(scene.lighting, &mut rng)
        } else {
            Appearance::preset_seeded(scene.lighting, i)
        };
        let appearance = match sample_shift(cfg, &self.shift, self.view, i) {
            Some(shift) => shift.appearance(&appearance),
            None => appearance,
        };
        let distractors = scene_distractors(cfg, self.view, s, &scene.cubes);
        // A late frame's arm: drawn where the loop's command at θ had it τ ago.
        let drawn = match sample_motion(cfg, self.view, i) {
            Some(tau) => {
                let gradient = nalgebra::Vector6::from(label.gradient);
                theta - loop_command(&self.labeller.chain, label.value, &gradient) * tau
            }
            None => theta,
        };
        let state = SceneState {
            theta: &drawn,
            cubes: &scene.cubes,
            gripper_opening: cfg.dataset.gripper_opening,
            appearance: &appearance,
            distractors: &distractors,
        };
        let view = match self.view {
            ViewKind::Global => View::Global,
            ViewKind::Local => View::Local,
        };
        let image = self.renderer.render_placed(&state, view, &theta).image;
        let tool_pixel = self.tool_pixel_in_view(&theta);
        let max_cubes = cfg.world.max_cubes;
        let cubes = (0..max_cubes)
            .map(|k| match scene.cubes.get(k) {
                Some(c) => [
                    c.position_xy[0] as f32,
                    c.position_xy[1] as f32,
                    c.yaw as f32,
                    1.0,
                ],
                None => [0.0; 4],
            })
            .collect();
        let sample = Sample {
            image: image.data,
            theta: theta.map(|x| x as f32).into(),
            value: label.value as f32,
            value_weighted: label.value_weighted as f32,
            gradient: label.gradient.map(|x| x as f32),
            goal: label.goal as i32,
            cube: label.cube as i32,
            target_cube: target_cube as i32,
            cubes,
            tool_pixel,
            sample_index: i as i64,
            scene_index: s as i64,
            lighting: match scene.lighting {
                Lighting::Day => 0,
                Lighting::Night => 1,
            },
            appearance_seed: appearance.noise_seed,
        };
        Ok((sample, rejected))
    }

    /// Sample `i`'s scenario, θ, target cube (`None` for a visit: the one its label descends
    /// to) and IK rejections: a visit ([`super::visits`]) or a pose drawn around a cube.
    fn scene_and_pose(
        &self,
        i: u64,
    ) -> Result<(Scenario, crate::robot::JointAngles, Option<usize>, u32)> {
        let cfg = &self.cfg;
        let pps = cfg.dataset.poses_per_scene as u64;
        let (s, j) = (i / pps, (i % pps) as usize);
        let n_visits = self.visits.as_ref().map_or(0, |v| v.visits.len());
        if let Some(k) = sample_visit(cfg, self.view, i, n_visits) {
            let v = &self.visits.as_ref().expect("visits collected").visits[k];
            let scene = Scenario {
                index: s,
                cubes: v.cubes.clone(),
                lighting: v.lighting,
            };
            return Ok((scene, v.theta, None, 0));
        }
        let scene = scenario(cfg, self.view, s);
        let pose = draw_pose(cfg, self.view, &self.labeller.chain, &self.ur, &scene, i, j)
            .ok_or_else(|| Error::InvalidSetting {
                what: "dataset config".into(),
                field: format!("{:?} sampling", self.view).to_lowercase(),
                message: format!("no reachable pose in 10000 draws around a cube of scene {s}"),
            })?;
        Ok((scene, pose.theta, Some(pose.target_cube), pose.rejected))
    }

    /// Where the tool frame projects in this dataset's view (N × N pixels).
    pub fn tool_pixel_in_view(&self, theta: &crate::robot::JointAngles) -> [f32; 2] {
        let x = self
            .renderer
            .model
            .chain
            .tool_in_base(theta)
            .translation
            .vector;
        self.point_in_view(theta, [x.x, x.y, x.z])
    }

    /// Where a base-frame point projects in this dataset's view for arm pose θ (the local
    /// view's crop follows the tool), with the nominal camera.
    pub fn point_in_view(&self, theta: &crate::robot::JointAngles, point: [f64; 3]) -> [f32; 2] {
        let r = &self.renderer;
        let n = r.config.views.size_of(self.view) as f64;
        let Some(uv) = r.camera.project(&nalgebra::Point3::from(point)) else {
            return [f32::NAN; 2];
        };
        match self.view {
            ViewKind::Global => {
                // The first band that holds the point (bands overlap at their seams).
                let bands = r.global_bands();
                let inside = |b: &&crate::render::GlobalBand| {
                    let [u0, v0, w, h] = b.rect.map(|x| x as f64);
                    (u0..u0 + w).contains(&uv[0]) && (v0..v0 + h).contains(&uv[1])
                };
                let b = bands.iter().find(inside).unwrap_or(&bands[0]);
                let [u0, v0, w, h] = b.rect.map(|x| x as f64);
                let rows = (b.rows[1] - b.rows[0]) as f64;
                [
                    ((uv[0] - u0) * n / w) as f32,
                    (b.rows[0] as f64 + (uv[1] - v0) * rows / h) as f32,
                ]
            }
            ViewKind::Local => {
                let o = r.local_crop_origin(theta).unwrap_or([0, 0]);
                let s = n / r.config.views.local_crop as f64;
                [
                    ((uv[0] - o[0] as f64) * s) as f32,
                    ((uv[1] - o[1] as f64) * s) as f32,
                ]
            }
        }
    }
}

/// The config's hash: SHA-256 of its canonical JSON (sorted keys).
pub fn config_hash(cfg: &DatasetConfig) -> String {
    sha256_hex(cfg.canonical_json().to_string().as_bytes())
}

/// The hash a dataset of `ctx` is known by: the config's, and with `dataset.visits` the
/// visits' digest folded in (the same folder name may hold other episodes later).
fn dataset_hash(ctx: &SampleContext) -> String {
    let hash = config_hash(&ctx.cfg);
    match &ctx.visits {
        Some(v) => sha256_hex(format!("{hash}{}", v.digest).as_bytes()),
        None => hash,
    }
}

fn dataset_error(dir: &Path, field: &str, message: String) -> Error {
    Error::InvalidFile {
        path: dir.to_path_buf(),
        field: field.to_string(),
        message,
    }
}

/// Generates (or resumes) a dataset.
pub fn generate(cfg: &DatasetConfig, opts: &GenerateOptions) -> Result<GenerateReport> {
    let t0 = Instant::now();
    let dir = &opts.out;
    if let Some((k, n)) = opts.slice {
        if n == 0 || k >= n {
            return Err(dataset_error(
                dir,
                "--shard",
                format!("{k}/{n}: need 0 <= k < n"),
            ));
        }
    }
    // Everything the config can get wrong (the views, the world) is refused here, before
    // the folder or its dataset.json is written: the corrected rerun is then not "another
    // dataset".
    let ctx = SampleContext::new(cfg.clone(), opts.view)?;
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let hash = dataset_hash(&ctx);
    let total = cfg.samples(opts.view);
    if total == 0 {
        return Err(dataset_error(
            dir,
            "dataset samples",
            format!("the config asks for no {:?} samples", opts.view),
        ));
    }
    prepare_folder(cfg, opts, &hash)?;
    let plan = Plan {
        cfg,
        opts,
        ctx: &ctx,
        hash,
        total,
        shard_size: cfg.dataset.shard_size,
    };
    let selected: Vec<usize> = (0..total.div_ceil(plan.shard_size))
        .filter(|k| opts.slice.is_none_or(|(a, n)| k % n == a))
        .collect();
    let selected_samples: usize = selected.iter().map(|&k| plan.shard_len(k)).sum();
    let bar = progress_bar(opts.progress, selected_samples as u64, opts.view);
    // A resumed run's kept shards: their rejection counts from the manifest being replaced.
    let previous = if opts.resume {
        previous_manifest(&manifest_path(dir, opts.slice), &plan.hash)
    } else {
        None
    };
    let mut tally = Tally::default();
    let mut entries = Vec::new();
    for &k in &selected {
        match plan.shard(k, previous.as_ref(), &bar, &mut tally)? {
            Some(entry) => entries.push(entry),
            None => {
                bar.finish_and_clear();
                return Ok(tally.report(None, t0));
            }
        }
    }
    bar.finish_and_clear();
    // Shards kept from a manifest without per-shard counts: when every shard was kept, its
    // total still holds.
    if tally.kept_uncounted && tally.new_shards == 0 {
        if let Some(m) = &previous {
            tally.rejections = m.ik_rejections;
        }
    }
    let manifest = plan.write_manifest(entries, tally.rejections)?;
    Ok(tally.report(Some(manifest), t0))
}

/// What a run generates.
struct Plan<'a> {
    cfg: &'a DatasetConfig,
    opts: &'a GenerateOptions,
    ctx: &'a SampleContext,
    hash: String,
    total: usize,
    shard_size: usize,
}

/// What a run did so far.
#[derive(Default)]
struct Tally {
    new_shards: usize,
    reused: usize,
    new_samples: usize,
    rejections: u64,
    /// A kept shard whose rejection count the previous manifest did not have.
    kept_uncounted: bool,
}

impl Tally {
    fn report(&self, manifest: Option<Manifest>, t0: Instant) -> GenerateReport {
        GenerateReport {
            manifest,
            new_shards: self.new_shards,
            reused_shards: self.reused,
            new_samples: self.new_samples,
            seconds: t0.elapsed().as_secs_f64(),
        }
    }
}

impl Plan<'_> {
    fn shard_len(&self, k: usize) -> usize {
        self.shard_size.min(self.total - k * self.shard_size)
    }

    /// Shard `k`: kept when a resume finds it intact, else drawn and written. `None` when
    /// `max_new_shards` is reached before it.
    fn shard(
        &self,
        k: usize,
        previous: Option<&Manifest>,
        bar: &indicatif::ProgressBar,
        tally: &mut Tally,
    ) -> Result<Option<ShardEntry>> {
        let (opts, first, len) = (self.opts, k * self.shard_size, self.shard_len(k));
        let path = opts.out.join(shard_file_name(k));
        let reuse = if opts.resume && path.exists() {
            reusable_shard(&path, first, len, &self.hash)?
        } else {
            None
        };
        let (bytes, sha, shard_rejections) = match reuse {
            Some((bytes, sha)) => {
                tally.reused += 1;
                bar.inc(len as u64);
                let counted = previous.and_then(|m| {
                    m.shards
                        .iter()
                        .find(|e| e.index == k && e.sha256 == sha)
                        .and_then(|e| e.ik_rejections)
                });
                tally.kept_uncounted |= counted.is_none();
                tally.rejections += counted.unwrap_or(0);
                (bytes, sha, counted)
            }
            None => {
                if opts.max_new_shards.is_some_and(|m| tally.new_shards >= m) {
                    return Ok(None);
                }
                let (samples, rej) = draw_samples(self.ctx, first, len, bar)?;
                tally.rejections += rej;
                let (image_size, max_cubes) = (self.image_size(), self.cfg.world.max_cubes);
                let data = encode_shard(&samples, image_size, max_cubes, opts.view, &self.hash)?;
                crate::io::write_atomic(&path, &data)?;
                tally.new_shards += 1;
                tally.new_samples += len;
                (data.len() as u64, sha256_hex(&data), Some(rej))
            }
        };
        Ok(Some(ShardEntry {
            index: k,
            file: shard_file_name(k),
            samples: len,
            first_sample: first as u64,
            bytes,
            sha256: sha,
            ik_rejections: shard_rejections,
        }))
    }

    fn image_size(&self) -> usize {
        self.cfg.views.size_of(self.opts.view)
    }

    /// Writes the manifest (of the slice, for a `--shard` run) naming `entries`.
    fn write_manifest(&self, entries: Vec<ShardEntry>, rejections: u64) -> Result<Manifest> {
        let (cfg, opts) = (self.cfg, self.opts);
        let manifest = Manifest {
            format: FORMAT.to_string(),
            crate_version: env!("CARGO_PKG_VERSION").to_string(),
            view: opts.view,
            seed: cfg.dataset.seed,
            samples: self.total,
            shard_size: self.shard_size,
            image_size: self.image_size(),
            max_cubes: cfg.world.max_cubes,
            config_hash: self.hash.clone(),
            config: cfg.canonical_json(),
            shards: entries,
            ik_rejections: rejections,
            slice: opts.slice,
        };
        let json = serde_json::to_string_pretty(&manifest).expect("json");
        crate::io::write_atomic(&manifest_path(&opts.out, opts.slice), json.as_bytes())?;
        Ok(manifest)
    }
}

/// The manifest at `path` when it is one of this config's (`hash`); `None` otherwise.
fn previous_manifest(path: &Path, hash: &str) -> Option<Manifest> {
    let text = std::fs::read_to_string(path).ok()?;
    let m: Manifest = serde_json::from_str(&text).ok()?;
    (m.config_hash == hash).then_some(m)
}

/// Checks what `opts.out` already holds (another dataset, stray files, this dataset without
/// `--resume` are refused), removes a killed run's temporary files, and writes dataset.json.
fn prepare_folder(cfg: &DatasetConfig, opts: &GenerateOptions, hash: &str) -> Result<()> {
    let dir = &opts.out;
    // What is already there?
    let config_file = dir.join("dataset.json");
    let existing: Vec<String> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
        .collect();
    let holds_dataset = existing
        .iter()
        .any(|f| f.ends_with(".safetensors") || f.starts_with("manifest") || f == "dataset.json");
    if holds_dataset && config_file.exists() {
        let other: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(&config_file).map_err(|e| Error::io(&config_file, e))?,
        )
        .map_err(|e| dataset_error(&config_file, "json", e.to_string()))?;
        let other_hash = other
            .get("config_hash")
            .and_then(|v| v.as_str())
            .unwrap_or("");
        let other_view = other.get("view").and_then(|v| v.as_str()).unwrap_or("");
        let view = format!("{:?}", opts.view).to_lowercase();
        if other_hash != hash || other_view != view {
            return Err(dataset_error(dir, "dataset.json", format!("the folder holds another dataset (view {other_view}, config {other_hash:.12}); use a new folder")));
        }
        // Slices of one dataset share a folder (cluster job arrays run them side by side).
        if !opts.resume && opts.slice.is_none() {
            return Err(dataset_error(
                dir,
                "dataset.json",
                "the folder already holds this dataset; pass --resume to finish it".into(),
            ));
        }
    } else if holds_dataset {
        return Err(dataset_error(
            dir,
            "folder",
            "holds dataset files but no dataset.json; use a new folder".into(),
        ));
    }
    // Leftovers of a killed run: partial temporary files (not while slices may be running).
    for f in existing
        .iter()
        .filter(|f| opts.slice.is_none() && (f.ends_with(".tmp") || f.starts_with(".tmp")))
    {
        let _ = std::fs::remove_file(dir.join(f));
    }
    let header = serde_json::json!({
        "format": FORMAT,
        "view": format!("{:?}", opts.view).to_lowercase(),
        "config_hash": hash,
        "config": cfg.canonical_json(),
    });
    crate::io::write_atomic(
        &config_file,
        serde_json::to_string_pretty(&header)
            .expect("json")
            .as_bytes(),
    )?;
    Ok(())
}

/// A complete shard of this dataset already at `path` (its bytes and SHA-256), or `None`
/// when it is partial or foreign (it is then regenerated).
fn reusable_shard(
    path: &Path,
    first: usize,
    len: usize,
    hash: &str,
) -> Result<Option<(u64, String)>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    Ok(match decode_shard(&bytes, path) {
        Ok(d)
            if d.len == len
                && d.sample_index.first() == Some(&(first as i64))
                && shard_hash(&bytes).as_deref() == Some(hash) =>
        {
            Some((bytes.len() as u64, sha256_hex(&bytes)))
        }
        _ => None,
    })
}

/// Samples `first .. first + len` in parallel, in order, with their IK rejections.
fn draw_samples(
    ctx: &SampleContext,
    first: usize,
    len: usize,
    bar: &indicatif::ProgressBar,
) -> Result<(Vec<Sample>, u64)> {
    let results: Vec<Result<(Sample, u32)>> = (first..first + len)
        .into_par_iter()
        .map(|i| {
            let r = ctx.sample(i as u64);
            bar.inc(1);
            r
        })
        .collect();
    let mut samples = Vec::with_capacity(len);
    let mut rejections = 0u64;
    for r in results {
        let (s, rej) = r?;
        rejections += rej as u64;
        samples.push(s);
    }
    Ok((samples, rejections))
}

/// The config hash recorded in a shard's metadata.
fn shard_hash(bytes: &[u8]) -> Option<String> {
    let (_, meta) = safetensors::SafeTensors::read_metadata(bytes).ok()?;
    let info: serde_json::Value =
        serde_json::from_str(meta.metadata().as_ref()?.get("clf")?).ok()?;
    info.get("config_hash")?.as_str().map(str::to_string)
}

fn progress_bar(show: bool, total: u64, view: ViewKind) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix} [{elapsed_precise}] {wide_bar} {pos}/{len} samples  {per_sec}  ETA {eta}",
        )
        .expect("valid template"),
    );
    bar.set_prefix(format!("{view:?}").to_lowercase());
    bar
}

/// Merges the slice manifests of a folder (`--shard k/n` runs) into `manifest.json`.
pub fn merge_slices(dir: &Path) -> Result<Manifest> {
    let mut parts: Vec<Manifest> = Vec::new();
    for e in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let e = e.map_err(|e| Error::io(dir, e))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with("manifest.slice-") && name.ends_with(".json") {
            parts.push(Manifest::from_file(&e.path())?);
        }
    }
    let Some(first) = parts.first().cloned() else {
        return Err(dataset_error(
            dir,
            "manifest.slice-*",
            "no slice manifests to merge".into(),
        ));
    };
    let n = first.slice.map(|s| s.1).unwrap_or(1);
    let mut seen = vec![false; n];
    for p in &parts {
        if p.config_hash != first.config_hash || p.view != first.view {
            return Err(dataset_error(
                dir,
                "config_hash",
                "slices of different datasets".into(),
            ));
        }
        match p.slice {
            Some((k, m)) if m == n && k < n => seen[k] = true,
            other => {
                return Err(dataset_error(
                    dir,
                    "slice",
                    format!("{other:?} does not fit {n} slices"),
                ))
            }
        }
    }
    if let Some(k) = seen.iter().position(|s| !s) {
        return Err(dataset_error(
            dir,
            "slice",
            format!("slice {k} of {n} is missing"),
        ));
    }
    let mut shards: Vec<ShardEntry> = parts.iter().flat_map(|p| p.shards.clone()).collect();
    shards.sort_by_key(|s| s.index);
    let expected = first.samples.div_ceil(first.shard_size);
    if shards.len() != expected || shards.iter().enumerate().any(|(i, s)| s.index != i) {
        return Err(dataset_error(
            dir,
            "shards",
            format!(
                "the slices hold {} shards, expected {expected}",
                shards.len()
            ),
        ));
    }
    let merged = Manifest {
        shards,
        ik_rejections: parts.iter().map(|p| p.ik_rejections).sum(),
        slice: None,
        ..first
    };
    crate::io::write_atomic(
        &manifest_path(dir, None),
        serde_json::to_string_pretty(&merged)
            .expect("json")
            .as_bytes(),
    )?;
    Ok(merged)
}
