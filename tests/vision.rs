//! Does a network see? The vision diagnostics of Table I (permuted images, the near-goal
//! subset), the standardised outputs and the learning-rate schedule of the training recipe.

use std::path::{Path, PathBuf};

use clf::checkpoint::{Schedule, TrainConfig};
use clf::dataset::{write_dataset, Dataset, Sample};
use clf::eval::{table1, Table1Options};
use clf::net::{joint_descriptors, ClfNet, ModelConfig};
use clf::render::ViewKind;
use clf::robot::RobotModel;
use clf::se3::Pose;
use clf::train::{
    aux_position_unit, aux_targets, image_permutation, is_eval_scene, label_stats,
    neighbour_distance, train, TrainOptions, NO_NEIGHBOUR,
};
use rand::{Rng, SeedableRng};
use tch::{nn, Device, Tensor};

const TINY_TRAIN: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/train_tiny.toml");
const SIZE: usize = 32;

/// A synthetic dataset: each image one colour (red t, green 1 − t), θ uniform, and the value
/// label `label(t, θ)` (its gradient label: the value in the first component). 8 scenes of 4
/// samples per shard; the goal's cube (slot 0) is turned by 0.35 t rad (so its 4-fold yaw is
/// in the image) and has a second cube 10 cm away in the odd scenes, 30 cm away in every
/// fourth, and none in the others.
fn synthetic(dir: &Path, label: fn(f32, &[f32; 6]) -> f32) -> PathBuf {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let (shards, per_shard) = (16, 32);
    let mut all = Vec::new();
    for k in 0..shards {
        let mut samples = Vec::new();
        for i in 0..per_shard {
            let n = (k * per_shard + i) as i64;
            let t: f32 = rng.random_range(0.0..1.0);
            let theta: [f32; 6] = std::array::from_fn(|_| rng.random_range(-3.0..3.0));
            let px = [(255.0 * t) as u8, (255.0 * (1.0 - t)) as u8, 128];
            let v = label(t, &theta);
            samples.push(Sample {
                image: px.repeat(SIZE * SIZE),
                theta,
                value: v,
                value_weighted: v,
                gradient: [v, 0.0, 0.0, 0.0, 0.0, 0.0],
                goal: 0,
                cube: 0,
                target_cube: 0,
                cubes: match (n / 4) % 4 {
                    1 | 3 => vec![[0.4, 0.0, 0.35 * t, 1.0], [0.46, 0.08, 0.3, 1.0]],
                    2 => vec![[0.4, 0.0, 0.35 * t, 1.0], [0.4, 0.3, 0.0, 1.0]],
                    _ => vec![[0.4, 0.0, 0.35 * t, 1.0], [0.0; 4]],
                },
                tool_pixel: [16.0, 16.0],
                sample_index: n,
                scene_index: n / 4,
                lighting: 0,
                appearance_seed: n as u64,
            });
        }
        all.push(samples);
    }
    let out = dir.join("data");
    write_dataset(
        &out,
        ViewKind::Local,
        SIZE,
        2,
        "synthetic",
        serde_json::Value::Null,
        &all,
    )
    .unwrap();
    out
}

/// The tiny recipe with standardised outputs and no augmentation (a colour jitter would
/// blur the label), trained on `data`; returns the best checkpoint.
fn trained(data: &Path, out: &Path) -> PathBuf {
    trained_with(data, out, false)
}

fn trained_with(data: &Path, out: &Path, aux_head: bool) -> PathBuf {
    let mut cfg = TrainConfig::from_file(TINY_TRAIN).unwrap();
    cfg.model.standardised_outputs = true;
    cfg.model.aux_head = aux_head;
    cfg.loss.aux_weight = if aux_head { 5.0 } else { 0.0 };
    cfg.augment.enabled = false;
    cfg.train.epochs = 12;
    cfg.train.schedule = Schedule::Cosine;
    cfg.train.warmup_epochs = 1.0;
    let opts = TrainOptions {
        data: data.to_path_buf(),
        out: out.to_path_buf(),
        siamese: false,
        resume: false,
        pretrained: None,
        init: None,
        epochs: None,
        progress: false,
    };
    train(&cfg, &opts).unwrap().best
}

#[test]
fn permuting_the_images_exposes_a_network_that_uses_them() {
    let dir = tempfile::tempdir().unwrap();
    let data = synthetic(dir.path(), |t, _| 2.0 * t);
    let best = trained(&data, &dir.path().join("run"));
    let rows = table1(&data, &[best], &Table1Options::default()).unwrap();
    let r = &rows[0];
    // The label is the image's colour: the network learns it, and a foreign image ruins it.
    assert!(r.metrics.rmse_v < 0.2, "RMSE V {:.3}", r.metrics.rmse_v);
    assert!(
        r.permuted_ratio_v > 2.5,
        "permuted RMSE V {:.3} vs {:.3}: ×{:.2}",
        r.permuted.rmse_v,
        r.metrics.rmse_v,
        r.permuted_ratio_v
    );
    // The near-goal subset: the held-out samples with a label below 0.5 (t < 0.25).
    let near = r.metrics.near_goal.as_ref().unwrap();
    assert_eq!(near.below, 0.5);
    assert!(near.samples > 0 && near.samples < r.metrics.samples);
    // The neighbour subset (16 cm): exactly the held-out samples of the odd scenes, counted
    // here from the split's own rule.
    let cfg = TrainConfig::from_file(TINY_TRAIN).unwrap();
    let held_out_odd = (0..16 * 32 / 4)
        .filter(|&s| s % 2 == 1 && is_eval_scene(s, cfg.train.eval_fraction, cfg.train.seed))
        .count()
        * 4;
    let pair = r.metrics.neighbour.as_ref().unwrap();
    assert_eq!(pair.below, 0.16);
    assert!(held_out_odd > 0);
    assert_eq!(pair.samples, held_out_odd);
    assert!(pair.rmse_v < 0.3, "{pair:?}");
}

#[test]
fn the_auxiliary_diagnostic_says_whether_the_trunk_sees_the_cubes_yaw() {
    let dir = tempfile::tempdir().unwrap();
    let data = synthetic(dir.path(), |_, th| 1.0 + th[0].sin());
    let plain = trained(&data, &dir.path().join("plain"));
    let rows = table1(&data, &[plain], &Table1Options::default()).unwrap();
    assert!(
        rows[0].metrics.aux.is_none(),
        "no auxiliary head, no diagnostic"
    );
    assert!(clf::eval::table1_markdown(&rows).contains("| – |"));
    let best = trained_with(&data, &dir.path().join("aux"), true);
    let rows = table1(&data, &[best], &Table1Options::default()).unwrap();
    let (own, foreign) = (
        rows[0].metrics.aux.clone().unwrap(),
        rows[0].permuted.aux.clone().unwrap(),
    );
    // The sd is the targets' own, independently: cos 4ψ and sin 4ψ of ψ = 0.35 t on the
    // held-out samples vary; the head reads the yaw off the colour, and a foreign image
    // leaves it guessing.
    assert!(own.sd[2] > 0.1 && own.sd[3] > 0.1, "{own:?}");
    assert_eq!(own.sd, foreign.sd);
    for k in [2, 3] {
        assert!((own.ratio[k] - own.rmse[k] / own.sd[k]).abs() < 1e-12);
        assert!(own.ratio[k] < 0.5, "yaw target {k}: {own:?}");
        assert!(
            foreign.ratio[k] > 0.9,
            "yaw target {k} with permuted images: {foreign:?}"
        );
    }
    let md = clf::eval::table1_markdown(&rows);
    assert!(
        md.contains("trunk sees")
            && md.contains(&format!("{:.2}", 0.5 * (own.ratio[2] + own.ratio[3]))),
        "{md}"
    );
}

#[test]
fn the_neighbour_distance_is_the_nearest_other_cube_on_the_table() {
    let cubes = [[0.4, 0.0, 0.1], [0.46, 0.08, 0.0], [0.4, -0.05, 1.0]];
    assert!((neighbour_distance(&cubes, 0) - 0.05).abs() < 1e-6);
    assert!((neighbour_distance(&cubes, 1) - 0.1).abs() < 1e-6);
    // from cube 2: (0.06, 0.13) to cube 1, 0.05 to cube 0
    assert!((neighbour_distance(&cubes, 2) - 0.05).abs() < 1e-6);
    assert_eq!(neighbour_distance(&cubes[..1], 0), NO_NEIGHBOUR);
}

#[test]
fn permuting_the_images_does_not_hurt_a_network_that_needs_only_theta() {
    let dir = tempfile::tempdir().unwrap();
    let data = synthetic(dir.path(), |_, th| 1.0 + th[0].sin());
    let best = trained(&data, &dir.path().join("run"));
    let rows = table1(&data, &[best], &Table1Options::default()).unwrap();
    let r = &rows[0];
    assert!(
        r.permuted_ratio_v < 1.3,
        "permuted RMSE V {:.3} vs {:.3}: ×{:.2} for a label of θ alone",
        r.permuted.rmse_v,
        r.metrics.rmse_v,
        r.permuted_ratio_v
    );
}

#[test]
fn the_image_permutation_pairs_every_sample_with_another_scene() {
    let scenes: Vec<i64> = (0..200).map(|i| i / 20).collect();
    let p = image_permutation(&scenes, 7, 3);
    let mut sorted = p.clone();
    sorted.sort_unstable();
    assert_eq!(sorted, (0..200).collect::<Vec<_>>(), "not a permutation");
    assert!((0..200).all(|i| scenes[p[i]] != scenes[i]));
    assert_eq!(p, image_permutation(&scenes, 7, 3), "seeded");
    assert_ne!(p, image_permutation(&scenes, 8, 3));
    assert_ne!(
        p,
        image_permutation(&scenes, 7, 4),
        "another shard, another draw"
    );
}

#[test]
fn label_statistics_are_the_training_splits_mean_and_sd() {
    let dir = tempfile::tempdir().unwrap();
    let data = synthetic(dir.path(), |t, _| 2.0 * t);
    let cfg = TrainConfig::from_file(TINY_TRAIN).unwrap();
    let (mean, sd) = label_stats(&Dataset::open(&data).unwrap(), &cfg).unwrap();
    // Independently: every training sample's label, from the shards.
    let ds = Dataset::open(&data).unwrap();
    let mut v = Vec::new();
    for d in ds.shards() {
        let d = d.unwrap();
        for i in 0..d.len {
            if !clf::train::is_eval_scene(d.scene_index[i], cfg.train.eval_fraction, cfg.train.seed)
            {
                v.push(f64::from(d.value_weighted[i]));
            }
        }
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let s = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    assert!((f64::from(mean[0]) - m).abs() < 1e-5 && (f64::from(sd[0]) - s).abs() < 1e-5);
    // ∂V's first component is the same label; the others are constant 0: unit scale.
    assert!((mean[1] - mean[0]).abs() < 1e-5 && (sd[1] - sd[0]).abs() < 1e-5);
    assert_eq!((mean[2], sd[2]), (0.0, 1.0));
}

#[test]
fn standardised_outputs_are_scaled_and_shifted_labels_and_survive_a_checkpoint() {
    let cfg = ModelConfig {
        width: 0.125,
        hidden: [32, 16],
        standardised_outputs: true,
        aux_head: false,
        pool_grid: 1,
        coord_channels: false,
        feature_bn: false,
        tool_yaw_harmonics: false,
        slots: 1,
        attention_pool: false,
        keypoints: false,
    };
    let plain = ModelConfig {
        standardised_outputs: false,
        ..cfg.clone()
    };
    let chain = RobotModel::ur5().chain;
    let images = Tensor::rand([2, 3, 32, 32], (tch::Kind::Float, Device::Cpu));
    let g = joint_descriptors(&chain, &[[0.1; 6], [-0.4; 6]]);
    // The same seed gives the same weights: the standardised model's output is s·z + μ.
    let vs0 = nn::VarStore::new(Device::Cpu);
    let z = ClfNet::new_seeded(&vs0.root(), &plain, 5).forward(&images, &g, false);
    let vs = nn::VarStore::new(Device::Cpu);
    let net = ClfNet::new_seeded(&vs.root(), &cfg, 5);
    let (mean, sd) = (
        [1.0, -2.0, 0.0, 3.0, 0.5, 0.0, 7.0],
        [0.5, 2.0, 1.0, 4.0, 1.0, 3.0, 0.25],
    );
    net.set_label_stats(&mean, &sd);
    let y = net.forward(&images, &g, false);
    let expect = &z * Tensor::from_slice(&sd) + Tensor::from_slice(&mean);
    assert!(y.allclose(&expect, 1e-5, 1e-5, false));
    // The statistics are weights of the checkpoint (not trained by Adam).
    let trainable = vs.trainable_variables().len();
    assert_eq!(trainable, vs0.trainable_variables().len());
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("w.safetensors");
    vs.save(&path).unwrap();
    let mut vs2 = nn::VarStore::new(Device::Cpu);
    let net2 = ClfNet::new(&vs2.root(), &cfg);
    clf::checkpoint::load_weights(&mut vs2, &path).unwrap();
    assert!(net2
        .forward(&images, &g, false)
        .allclose(&y, 1e-6, 1e-6, false));
}

#[test]
fn the_schedule_warms_up_then_follows_its_rule() {
    let mut t = TrainConfig::from_file(TINY_TRAIN).unwrap().train;
    t.lr = 1e-3;
    t.epochs = 10;
    t.warmup_epochs = 0.5;
    let spe = 100.0;
    t.schedule = Schedule::Plateau;
    assert!(
        (t.lr_at(25, spe, 10) - 0.5e-3).abs() < 1e-12,
        "half-way through the warm-up"
    );
    assert_eq!(t.lr_at(50, spe, 10), 1e-3);
    assert_eq!(t.lr_at(900, spe, 10), 1e-3);
    t.schedule = Schedule::Cosine;
    assert!(
        (t.lr_at(500, spe, 10) - 0.5e-3).abs() < 1e-12,
        "cos(π/2): half"
    );
    assert!(t.lr_at(1000, spe, 10).abs() < 1e-15 && t.lr_at(5000, spe, 10).abs() < 1e-15);
    let expect = 1e-3 * 0.5 * (1.0 + (std::f64::consts::PI * 0.25).cos());
    assert!((t.lr_at(250, spe, 10) - expect).abs() < 1e-12);
    t.warmup_epochs = 0.0;
    assert_eq!(t.lr_at(0, spe, 10), 1e-3);
}

#[test]
fn the_auxiliary_targets_are_the_cubes_offset_from_the_tool_and_its_yaw() {
    use clf::clf::{grasp_goals, Cube};
    use clf::robot::UrGeometry;
    use nalgebra::{Rotation3, Translation3, Vector3};
    let chain = RobotModel::ur5().chain;
    let ur = UrGeometry::from_chain(&chain).unwrap();
    let cube = Cube {
        position_xy: [0.45, 0.1],
        yaw: 0.3,
        edge: 0.05,
    };
    // The tool 2 cm short in x, 3 cm beyond in y, 5 cm above, turned 10° past the second of
    // the cube's four grasp frames.
    let goal = grasp_goals(&[cube], true)[1].goal_in_base;
    let tool = Pose::from_parts(Translation3::new(0.02, -0.03, 0.05), Rotation3::identity())
        * goal
        * Rotation3::from_axis_angle(&Vector3::z_axis(), -10f64.to_radians());
    let theta = ur.solve_tool(&tool).as_slice()[0];
    let t: [f32; 6] = std::array::from_fn(|i| theta[i] as f32);
    let s = aux_position_unit(ViewKind::Local);
    let a = aux_targets(&chain, &t, [0.45, 0.1, 0.3], s);
    // The cube's own yaw, 4-fold: cos 1.2, sin 1.2, whatever the tool's yaw.
    let expect = [-0.02 / s, 0.03 / s, 1.2f64.cos(), 1.2f64.sin()];
    for k in 0..4 {
        assert!(
            (f64::from(a[k]) - expect[k]).abs() < 1e-4,
            "{a:?} vs {expect:?}"
        );
    }
}

#[test]
fn the_tool_yaw_harmonics_are_cos_and_sin_of_four_times_the_tools_yaw() {
    let cfg = ModelConfig {
        width: 0.125,
        hidden: [32, 16],
        tool_yaw_harmonics: true,
        ..ModelConfig::default()
    };
    let vs = nn::VarStore::new(Device::Cpu);
    let net = ClfNet::new_seeded(&vs.root(), &cfg, 1);
    let chain = RobotModel::ur5().chain;
    let thetas = [
        [0.3f32, -1.2, 1.4, -1.8, -1.57, 0.7],
        [-0.9, -1.0, 1.1, -1.6, -1.2, -2.4],
    ];
    let g = joint_descriptors(&chain, &thetas);
    let gt = net.joint_features(&g);
    assert_eq!(gt.size(), [2, 74]);
    for (k, t) in thetas.iter().enumerate() {
        // Independently: the tool frame's x axis from the forward kinematics.
        let r = chain
            .tool_in_base(&clf::robot::JointAngles::from(t.map(f64::from)))
            .rotation;
        let psi = r.matrix()[(1, 0)].atan2(r.matrix()[(0, 0)]);
        let row = gt.get(k as i64);
        // g̃ is normalised as a whole: compare the harmonics to the rotation entries' scale.
        let norm = g.get(k as i64).norm().double_value(&[]);
        let full = (norm * norm + 1.0).sqrt();
        let c4 = row.double_value(&[72]) * full;
        let s4 = row.double_value(&[73]) * full;
        assert!(
            (c4 - (4.0 * psi).cos()).abs() < 1e-4,
            "{c4} vs {}",
            (4.0 * psi).cos()
        );
        assert!(
            (s4 - (4.0 * psi).sin()).abs() < 1e-4,
            "{s4} vs {}",
            (4.0 * psi).sin()
        );
    }
    // Without the option g̃ is the paper's normalised 72-vector.
    let plain = ClfNet::new_seeded(
        &nn::VarStore::new(Device::Cpu).root(),
        &ModelConfig::default(),
        1,
    );
    let p = plain.joint_features(&g);
    assert!(p.allclose(
        &(&g / g.norm_scalaropt_dim(2, [1], true)),
        1e-6,
        1e-6,
        false
    ));
}
