//! The ONNX Runtime backend against libtorch: the exported graph computes what `ClfNet` does
//! (batch norms folded, features normalised, the output standardisation), the table-driven
//! centre crop and normalisation give the bytes and values of the reference functions, and
//! the shipped networks' estimates agree between the two engines. ONNX Runtime is an
//! independent implementation, so agreement checks the export, not a copy of it.

use clf::estimator::ClfEstimator;
use clf::net::{center_view, CenterCrop, ClfNet, ModelConfig, Normaliser};
use clf::robot::JointAngles;
use rand::{Rng, SeedableRng};
use tch::{nn, Device, Kind, Tensor};

fn shipped(which: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("models/cpu")
        .join(format!("{which}-siamese.safetensors"))
}

fn runtime() {
    clf::infer::runtime()
        .expect("ONNX Runtime loads (scripts/setup installs the onnxruntime wheel)");
}

fn random_image(n: usize, seed: u64) -> Vec<u8> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..3 * n * n).map(|_| rng.random()).collect()
}

#[test]
fn the_crop_table_gives_center_views_bytes_and_the_normalised_planar_input() {
    let norm = Normaliser::default();
    let shipped = 180.0 / 224.0;
    let cases = [
        (160, 0.95, 1),
        (192, 0.95, 2),
        (128, 0.8, 3),
        (64, 1.0, 4),
        (160, shipped, 5),
    ];
    for (n, f, seed) in cases {
        let src = random_image(n, seed);
        let mut want = vec![0u8; src.len()];
        center_view(&src, n, f, &mut want);
        let crop = CenterCrop::new(n, f);
        let mut got = vec![0u8; src.len()];
        crop.apply(&src, &mut got);
        assert_eq!(got, want, "n {n}, crop {f}");
        // Planar and normalised: libtorch's prepare_images of the same bytes.
        let mut planar = vec![0f32; src.len()];
        crop.apply_planar(&src, &norm, &mut planar);
        let t = ClfNet::prepare_images(
            &Tensor::from_slice(&want).view([1, n as i64, n as i64, 3]),
            Device::Cpu,
        )
        .contiguous();
        let reference = Vec::<f32>::try_from(t.flatten(0, -1)).unwrap();
        let worst = planar
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs())
            .fold(0f32, f32::max);
        assert!(worst < 1e-6, "n {n}: max |Δ| {worst}");
        let mut direct = vec![0f32; src.len()];
        norm.planar(&want, &mut direct);
        assert_eq!(direct, planar);
    }
}

#[test]
fn joint_features_match_the_networks_own() {
    let vs = nn::VarStore::new(Device::Cpu);
    let chain = clf::robot::RobotModel::ur5().chain;
    for harmonics in [false, true] {
        let cfg = ModelConfig {
            width: 0.125,
            hidden: [16, 8],
            tool_yaw_harmonics: harmonics,
            ..Default::default()
        };
        let net = ClfNet::new(&(vs.root() / format!("h{harmonics}")), &cfg);
        let theta = [0.3f32, -1.2, 1.4, -1.7, -1.5, 0.9];
        let g = clf::net::joint_descriptor_f32(&chain, &theta);
        let want = net.joint_features(&Tensor::from_slice(&g).view([1, 72]));
        let want = Vec::<f32>::try_from(want.flatten(0, -1)).unwrap();
        let got = clf::net::onnx::joint_features(&g, harmonics);
        assert_eq!(got.len(), want.len());
        for (a, b) in got.iter().zip(&want) {
            assert!((a - b).abs() < 1e-6, "{a} vs {b}");
        }
    }
}

/// An untrained network of every part the graph models: standardised outputs, the harmonics,
/// `slots` hypotheses.
fn graph_cfg(slots: i64) -> ModelConfig {
    ModelConfig {
        width: 0.25,
        hidden: [64, 32],
        standardised_outputs: true,
        tool_yaw_harmonics: true,
        slots,
        ..Default::default()
    }
}

/// [`graph_cfg`]'s network from seed 7, with output statistics far from (0, 1).
fn graph_net(vs: &nn::VarStore, cfg: &ModelConfig) -> ClfNet {
    let net = ClfNet::new_seeded(&vs.root(), cfg, 7);
    net.set_label_stats(
        &[0.5, 0.1, -0.1, 0.2, 0.0, 0.3, -0.2],
        &[2.0, 0.5, 0.5, 1.0, 1.0, 0.7, 0.9],
    );
    net
}

#[test]
fn the_onnx_graph_computes_the_network_on_onnx_runtime() {
    runtime();
    // An untrained network with non-trivial batch-norm statistics, standardised outputs and
    // the harmonics: every part of the graph; with and without CoordConv's channels, and
    // with attention pooling (its logits made non-zero, so the weights are not uniform).
    for (coord_channels, attention_pool) in [(false, false), (true, false), (false, true)] {
        let cfg = ModelConfig {
            coord_channels,
            attention_pool,
            ..graph_cfg(1)
        };
        graph_matches_the_network(&cfg);
    }
}

/// The graph of an untrained network of `cfg` against libtorch's forward on three images.
fn graph_matches_the_network(cfg: &ModelConfig) {
    let vs = nn::VarStore::new(Device::Cpu);
    let net = graph_net(&vs, cfg);
    tch::no_grad(|| {
        for (name, t) in vs.variables() {
            if name.ends_with("running_mean") {
                t.shallow_clone().copy_(&(Tensor::randn_like(&t) * 0.1));
            } else if name.ends_with("running_var")
                || name.ends_with("bn1.weight")
                || name.ends_with("bn2.weight")
            {
                t.shallow_clone().copy_(&(Tensor::rand_like(&t) + 0.5));
            } else if name.starts_with("attn_pool") {
                t.shallow_clone().copy_(&(Tensor::randn_like(&t) * 2.0));
            }
        }
    });
    let n = 96;
    let onnx = clf::net::onnx::export(&vs.variables(), cfg, n).unwrap();
    let ort = clf::infer::OrtNet::new(&onnx, n, 74, 1).unwrap();
    let chain = clf::robot::RobotModel::ur5().chain;
    for seed in 0..3 {
        let img = random_image(n, 10 + seed);
        let x = ClfNet::prepare_images(
            &Tensor::from_slice(&img).view([1, n as i64, n as i64, 3]),
            Device::Cpu,
        );
        let theta = [0.1 * seed as f32, -1.0, 1.2, -1.5, -1.6, 0.4];
        let g = clf::net::joint_descriptor_f32(&chain, &theta);
        let want = tch::no_grad(|| net.forward(&x, &Tensor::from_slice(&g).view([1, 72]), false));
        let want = Vec::<f32>::try_from(want.to_kind(Kind::Float).flatten(0, -1)).unwrap();
        let planar = Vec::<f32>::try_from(x.contiguous().flatten(0, -1)).unwrap();
        let got = ort
            .run(&planar, &clf::net::onnx::joint_features(&g, true))
            .unwrap();
        for (a, b) in got.iter().zip(&want) {
            assert!(
                (a - b).abs() <= 1e-4 * (1.0 + b.abs()),
                "seed {seed}: {got:?} vs {want:?}"
            );
        }
    }
}

#[test]
fn sessions_on_the_shared_pool_and_on_pools_of_their_own_compute_the_same() {
    // Sessions asking for the shared pool's thread count run on it (the servo's two
    // networks); others get a pool of their own. Two sessions on the shared pool, run at once
    // from two threads as Table II's workers do, and sessions of other thread counts must
    // give the same outputs as each other, call after call.
    runtime();
    let cfg = graph_cfg(1);
    let vs = nn::VarStore::new(Device::Cpu);
    let _net = graph_net(&vs, &cfg);
    let n = 96;
    let onnx = clf::net::onnx::export(&vs.variables(), &cfg, n).unwrap();
    let pool = clf::infer::shared_pool_threads().expect("the runtime has loaded");
    let net = |threads| clf::infer::OrtNet::new(&onnx, n, 74, threads).unwrap();
    let (a, b) = (net(pool), net(pool));
    let own: Vec<_> = [pool + 1, pool + 2].into_iter().map(net).collect();
    let inputs: Vec<(Vec<f32>, Vec<f32>)> = (0..4)
        .map(|seed| {
            let img = random_image(n, 40 + seed);
            let x = ClfNet::prepare_images(
                &Tensor::from_slice(&img).view([1, n as i64, n as i64, 3]),
                Device::Cpu,
            );
            let planar = Vec::<f32>::try_from(x.contiguous().flatten(0, -1)).unwrap();
            let theta = [0.2 * seed as f32, -1.1, 1.3, -1.4, -1.6, 0.3];
            let g = clf::net::joint_descriptor_f32(&clf::robot::RobotModel::ur5().chain, &theta);
            (planar, clf::net::onnx::joint_features(&g, true))
        })
        .collect();
    let want: Vec<[f32; 7]> = inputs.iter().map(|(x, g)| a.run(x, g).unwrap()).collect();
    let each = |s: &clf::infer::OrtNet| -> Vec<[f32; 7]> {
        (0..5)
            .flat_map(|_| inputs.iter().map(|(x, g)| s.run(x, g).unwrap()))
            .collect()
    };
    let (got_a, got_b) = std::thread::scope(|sc| {
        let ta = sc.spawn(|| each(&a));
        let tb = sc.spawn(|| each(&b));
        (ta.join().unwrap(), tb.join().unwrap())
    });
    let want5: Vec<[f32; 7]> = (0..5).flat_map(|_| want.iter().copied()).collect();
    assert_eq!(got_a, want5, "the shared pool, run beside another session");
    assert_eq!(got_b, want5, "a second session on the shared pool");
    for (k, s) in own.iter().enumerate() {
        for ((x, g), w) in inputs.iter().zip(&want) {
            let got = s.run(x, g).unwrap();
            for (u, v) in got.iter().zip(w) {
                assert!(
                    (u - v).abs() <= 1e-5 * (1.0 + v.abs()),
                    "own pool {k}: {got:?} vs {w:?}"
                );
            }
        }
    }
}

#[test]
fn with_several_hypotheses_the_graph_outputs_the_one_of_least_value() {
    runtime();
    let cfg = graph_cfg(3);
    let n = 64;
    let chain = clf::robot::RobotModel::ur5().chain;
    for winner in 0..3i64 {
        let vs = nn::VarStore::new(Device::Cpu);
        let net = graph_net(&vs, &cfg);
        // Hypothesis `winner`'s V̂ lowered well below the others'.
        tch::no_grad(|| {
            let b = &vs.variables()["head.fc3.bias"];
            let _ = b.get(7 * winner).shallow_clone().g_sub_scalar_(20.0);
        });
        let onnx = clf::net::onnx::export(&vs.variables(), &cfg, n).unwrap();
        let ort = clf::infer::OrtNet::new(&onnx, n, 74, 1).unwrap();
        let img = random_image(n, 20 + winner as u64);
        let x = ClfNet::prepare_images(
            &Tensor::from_slice(&img).view([1, n as i64, n as i64, 3]),
            Device::Cpu,
        );
        let g = clf::net::joint_descriptor_f32(&chain, &[0.2, -1.0, 1.2, -1.5, -1.6, 0.4]);
        let hyps = tch::no_grad(|| {
            net.head(
                &net.features(&x, false),
                &Tensor::from_slice(&g).view([1, 72]),
            )
        });
        let hyps = Vec::<f32>::try_from(hyps.flatten(0, -1)).unwrap();
        let least = (0..3).fold(0, |b, k| if hyps[7 * k] < hyps[7 * b] { k } else { b });
        assert_eq!(least, winner as usize);
        let want = &hyps[7 * least..7 * least + 7];
        let planar = Vec::<f32>::try_from(x.contiguous().flatten(0, -1)).unwrap();
        let got = ort
            .run(&planar, &clf::net::onnx::joint_features(&g, true))
            .unwrap();
        for (a, b) in got.iter().zip(want) {
            assert!(
                (a - b).abs() <= 1e-4 * (1.0 + b.abs()),
                "{winner}: {got:?} vs {want:?}"
            );
        }
    }
}

#[test]
fn the_shipped_networks_estimate_the_same_on_both_engines() {
    runtime();
    let theta = JointAngles::from(clf::HOME_THETA);
    for which in ["global", "local"] {
        let torch = ClfEstimator::load_on(&shipped(which), false).unwrap();
        let ort = ClfEstimator::load_on(&shipped(which), true).unwrap();
        assert_eq!((torch.backend(), ort.backend()), ("torch", "onnxruntime"));
        assert!(
            torch.center_crop().is_some(),
            "the shipped networks crop (both paths do)"
        );
        let n = torch.input_size;
        for seed in 0..2 {
            let image = clf::render::RgbImage {
                width: n,
                height: n,
                data: random_image(n, 20 + seed),
            };
            let (a, b) = (
                torch.infer(&image, &theta).unwrap(),
                ort.infer(&image, &theta).unwrap(),
            );
            let close = |x: f64, y: f64| (x - y).abs() <= 1e-4 * (1.0 + x.abs());
            assert!(close(a.value, b.value), "{which}: {a:?} vs {b:?}");
            assert!(
                a.gradient
                    .iter()
                    .zip(&b.gradient)
                    .all(|(x, y)| close(*x, *y)),
                "{which}: {a:?} vs {b:?}"
            );
        }
    }
}

#[test]
fn export_refuses_what_the_graph_does_not_model() {
    let small = ModelConfig {
        width: 0.125,
        hidden: [16, 8],
        ..Default::default()
    };
    let refused = [
        (
            "model.feature_bn",
            ModelConfig {
                feature_bn: true,
                ..small.clone()
            },
        ),
        (
            "model.keypoints",
            ModelConfig {
                keypoints: true,
                ..small
            },
        ),
    ];
    for (field, cfg) in refused {
        let vs = nn::VarStore::new(Device::Cpu);
        let _net = ClfNet::new(&vs.root(), &cfg);
        let e = clf::net::onnx::export(&vs.variables(), &cfg, 64)
            .unwrap_err()
            .to_string();
        assert!(e.contains(field) && e.contains("only false"), "{e}");
    }
}

fn clf() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_clf"))
}

#[test]
fn clf_export_onnx_writes_the_graph_once_and_bad_input_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("local.onnx");
    let run = |extra: &[&str]| {
        clf()
            .args(["export", "--onnx", "--checkpoint"])
            .arg(shipped("local"))
            .arg("--out")
            .arg(&out)
            .args(extra)
            .output()
            .unwrap()
    };
    let first = run(&[]);
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let printed: serde_json::Value = serde_json::from_slice(&first.stdout).unwrap();
    assert_eq!(
        printed["inputs"]["image"],
        serde_json::json!([1, 3, 160, 160])
    );
    assert_eq!(printed["inputs"]["joints"], serde_json::json!([1, 74]));
    let bytes = std::fs::read(&out).unwrap();
    assert_eq!(bytes.len() as u64, printed["bytes"].as_u64().unwrap());
    // The same graph as the library exports, loaded by ONNX Runtime.
    runtime();
    clf::infer::OrtNet::new(&bytes, 160, 74, 1).unwrap();
    let again = run(&[]);
    assert!(!again.status.success());
    let e = String::from_utf8_lossy(&again.stderr);
    assert!(e.contains("exists") && e.contains("--force"), "{e}");
    assert!(run(&["--force"]).status.success());
    let half = run(&["--half", "--force"]);
    assert!(!half.status.success());
    assert!(String::from_utf8_lossy(&half.stderr).contains("--half"));
}

#[test]
fn an_onnx_runtime_that_does_not_load_is_named_and_auto_falls_back_to_libtorch() {
    let info = |backend: &str| {
        clf()
            .args(["--backend", backend, "info"])
            .env("CLF_ONNXRUNTIME", "/nonexistent/libonnxruntime.so")
            .output()
            .unwrap()
    };
    let forced = info("onnxruntime");
    assert!(!forced.status.success());
    let e = String::from_utf8_lossy(&forced.stderr);
    assert!(
        e.contains("--backend") && e.contains("/nonexistent/libonnxruntime.so"),
        "{e}"
    );
    let auto = info("auto");
    assert!(auto.status.success());
    let j: serde_json::Value = serde_json::from_slice(&auto.stdout).unwrap();
    assert_eq!(j["inference_backend"], "torch");
    assert!(j["onnxruntime_error"]
        .as_str()
        .unwrap()
        .contains("no such file"));
}

#[test]
fn a_centre_crop_set_after_loading_is_the_one_inference_applies() {
    // A loaded network with its crop removed and set again estimates as loaded; without the
    // crop it estimates otherwise (so setting the fraction reaches the crop taps).
    runtime();
    let theta = JointAngles::from(clf::HOME_THETA);
    for onnxruntime in [false, true] {
        let loaded = ClfEstimator::load_on(&shipped("local"), onnxruntime).unwrap();
        let fraction = loaded.center_crop();
        let mut reset = ClfEstimator::load_on(&shipped("local"), onnxruntime).unwrap();
        reset.set_center_crop(None);
        let n = loaded.input_size;
        let image = clf::render::RgbImage {
            width: n,
            height: n,
            data: random_image(n, 40),
        };
        let uncropped = reset.infer(&image, &theta).unwrap();
        reset.set_center_crop(fraction);
        let (a, b) = (
            loaded.infer(&image, &theta).unwrap(),
            reset.infer(&image, &theta).unwrap(),
        );
        assert_eq!((a.value, a.gradient), (b.value, b.gradient));
        assert_ne!(a.value, uncropped.value, "the crop changes the input");
    }
}
