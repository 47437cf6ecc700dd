//! The network: torchvision-compatible trunk, the Siamese loss against a direct computation,
//! and γ = 0 really being vanilla regression.

mod common;

use clf::net::{
    clf_loss, joint_descriptors, select_slot, siamese_descriptors, ClfNet, LossWeights,
    ModelConfig, SlotLoss, TrunkPrecision,
};
use tch::{nn, Device, Kind, Tensor};

fn small() -> ModelConfig {
    ModelConfig {
        width: 0.125,
        hidden: [64, 32],
        ..Default::default()
    }
}

#[test]
fn trunk_matches_torchvision_resnet18() {
    let vs = nn::VarStore::new(Device::Cpu);
    let _net = ClfNet::new(&vs.root(), &ModelConfig::default());
    let vars = vs.variables();
    let trunk: i64 = vs
        .trainable_variables()
        .iter()
        .map(|t| t.numel() as i64)
        .sum::<i64>()
        - vars
            .iter()
            .filter(|(k, _)| k.starts_with("head."))
            .map(|(_, t)| t.numel() as i64)
            .sum::<i64>();
    // torchvision resnet18: 11 689 512 parameters, of which 513 000 in its final fc layer.
    assert_eq!(trunk, 11_176_512);
    for (name, shape) in [
        ("conv1.weight", vec![64, 3, 7, 7]),
        ("bn1.running_mean", vec![64]),
        ("layer1.0.conv1.weight", vec![64, 64, 3, 3]),
        ("layer2.0.downsample.0.weight", vec![128, 64, 1, 1]),
        ("layer2.0.downsample.1.running_var", vec![128]),
        ("layer4.1.conv2.weight", vec![512, 512, 3, 3]),
        ("layer4.1.bn2.bias", vec![512]),
        ("head.fc1.weight", vec![2048, 512 + 72]),
        ("head.fc3.bias", vec![7]),
    ] {
        let t = vars
            .get(name)
            .unwrap_or_else(|| panic!("no parameter {name}"));
        assert_eq!(t.size(), shape, "{name}");
    }
    assert!(!vars.contains_key("fc.weight"));
}

fn batch(b: usize) -> (Tensor, Vec<[f32; 6]>, Tensor, Tensor) {
    let images = clf::net::with_torch_seed(3, || {
        Tensor::randn([b as i64, 3, 32, 32], (Kind::Float, Device::Cpu))
    });
    let mut rng = common::rng(4);
    let thetas: Vec<[f32; 6]> = (0..b)
        .map(|_| common::random_theta(&mut rng).map(|x| x as f32).into())
        .collect();
    let (v, dv) = clf::net::with_torch_seed(5, || {
        (
            Tensor::rand([b as i64], (Kind::Float, Device::Cpu)),
            Tensor::randn([b as i64, 6], (Kind::Float, Device::Cpu)),
        )
    });
    (images, thetas, v, dv)
}

#[test]
fn consistency_loss_equals_seven_separate_passes() {
    let vs = nn::VarStore::new(Device::Cpu);
    let net = ClfNet::new(&vs.root(), &small());
    let chain = common::ur5().chain;
    let (images, thetas, v, dv) = batch(5);
    let w = LossWeights::new(1.0, 6.0, 0.5, 0.05);
    let parts = clf_loss(
        &net,
        &images,
        &siamese_descriptors(&chain, &thetas, 0.05),
        &v,
        &dv,
        &w,
        false,
    );
    let base = net.forward(&images, &joint_descriptors(&chain, &thetas), false);
    let mut direct = 0.0;
    for i in 0..6 {
        let pert: Vec<[f32; 6]> = thetas
            .iter()
            .map(|t| {
                let mut p = *t;
                p[i] += 0.05;
                p
            })
            .collect();
        let out = net.forward(&images, &joint_descriptors(&chain, &pert), false);
        let fd = (out.select(1, 0) - base.select(1, 0)) / 0.05;
        let d: f64 = (base.select(1, 1 + i as i64) - fd)
            .square()
            .sum(Kind::Float)
            .double_value(&[]);
        direct += d;
    }
    direct /= 6.0 * 5.0;
    let got = parts.consistency.double_value(&[]);
    assert!(
        (got - direct).abs() < 1e-4 * direct.max(1e-6),
        "{got} vs {direct}"
    );
    let data = ((base.select(1, 0) - &v).square().mean(Kind::Float)
        + (base.narrow(1, 1, 6) - &dv).square().mean(Kind::Float) * 6.0)
        .double_value(&[]);
    assert!((parts.data.double_value(&[]) - data).abs() < 1e-5 * data);
    let total = parts.total.double_value(&[]);
    assert!((total - (data + 0.5 * direct)).abs() < 1e-4 * total);
}

#[test]
fn with_gamma_zero_the_gradient_ignores_the_consistency_term() {
    let chain = common::ur5().chain;
    let (images, thetas, v, dv) = batch(4);
    let g7 = siamese_descriptors(&chain, &thetas, 0.05);
    // One network for all three (tests run in parallel and share libtorch's global RNG, so
    // re-seeding is not enough to rebuild the same weights).
    let vs = nn::VarStore::new(Device::Cpu);
    let net = ClfNet::new(&vs.root(), &small());
    let grads = |gamma: f64, data_only: bool| {
        for mut t in vs.trainable_variables() {
            t.zero_grad();
        }
        let w = LossWeights::new(1.0, 6.0, gamma, 0.05);
        let p = clf_loss(&net, &images, &g7, &v, &dv, &w, true);
        if data_only {
            p.data.backward()
        } else {
            p.total.backward()
        }
        vs.trainable_variables()
            .iter()
            .map(|t| t.grad().flatten(0, -1).copy())
            .collect::<Vec<_>>()
    };
    let (a, b, c) = (grads(0.0, false), grads(0.0, true), grads(0.5, false));
    let diff = |x: &[Tensor], y: &[Tensor]| {
        x.iter()
            .zip(y)
            .map(|(p, q)| (p - q).abs().max().double_value(&[]))
            .fold(0.0, f64::max)
    };
    assert_eq!(diff(&a, &b), 0.0);
    assert!(diff(&a, &c) > 1e-6);
}

#[test]
fn torchvision_resnet18_weights_load_and_compute_the_same_features() {
    let dir = tempfile::tempdir().unwrap();
    let weights = dir.path().join("tv.safetensors");
    let check = dir.path().join("check.safetensors");
    let py = concat!(env!("CARGO_MANIFEST_DIR"), "/.deps/venv/bin/python");
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scripts/convert_torchvision_resnet18.py"
    );
    let out = std::process::Command::new(py)
        .args([
            script,
            "--random",
            weights.to_str().unwrap(),
            "--check",
            check.to_str().unwrap(),
        ])
        .output()
        .expect("the venv from scripts/setup has torchvision");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut vs = nn::VarStore::new(Device::Cpu);
    let net = ClfNet::new(&vs.root(), &ModelConfig::default());
    let loaded = clf::checkpoint::load_pretrained_trunk(&mut vs, &weights).unwrap();
    assert_eq!(
        loaded, 100,
        "every trunk tensor (weights, biases, running statistics)"
    );
    let t: std::collections::HashMap<String, Tensor> = Tensor::read_safetensors(&check)
        .unwrap()
        .into_iter()
        .collect();
    let ours = net.features(&t["input"], false);
    let diff = (&ours - &t["features"]).abs().max().double_value(&[]);
    assert!(diff < 1e-5, "clf and torchvision trunks differ by {diff}");
    // A width-1/4 trunk cannot take ImageNet weights: a clear error.
    let mut vs = nn::VarStore::new(Device::Cpu);
    let _ = ClfNet::new(&vs.root(), &small());
    let e = clf::checkpoint::load_pretrained_trunk(&mut vs, &weights)
        .unwrap_err()
        .to_string();
    assert!(e.contains("width must be 1"), "{e}");
}

#[test]
fn near_goal_emphasis_weighs_each_samples_data_error_as_documented() {
    let vs = nn::VarStore::new(Device::Cpu);
    let net = ClfNet::new(&vs.root(), &small());
    let chain = common::ur5().chain;
    let (images, thetas, v, dv) = batch(6);
    let g7 = siamese_descriptors(&chain, &thetas, 0.05);
    let plain = LossWeights::new(1.0, 6.0, 0.0, 0.05);
    let emphasis = LossWeights {
        near_goal_weight: 4.0,
        near_goal_scale: 0.1,
        ..plain
    };
    let loss = |w: &LossWeights| clf_loss(&net, &images, &g7, &v, &dv, w, false);
    let p0 = loss(&plain);
    let p1 = loss(&emphasis);
    // Independently, in f64: e_i = α (V̂ − V)² + β mean_j (∂V̂_j − ∂V_j)² (no standardised
    // outputs here), weights 1 + 4 exp(−V_i / 0.1) normalised to mean 1.
    let out: Vec<Vec<f64>> = Vec::<Vec<f64>>::try_from(&p0.outputs.to_kind(Kind::Double)).unwrap();
    let vv: Vec<f64> = Vec::<f64>::try_from(&v.to_kind(Kind::Double)).unwrap();
    let dd: Vec<Vec<f64>> = Vec::<Vec<f64>>::try_from(&dv.to_kind(Kind::Double)).unwrap();
    let e: Vec<f64> = (0..6)
        .map(|i| {
            let ev = (out[i][0] - vv[i]).powi(2);
            let edv = (0..6)
                .map(|j| (out[i][1 + j] - dd[i][j]).powi(2))
                .sum::<f64>()
                / 6.0;
            ev + 6.0 * edv
        })
        .collect();
    let w: Vec<f64> = vv.iter().map(|x| 1.0 + 4.0 * (-x / 0.1).exp()).collect();
    let wm = w.iter().sum::<f64>() / 6.0;
    let expect0 = e.iter().sum::<f64>() / 6.0;
    let expect1 = e.iter().zip(&w).map(|(e, w)| e * w / wm).sum::<f64>() / 6.0;
    let got = |t: &Tensor| t.double_value(&[]);
    assert!(
        (got(&p0.data) - expect0).abs() < 1e-4 * expect0,
        "{} {expect0}",
        got(&p0.data)
    );
    assert!(
        (got(&p1.data) - expect1).abs() < 1e-4 * expect1,
        "{} {expect1}",
        got(&p1.data)
    );
    assert!(
        (expect1 - expect0).abs() > 1e-3 * expect0,
        "the emphasis changes the loss"
    );
    // ℓ_C is not weighted.
    assert_eq!(got(&p0.consistency), got(&p1.consistency));
}

#[test]
fn bf16_trunk_runs_in_bf16_in_training_and_trains_the_fp32_weights() {
    let vs = nn::VarStore::new(Device::Cpu);
    let mut net = ClfNet::new_seeded(&vs.root(), &small(), 7);
    let chain = common::ur5().chain;
    let (_, thetas, v, dv) = batch(16);
    let images = clf::net::with_torch_seed(8, || {
        Tensor::randn([16, 3, 64, 64], (Kind::Float, Device::Cpu))
    });
    let g7 = siamese_descriptors(&chain, &thetas, 0.05);
    let w = LossWeights::new(1.0, 6.0, 0.5, 0.05);
    let conv1 = || vs.variables()["conv1.weight"].shallow_clone();
    // Features and the gradient of conv1's weight for one training-mode pass.
    let pass = |net: &ClfNet| {
        for mut t in vs.trainable_variables() {
            t.zero_grad();
        }
        let f = net.features(&images, true);
        clf_loss(net, &images, &g7, &v, &dv, &w, true)
            .total
            .backward();
        let all: Vec<Tensor> = vs
            .trainable_variables()
            .iter()
            .map(|t| t.grad().flatten(0, -1))
            .collect();
        (
            f,
            conv1().grad().flatten(0, -1).copy(),
            Tensor::cat(&all, 0),
        )
    };
    let (f32_features, f32_grad, f32_all) = pass(&net);
    net.set_trunk_precision(TrunkPrecision::Bf16);
    let (bf_features, bf_grad, bf_all) = pass(&net);
    assert_eq!(bf_features.kind(), Kind::Float);
    assert_eq!(conv1().kind(), Kind::Float, "the weights stay fp32");
    assert_eq!(bf_grad.kind(), Kind::Float);
    // Close to the fp32 pass but not equal: bf16 ran. (bf16 keeps 8 bits of mantissa: the
    // features move by 2.8 % here; PyTorch's CPU autocast moves this trunk's by 1.5–5.7 %.)
    let rel =
        |a: &Tensor, b: &Tensor| ((a - b).norm().double_value(&[]), b.norm().double_value(&[]));
    let (d, n) = rel(&bf_features, &f32_features);
    assert!(
        d > 1e-5 * n,
        "bf16 features equal the fp32 ones: no bf16 pass"
    );
    assert!(d < 0.06 * n, "features differ by {d} of {n}");
    // The gradients agree in direction (cosine 0.93 for all of them here, 0.89 for conv1's,
    // 17 bf16 layers down at random initial weights; PyTorch's autocast gives 0.91–0.93 for
    // this trunk's conv1). A cast that dropped the gradient would leave conv1's at zero.

    let cos = |a: &Tensor, b: &Tensor| {
        (a * b).sum(Kind::Float).double_value(&[])
            / (a.norm().double_value(&[]) * b.norm().double_value(&[]))
    };
    let (c_all, c_conv1) = (cos(&bf_all, &f32_all), cos(&bf_grad, &f32_grad));
    assert!(c_all > 0.85, "gradient cosine {c_all}");
    assert!(c_conv1 > 0.8, "conv1 gradient cosine {c_conv1}");
    // Evaluation passes stay fp32, bit for bit.
    let bf_eval = net.features(&images, false);
    net.set_trunk_precision(TrunkPrecision::Fp32);
    let f32_eval = net.features(&images, false);
    net.set_trunk_precision(TrunkPrecision::Bf16);
    assert_eq!((&bf_eval - &f32_eval).abs().max().double_value(&[]), 0.0);
    // And Adam on the bf16 passes lowers the loss of a fixed batch.
    let mut adam = clf::train::Adam::new(&vs, 1e-3);
    let loss = |net: &ClfNet| {
        clf_loss(net, &images, &g7, &v, &dv, &w, false)
            .total
            .double_value(&[])
    };
    let before = loss(&net);
    for _ in 0..20 {
        adam.zero_grad();
        clf_loss(&net, &images, &g7, &v, &dv, &w, true)
            .total
            .backward();
        adam.step();
    }
    let after = loss(&net);
    assert!(after < 0.8 * before, "loss {before} -> {after}");
}

/// `prepare_images` hands the trunk an NCHW tensor laid out channels-last (the stored HWC
/// bytes permuted as a view, then converted with their strides kept), the layout in which
/// libtorch's oneDNN convolutions run 1.15–1.4× faster on this CPU than NCHW-contiguous
/// (`scripts/probe_channels_last.py`; docs/speed.md "Speed"). A `.contiguous()` in it would pass every
/// numerical test and silently slow training: this test is what notices. The values are checked
/// against a direct computation of ((u8 / 255) − μ_c) / σ_c.
#[test]
fn prepared_images_are_channels_last_and_normalised() {
    let (b, n) = (2_i64, 5_i64);
    let bytes: Vec<u8> = (0..b * n * n * 3).map(|k| (k * 37 % 256) as u8).collect();
    let u8s = Tensor::from_slice(&bytes).view([b, n, n, 3]);
    let x = ClfNet::prepare_images(&u8s, Device::Cpu);
    assert_eq!(x.size(), [b, 3, n, n]);
    // Channels-last strides: C fastest, then W, then H.
    assert_eq!(
        x.stride(),
        [n * n * 3, 1, n * 3, 3],
        "prepare_images lost the channels-last layout"
    );
    // Kept through the bf16 cast of a mixed-precision pass.
    assert_eq!(x.to_kind(Kind::BFloat16).stride(), x.stride());
    let (mean, sd) = ([0.485, 0.456, 0.406], [0.229, 0.224, 0.225]);
    for (bi, h, w, c) in [(0, 0, 0, 0), (0, 1, 3, 2), (1, 4, 2, 1), (1, 4, 4, 2)] {
        let byte = bytes[(((bi * n + h) * n + w) * 3 + c) as usize] as f64;
        let want = (byte / 255.0 - mean[c as usize]) / sd[c as usize];
        let got = x.double_value(&[bi, c, h, w]);
        assert!(
            (got - want).abs() < 1e-5,
            "({bi}, {c}, {h}, {w}): {got} vs {want}"
        );
    }
}

#[test]
fn the_selected_hypothesis_is_the_one_of_least_value_the_first_on_a_tie() {
    // Three rows of two hypotheses (V̂, then six entries that name the hypothesis).
    let mut flat = Vec::new();
    for (a, b) in [(0.5f32, 0.2f32), (0.1, 0.9), (0.3, 0.3)] {
        flat.push(a);
        flat.extend([1.0; 6]);
        flat.push(b);
        flat.extend([2.0; 6]);
    }
    let out = select_slot(&Tensor::from_slice(&flat).view([3, 14]));
    let got = Vec::<f32>::try_from(out.flatten(0, -1)).unwrap();
    let want: Vec<f32> = [(0.2, 2.0), (0.1, 1.0), (0.3, 1.0)]
        .iter()
        .flat_map(|&(v, g)| std::iter::once(v).chain([g; 6]))
        .collect();
    assert_eq!(got, want);
    // One hypothesis: the outputs themselves.
    let one = Tensor::from_slice(&flat[..7]).view([1, 7]);
    assert_eq!(
        Vec::<f32>::try_from(select_slot(&one).flatten(0, -1)).unwrap(),
        flat[..7]
    );
}

/// A network of `slots` hypotheses with FC3 repeated from `single`'s (eval-mode passes).
fn split_into(single: &nn::VarStore, cfg: &ModelConfig, slots: i64) -> (nn::VarStore, ClfNet) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("one.safetensors");
    single.save(&path).unwrap();
    let mut vs = nn::VarStore::new(Device::Cpu);
    let net = ClfNet::new(
        &vs.root(),
        &ModelConfig {
            slots,
            ..cfg.clone()
        },
    );
    clf::checkpoint::load_weights_tiling_head(&mut vs, &path, slots).unwrap();
    (vs, net)
}

#[test]
fn equal_hypotheses_give_the_one_hypothesis_loss_and_outputs() {
    let cfg = small();
    let vs = nn::VarStore::new(Device::Cpu);
    let net = ClfNet::new(&vs.root(), &cfg);
    let (_vs2, net2) = split_into(&vs, &cfg, 2);
    assert_eq!((net.slots(), net2.slots()), (1, 2));
    let chain = common::ur5().chain;
    let (images, thetas, v, dv) = batch(5);
    let g7 = siamese_descriptors(&chain, &thetas, 0.05);
    let w = LossWeights::new(1.0, 6.0, 0.5, 0.05);
    let (a, b) = (
        clf_loss(&net, &images, &g7, &v, &dv, &w, false),
        clf_loss(&net2, &images, &g7, &v, &dv, &w, false),
    );
    let close = |x: &Tensor, y: &Tensor| (x - y).abs().max().double_value(&[]) < 1e-5;
    assert!(close(&a.data, &b.data), "{:?} {:?}", a.data, b.data);
    assert!(close(&a.consistency, &b.consistency));
    assert!(close(&a.outputs, &b.outputs));
    let g = joint_descriptors(&chain, &thetas);
    assert!(close(
        &net.forward(&images, &g, false),
        &net2.forward(&images, &g, false)
    ));
}

#[test]
fn the_multiple_choice_data_losses_are_as_documented() {
    let cfg = small();
    let vs = nn::VarStore::new(Device::Cpu);
    let _net = ClfNet::new(&vs.root(), &cfg);
    let (vs2, net) = split_into(&vs, &cfg, 3);
    // Part the hypotheses: each FC3 block moved by its own noise.
    tch::no_grad(|| {
        for (name, t) in vs2.variables() {
            if name.starts_with("head.fc3") {
                let noise = clf::net::with_torch_seed(9, || Tensor::randn_like(&t)) * 0.5;
                t.shallow_clone().copy_(&(&t + noise));
            }
        }
    });
    let chain = common::ur5().chain;
    let (images, thetas, v, dv) = batch(6);
    let g7 = siamese_descriptors(&chain, &thetas, 0.05);
    // The hypotheses at θ, from the head directly, and the losses by hand.
    let raw = net.head(
        &net.features(&images, false),
        &joint_descriptors(&chain, &thetas),
    );
    let raw = Vec::<f32>::try_from(raw.flatten(0, -1)).unwrap();
    let (vl, dvl) = (
        Vec::<f32>::try_from(&v).unwrap(),
        Vec::<f32>::try_from(dv.flatten(0, -1)).unwrap(),
    );
    let (mut mean, mut floor) = (0.0, 0.0);
    let (mut chosen_differs, mut undercut) = (0, 0);
    for i in 0..6 {
        let hyp = |k: usize| &raw[21 * i + 7 * k..21 * i + 7 * k + 7];
        let err = |h: &[f32]| {
            let e_v = (h[0] - vl[i]) as f64;
            let e_dv: f64 = (0..6)
                .map(|j| ((h[1 + j] - dvl[6 * i + j]) as f64).powi(2))
                .sum();
            e_v * e_v + 6.0 * e_dv / 6.0
        };
        let chosen = (0..3).fold(0, |best, k| if hyp(k)[0] < hyp(best)[0] { k } else { best });
        let nearest = (0..3).map(|k| err(hyp(k))).fold(f64::INFINITY, f64::min);
        chosen_differs += usize::from(err(hyp(chosen)) > nearest);
        mean += 0.5 * (err(hyp(chosen)) + nearest);
        let short = (vl[i] as f64 - hyp(chosen)[0] as f64).max(0.0);
        undercut += usize::from(short > 0.0);
        floor += nearest + short * short;
    }
    for (slot_loss, want) in [
        (SlotLoss::Mean, mean / 6.0),
        (SlotLoss::NearestFloor, floor / 6.0),
    ] {
        let w = LossWeights {
            slot_loss,
            ..LossWeights::new(1.0, 6.0, 0.0, 0.05)
        };
        let got = clf_loss(&net, &images, &g7, &v, &dv, &w, false)
            .data
            .double_value(&[]);
        assert!(
            (got - want).abs() < 1e-4 * want,
            "{slot_loss:?}: {got} vs {want}"
        );
    }
    assert!(
        chosen_differs > 0 && undercut > 0,
        "the test needs a sample whose selected hypothesis is not the nearest and one below its label"
    );
}

#[test]
fn attention_pooling_at_zero_logits_is_the_average_pool_and_otherwise_weighs_the_locations() {
    let cfg = small();
    let att = ModelConfig {
        attention_pool: true,
        ..small()
    };
    let (va, vb) = (
        nn::VarStore::new(Device::Cpu),
        nn::VarStore::new(Device::Cpu),
    );
    let (plain, pooled) = (
        ClfNet::new_seeded(&va.root(), &cfg, 3),
        ClfNet::new_seeded(&vb.root(), &att, 3),
    );
    // The same weights but the pooling's own (built at zero, drawing nothing).
    let w = vb.variables();
    assert!(w["attn_pool.weight"].abs().max().double_value(&[]) == 0.0);
    for (name, t) in va.variables() {
        assert!(t.equal(&w[&name]), "{name}");
    }
    let x = Tensor::randn([2, 3, 96, 96], (Kind::Float, Device::Cpu));
    let gap = |a: &Tensor, b: &Tensor| (a - b).abs().max().double_value(&[]);
    let (fa, fb) = tch::no_grad(|| (plain.features(&x, false), pooled.features(&x, false)));
    assert!(gap(&fa, &fb) < 1e-6, "{}", gap(&fa, &fb));
    // Non-zero logits: the features are the softmax-weighted sum over the last map's locations.
    tch::no_grad(|| {
        let _ = w["attn_pool.weight"].shallow_clone().normal_(0.0, 1.0);
    });
    let fb = tch::no_grad(|| pooled.features(&x, false));
    assert!(gap(&fa, &fb) > 1e-3);
}
