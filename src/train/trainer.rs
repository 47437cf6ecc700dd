//! `clf train`: the training loop of section IV-B with checkpoints, exact resume, metrics and
//! a loss plot.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use tch::{nn, Device, Kind, Tensor};

use super::adam::Adam;
use super::loader::{is_eval_scene, spawn, LoaderSpec, Split};
use super::sums::{AuxSums, ErrorSums};
use crate::checkpoint::{
    git_commit, global_view_of, load_pretrained_trunk, load_weights, meta_path, CheckpointMeta,
    EpochMetrics, EvalMetrics, Schedule, TrainConfig, TrainState, CHECKPOINT_FORMAT,
};
use crate::dataset::Dataset;
use crate::net::{clf_loss, ClfNet, LossWeights};
use crate::render::ViewKind;
use crate::robot::RobotModel;
use crate::{Error, Result};

/// What to train.
#[derive(Debug, Clone)]
pub struct TrainOptions {
    pub data: PathBuf,
    pub out: PathBuf,
    pub siamese: bool,
    pub resume: bool,
    pub pretrained: Option<PathBuf>,
    /// Start from this checkpoint's weights (all of them, the label standardisation
    /// included) with a fresh optimizer and schedule: a fine-tune. Its architecture, input
    /// size and view must be this run's.
    pub init: Option<PathBuf>,
    pub epochs: Option<usize>,
    pub progress: bool,
}

/// Which samples an evaluation pass reads and what it measures besides the losses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvalPass {
    pub split: Split,
    /// Pair each sample with another scene's image (seeded, [`LoaderSpec::permute_images`]).
    pub permute_images: Option<u64>,
    /// Also report [`EvalMetrics::near_goal`] for true values below this.
    pub near_goal: Option<f64>,
    /// Also report [`EvalMetrics::neighbour`] for goal cubes with another cube nearer than
    /// this (m).
    pub neighbour_within: Option<f64>,
}

impl EvalPass {
    /// The held-out split as the trainer evaluates it each epoch.
    pub fn held_out() -> Self {
        EvalPass {
            split: Split::Eval,
            permute_images: None,
            near_goal: None,
            neighbour_within: None,
        }
    }
}

/// Evaluates `net` on a split of `ds` (eval-mode batch norm, no augmentation but the centre
/// crop matching the training crops), with the diagnostics `pass` asks for.
pub fn evaluate(
    net: &ClfNet,
    ds: &Dataset,
    chain: &crate::robot::Chain,
    cfg: &TrainConfig,
    w: &LossWeights,
    device: Device,
    pass: EvalPass,
) -> Result<EvalMetrics> {
    let spec = LoaderSpec {
        dataset: ds.clone(),
        chain: chain.clone(),
        split: pass.split,
        batch_size: cfg.train.batch_size,
        eval_fraction: cfg.train.eval_fraction,
        seed: cfg.train.seed,
        epoch: 0,
        augment: None,
        center_crop: cfg.augment.enabled.then_some(cfg.augment.crop_fraction),
        delta_theta: w.delta_theta,
        value_target: cfg.loss.value_target,
        value_cap: 0.0,
        verify_checksums: false,
        permute_images: pass.permute_images,
    };
    let (rx, handle) = spawn(spec, cfg.train.prefetch);
    let mut m = EvalMetrics::default();
    let (mut all, mut near, mut pair) = <(ErrorSums, ErrorSums, ErrorSums)>::default();
    let mut aux = AuxSums::default();
    tch::no_grad(|| -> Result<()> {
        for batch in rx {
            let b = batch?;
            let n = b.thetas.len();
            let images = ClfNet::prepare_images(&b.images, device);
            let (v, dv) = (b.value.to_device(device), b.gradient.to_device(device));
            let parts = clf_loss(net, &images, &b.g7.to_device(device), &v, &dv, w, false);
            if let Some(out) = net.aux(&parts.features) {
                aux.add(&out, &b.aux.to_device(device));
            }
            m.loss += parts.total.double_value(&[]) * n as f64;
            m.data_loss += parts.data.double_value(&[]) * n as f64;
            m.consistency_loss += parts.consistency.double_value(&[]) * n as f64;
            // Errors on the value scale the servo reads (V_η), whatever the target.
            let target = cfg.loss.value_target;
            let outputs = target.to_value_scale(&parts.outputs);
            let labels =
                target.to_value_scale(&Tensor::cat(&[v.unsqueeze(1), dv.shallow_clone()], 1));
            let (v, dv) = (labels.select(1, 0), labels.narrow(1, 1, 6));
            all.add(&outputs, &v, &dv, &v.ones_like());
            if let Some(below) = pass.near_goal {
                near.add(&outputs, &v, &dv, &v.lt(below).to_kind(Kind::Float));
            }
            if let Some(within) = pass.neighbour_within {
                let mask = b
                    .neighbour
                    .lt(within)
                    .to_kind(Kind::Float)
                    .to_device(device);
                pair.add(&outputs, &v, &dv, &mask);
            }
            m.samples += n;
        }
        Ok(())
    })?;
    let _ = handle.join();
    let n = m.samples.max(1) as f64;
    m.loss /= n;
    m.data_loss /= n;
    m.consistency_loss /= n;
    (m.rmse_v, m.rmse_dv, m.mre_v, m.mre_dv) = all.finish();
    m.near_goal = pass.near_goal.map(|below| near.subset(below));
    m.neighbour = pass.neighbour_within.map(|within| pair.subset(within));
    m.aux = aux.finish();
    Ok(m)
}

/// The outcome of a training run.
#[derive(Debug, Clone)]
pub struct TrainReport {
    pub state: TrainState,
    pub history: Vec<EpochMetrics>,
    pub best: PathBuf,
    pub last: PathBuf,
}

/// The files of a run in its output folder.
struct RunFiles {
    last: PathBuf,
    best: PathBuf,
    adam: PathBuf,
    metrics: PathBuf,
}

impl RunFiles {
    fn epoch_paths(&self) -> super::commit::EpochPaths<'_> {
        super::commit::EpochPaths {
            last: &self.last,
            best: &self.best,
            adam: &self.adam,
        }
    }

    fn in_dir(out: &Path) -> Self {
        RunFiles {
            last: out.join("last.safetensors"),
            best: out.join("best.safetensors"),
            adam: out.join("last.adam.safetensors"),
            metrics: out.join("metrics.jsonl"),
        }
    }
}

/// Trains one model (global or local, as the dataset says).
pub fn train(cfg: &TrainConfig, opts: &TrainOptions) -> Result<TrainReport> {
    let ds = Dataset::open(&opts.data)?;
    let m = &ds.manifest;
    let cfg = &view_config(cfg, &ds, opts)?;
    if cfg.train.threads > 0 {
        tch::set_num_threads(cfg.train.threads as i32);
    }
    let device = crate::device::device();
    let weights = loss_weights(cfg, m.view, opts.siamese);
    let epochs = opts.epochs.unwrap_or(cfg.train.epochs);
    std::fs::create_dir_all(&opts.out).map_err(|e| Error::io(&opts.out, e))?;
    let files = RunFiles::in_dir(&opts.out);

    let mut vs = nn::VarStore::new(device);
    let mut net = ClfNet::new_seeded(&vs.root(), &cfg.model, cfg.train.seed);
    net.set_trunk_precision(cfg.train.precision);
    if cfg.model.standardised_outputs && !(opts.resume && files.last.exists()) {
        let (mean, sd) = label_stats(&ds, cfg)?;
        net.set_label_stats(&mean, &sd);
    }
    let mut adam = Adam::new(&vs, cfg.train.lr);
    let (mut state, mut history) = start_or_resume(cfg, opts, &ds, &files, &mut vs, &mut adam)?;
    rewrite_metrics(&files.metrics, &history)?;
    let template = meta_template(cfg, opts, &ds, weights)?;
    let meta_for = |state: &TrainState, metrics: &EpochMetrics| CheckpointMeta {
        state: state.clone(),
        metrics: Some(metrics.clone()),
        git_commit: git_commit(),
        ..template.clone()
    };
    let chain = RobotModel::ur5().chain;
    let epoch_run = EpochRun {
        cfg,
        opts,
        ds: &ds,
        chain: &chain,
        weights: &weights,
        device,
        epochs,
        first_epoch: state.epoch + 1,
        last: &files.last,
    };
    while state.epoch < epochs && !state.stopped_early {
        let epoch = state.epoch + 1;
        let t0 = Instant::now();
        let sums = epoch_run.train_epoch(&net, &mut adam, state.lr, epoch)?;
        let train_seconds = t0.elapsed().as_secs_f64();
        let eval = evaluate(
            &net,
            &ds,
            &chain,
            cfg,
            &weights,
            device,
            EvalPass::held_out(),
        )?;
        let em = sums.metrics(
            epoch,
            adam.lr,
            train_seconds,
            eval,
            t0.elapsed().as_secs_f64(),
        );
        state.epoch = epoch;
        update_schedule(&mut state, &em, cfg);
        state.adam_step = adam.step;
        write_checkpoint(
            &vs,
            &adam,
            &files,
            &meta_for(&state, &em),
            state.best_epoch == epoch,
        )?;
        history.push(em.clone());
        rewrite_metrics(&files.metrics, &history)?;
        super::plot::loss_plot(&history).save_png(opts.out.join("loss.png"))?;
        if opts.progress {
            eprintln!("{}", epoch_line(&em));
        }
    }
    Ok(TrainReport {
        state,
        history,
        best: files.best,
        last: files.last,
    })
}

/// The training config for the dataset's view (`[model_local]` for a local dataset),
/// refused when its input size is not the dataset's image size.
fn view_config(cfg: &TrainConfig, ds: &Dataset, opts: &TrainOptions) -> Result<TrainConfig> {
    let m = &ds.manifest;
    let cfg = cfg.for_view(m.view).map_err(|message| Error::InvalidFile {
        path: opts.data.join("manifest.json"),
        field: "model_local".into(),
        message: format!(
            "the training config's [model_local] for this {:?} view: {message}",
            m.view
        ),
    })?;
    if m.image_size != cfg.input_size {
        return Err(Error::InvalidFile {
            path: opts.data.join("manifest.json"),
            field: "image_size".into(),
            message: format!(
                "the dataset's images are {0}×{0} px, the training config expects input_size = {1}",
                m.image_size, cfg.input_size
            ),
        });
    }
    Ok(cfg)
}

/// The run's checkpoint metadata before any epoch (state and metrics are each epoch's).
fn meta_template(
    cfg: &TrainConfig,
    opts: &TrainOptions,
    ds: &Dataset,
    weights: LossWeights,
) -> Result<CheckpointMeta> {
    let m = &ds.manifest;
    let global_view = match m.view {
        ViewKind::Global => global_view_of(&m.config, &opts.data)?,
        ViewKind::Local => None,
    };
    Ok(CheckpointMeta {
        format: CHECKPOINT_FORMAT.into(),
        model: cfg.model.clone(),
        input_size: cfg.input_size,
        view: m.view,
        siamese: opts.siamese,
        weights,
        value_target: cfg.loss.value_target,
        train_config: cfg.clone(),
        dataset: opts.data.display().to_string(),
        dataset_config_hash: m.config_hash.clone(),
        state: TrainState::default(),
        metrics: None,
        git_commit: None,
        crate_version: env!("CARGO_PKG_VERSION").into(),
        init_from: opts.init.as_ref().map(|p| p.display().to_string()),
        averaged_from: Vec::new(),
        global_view,
        files: None,
    })
}

/// One epoch's progress line.
fn epoch_line(em: &EpochMetrics) -> String {
    format!(
        "epoch {}: train {:.4} (ℓ_D {:.4}, ℓ_C {:.4}) eval {:.4} RMSE V {:.3} dV {:.3}  lr {:.1e}  {:.0} samples/s",
        em.epoch, em.train_loss, em.train_data_loss, em.train_consistency_loss, em.eval.loss, em.eval.rmse_v, em.eval.rmse_dv, em.lr, em.train_samples_per_s
    )
}

/// The weights of eq. (10): α, β from the config, γ of the view for a Siamese run (0 for
/// vanilla), Δθ.
fn loss_weights(cfg: &TrainConfig, view: ViewKind, siamese: bool) -> LossWeights {
    let gamma = match (siamese, view) {
        (false, _) => 0.0,
        (true, ViewKind::Global) => cfg.loss.gamma_global,
        (true, ViewKind::Local) => cfg.loss.gamma_local,
    };
    LossWeights {
        near_goal_weight: cfg.loss.near_goal_weight,
        near_goal_scale: cfg.loss.near_goal_scale,
        slot_loss: cfg.loss.slot_loss,
        ..LossWeights::new(cfg.loss.alpha, cfg.loss.beta, gamma, cfg.loss.delta_theta)
    }
}

/// A fresh run's state (refusing an `--out` that holds a checkpoint, loading pretrained trunk
/// weights if asked), or, with `--resume`, the checkpoint's weights, optimizer, state and the
/// metrics of its completed epochs (refusing one of another config, dataset or loss).
fn start_or_resume(
    cfg: &TrainConfig,
    opts: &TrainOptions,
    ds: &Dataset,
    files: &RunFiles,
    vs: &mut nn::VarStore,
    adam: &mut Adam,
) -> Result<(TrainState, Vec<EpochMetrics>)> {
    let fresh = TrainState {
        epoch: 0,
        lr: cfg.train.lr,
        best_eval_loss: f64::INFINITY,
        best_epoch: 0,
        epochs_since_lr_change: 0,
        epochs_since_best: 0,
        adam_step: 0,
        stopped_early: false,
    };
    if !(opts.resume && files.last.exists()) {
        // A folder with any checkpoint of an earlier run is not this run's to overwrite.
        if let Some(p) = [&files.last, &files.best].into_iter().find(|p| p.exists()) {
            let message = if files.last.exists() {
                "holds a checkpoint; pass --resume to continue it or use another folder"
            } else {
                "holds a best checkpoint without the last one it would resume from; use another folder"
            };
            return Err(Error::InvalidFile {
                path: p.clone(),
                field: "--out".into(),
                message: message.into(),
            });
        }
        if let Some(p) = &opts.pretrained {
            load_pretrained_trunk(vs, p)?;
        }
        if let Some(p) = &opts.init {
            load_init(vs, p, cfg, ds)?;
        }
        return Ok((fresh, Vec::new()));
    }
    super::commit::recover(&files.epoch_paths())?;
    let meta = CheckpointMeta::for_weights(&files.last)?;
    let differs = if meta.siamese != opts.siamese {
        Some("--siamese")
    } else if meta.model != cfg.model {
        Some("model")
    } else if meta.dataset_config_hash != ds.manifest.config_hash {
        Some("dataset")
    } else if meta.value_target != cfg.loss.value_target {
        Some("value_target")
    } else if meta.weights != loss_weights(cfg, ds.manifest.view, opts.siamese) {
        Some("weights")
    } else if meta.input_size != cfg.input_size {
        Some("input_size")
    } else if meta.train_config.train.precision != cfg.train.precision {
        Some("train.precision")
    } else if meta.train_config.augment != cfg.augment {
        Some("augment")
    } else {
        None
    };
    if let Some(field) = differs {
        return Err(Error::InvalidFile {
            path: meta_path(&files.last),
            field: field.into(),
            message: "was trained with another setting than this run's; use another --out".into(),
        });
    }
    load_weights(vs, &files.last)?;
    adam.load(&files.adam, meta.state.adam_step)?;
    let state = meta.state;
    // Keep the metrics of completed epochs only.
    let history = std::fs::read_to_string(&files.metrics)
        .map(|text| {
            text.lines()
                .filter_map(|l| serde_json::from_str::<EpochMetrics>(l).ok())
                .filter(|e| e.epoch <= state.epoch)
                .collect()
        })
        .unwrap_or_default();
    Ok((state, history))
}

/// Loads a fine-tune's starting weights (`--init`), refusing a checkpoint of another
/// architecture (but the changes of [`crate::net::ModelConfig::init_change`]), input size or view.
fn load_init(vs: &mut nn::VarStore, path: &Path, cfg: &TrainConfig, ds: &Dataset) -> Result<()> {
    let meta = CheckpointMeta::for_weights(path)?;
    let change = cfg.model.init_change(&meta.model);
    let mismatch = if meta.model != cfg.model && change.is_none() {
        Some((
            "model",
            "another architecture than the training config's [model]".to_string(),
        ))
    } else if meta.input_size != cfg.input_size {
        Some((
            "input_size",
            format!("{} px, the config has {}", meta.input_size, cfg.input_size),
        ))
    } else if meta.view != ds.manifest.view {
        Some((
            "view",
            format!(
                "a {:?} network, the dataset is {:?}",
                meta.view, ds.manifest.view
            ),
        ))
    } else {
        None
    };
    if let Some((field, message)) = mismatch {
        return Err(Error::InvalidFile {
            path: meta_path(path),
            field: field.into(),
            message: format!("--init: {message}"),
        });
    }
    crate::checkpoint::load_init_weights(vs, path, change, cfg.model.slots)
}

/// What every training epoch of a run shares.
struct EpochRun<'a> {
    cfg: &'a TrainConfig,
    opts: &'a TrainOptions,
    ds: &'a Dataset,
    chain: &'a crate::robot::Chain,
    weights: &'a LossWeights,
    device: Device,
    epochs: usize,
    /// The first epoch of this process (it checks every shard's checksum).
    first_epoch: usize,
    last: &'a Path,
}

/// Sample-weighted sums of the training losses over an epoch.
struct EpochSums {
    total: f64,
    data: f64,
    consistency: f64,
    samples: usize,
}

impl EpochSums {
    fn metrics(
        &self,
        epoch: usize,
        lr: f64,
        train_seconds: f64,
        eval: EvalMetrics,
        seconds: f64,
    ) -> EpochMetrics {
        let n = self.samples.max(1) as f64;
        EpochMetrics {
            epoch,
            lr,
            train_loss: self.total / n,
            train_data_loss: self.data / n,
            train_consistency_loss: self.consistency / n,
            train_samples_per_s: self.samples as f64 / train_seconds,
            eval,
            seconds,
        }
    }
}

impl EpochRun<'_> {
    /// One pass over the training split: eq. (10) (+ the auxiliary loss) per batch, Adam at
    /// the schedule's rate times `plateau_lr` / the base rate, a progress bar.
    fn train_epoch(
        &self,
        net: &ClfNet,
        adam: &mut Adam,
        plateau_lr: f64,
        epoch: usize,
    ) -> Result<EpochSums> {
        let (cfg, ds, device) = (self.cfg, self.ds, self.device);
        let spec = LoaderSpec {
            dataset: ds.clone(),
            chain: self.chain.clone(),
            split: Split::Train,
            batch_size: cfg.train.batch_size,
            eval_fraction: cfg.train.eval_fraction,
            seed: cfg.train.seed,
            epoch: epoch as u64,
            augment: Some(cfg.augment.clone()),
            center_crop: None,
            delta_theta: self.weights.delta_theta,
            value_target: cfg.loss.value_target,
            value_cap: cfg.loss.value_cap as f32,
            // The first epoch of a run checks every shard; later passes trust it.
            verify_checksums: epoch == self.first_epoch,
            permute_images: None,
        };
        let steps_per_epoch = (ds.len() as f64 * (1.0 - cfg.train.eval_fraction)
            / cfg.train.batch_size as f64)
            .max(1.0);
        let (rx, handle) = spawn(spec, cfg.train.prefetch);
        let bar = if self.opts.progress {
            indicatif::ProgressBar::new(ds.len() as u64)
        } else {
            indicatif::ProgressBar::hidden()
        };
        bar.set_style(indicatif::ProgressStyle::with_template("epoch {prefix} [{elapsed_precise}] {wide_bar} {pos}/{len}  {per_sec}  ETA {eta}  {msg}").expect("template"));
        bar.set_prefix(format!("{epoch}/{}", self.epochs));
        let mut sums = EpochSums {
            total: 0.0,
            data: 0.0,
            consistency: 0.0,
            samples: 0,
        };
        for batch in rx {
            let b = batch?;
            let bs = b.thetas.len();
            if bs < 2 {
                continue; // batch norm needs two samples in training mode
            }
            let images = ClfNet::prepare_images(&b.images, device);
            let parts = clf_loss(
                net,
                &images,
                &b.g7.to_device(device),
                &b.value.to_device(device),
                &b.gradient.to_device(device),
                self.weights,
                true,
            );
            let total = match net.aux(&parts.features) {
                Some(aux) if cfg.loss.aux_weight > 0.0 => {
                    let target = b.aux.to_device(device);
                    &parts.total + (aux - target).square().mean(Kind::Float) * cfg.loss.aux_weight
                }
                _ => parts.total.shallow_clone(),
            };
            let loss = total.double_value(&[]);
            if !loss.is_finite() {
                let last_good = if self.last.is_file() {
                    format!("the last good checkpoint is {}", self.last.display())
                } else {
                    "no epoch finished, so there is no checkpoint to resume from".into()
                };
                return Err(Error::InvalidSetting {
                    what: format!("training into {}", self.opts.out.display()),
                    field: "loss".into(),
                    message: format!(
                        "the loss became {loss} at step {} of epoch {epoch}; training stopped and {last_good} (try a lower train.lr)",
                        sums.samples / bs.max(1) + 1
                    ),
                });
            }
            adam.zero_grad();
            total.backward();
            // The schedule's rate, times what the plateau rule has taken off so far.
            adam.lr = cfg.train.lr_at(adam.step + 1, steps_per_epoch, self.epochs) * plateau_lr
                / cfg.train.lr;
            adam.step();
            sums.total += loss * bs as f64;
            sums.data += parts.data.double_value(&[]) * bs as f64;
            sums.consistency += parts.consistency.double_value(&[]) * bs as f64;
            sums.samples += bs;
            bar.inc(bs as u64);
            bar.set_message(format!("loss {:.4}", sums.total / sums.samples as f64));
        }
        let _ = handle.join();
        bar.finish_and_clear();
        Ok(sums)
    }
}

/// The plateau schedule and early stopping on the evaluation loss.
fn update_schedule(state: &mut TrainState, em: &EpochMetrics, cfg: &TrainConfig) {
    if em.eval.loss < state.best_eval_loss {
        state.best_eval_loss = em.eval.loss;
        state.best_epoch = em.epoch;
        state.epochs_since_best = 0;
        state.epochs_since_lr_change = 0;
        return;
    }
    state.epochs_since_best += 1;
    state.epochs_since_lr_change += 1;
    if state.epochs_since_lr_change >= cfg.train.lr_patience
        && cfg.train.schedule == Schedule::Plateau
    {
        state.lr *= cfg.train.lr_factor;
        state.epochs_since_lr_change = 0;
    }
    if state.epochs_since_best >= cfg.train.early_stop_patience {
        state.stopped_early = true;
    }
}

/// Writes the epoch's checkpoint as one unit ([`super::commit`]).
fn write_checkpoint(
    vs: &nn::VarStore,
    adam: &Adam,
    files: &RunFiles,
    meta: &CheckpointMeta,
    is_best: bool,
) -> Result<()> {
    super::commit::commit_epoch(vs, adam, &files.epoch_paths(), meta, is_best)
}

/// Mean and standard deviation of the 7 labels (value, then the 6 components of ∂V) over
/// the training split, for [`ModelConfig::standardised_outputs`].
pub fn label_stats(ds: &Dataset, cfg: &TrainConfig) -> Result<([f32; 7], [f32; 7])> {
    let (mut n, mut sum, mut sq) = (0.0f64, [0.0f64; 7], [0.0f64; 7]);
    for k in 0..ds.manifest.shards.len() {
        let d = ds.shard_unverified(k)?;
        for i in 0..d.len {
            if is_eval_scene(d.scene_index[i], cfg.train.eval_fraction, cfg.train.seed) {
                continue;
            }
            let (v, g) =
                cfg.loss
                    .value_target
                    .labels(d.value[i], d.value_weighted[i], d.gradient(i));
            for (j, x) in std::iter::once(v).chain(g).enumerate() {
                sum[j] += f64::from(x);
                sq[j] += f64::from(x) * f64::from(x);
            }
            n += 1.0;
        }
    }
    if n < 2.0 {
        return Err(Error::InvalidFile {
            path: ds.dir.join("manifest.json"),
            field: "shards".into(),
            message: "fewer than 2 training samples: no label statistics".into(),
        });
    }
    let mean = sum.map(|s| s / n);
    let mut sd = [0.0f32; 7];
    for j in 0..7 {
        let var = (sq[j] / n - mean[j] * mean[j]) * n / (n - 1.0);
        // A constant label (a tiny dataset) keeps unit scale rather than dividing by ~0.
        sd[j] = if var > 1e-12 { var.sqrt() as f32 } else { 1.0 };
    }
    Ok((mean.map(|m| m as f32), sd))
}

fn rewrite_metrics(path: &Path, history: &[EpochMetrics]) -> Result<()> {
    let mut text = Vec::new();
    for e in history {
        writeln!(text, "{}", serde_json::to_string(e).expect("json")).expect("vec write");
    }
    crate::io::write_atomic(path, &text)
}
