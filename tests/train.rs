//! Training: it learns, checkpoints round-trip, resume is exact, bad input is refused.

mod common;

use std::path::{Path, PathBuf};

use clf::checkpoint::{load_weights, AugmentConfig, EpochMetrics, TrainConfig, ValueTarget};
use clf::dataset::{generate, DatasetConfig, GenerateOptions};
use clf::net::{joint_descriptors, ClfNet};
use clf::render::ViewKind;
use clf::train::{augment, train, TrainOptions};
use tch::{nn, Device, Tensor};

const TINY_DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/tiny.toml");
const TINY_TRAIN: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/train_tiny.toml");

fn dataset(dir: &Path, samples: usize) -> PathBuf {
    dataset_of(dir, samples, ViewKind::Global)
}

fn dataset_of(dir: &Path, samples: usize, view: ViewKind) -> PathBuf {
    let mut cfg = DatasetConfig::from_file(TINY_DATA).unwrap();
    cfg.dataset.global_samples = samples;
    cfg.dataset.local_samples = samples;
    cfg.dataset.shard_size = 64;
    let out = dir.join(format!("data-{view:?}"));
    let opts = GenerateOptions {
        view,
        out: out.clone(),
        resume: false,
        slice: None,
        progress: false,
        max_new_shards: None,
    };
    generate(&cfg, &opts).unwrap();
    out
}

fn opts(data: &Path, out: &Path, epochs: usize) -> TrainOptions {
    TrainOptions {
        data: data.to_path_buf(),
        out: out.to_path_buf(),
        siamese: true,
        resume: false,
        pretrained: None,
        init: None,
        epochs: Some(epochs),
        progress: false,
    }
}

#[test]
fn training_reduces_the_evaluation_loss() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path(), 480);
    let cfg = TrainConfig::from_file(TINY_TRAIN).unwrap();
    let r = train(&cfg, &opts(&data, &dir.path().join("run"), 8)).unwrap();
    let first = r.history.first().unwrap().eval.loss;
    let best = r
        .history
        .iter()
        .map(|e| e.eval.loss)
        .fold(f64::INFINITY, f64::min);
    assert!(
        best < 0.8 * first,
        "eval loss {first:.3} -> best {best:.3}: not a substantial improvement"
    );
    assert!(r
        .history
        .iter()
        .all(|e| e.eval.samples > 0 && e.eval.samples < 480));
    // Outputs written.
    for f in [
        "best.safetensors",
        "best.json",
        "last.safetensors",
        "last.json",
        "last.adam.safetensors",
        "metrics.jsonl",
        "loss.png",
    ] {
        assert!(dir.path().join("run").join(f).exists(), "{f}");
    }
    let lines = std::fs::read_to_string(dir.path().join("run/metrics.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), 8);
}

#[test]
fn checkpoint_round_trip_gives_identical_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path(), 96);
    let cfg = TrainConfig::from_file(TINY_TRAIN).unwrap();
    let run = dir.path().join("run");
    train(&cfg, &opts(&data, &run, 1)).unwrap();
    let chain = common::ur5().chain;
    let thetas = vec![
        [0.1f32, -1.2, 1.3, -1.6, -1.5, 0.2],
        [0.4, -1.0, 1.1, -1.9, -1.4, -0.3],
    ];
    let images = clf::net::with_torch_seed(9, || {
        Tensor::randn([2, 3, 32, 32], (tch::Kind::Float, Device::Cpu))
    });
    let outputs = |path: &Path| {
        let mut vs = nn::VarStore::new(Device::Cpu);
        let net = ClfNet::new(&vs.root(), &cfg.model);
        load_weights(&mut vs, path).unwrap();
        net.forward(&images, &joint_descriptors(&chain, &thetas), false)
    };
    let a = outputs(&run.join("last.safetensors"));
    let b = outputs(&run.join("last.safetensors"));
    assert!(a.abs().sum(tch::Kind::Double).double_value(&[]) > 0.0);
    assert!(a.equal(&b));
    // A model of another architecture refuses the checkpoint, naming the parameter.
    let mut other = cfg.model.clone();
    other.width = 0.25;
    let mut vs = nn::VarStore::new(Device::Cpu);
    let _ = ClfNet::new(&vs.root(), &other);
    let e = load_weights(&mut vs, &run.join("last.safetensors"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("another architecture") && e.contains("last.safetensors"),
        "{e}"
    );
}

#[test]
fn resume_gives_the_same_next_epoch_as_an_uninterrupted_run() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path(), 160);
    let cfg = TrainConfig::from_file(TINY_TRAIN).unwrap();
    let whole = train(&cfg, &opts(&data, &dir.path().join("whole"), 3)).unwrap();
    let part = dir.path().join("part");
    train(&cfg, &opts(&data, &part, 2)).unwrap();
    // Without --resume an existing run is refused.
    assert!(train(&cfg, &opts(&data, &part, 3))
        .unwrap_err()
        .to_string()
        .contains("--resume"));
    let mut o = opts(&data, &part, 3);
    o.resume = true;
    // A resume under another loss (value target, weights) is refused by name.
    let mut other = cfg.clone();
    other.loss.value_target = ValueTarget::SqrtVEta;
    let e = train(&other, &o).unwrap_err().to_string();
    assert!(e.contains("value_target"), "{e}");
    let mut other = cfg.clone();
    other.loss.gamma_global += 0.25;
    let e = train(&other, &o).unwrap_err().to_string();
    assert!(e.contains("weights"), "{e}");
    // … and under another trunk precision or augmentation (the epochs would not be one run's).
    let mut other = cfg.clone();
    other.train.precision = clf::net::TrunkPrecision::Bf16;
    let e = train(&other, &o).unwrap_err().to_string();
    assert!(e.contains("train.precision"), "{e}");
    let mut other = cfg.clone();
    other.augment.crop_fraction = 0.9;
    let e = train(&other, &o).unwrap_err().to_string();
    assert!(e.contains("augment"), "{e}");
    let resumed = train(&cfg, &o).unwrap();
    let (a, b): (&EpochMetrics, &EpochMetrics) = (&whole.history[2], &resumed.history[2]);
    assert_eq!(resumed.history.len(), 3);
    assert!(
        (a.train_loss - b.train_loss).abs() <= 1e-9 * a.train_loss,
        "{} vs {}",
        a.train_loss,
        b.train_loss
    );
    assert!(
        (a.eval.loss - b.eval.loss).abs() <= 1e-9 * a.eval.loss,
        "{} vs {}",
        a.eval.loss,
        b.eval.loss
    );
}

#[test]
fn bad_inputs_are_refused_with_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path(), 64);
    // Wrong image size for the config.
    let mut cfg = TrainConfig::from_file(TINY_TRAIN).unwrap();
    cfg.input_size = 48;
    let e = train(&cfg, &opts(&data, &dir.path().join("a"), 1))
        .unwrap_err()
        .to_string();
    assert!(e.contains("32×32") && e.contains("input_size = 48"), "{e}");
    // NaN: a checkpoint whose weights are NaN stops training with a message, and the
    // checkpoint files are left as they were.
    let cfg = TrainConfig::from_file(TINY_TRAIN).unwrap();
    let run = dir.path().join("nan");
    train(&cfg, &opts(&data, &run, 1)).unwrap();
    let w = run.join("last.safetensors");
    let tensors: Vec<(String, Tensor)> = Tensor::read_safetensors(&w).unwrap();
    let poisoned: Vec<(String, Tensor)> = tensors
        .into_iter()
        .map(|(n, t)| {
            if n == "head.fc3.bias" {
                (n, t.fill(f64::NAN))
            } else {
                (n, t)
            }
        })
        .collect();
    Tensor::write_safetensors(&poisoned, &w).unwrap();
    let before = std::fs::read(&w).unwrap();
    // A checkpoint committed with these weights (its JSON names their hash), so the resume
    // reaches the NaN rather than refusing a torn checkpoint.
    let json_path = w.with_extension("json");
    let mut meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json_path).unwrap()).unwrap();
    meta["files"]["weights_sha256"] = clf::io::sha256_hex(&before).into();
    std::fs::write(&json_path, serde_json::to_string(&meta).unwrap()).unwrap();
    let mut o = opts(&data, &run, 2);
    o.resume = true;
    let e = train(&cfg, &o).unwrap_err().to_string();
    assert!(
        e.contains("the loss became NaN") && e.contains("last good checkpoint"),
        "{e}"
    );
    assert_eq!(std::fs::read(&w).unwrap(), before);
    // A loss that goes non-finite before any epoch finished names no checkpoint that does not
    // exist (a learning rate of 1e30 overflows the weights at the first step).
    let mut wild = cfg.clone();
    wild.train.lr = 1e30;
    wild.train.warmup_epochs = 0.0;
    let fresh = dir.path().join("nan-fresh");
    let e = train(&wild, &opts(&data, &fresh, 1))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("no epoch finished, so there is no checkpoint to resume from"),
        "{e}"
    );
    assert!(!fresh.join("last.safetensors").exists());
    // Bad config values.
    let text = std::fs::read_to_string(TINY_TRAIN).unwrap();
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, text.replacen("batch_size = 16", "batch_size = 1", 1)).unwrap();
    assert!(TrainConfig::from_file(&path)
        .unwrap_err()
        .to_string()
        .contains("train.batch_size"));
    std::fs::write(&path, text.replacen("[model]", "[model]\ndepth = 34", 1)).unwrap();
    assert!(TrainConfig::from_file(&path)
        .unwrap_err()
        .to_string()
        .contains("unknown field `depth`"));
}

#[test]
fn the_local_network_takes_model_local_over_model_and_the_global_one_does_not() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(TINY_TRAIN).unwrap();
    let path = dir.path().join("per-view.toml");
    let with = |extra: &str| {
        std::fs::write(&path, format!("{text}\n[model_local]\n{extra}\n")).unwrap();
        TrainConfig::from_file(&path)
    };
    let cfg = with("pool_grid = 2").unwrap();
    let (global, local) = (
        cfg.for_view(ViewKind::Global).unwrap(),
        cfg.for_view(ViewKind::Local).unwrap(),
    );
    assert_eq!(global.model, cfg.model);
    assert_eq!((cfg.model.pool_grid, local.model.pool_grid), (1, 2));
    let mut back = local.model.clone();
    back.pool_grid = 1;
    assert_eq!(back, cfg.model, "only pool_grid differs");
    assert!(global.model_local.is_none() && local.model_local.is_none());
    // Refused by name: a key [model] does not have, a value [model] would refuse.
    let e = with("depth = 34").unwrap_err().to_string();
    assert!(e.contains("model_local") && e.contains("depth"), "{e}");
    let e = with("pool_grid = 9").unwrap_err().to_string();
    assert!(e.contains("model_local") && e.contains("pool_grid"), "{e}");
    // Each view's checkpoint records the architecture it was trained with.
    for (view, grid) in [(ViewKind::Global, 1), (ViewKind::Local, 2)] {
        let data = dataset_of(dir.path(), 64, view);
        let run = dir.path().join(format!("run-{view:?}"));
        let best = train(&cfg, &opts(&data, &run, 1)).unwrap().best;
        let meta = clf::checkpoint::CheckpointMeta::for_weights(&best).unwrap();
        assert_eq!(meta.model.pool_grid, grid, "{view:?}");
        assert!(meta.train_config.model_local.is_none());
    }
}

#[test]
fn the_global_network_takes_global_input_size_and_the_local_one_input_size() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(TINY_TRAIN).unwrap();
    let path = dir.path().join("sizes.toml");
    let with = |n: usize| {
        let line = format!("global_input_size = {n}\n");
        std::fs::write(
            &path,
            text.replacen("input_size", &format!("{line}input_size"), 1),
        )
        .unwrap();
        TrainConfig::from_file(&path)
    };
    let cfg = with(160).unwrap();
    let (global, local) = (
        cfg.for_view(ViewKind::Global).unwrap(),
        cfg.for_view(ViewKind::Local).unwrap(),
    );
    assert_eq!((global.input_size, local.input_size), (160, cfg.input_size));
    assert!(global.global_input_size.is_none() && local.global_input_size.is_none());
    // Absent: both at input_size, and not written (earlier configs serialise as before).
    let plain = TrainConfig::from_file(TINY_TRAIN).unwrap();
    assert_eq!(
        plain.for_view(ViewKind::Global).unwrap().input_size,
        plain.input_size
    );
    assert!(!serde_json::to_string(&plain)
        .unwrap()
        .contains("global_input_size"));
    // Refused by name: a size too small; a global dataset at input_size.
    let e = with(8).unwrap_err().to_string();
    assert!(e.contains("global_input_size"), "{e}");
    let data = dataset_of(dir.path(), 64, ViewKind::Global);
    let e = train(&cfg, &opts(&data, &dir.path().join("run"), 1))
        .unwrap_err()
        .to_string();
    assert!(e.contains("image_size") && e.contains("160"), "{e}");
}

#[test]
fn augmentation_is_the_identity_when_neutral_and_bounded_otherwise() {
    let mut rng = common::rng(1);
    let n = 24;
    let src: Vec<u8> = (0..n * n * 3).map(|i| ((i * 37) % 251) as u8).collect();
    let neutral = AugmentConfig {
        enabled: true,
        crop_fraction: 1.0,
        rotation_deg: 0.0,
        brightness: 0.0,
        contrast: 0.0,
        saturation: 0.0,
        hue: 0.0,
    };
    let mut out = vec![0u8; src.len()];
    augment(&src, n, &neutral, &mut rng, &mut out);
    let max_diff = src
        .iter()
        .zip(&out)
        .map(|(a, b)| (*a as i32 - *b as i32).abs())
        .max()
        .unwrap();
    assert!(
        max_diff <= 1,
        "neutral augmentation changed pixels by {max_diff}"
    );
    // Brightness alone scales the mean by at most 10 %.
    let bright = AugmentConfig {
        brightness: 0.1,
        ..neutral
    };
    let mean = |v: &[u8]| v.iter().map(|&x| x as f64).sum::<f64>() / v.len() as f64;
    for _ in 0..20 {
        augment(&src, n, &bright, &mut rng, &mut out);
        let r = mean(&out) / mean(&src);
        assert!((0.89..=1.11).contains(&r), "{r}");
    }
}

#[test]
fn hue_and_saturation_jitter_keep_grey_pixels_grey() {
    let mut rng = common::rng(2);
    let n = 16;
    let src: Vec<u8> = (0..n * n)
        .flat_map(|i| {
            let g = (i % 200) as u8 + 20;
            [g, g, g]
        })
        .collect();
    let cfg = AugmentConfig {
        enabled: true,
        crop_fraction: 1.0,
        rotation_deg: 0.0,
        brightness: 0.0,
        contrast: 0.0,
        saturation: 0.1,
        hue: 0.1,
    };
    let mut out = vec![0u8; src.len()];
    for _ in 0..10 {
        augment(&src, n, &cfg, &mut rng, &mut out);
        for p in out.chunks_exact(3) {
            let (lo, hi) = (p.iter().min().unwrap(), p.iter().max().unwrap());
            assert!(hi - lo <= 1, "grey pixel became {p:?}");
        }
    }
}

#[test]
fn the_centre_view_is_the_expected_crop_at_the_scale_training_sees() {
    use clf::net::center_view;
    let n = 32;
    // A horizontal ramp: value = 8·x.
    let src: Vec<u8> = (0..n * n)
        .flat_map(|i| {
            let v = (8 * (i % n)) as u8;
            [v, v, v]
        })
        .collect();
    let mut out = vec![0u8; src.len()];
    center_view(&src, n, 1.0, &mut out);
    assert_eq!(out, src, "crop fraction 1 is the identity");
    // Half the side, centred: output column x samples source column 8 + (x + 0.5)/2 − 0.5,
    // so the ramp's slope halves and column 15.5 (the centre) is unchanged.
    center_view(&src, n, 0.5, &mut out);
    for x in [4usize, 10, 20, 27] {
        let expect = 8.0 * (8.0 + (x as f64 + 0.5) / 2.0 - 0.5);
        let got = out[3 * (16 * n + x)] as f64;
        assert!((got - expect).abs() <= 1.0, "x {x}: {got} vs {expect}");
    }
    // Rows are untouched by a horizontal ramp; colour is not jittered.
    assert_eq!(out[3 * (3 * n + 10)], out[3 * (29 * n + 10)]);
    assert_eq!(out[3 * (3 * n + 10)], out[3 * (3 * n + 10) + 2]);
}

#[test]
fn init_starts_a_fine_tune_from_a_checkpoints_weights_and_refuses_another_architecture() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path(), 160);
    let cfg = TrainConfig::from_file(TINY_TRAIN).unwrap();
    let a = train(&cfg, &opts(&data, &dir.path().join("a"), 1)).unwrap();
    // A fine-tune at a negligible learning rate keeps the source's weights; a run from
    // scratch at the same rate keeps its initialisation, which is not the source's.
    let mut still = cfg.clone();
    still.train.lr = 1e-12;
    let fine = train(
        &still,
        &TrainOptions {
            init: Some(a.best.clone()),
            ..opts(&data, &dir.path().join("b"), 1)
        },
    )
    .unwrap();
    let scratch = train(&still, &opts(&data, &dir.path().join("c"), 1)).unwrap();
    let head_distance = |x: &Path, y: &Path| {
        let load = |p: &Path| {
            let mut vs = nn::VarStore::new(Device::Cpu);
            let _net = ClfNet::new(&vs.root(), &cfg.model);
            load_weights(&mut vs, p).unwrap();
            vs
        };
        let (vx, vy) = (load(x), load(y));
        let (mx, my) = (vx.variables(), vy.variables());
        mx.iter()
            .filter(|(n, _)| n.starts_with("head.") && n.ends_with("weight"))
            .map(|(n, t)| (t - &my[n]).abs().max().double_value(&[]))
            .fold(0.0, f64::max)
    };
    assert!(head_distance(&a.best, &fine.best) < 1e-6);
    assert!(head_distance(&a.best, &scratch.best) > 1e-4);
    let meta = clf::checkpoint::CheckpointMeta::for_weights(&fine.best).unwrap();
    assert_eq!(meta.init_from.as_deref(), a.best.to_str());
    // Another architecture: refused by name.
    let mut wide = cfg.clone();
    wide.model.hidden = [32, 16];
    let e = train(
        &wide,
        &TrainOptions {
            init: Some(a.best.clone()),
            ..opts(&data, &dir.path().join("d"), 1)
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("--init") && e.contains("best.json"), "{e}");
    // Two hypotheses from one: FC3 repeated, so at a negligible rate each hypothesis is the
    // source's head and the network's estimates are the source's.
    let mut two = still.clone();
    two.model.slots = 2;
    let split = train(
        &two,
        &TrainOptions {
            init: Some(a.best.clone()),
            ..opts(&data, &dir.path().join("e"), 1)
        },
    )
    .unwrap();
    let named = |p: &Path| clf::checkpoint::read_named(p).unwrap();
    let (src, dst) = (named(&a.best), named(&split.best));
    for name in ["head.fc3.weight", "head.fc3.bias"] {
        let (s, d) = (&src[name], &dst[name]);
        assert_eq!(d.size()[0], 2 * s.size()[0], "{name}");
        for k in 0..2 {
            let half = d.narrow(0, k * s.size()[0], s.size()[0]);
            assert!(
                (half - s).abs().max().double_value(&[]) < 1e-6,
                "{name} {k}"
            );
        }
    }
    let meta = clf::checkpoint::CheckpointMeta::for_weights(&split.best).unwrap();
    assert_eq!(meta.model.slots, 2);
    // ...but not the other way, nor with another change beside it.
    let mut two_wide = wide.clone();
    two_wide.model.slots = 2;
    for (cfg, init, out) in [(&cfg, &split.best, "f"), (&two_wide, &a.best, "g")] {
        let e = train(
            cfg,
            &TrainOptions {
                init: Some(init.clone()),
                ..opts(&data, &dir.path().join(out), 1)
            },
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("--init") && e.contains("model"), "{e}");
    }
}

#[test]
fn init_adds_coordinate_channels_at_zero_weight_and_refuses_to_drop_them() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path(), 160);
    let cfg = TrainConfig::from_file(TINY_TRAIN).unwrap();
    assert!(!cfg.model.coord_channels);
    let a = train(&cfg, &opts(&data, &dir.path().join("a"), 1)).unwrap();
    // At a negligible rate, conv1's image channels stay the source's and its two coordinate
    // channels stay zero: the network begins as the source.
    let mut coords = cfg.clone();
    coords.train.lr = 1e-12;
    coords.model.coord_channels = true;
    let b = train(
        &coords,
        &TrainOptions {
            init: Some(a.best.clone()),
            ..opts(&data, &dir.path().join("b"), 1)
        },
    )
    .unwrap();
    let named = |p: &Path| clf::checkpoint::read_named(p).unwrap();
    let (src, dst) = (named(&a.best), named(&b.best));
    let (s, d) = (&src["conv1.weight"], &dst["conv1.weight"]);
    assert_eq!((s.size()[1], d.size()[1]), (3, 5));
    let gap = |x: Tensor| x.abs().max().double_value(&[]);
    assert!(gap(d.narrow(1, 0, 3) - s) < 1e-6);
    assert!(gap(d.narrow(1, 3, 2)) < 1e-9);
    for (name, t) in &src {
        if name != "conv1.weight" && name.ends_with("weight") {
            assert!(gap(&dst[name] - t) < 1e-6, "{name}");
        }
    }
    let meta = clf::checkpoint::CheckpointMeta::for_weights(&b.best).unwrap();
    assert!(meta.model.coord_channels);
    // The other way (dropping them), or with another change beside them: refused by name.
    let mut wide_coords = coords.clone();
    wide_coords.model.hidden = [32, 16];
    for (c, init, out) in [(&cfg, &b.best, "c"), (&wide_coords, &a.best, "d")] {
        let e = train(
            c,
            &TrainOptions {
                init: Some(init.clone()),
                ..opts(&data, &dir.path().join(out), 1)
            },
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("--init") && e.contains("model"), "{e}");
    }
}

#[test]
fn init_adds_attention_pooling_at_zero_logits() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path(), 160);
    let cfg = TrainConfig::from_file(TINY_TRAIN).unwrap();
    let a = train(&cfg, &opts(&data, &dir.path().join("a"), 1)).unwrap();
    let mut att = cfg.clone();
    att.train.lr = 1e-12;
    att.model.attention_pool = true;
    let o = TrainOptions {
        init: Some(a.best.clone()),
        ..opts(&data, &dir.path().join("b"), 1)
    };
    let b = train(&att, &o).unwrap();
    let (src, dst) = (
        clf::checkpoint::read_named(&a.best).unwrap(),
        clf::checkpoint::read_named(&b.best).unwrap(),
    );
    let gap = |x: Tensor| x.abs().max().double_value(&[]);
    assert!(gap(dst["attn_pool.weight"].shallow_clone()) < 1e-9);
    assert!(gap(&dst["conv1.weight"] - &src["conv1.weight"]) < 1e-6);
    assert!(
        clf::checkpoint::CheckpointMeta::for_weights(&b.best)
            .unwrap()
            .model
            .attention_pool
    );
    // With a pooling grid it is refused by name.
    att.model.pool_grid = 2;
    let e = att.validate(Path::new("t.toml")).unwrap_err().to_string();
    assert!(e.contains("model.attention_pool"), "{e}");
}

#[test]
fn weight_averaging_takes_the_mean_of_fine_tunes_of_one_checkpoint_and_refuses_others() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path(), 160);
    let cfg = TrainConfig::from_file(TINY_TRAIN).unwrap();
    let a = train(&cfg, &opts(&data, &dir.path().join("a"), 1)).unwrap();
    let fine_tune = |name: &str, seed: u64| {
        let mut c = cfg.clone();
        c.train.seed = seed;
        let o = TrainOptions {
            init: Some(a.best.clone()),
            ..opts(&data, &dir.path().join(name), 1)
        };
        train(&c, &o).unwrap().best
    };
    let (b, c) = (fine_tune("b", 2), fine_tune("c", 3));
    let soup = dir.path().join("soup/best.safetensors");
    clf::train::average_checkpoints(&[b.clone(), c.clone()], &soup, false).unwrap();
    // Every float tensor is the members' mean, read back independently of the loader.
    let read = |p: &Path| -> std::collections::HashMap<String, Tensor> {
        Tensor::read_safetensors(p).unwrap().into_iter().collect()
    };
    let (tb, tc, ts) = (read(&b), read(&c), read(&soup));
    assert_eq!(ts.len(), tb.len());
    let mut moved = 0.0f64;
    for (name, s) in &ts {
        if s.is_floating_point() {
            let mean = (&tb[name] + &tc[name]) / 2.0;
            let err = (s - &mean).abs().max().double_value(&[]);
            assert!(err < 1e-6, "{name}: {err}");
            moved = moved.max((&tb[name] - &tc[name]).abs().max().double_value(&[]));
        } else {
            assert!(s.equal(&tb[name]), "{name}: not the first member's");
        }
    }
    assert!(moved > 1e-4, "the two fine-tunes are the same network");
    let meta = clf::checkpoint::CheckpointMeta::for_weights(&soup).unwrap();
    assert_eq!(
        meta.averaged_from,
        [b.display().to_string(), c.display().to_string()]
    );
    assert!(meta.metrics.is_none());
    // It loads as any checkpoint; f16 on request.
    let mut vs = nn::VarStore::new(Device::Cpu);
    let _net = ClfNet::new(&vs.root(), &meta.model);
    load_weights(&mut vs, &soup).unwrap();
    let half = dir.path().join("half.safetensors");
    clf::train::average_checkpoints(&[b.clone(), c.clone()], &half, true).unwrap();
    assert!(read(&half)
        .values()
        .filter(|t| t.is_floating_point())
        .all(|t| t.kind() == tch::Kind::Half));
    // Not fine-tunes of one checkpoint, or a single member: refused by name.
    let e = clf::train::average_checkpoints(&[b.clone(), a.best.clone()], &soup, false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("init_from") && e.contains("a/best"), "{e}");
    let e = clf::train::average_checkpoints(std::slice::from_ref(&b), &soup, false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("at least two"), "{e}");
}

/// The √V_η target (`loss.value_target = "sqrt_v_eta"`): its gradient label is the gradient of
/// √V_η (central differences of the exact multi-goal cLf over θ), and mapping labels or
/// outputs back to the value scale gives V_η and ∂V_η again, for one estimate and for a batch.
#[test]
fn the_sqrt_target_labels_the_gradient_of_sqrt_v_eta_and_maps_back() {
    use clf::clf::{evaluate, grasp_goals, ClfParams, Cube};
    use clf::robot::{JointAngles, RobotModel};
    let chain = RobotModel::ur5().chain;
    let cubes = [
        Cube {
            position_xy: [0.45, 0.05],
            yaw: 0.3,
            edge: 0.05,
        },
        Cube {
            position_xy: [0.40, -0.15],
            yaw: -0.7,
            edge: 0.05,
        },
    ];
    let goals = grasp_goals(&cubes, true);
    let params = ClfParams::default();
    let target = ValueTarget::SqrtVEta;
    for theta in [
        [0.1, -1.4, 1.6, -1.8, -1.57, 0.2],
        [-0.3, -1.2, 1.3, -1.7, -1.5, 0.9],
        [0.05, -0.9, 1.9, -2.4, -1.6, -0.4],
    ] {
        let e = evaluate(&chain, &JointAngles::from(theta), &goals, &params).unwrap();
        let grad: [f32; 6] = e.gradient.map(|g| g as f32).into();
        let (s, ds) = target.labels(e.value as f32, e.value_weighted as f32, grad);
        assert!((f64::from(s) - e.value_weighted.sqrt()).abs() < 1e-6);
        let h = 1e-5;
        for i in 0..6 {
            let at = |d: f64| {
                let mut t = theta;
                t[i] += d;
                evaluate(&chain, &JointAngles::from(t), &goals, &params)
                    .unwrap()
                    .value_weighted
                    .sqrt()
            };
            let fd = (at(h) - at(-h)) / (2.0 * h);
            assert!(
                (f64::from(ds[i]) - fd).abs() < 1e-3 * (1.0 + fd.abs()),
                "θ {theta:?}, joint {i}: label {} vs finite difference {fd}",
                ds[i]
            );
        }
        // Back to V_η's scale: one estimate in f64 (as `ClfEstimator::infer` maps it) and a batch row.
        let one: Vec<f64> = std::iter::once(s).chain(ds).map(f64::from).collect();
        let one = target.to_value_scale(&Tensor::from_slice(&one).view([1, 7]));
        let one: Vec<f64> = Vec::try_from(one.view([7])).unwrap();
        let (v, g) = (one[0], &one[1..]);
        assert!((v - e.value_weighted).abs() < 1e-6);
        for (gi, ei) in g.iter().zip(e.gradient.iter()) {
            assert!((gi - ei).abs() < 1e-4 * (1.0 + ei.abs()));
        }
        let row: Vec<f32> = std::iter::once(s).chain(ds).collect();
        let back = target.to_value_scale(&Tensor::from_slice(&row).view([1, 7]));
        let back: Vec<f32> = Vec::try_from(back.view([7])).unwrap();
        assert!((f64::from(back[0]) - e.value_weighted).abs() < 1e-5);
        for i in 0..6 {
            assert!(
                (f64::from(back[i + 1]) - e.gradient[i]).abs() < 1e-3 * (1.0 + e.gradient[i].abs())
            );
        }
    }
    // A negative ŝ is at the goal: V̂ = 0 and no push, never a climb.
    let below = target
        .to_value_scale(&Tensor::from_slice(&[-0.2f64, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]).view([1, 7]));
    assert_eq!(Vec::<f64>::try_from(below.view([7])).unwrap(), vec![0.0; 7]);
    // The other targets are the identity.
    assert_eq!(
        ValueTarget::VEta.labels(2.0, 1.0, [3.0; 6]),
        (1.0, [3.0; 6])
    );
    assert_eq!(ValueTarget::V.labels(2.0, 1.0, [3.0; 6]), (2.0, [3.0; 6]));
}

#[test]
fn train_precision_is_fp32_by_default_unwritten_and_bf16_on_request() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(TINY_TRAIN).unwrap();
    let path = dir.path().join("precision.toml");
    let cfg = TrainConfig::from_file(TINY_TRAIN).unwrap();
    assert_eq!(cfg.train.precision, clf::net::TrunkPrecision::Fp32);
    // An fp32 config serialises as before the field existed (checkpoint JSON, config hashes).
    let json = serde_json::to_string(&cfg).unwrap();
    assert!(!json.contains("precision"), "{json}");
    let over = ["train.precision=\"bf16\"".to_string()];
    let bf = TrainConfig::from_file_with(TINY_TRAIN, &over).unwrap();
    assert_eq!(bf.train.precision, clf::net::TrunkPrecision::Bf16);
    assert!(serde_json::to_string(&bf)
        .unwrap()
        .contains("\"precision\":\"bf16\""));
    std::fs::write(
        &path,
        text.replacen("[train]", "[train]\nprecision = \"fp16\"", 1),
    )
    .unwrap();
    let e = TrainConfig::from_file(&path).unwrap_err().to_string();
    assert!(e.contains("precision") && e.contains("fp16"), "{e}");
}

/// `clf train` on the tiny config into `out`, with `env` set.
fn clf_train(
    data: &Path,
    out: &Path,
    epochs: usize,
    resume: bool,
    env: Option<&str>,
) -> std::process::Output {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_clf"));
    c.args(["train", "--siamese", "--config", TINY_TRAIN, "--data"])
        .arg(data)
        .arg("--out")
        .arg(out)
        .args(["--epochs", &epochs.to_string()]);
    if resume {
        c.arg("--resume");
    }
    if let Some(v) = env {
        c.env("CLF_TEST_CHECKPOINT_CRASH", v);
    }
    c.output().unwrap()
}

#[test]
fn a_kill_at_any_point_of_a_checkpoint_write_resumes_to_the_same_weights() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path(), 160);
    let whole = dir.path().join("whole");
    let o = clf_train(&data, &whole, 3, false, None);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = |p: &Path| std::fs::read(p).unwrap();
    let history = std::fs::read_to_string(whole.join("metrics.jsonl")).unwrap();
    let best_epoch: Vec<serde_json::Value> = history
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(best_epoch.len(), 3);
    // Every step of the last epoch's commit (steps 2, 6, 7 exist only when the epoch is the
    // best), so that the best checkpoint is the one being written.
    let mut killed = 0;
    for step in 0..8 {
        let run = dir.path().join(format!("crash-{step}"));
        let o = clf_train(&data, &run, 3, false, Some(&format!("3:{step}")));
        let stderr = String::from_utf8_lossy(&o.stderr);
        if !stderr.contains("aborting") {
            // This step does not happen in epoch 3 (it was not the best): nothing to kill.
            assert!(o.status.success(), "step {step}: {stderr}");
            continue;
        }
        assert!(!o.status.success(), "step {step}");
        killed += 1;
        let r = clf_train(&data, &run, 3, true, None);
        assert!(
            r.status.success(),
            "step {step}: resume failed: {}",
            String::from_utf8_lossy(&r.stderr)
        );
        for f in [
            "last.safetensors",
            "best.safetensors",
            "last.adam.safetensors",
        ] {
            assert!(
                bytes(&run.join(f)) == bytes(&whole.join(f)),
                "step {step}: {f} differs from the uninterrupted run"
            );
        }
        assert!(!run.join("next-last.safetensors").exists(), "step {step}");
    }
    eprintln!("interrupted the commit at {killed} of its 8 steps");
    assert!(killed >= 5, "only {killed} commit steps were interrupted");
    // A checkpoint whose weights match neither its JSON nor a staged file is refused by name.
    let torn = dir.path().join("crash-0");
    std::fs::write(torn.join("last.safetensors"), b"not these weights").unwrap();
    let r = clf_train(&data, &torn, 4, true, None);
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success());
    assert!(
        e.contains("last.safetensors") && e.contains("weights_sha256"),
        "{e}"
    );
}

#[test]
fn a_folder_holding_only_a_best_checkpoint_is_not_overwritten() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path(), 96);
    let cfg = TrainConfig::from_file(TINY_TRAIN).unwrap();
    let run = dir.path().join("run");
    train(&cfg, &opts(&data, &run, 1)).unwrap();
    for f in ["last.safetensors", "last.json", "last.adam.safetensors"] {
        std::fs::remove_file(run.join(f)).unwrap();
    }
    let before = std::fs::read(run.join("best.safetensors")).unwrap();
    for resume in [false, true] {
        let mut o = opts(&data, &run, 1);
        o.resume = resume;
        let e = train(&cfg, &o).unwrap_err().to_string();
        assert!(e.contains("best.safetensors") && e.contains("--out"), "{e}");
    }
    assert_eq!(std::fs::read(run.join("best.safetensors")).unwrap(), before);
}

#[test]
fn a_value_cap_trains_far_samples_toward_it_and_leaves_evaluation_its_true_labels() {
    use clf::checkpoint::cap_labels;
    use clf::train::{spawn_loader, LoaderSpec, Split};
    // The labels of min(V_η, cap): above it V_η = cap, V scaled with it, ∂ = 0.
    let g = [1.0, -2.0, 3.0, -4.0, 5.0, -6.0];
    assert_eq!(cap_labels(2.0, 4.0, g, 1.0), (0.5, 1.0, [0.0; 6]));
    assert_eq!(cap_labels(0.2, 0.4, g, 1.0), (0.2, 0.4, g));
    assert_eq!(cap_labels(2.0, 4.0, g, 0.0), (2.0, 4.0, g));
    // The loader applies it to the batches it is given it for, the training ones.
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path(), 128);
    let cfg = TrainConfig::from_file(TINY_TRAIN).unwrap();
    let values = |cap: f32| -> Vec<(f32, f32)> {
        let spec = LoaderSpec {
            dataset: clf::dataset::Dataset::open(&data).unwrap(),
            chain: common::ur5().chain,
            split: Split::Eval,
            batch_size: 16,
            eval_fraction: 1.0,
            seed: 0,
            epoch: 0,
            augment: None,
            center_crop: None,
            delta_theta: 0.05,
            value_target: ValueTarget::VEta,
            value_cap: cap,
            verify_checksums: false,
            permute_images: None,
        };
        let (rx, handle) = spawn_loader(spec, 2);
        let mut out = Vec::new();
        for b in rx {
            let b = b.unwrap();
            let v = Vec::<f32>::try_from(&b.value).unwrap();
            let g =
                Vec::<f32>::try_from(b.gradient.abs().sum_dim_intlist(1, false, tch::Kind::Float))
                    .unwrap();
            out.extend(v.into_iter().zip(g));
        }
        handle.join().unwrap();
        out
    };
    let (plain, capped) = (values(0.0), values(0.5));
    assert_eq!(plain.len(), capped.len());
    let above = plain.iter().filter(|(v, _)| *v > 0.5).count();
    assert!(
        above > 10 && above < plain.len(),
        "{above} of {} above the cap",
        plain.len()
    );
    for (&(v, g), &(vc, gc)) in plain.iter().zip(&capped) {
        if v > 0.5 {
            assert_eq!((vc, gc), (0.5, 0.0));
        } else {
            assert_eq!((vc, gc), (v, g));
        }
    }
    // Written only when set; refused below zero, by name.
    assert!(!serde_json::to_string(&cfg.loss)
        .unwrap()
        .contains("value_cap"));
    let e = TrainConfig::from_file_with(TINY_TRAIN, &["loss.value_cap=-1".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("loss.value_cap"), "{e}");
    let c = TrainConfig::from_file_with(TINY_TRAIN, &["loss.value_cap=1.0".into()]).unwrap();
    assert_eq!(c.loss.value_cap, 1.0);
}
