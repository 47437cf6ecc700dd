//! `clf gen-dataset` and `clf dataset`: generate, inspect, merge and verify datasets.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Subcommand, ValueEnum};
use serde_json::json;

use super::print_json;

#[derive(Args)]
pub struct GenDatasetArgs {
    /// Dataset config (configs/paper.toml, configs/cpu.toml, configs/tiny.toml).
    #[arg(long)]
    pub config: PathBuf,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, value_enum, default_value_t = ViewArg::Global)]
    pub view: ViewArg,
    /// Finish an interrupted run: keep its complete shards, redo the partial one.
    #[arg(long)]
    pub resume: bool,
    /// Generate only the slice k/n of the shards (k in 0..n), for cluster job arrays;
    /// merge with `clf dataset merge`.
    #[arg(long)]
    pub shard: Option<String>,
    /// Override the config's seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Override the number of samples of the chosen view.
    #[arg(long)]
    pub samples: Option<usize>,
    /// Override a config key: `--set local.goal_fraction=0` (dotted path = TOML value);
    /// repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Stop after writing this many new shards, without a manifest (to test resuming).
    #[arg(long, hide = true)]
    pub max_new_shards: Option<usize>,
}

#[derive(Args)]
pub struct DatasetArgs {
    #[command(subcommand)]
    pub command: DatasetCommand,
}

#[derive(Subcommand)]
pub enum DatasetCommand {
    /// Counts and label statistics as JSON, and a preview grid PNG of random samples.
    Inspect {
        dir: PathBuf,
        /// Preview image (default: DIR/preview.png).
        #[arg(long)]
        preview: Option<PathBuf>,
        /// Samples in the preview grid.
        #[arg(long, default_value_t = 16)]
        count: usize,
    },
    /// Merge the slice manifests of `--shard k/n` runs into manifest.json.
    Merge { dir: PathBuf },
    /// Check every shard against the manifest's checksums.
    Verify { dir: PathBuf },
}

#[derive(Clone, Copy, ValueEnum)]
pub enum ViewArg {
    Global,
    Local,
}

pub fn gen_dataset(args: GenDatasetArgs) -> Result<()> {
    let GenDatasetArgs {
        config,
        out,
        view,
        resume,
        shard,
        seed,
        samples,
        overrides,
        max_new_shards,
    } = args;
    use clf::dataset::{generate, DatasetConfig, GenerateOptions};
    use clf::render::ViewKind;
    let mut cfg = DatasetConfig::from_file_with(&config, &overrides)?;
    let view = match view {
        ViewArg::Global => ViewKind::Global,
        ViewArg::Local => ViewKind::Local,
    };
    if let Some(s) = seed {
        cfg.dataset.seed = s;
    }
    if let Some(n) = samples {
        anyhow::ensure!(n > 0, "--samples: must be at least 1");
        match view {
            ViewKind::Global => cfg.dataset.global_samples = n,
            ViewKind::Local => cfg.dataset.local_samples = n,
        }
    }
    let slice = shard.map(|s| parse_slice(&s)).transpose()?;
    let opts = GenerateOptions {
        view,
        out: out.clone(),
        resume,
        slice,
        progress: true,
        max_new_shards,
    };
    let report = generate(&cfg, &opts)?;
    let rate = report.new_samples as f64 / report.seconds.max(1e-9);
    eprintln!(
        "{}: {} new shards ({} samples, {rate:.1} samples/s on {} threads), {} kept from an earlier run, {:.1} s",
        out.display(),
        report.new_shards,
        report.new_samples,
        rayon::current_num_threads(),
        report.reused_shards,
        report.seconds
    );
    if let Some(m) = &report.manifest {
        print_json(&json!({
            "out": out.display().to_string(),
            "view": format!("{:?}", m.view).to_lowercase(),
            "samples": m.samples,
            "shards": m.shards.len(),
            "ik_rejections": m.ik_rejections,
            "new_samples": report.new_samples,
            "seconds": report.seconds,
            "samples_per_second": rate,
            "slice": m.slice,
        }));
    }
    Ok(())
}

pub fn run(args: DatasetArgs) -> Result<()> {
    match args.command {
        DatasetCommand::Inspect {
            dir,
            preview,
            count,
        } => {
            let preview = preview.unwrap_or_else(|| dir.join("preview.png"));
            let r = clf::dataset::inspect(&dir, Some(&preview), count)?;
            print_json(&serde_json::to_value(&r)?);
            eprintln!("preview: {}", preview.display());
        }
        DatasetCommand::Merge { dir } => {
            let m = clf::dataset::merge_slices(&dir)?;
            print_json(&json!({"samples": m.samples, "shards": m.shards.len()}));
        }
        DatasetCommand::Verify { dir } => {
            let ds = clf::dataset::Dataset::open(&dir)?;
            for k in 0..ds.manifest.shards.len() {
                ds.shard(k)?;
            }
            print_json(
                &json!({"samples": ds.len(), "shards": ds.manifest.shards.len(), "ok": true}),
            );
        }
    }
    Ok(())
}

/// `--shard k/n`.
fn parse_slice(s: &str) -> Result<(usize, usize)> {
    let (k, n) = s
        .split_once('/')
        .with_context(|| format!("--shard: '{s}' is not k/n"))?;
    let k: usize = k
        .trim()
        .parse()
        .with_context(|| format!("--shard: '{k}' is not a number"))?;
    let n: usize = n
        .trim()
        .parse()
        .with_context(|| format!("--shard: '{n}' is not a number"))?;
    anyhow::ensure!(n > 0 && k < n, "--shard: {k}/{n} needs 0 <= k < n");
    Ok((k, n))
}
