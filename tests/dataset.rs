//! Dataset generation: the paper's sampling, labels, storage, determinism, resuming, slices,
//! bad input, and reading shards from Python (the CPU recipe's pose draws:
//! tests/dataset_poses.rs; images through distractors and shifts, and the loop's states:
//! tests/dataset_loop.rs).

mod common;

use std::path::{Path, PathBuf};

use clf::clf::{grasp_goals, ClfParams, Cube, Labeller};
use clf::dataset::{
    decode_shard, draw_pose, draw_tool_pose, generate, merge_slices, scenario, stream_rng, Dataset,
    DatasetConfig, Manifest,
};
use clf::render::ViewKind;
use clf::robot::{JointAngles, UrGeometry};
use common::dataset::{files, opts, tiny, TINY};
use rand::Rng;

#[test]
fn sampled_poses_follow_the_documented_distributions() {
    let cfg =
        DatasetConfig::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/cpu.toml")).unwrap();
    let model = common::ur5();
    let ur = UrGeometry::from_chain(&model.chain).unwrap();
    // Scenarios: P(k cubes | at least one) for k ~ Binomial(3, 0.7).
    let mut counts = [0usize; 4];
    for s in 0..3000 {
        counts[scenario(&cfg, ViewKind::Global, s).cubes.len()] += 1;
    }
    for (k, p) in [(1, 0.189), (2, 0.441), (3, 0.343)] {
        let expected = 3000.0 * p / 0.973;
        assert!(
            (counts[k] as f64 - expected).abs() < 4.0 * expected.sqrt(),
            "{counts:?}"
        );
    }
    // Radii: half |N(0, σ)|, half U[0, r_max]; positions on the upper half-sphere; tilt within
    // the roll/pitch bounds (always pointing down).
    let cube = Cube {
        position_xy: [0.45, 0.1],
        yaw: 0.3,
        edge: 0.05,
    };
    let mut rng = stream_rng(5, 0, 0);
    let s = &cfg.global;
    let n = 20000;
    let mut sum_r = 0.0;
    let max_tilt = s.roll_max_deg.to_radians().cos() * s.pitch_max_deg.to_radians().cos();
    for _ in 0..n {
        let p = draw_tool_pose(s, &cube, &mut rng);
        let d = p.translation.vector - nalgebra::Vector3::from(cube.centre());
        assert!(d.z >= -1e-12, "below the cube centre");
        sum_r += d.norm();
        let z = p.rotation.matrix().column(2).into_owned();
        assert!(-z.z >= max_tilt - 1e-9, "tool z {z} tilts too far");
    }
    let expected_mean =
        0.5 * (s.sigma * (2.0 / std::f64::consts::PI).sqrt()) + 0.5 * (s.r_max / 2.0);
    assert!(
        (sum_r / n as f64 - expected_mean).abs() < 0.01,
        "mean radius {} vs {expected_mean}",
        sum_r / n as f64
    );
    // Every drawn pose is IK-verified: FK(θ) is the sampled tool pose, the arm above the table.
    let mut rejected = 0;
    for i in 0..300u64 {
        let scene = scenario(&cfg, ViewKind::Global, i / 20);
        let d = draw_pose(
            &cfg,
            ViewKind::Global,
            &model.chain,
            &ur,
            &scene,
            i,
            (i % 20) as usize,
        )
        .unwrap();
        let err = (model.chain.tool_in_base(&d.theta).to_homogeneous()
            - d.tool_in_base.to_homogeneous())
        .abs()
        .max();
        assert!(err < 1e-9);
        assert!(model.chain.within_limits(&d.theta));
        assert!(clf::dataset::arm_above_table(
            &model.chain,
            &d.theta,
            cfg.dataset.min_joint_height
        ));
        assert_eq!(d.target_cube, (i % 20) as usize % scene.cubes.len());
        rejected += d.rejected;
    }
    assert!(rejected < 300, "{rejected} rejections in 300 draws");
}

#[test]
fn shard_labels_equal_a_fresh_labeller_call() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = tiny();
    // The global view at its own size (views.global_size), the local one at views.size.
    cfg.views.global_size = Some(cfg.views.size + 16);
    for view in [ViewKind::Global, ViewKind::Local] {
        let out = dir.path().join(format!("{view:?}"));
        generate(&cfg, &opts(view, &out)).unwrap();
        let ds = Dataset::open(&out).unwrap();
        assert_eq!(ds.len(), cfg.samples(view));
        let labeller = Labeller::new(common::ur5().chain, ClfParams { eta: cfg.clf.eta }, true);
        let mut seen = 0;
        for shard in ds.shards() {
            let d = shard.unwrap();
            let want = match view {
                ViewKind::Global => cfg.views.size + 16,
                ViewKind::Local => cfg.views.size,
            };
            assert_eq!(d.image_size, want);
            for k in 0..d.len {
                let theta = JointAngles::from(d.theta(k).map(f64::from));
                let cubes: Vec<Cube> = d
                    .cubes(k)
                    .iter()
                    .map(|c| Cube {
                        position_xy: [c[0] as f64, c[1] as f64],
                        yaw: c[2] as f64,
                        edge: cfg.world.cube_edge,
                    })
                    .collect();
                let l = labeller.label(&cubes, &theta).unwrap();
                assert!(
                    (l.value as f32 - d.value[k]).abs() < 1e-4 * (1.0 + l.value as f32),
                    "V"
                );
                for (a, b) in l.gradient.iter().zip(d.gradient(k)) {
                    assert!(
                        (*a as f32 - b).abs() < 1e-3 * (1.0 + a.abs() as f32),
                        "dV {a} vs {b}"
                    );
                }
                assert_eq!(l.goal as i32, d.goal[k]);
                assert_eq!(d.sample_index[k], seen as i64);
                // The tool point lies inside the view.
                let (u, v) = (d.tool_pixel[2 * k], d.tool_pixel[2 * k + 1]);
                assert!(u >= 0.0 && v >= 0.0 && u < d.image_size as f32 && v < d.image_size as f32);
                seen += 1;
            }
        }
        assert_eq!(seen, ds.len());
    }
}

#[test]
fn same_bytes_whatever_the_number_of_threads() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = tiny();
    let run = |threads: usize, name: &str| {
        let out = dir.path().join(name);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| generate(&cfg, &opts(ViewKind::Global, &out)))
            .unwrap();
        files(&out)
    };
    assert_eq!(run(1, "one"), run(2, "two"));
}

#[test]
fn an_interrupted_run_resumes_to_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = tiny();
    let whole = dir.path().join("whole");
    generate(&cfg, &opts(ViewKind::Global, &whole)).unwrap();
    // Killed after one shard: no manifest, a partial temporary file, one corrupted shard.
    let part = dir.path().join("part");
    let mut o = opts(ViewKind::Global, &part);
    o.max_new_shards = Some(2);
    let r = generate(&cfg, &o).unwrap();
    assert!(r.manifest.is_none() && r.new_shards == 2);
    assert!(!part.join("manifest.json").exists());
    std::fs::write(part.join(".tmpPARTIAL"), b"half a shard").unwrap();
    let second = part.join(clf::dataset::shard_file_name(1));
    let bytes = std::fs::read(&second).unwrap();
    std::fs::write(&second, &bytes[..bytes.len() / 2]).unwrap();
    // Without --resume the folder is refused; with it, the run completes.
    let e = generate(&cfg, &opts(ViewKind::Global, &part))
        .unwrap_err()
        .to_string();
    assert!(e.contains("--resume"), "{e}");
    let mut o = opts(ViewKind::Global, &part);
    o.resume = true;
    let r = generate(&cfg, &o).unwrap();
    assert_eq!((r.reused_shards, r.new_shards), (1, 2));
    assert!(!part.join(".tmpPARTIAL").exists());
    assert_eq!(files(&whole), files(&part));
    let (a, b) = (
        Manifest::from_file(&whole.join("manifest.json")).unwrap(),
        Manifest::from_file(&part.join("manifest.json")).unwrap(),
    );
    // The shard kept from before the kill has no manifest entry to take its rejection count
    // from; the others are counted, so the total is a lower bound.
    let uncounted = |m: &Manifest| {
        let mut s = m.shards.clone();
        s[0].ik_rejections = None;
        s
    };
    assert!(a.shards.iter().all(|e| e.ik_rejections.is_some()));
    assert_eq!(b.shards[0].ik_rejections, None);
    assert_eq!(uncounted(&a), b.shards);
    let kept = a.shards[0].ik_rejections.unwrap();
    assert_eq!(b.ik_rejections, a.ik_rejections - kept);
    // Resuming a complete dataset keeps everything, its rejection counts included.
    let mut o = opts(ViewKind::Global, &whole);
    o.resume = true;
    let r = generate(&cfg, &o).unwrap();
    assert_eq!((r.reused_shards, r.new_shards), (3, 0));
    assert_eq!(
        Manifest::from_file(&whole.join("manifest.json")).unwrap(),
        a
    );
}

#[test]
fn slices_merge_into_the_whole_dataset() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = tiny();
    let whole = dir.path().join("whole");
    generate(&cfg, &opts(ViewKind::Local, &whole)).unwrap();
    let sliced = dir.path().join("sliced");
    assert!(merge_slices(&sliced).is_err());
    for k in 0..2 {
        let mut o = opts(ViewKind::Local, &sliced);
        o.slice = Some((k, 2));
        generate(&cfg, &o).unwrap();
        if k == 0 {
            let e = merge_slices(&sliced).unwrap_err().to_string();
            assert!(e.contains("slice 1 of 2 is missing"), "{e}");
        }
    }
    let m = merge_slices(&sliced).unwrap();
    assert_eq!(
        m.shards,
        Manifest::from_file(&whole.join("manifest.json"))
            .unwrap()
            .shards
    );
    assert_eq!(files(&whole), files(&sliced));
    Dataset::open(&sliced).unwrap();
}

#[test]
fn bad_configs_and_folders_are_clear_errors() {
    let text = std::fs::read_to_string(TINY).unwrap();
    let parse = |t: &str| {
        DatasetConfig::from_toml_str(t, Path::new("bad.toml"))
            .unwrap_err()
            .to_string()
    };
    let e = parse(&text.replacen("sigma = 0.2", "sigma = -0.2", 1));
    assert!(e.contains("bad.toml") && e.contains("global.sigma"), "{e}");
    let e = parse(
        &text
            .replacen("global_samples = 48", "global_samples = 0", 1)
            .replacen("local_samples = 24", "local_samples = 0", 1),
    );
    assert!(e.contains("dataset.global_samples"), "{e}");
    let e = parse(&text.replacen("seed = 1", "seed = 1\nsed = 2", 1));
    assert!(e.contains("unknown field `sed`"), "{e}");
    let e = parse(&text.replacen("roll_max_deg = 30.0", "roll_max_deg = 95.0", 1));
    assert!(
        e.contains("global.roll_max_deg") && e.contains("downward"),
        "{e}"
    );
    let e = parse(&text.replacen("shard_size = 16", "shard_size = 0", 1));
    assert!(e.contains("dataset.shard_size"), "{e}");

    // A folder that holds another dataset.
    let dir = tempfile::tempdir().unwrap();
    let cfg = tiny();
    generate(&cfg, &opts(ViewKind::Global, dir.path())).unwrap();
    let mut other = cfg.clone();
    other.dataset.seed = 2;
    let mut o = opts(ViewKind::Global, dir.path());
    o.resume = true;
    let e = generate(&other, &o).unwrap_err().to_string();
    assert!(e.contains("another dataset"), "{e}");
    let e = generate(&cfg, &opts(ViewKind::Local, dir.path()))
        .unwrap_err()
        .to_string();
    assert!(e.contains("another dataset"), "{e}");
}

#[test]
fn truncated_corrupted_and_mismatched_files_are_detected() {
    let dir = tempfile::tempdir().unwrap();
    generate(&tiny(), &opts(ViewKind::Global, dir.path())).unwrap();
    let shard = dir.path().join(clf::dataset::shard_file_name(0));
    let good = std::fs::read(&shard).unwrap();
    // Flip one image byte: same size, checksum differs.
    let mut flipped = good.clone();
    let last = flipped.len() - 100;
    flipped[last] ^= 0xff;
    std::fs::write(&shard, &flipped).unwrap();
    let ds = Dataset::open(dir.path()).unwrap();
    let e = ds.shard(0).unwrap_err().to_string();
    assert!(
        e.contains("checksum mismatch") && e.contains("shard-00000"),
        "{e}"
    );
    // Truncated: the manifest's size check fails at open.
    std::fs::write(&shard, &good[..good.len() - 10]).unwrap();
    let e = Dataset::open(dir.path()).unwrap_err().to_string();
    assert!(e.contains("truncated"), "{e}");
    assert!(decode_shard(&good[..good.len() / 3], &shard).is_err());
    std::fs::write(&shard, &good).unwrap();
    // A manifest that does not match its shards.
    let mpath = dir.path().join("manifest.json");
    let text = std::fs::read_to_string(&mpath).unwrap();
    std::fs::write(
        &mpath,
        text.replacen("\"samples\": 48", "\"samples\": 50", 1),
    )
    .unwrap();
    let e = Dataset::open(dir.path()).unwrap_err().to_string();
    assert!(e.contains("shards hold 48 samples"), "{e}");
    std::fs::write(&mpath, "{ not json").unwrap();
    assert!(Dataset::open(dir.path())
        .unwrap_err()
        .to_string()
        .contains("manifest.json"));
}

fn venv_python() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/.deps/venv/bin/python"
    ))
}

#[test]
fn python_reads_a_shard_with_safetensors() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = tiny();
    generate(&cfg, &opts(ViewKind::Global, dir.path())).unwrap();
    let ds = Dataset::open(dir.path()).unwrap();
    let d = ds.shard(0).unwrap();
    let py = venv_python();
    assert!(
        py.exists(),
        "scripts/setup installs the venv with safetensors and numpy"
    );
    let script = r#"
import sys, json
from safetensors.numpy import load_file
d = load_file(sys.argv[1])
print(json.dumps({"images": list(d["images"].shape), "dtype": str(d["images"].dtype),
                  "V0": float(d["V"][0]), "theta": list(d["theta"].shape), "goal0": int(d["goal"][0])}))
"#;
    let out = std::process::Command::new(py)
        .args([
            "-c",
            script,
            dir.path().join("shard-00000.safetensors").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["images"], serde_json::json!([16, 32, 32, 3]));
    assert_eq!(v["dtype"], "uint8");
    assert_eq!(v["theta"], serde_json::json!([16, 6]));
    assert_eq!(v["V0"].as_f64().unwrap() as f32, d.value[0]);
    assert_eq!(v["goal0"].as_i64().unwrap() as i32, d.goal[0]);
}

#[test]
fn scenario_draws_depend_only_on_seed_and_index() {
    let cfg = tiny();
    let a = scenario(&cfg, ViewKind::Global, 17);
    let b = scenario(&cfg, ViewKind::Global, 17);
    assert_eq!(a.cubes, b.cubes);
    let mut other = cfg.clone();
    other.dataset.seed = 99;
    assert_ne!(scenario(&other, ViewKind::Global, 17).cubes, a.cubes);
    let mut r1 = stream_rng(1, 2, 3);
    let mut r2 = stream_rng(1, 2, 3);
    assert_eq!(r1.random::<u64>(), r2.random::<u64>());
    let goals = grasp_goals(&a.cubes, true);
    assert_eq!(goals.len(), 4 * a.cubes.len());
}
