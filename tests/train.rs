//! Training: it learns, checkpoints round-trip, resume is exact, bad input is refused, each
//! network takes its own input size, augmentation is bounded (starting from a checkpoint:
//! tests/train_init.rs; targets, precision and checkpoint writes: tests/train_targets.rs).

mod common;

use std::path::Path;

use clf::checkpoint::{load_weights, AugmentConfig, EpochMetrics, TrainConfig, ValueTarget};
use clf::net::{joint_descriptors, ClfNet};
use clf::render::ViewKind;
use clf::train::{augment, train};
use common::train::{dataset, dataset_of, opts, TINY_TRAIN};
use tch::{nn, Device, Tensor};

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
