//! Training from a checkpoint: `--init` starts a fine-tune from its weights and refuses another
//! architecture, adds coordinate channels and attention pooling at zero weight, and weight
//! averaging takes the mean of fine-tunes of one checkpoint.

mod common;

use std::path::Path;

use clf::checkpoint::{load_weights, TrainConfig};
use clf::net::ClfNet;
use clf::train::{train, TrainOptions};
use common::train::{dataset, opts, TINY_TRAIN};
use tch::{nn, Device, Tensor};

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
