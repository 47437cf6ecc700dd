//! What training writes and fits: the √V_η target and its gradient label, the training
//! precision, checkpoint writes killed at any point, a folder of a best checkpoint kept, and
//! the value cap.

mod common;

use std::path::Path;

use clf::checkpoint::{TrainConfig, ValueTarget};
use clf::train::train;
use common::train::{dataset, opts, TINY_TRAIN};
use tch::Tensor;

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
