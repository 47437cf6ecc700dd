//! Dataset generation: the paper's sampling, labels, storage, determinism, resuming, slices,
//! bad input, and reading shards from Python.

mod common;

use std::path::{Path, PathBuf};

use clf::clf::{grasp_goals, ClfParams, Cube, Labeller};
use clf::dataset::{
    between_centre, decode_shard, distractor_centre, draw_far_pose, draw_pose, draw_tool_pose,
    generate, loop_command, merge_slices, sample_motion, scenario, scene_distractors, stream_rng,
    Dataset, DatasetConfig, GenerateOptions, Manifest,
};
use clf::render::ViewKind;
use clf::robot::{JointAngles, UrGeometry};
use rand::Rng;

const TINY: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/tiny.toml");

fn tiny() -> DatasetConfig {
    DatasetConfig::from_file(TINY).unwrap()
}

/// The error of the tiny config with `edit` applied, read back from TOML as `d.toml`.
fn refused_tiny(edit: &dyn Fn(&mut DatasetConfig)) -> String {
    let mut bad = tiny();
    edit(&mut bad);
    DatasetConfig::from_toml_str(&toml::to_string(&bad).unwrap(), Path::new("d.toml"))
        .unwrap_err()
        .to_string()
}

fn opts(view: ViewKind, out: &Path) -> GenerateOptions {
    GenerateOptions {
        view,
        out: out.to_path_buf(),
        resume: false,
        slice: None,
        progress: false,
        max_new_shards: None,
    }
}

/// (file name, SHA-256) of every shard in a folder.
fn files(dir: &Path) -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "safetensors"))
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                clf::io::sha256_hex(&std::fs::read(&p).unwrap()),
            )
        })
        .collect();
    v.sort();
    v
}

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

#[test]
fn close_pairs_put_a_second_cube_beside_the_first_and_are_absent_from_the_paper_configs() {
    let mut cfg =
        DatasetConfig::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/cpu.toml")).unwrap();
    // Off by default, and then not in the serialised config (so no existing hash changes).
    assert_eq!(cfg.dataset.close_pair_fraction, 0.0);
    let json = serde_json::to_string(&cfg).unwrap();
    assert!(!json.contains("close_pair"), "{json}");
    let centre_distance = |c: &[Cube]| {
        let (a, b) = (c[0].position_xy, c[1].position_xy);
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
    };
    let near = |cfg: &DatasetConfig| {
        let multi: Vec<_> = (0..400)
            .map(|s| scenario(cfg, ViewKind::Local, s).cubes)
            .filter(|c| c.len() >= 2)
            .collect();
        let n = multi
            .iter()
            .filter(|c| (0.06..=0.16).contains(&centre_distance(c)))
            .count();
        (n, multi.len(), multi)
    };
    let (n0, m0, _) = near(&cfg);
    cfg.dataset.close_pair_fraction = 1.0;
    let (n1, m1, multi) = near(&cfg);
    assert_eq!(m0, m1, "the number of cubes per scene is unchanged");
    assert!(
        n0 < m0 / 4,
        "independent cubes are that close in a minority of scenes: {n0}/{m0}"
    );
    assert_eq!(n1, m1, "every multi-cube scene has its pair");
    for c in &multi {
        for (i, a) in c.iter().enumerate() {
            for b in &c[i + 1..] {
                assert!(!clf::scene::cubes_overlap(a, b));
            }
            let w = &cfg.world;
            assert!((w.workspace_x[0]..=w.workspace_x[1]).contains(&a.position_xy[0]));
            assert!((w.workspace_y[0]..=w.workspace_y[1]).contains(&a.position_xy[1]));
        }
    }
    // Bad values are refused by name.
    let e = cpu_config_error("close_pair_fraction = 1.5");
    assert!(e.contains("close_pair_fraction"), "{e}");
    // Along the camera's depth axis: the same scenes' pairs, now within ±15° of the optical
    // axis's heading on the table (x, as configs/cpu.toml's camera looks back along −x),
    // both ways, and the same number of cubes.
    assert!(!json.contains("depth_deg"));
    cfg.dataset.close_pair_depth_deg = 15.0;
    let (n2, m2, aligned) = near(&cfg);
    assert_eq!((n2, m2), (m1, m1));
    let heading = cfg.camera.heading_deg.to_radians();
    let mut ways = [0, 0];
    for c in &aligned {
        let (dx, dy) = (
            c[1].position_xy[0] - c[0].position_xy[0],
            c[1].position_xy[1] - c[0].position_xy[1],
        );
        let along = (dx * heading.cos() + dy * heading.sin()) / dx.hypot(dy);
        assert!(along.abs() >= 15f64.to_radians().cos() - 1e-9, "{dx}, {dy}");
        ways[(along > 0.0) as usize] += 1;
    }
    assert!(ways[0] > m2 / 4 && ways[1] > m2 / 4, "{ways:?}");
    let e = cpu_config_error("close_pair_depth_deg = 91.0");
    assert!(
        e.contains("close_pair_depth_deg") && e.contains("[0, 90]"),
        "{e}"
    );
}

#[test]
fn between_samples_lie_on_the_segment_to_a_close_neighbour_and_are_absent_from_the_paper_configs() {
    let mut cfg =
        DatasetConfig::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/cpu.toml")).unwrap();
    assert_eq!(cfg.dataset.between_fraction, 0.0);
    assert!(!serde_json::to_string(&cfg).unwrap().contains("between"));
    let cube = |x: f64, y: f64| Cube {
        position_xy: [x, y],
        yaw: 0.3,
        edge: 0.05,
    };
    let scene = |cubes: Vec<Cube>| clf::dataset::Scenario {
        index: 0,
        cubes,
        lighting: clf::scene::Lighting::Day,
    };
    let (a, b) = (cube(0.45, 0.0), cube(0.51, 0.08)); // 10 cm apart
    let pair = scene(vec![a, b]);
    // Fraction 0: the target itself, and nothing drawn from the stream.
    let mut rng = stream_rng(1, 9, 0);
    assert_eq!(between_centre(&cfg, &pair, 0, &mut rng), a);
    assert_eq!(rng.random::<u64>(), stream_rng(1, 9, 0).random::<u64>());
    // Fraction 1: points on the segment A–B, spread along it, the target's yaw and edge kept.
    cfg.dataset.between_fraction = 1.0;
    let ts: Vec<f64> = (0..400)
        .map(|_| {
            let c = between_centre(&cfg, &pair, 0, &mut rng);
            let d = |p: [f64; 2], q: [f64; 2]| (p[0] - q[0]).hypot(p[1] - q[1]);
            let (da, db) = (
                d(c.position_xy, a.position_xy),
                d(c.position_xy, b.position_xy),
            );
            assert!((da + db - 0.1).abs() < 1e-9, "off the segment: {c:?}");
            assert_eq!((c.yaw, c.edge), (a.yaw, a.edge));
            da / 0.1
        })
        .collect();
    let mean = ts.iter().sum::<f64>() / ts.len() as f64;
    assert!(
        (mean - 0.5).abs() < 0.05 && ts.iter().any(|&t| t < 0.1) && ts.iter().any(|&t| t > 0.9)
    );
    // From B the segment runs back to A; a cube 30 cm away (beyond 16 cm) is no neighbour.
    let c = between_centre(&cfg, &pair, 1, &mut rng);
    assert!(c.position_xy[0] <= b.position_xy[0] && c.position_xy[0] >= a.position_xy[0]);
    let far = scene(vec![a, cube(0.45, 0.3)]);
    assert!((0..50).all(|_| between_centre(&cfg, &far, 0, &mut rng) == a));
    // draw_pose uses it: the tool's mean position over the draws lies near the midpoint.
    let model = common::ur5();
    let ur = UrGeometry::from_chain(&model.chain).unwrap();
    let n = 200;
    let mean_xy = (0..n).fold([0.0; 2], |m, i| {
        let p = draw_pose(&cfg, ViewKind::Local, &model.chain, &ur, &pair, i, 0)
            .unwrap()
            .tool_in_base
            .translation;
        [m[0] + p.x / n as f64, m[1] + p.y / n as f64]
    });
    let mid = [0.48, 0.04];
    assert!(
        (mean_xy[0] - mid[0]).hypot(mean_xy[1] - mid[1]) < 0.015,
        "mean tool position {mean_xy:?}, midpoint {mid:?}"
    );
    // Bad values are refused by name.
    let e = cpu_config_error("between_fraction = -0.1");
    assert!(e.contains("between_fraction"), "{e}");
}

#[test]
fn distractor_poses_are_drawn_around_a_distractor_as_around_a_cube() {
    let mut cfg =
        DatasetConfig::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/cpu.toml")).unwrap();
    assert_eq!(cfg.dataset.distractor_pose_fraction, 0.0);
    assert!(!serde_json::to_string(&cfg)
        .unwrap()
        .contains("distractor_pose"));
    cfg.dataset.max_distractors = 2;
    let scenes: Vec<_> = (0..40)
        .map(|s| scenario(&cfg, ViewKind::Local, s))
        .collect();
    let with: Vec<_> = scenes
        .iter()
        .filter(|sc| !scene_distractors(&cfg, ViewKind::Local, sc.index, &sc.cubes).is_empty())
        .collect();
    assert!(
        with.len() >= 10,
        "{} of 40 scenes with distractors",
        with.len()
    );
    // Fraction 0: no centre, so draw_pose draws around the cubes as before.
    assert!(scenes
        .iter()
        .all(|sc| distractor_centre(&cfg, ViewKind::Local, sc, 3).is_none()));
    cfg.dataset.distractor_pose_fraction = 0.5;
    let model = common::ur5();
    let ur = UrGeometry::from_chain(&model.chain).unwrap();
    let s = cfg.sampling(ViewKind::Local).clone();
    let reach = s.r_max.max(3.0 * s.sigma).max(4.0 * s.goal_sigma);
    let (mut drawn, mut tried, mut nearer) = (0, 0, 0);
    for sc in &with {
        let ds = scene_distractors(&cfg, ViewKind::Local, sc.index, &sc.cubes);
        for i in 0..20 {
            let sample = sc.index * 1000 + i;
            tried += 1;
            let Some(c) = distractor_centre(&cfg, ViewKind::Local, sc, sample) else {
                continue;
            };
            drawn += 1;
            // A distractor's footprint and yaw, the cube's edge (its height).
            assert!(
                ds.iter()
                    .any(|d| d.position_xy == c.position_xy && d.yaw == c.yaw),
                "{c:?} is no distractor of {ds:?}"
            );
            assert_eq!(c.edge, sc.cubes[0].edge);
            // draw_pose puts the tool within the local sampling's reach of it, and mostly
            // nearer to it than to any cube.
            let p = draw_pose(&cfg, ViewKind::Local, &model.chain, &ur, sc, sample, 0)
                .unwrap()
                .tool_in_base
                .translation;
            let d = |q: [f64; 2]| (p.x - q[0]).hypot(p.y - q[1]);
            let to_cube = sc
                .cubes
                .iter()
                .map(|k| d(k.position_xy))
                .fold(f64::MAX, f64::min);
            assert!(
                d(c.position_xy) <= reach,
                "tool {p:?}, distractor {c:?}, reach {reach}"
            );
            nearer += usize::from(d(c.position_xy) < to_cube);
        }
    }
    let share = drawn as f64 / tried as f64;
    assert!((share - 0.5).abs() < 0.1, "{drawn} of {tried}");
    assert!(
        nearer * 10 >= drawn * 8,
        "{nearer} of {drawn} nearer the distractor"
    );
    // A scene without distractors draws none, whatever the fraction.
    let bare = scenes
        .iter()
        .find(|sc| scene_distractors(&cfg, ViewKind::Local, sc.index, &sc.cubes).is_empty())
        .unwrap();
    assert!((0..50).all(|i| distractor_centre(&cfg, ViewKind::Local, bare, i).is_none()));
    // Refused: a fraction out of [0, 1], and a fraction without distractors to draw around.
    let e = cpu_config_error("distractor_pose_fraction = 1.5");
    assert!(e.contains("distractor_pose_fraction"), "{e}");
    let e = cpu_config_error("distractor_pose_fraction = 0.2");
    assert!(e.contains("max_distractors is 0"), "{e}");
}

#[test]
fn far_poses_lie_low_and_beyond_the_cube_and_leave_the_other_samples_as_they_were() {
    let cpu = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/cpu.toml");
    let plain = DatasetConfig::from_file(cpu).unwrap();
    assert_eq!(plain.global.far_fraction, 0.0);
    assert!(!serde_json::to_string(&plain).unwrap().contains("far_"));
    let cfg = DatasetConfig::from_file_with(cpu, &["global.far_fraction=0.3".into()]).unwrap();
    let cube = Cube {
        position_xy: [0.45, 0.3],
        yaw: 0.2,
        edge: 0.05,
    };
    // Each far draw, from its position alone: 10-30 cm from the cube across the table, within
    // 60° of the direction from the base to the cube, 3-10 cm above the table top, pointing
    // down; the bounds reached within a few per cent.
    let mut rng = stream_rng(5, 0, 0);
    let away = nalgebra::Vector2::new(0.45, 0.3).normalize();
    let (mut radius, mut height, mut turn) = ([1.0f64, 0.0], [1.0f64, 0.0], 0.0f64);
    for _ in 0..2000 {
        let p = draw_far_pose(&cfg.global, &cube, &mut rng);
        let t = p.translation.vector;
        let d = nalgebra::Vector2::new(t.x - 0.45, t.y - 0.3);
        let angle = (d.normalize().dot(&away))
            .clamp(-1.0, 1.0)
            .acos()
            .to_degrees();
        let tool_z = p.rotation * nalgebra::Vector3::z();
        assert!(tool_z.z < 0.0, "the gripper points up: {tool_z}");
        radius = [radius[0].min(d.norm()), radius[1].max(d.norm())];
        height = [height[0].min(t.z), height[1].max(t.z)];
        turn = turn.max(angle);
    }
    assert!(
        radius[0] >= 0.1 - 1e-12
            && radius[0] < 0.102
            && radius[1] <= 0.3 + 1e-12
            && radius[1] > 0.298,
        "{radius:?}"
    );
    assert!(
        height[0] >= 0.03 && height[0] < 0.032 && height[1] <= 0.1 && height[1] > 0.098,
        "{height:?}"
    );
    assert!(turn <= 60.0 + 1e-9 && turn > 58.0, "{turn}°");
    // Through draw_pose: 30 % of a scene's samples far (the tool more than 10 cm from the
    // cube and low), the rest the very poses of the config without far poses.
    let (model, ur, scene) = one_cube_scene(cube);
    let (mut far, n) = (0, 400u64);
    for i in 0..n {
        let with = draw_pose(&cfg, ViewKind::Global, &model.chain, &ur, &scene, i, 0).unwrap();
        let without = draw_pose(&plain, ViewKind::Global, &model.chain, &ur, &scene, i, 0).unwrap();
        if with.theta == without.theta {
            continue;
        }
        far += 1;
        let t = with.tool_in_base.translation.vector;
        assert!(
            (t.x - 0.45).hypot(t.y - 0.3) >= 0.1 - 1e-9 && t.z <= 0.1 + 1e-9,
            "{t}"
        );
    }
    assert!(
        (far as f64 / n as f64 - 0.3).abs() < 0.06,
        "{far} of {n} far"
    );
    // The local view's sampling is its own: no far poses there.
    assert!((0..50).all(|i| {
        draw_pose(&cfg, ViewKind::Local, &model.chain, &ur, &scene, i, 0)
            .unwrap()
            .theta
            == draw_pose(&plain, ViewKind::Local, &model.chain, &ur, &scene, i, 0)
                .unwrap()
                .theta
    }));
    // Bad values are refused by name.
    let e = cpu_config_error_after("[global]", "far_fraction = 1.2");
    assert!(e.contains("global.far_fraction"), "{e}");
    let e = cpu_config_error_after("[global]", "far_height = [0.1, 0.05]");
    assert!(
        e.contains("global.far_height") && e.contains("[0.1, 0.05]"),
        "{e}"
    );
    let e = cpu_config_error_after("[local]", "far_radius = [0.0, 0.2]");
    assert!(e.contains("local.far_radius"), "{e}");
}

/// The UR5, its IK and a day scene of scenario index 0 holding only `cube`.
fn one_cube_scene(cube: Cube) -> (clf::robot::RobotModel, UrGeometry, clf::dataset::Scenario) {
    let model = common::ur5();
    let ur = UrGeometry::from_chain(&model.chain).unwrap();
    let scene = clf::dataset::Scenario {
        index: 0,
        cubes: vec![cube],
        lighting: clf::scene::Lighting::Day,
    };
    (model, ur, scene)
}

/// The error of configs/cpu.toml with `line` added to its [dataset] section.
fn cpu_config_error(line: &str) -> String {
    cpu_config_error_after("symmetric_goals = true", line)
}

/// The error of configs/cpu.toml with `line` added after its first line `anchor`.
fn cpu_config_error_after(anchor: &str, line: &str) -> String {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/cpu.toml"))
        .unwrap()
        .replacen(anchor, &format!("{anchor}\n{line}"), 1);
    DatasetConfig::from_toml_str(&text, Path::new("x.toml"))
        .unwrap_err()
        .to_string()
}

#[test]
fn goal_poses_lie_near_a_grasp_frame_and_are_absent_from_the_paper_configs() {
    use std::f64::consts::FRAC_PI_2;
    let mut cfg =
        DatasetConfig::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/cpu.toml")).unwrap();
    assert_eq!(cfg.local.goal_fraction, 0.0);
    assert!(!serde_json::to_string(&cfg).unwrap().contains("goal_"));
    // `clf gen-dataset --set local.goal_fraction=0.3` (configs/ablation/cpu_goal.toml's set).
    let cpu = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/cpu.toml");
    let mut with = DatasetConfig::from_file_with(cpu, &["local.goal_fraction=0.3".into()]).unwrap();
    let ablation = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/configs/ablation/cpu_goal.toml"
    );
    // The ablation ran before configs/cpu.toml framed the global view in workspace bands
    // (which no local image shows): equal in everything else.
    let ablation = DatasetConfig::from_file(ablation).unwrap();
    assert_ne!(with.views, ablation.views);
    with.views = ablation.views.clone();
    assert_eq!(with, ablation);
    let e = DatasetConfig::from_file_with(cpu, &["local.goal_fraction=2".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("local.goal_fraction"), "{e}");
    let e = DatasetConfig::from_file_with(cpu, &["local.goal_fractio=0".into()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("goal_fractio") && e.contains("cpu.toml"), "{e}");
    let cube = Cube {
        position_xy: [0.45, 0.1],
        yaw: 0.3,
        edge: 0.05,
    };
    // Every draw near a grasp frame: offsets N(0, 2 cm) (above the centre), the rotation from
    // the nearest of the four frames a few times 10°, each frame as often as the others.
    cfg.local.goal_fraction = 1.0;
    let s = &cfg.local;
    let mut rng = stream_rng(3, 0, 0);
    let n = 4000;
    let (mut sum, mut sq, mut angle_sum, mut per_k) = ([0.0; 3], [0.0; 3], 0.0, [0usize; 4]);
    for _ in 0..n {
        let p = draw_tool_pose(s, &cube, &mut rng);
        let d = p.translation.vector - nalgebra::Vector3::from(cube.centre());
        assert!(d.z >= 0.0, "below the cube centre: {d}");
        for a in 0..3 {
            sum[a] += d[a] / n as f64;
            sq[a] += d[a] * d[a] / n as f64;
        }
        // The angle to each grasp frame R_G = Rz(yaw + kπ/2) Rx(π), computed from the matrices.
        let angles: Vec<f64> = (0..4)
            .map(|k| {
                let g = nalgebra::Rotation3::from_axis_angle(
                    &nalgebra::Vector3::z_axis(),
                    cube.yaw + k as f64 * FRAC_PI_2,
                ) * nalgebra::Rotation3::from_axis_angle(
                    &nalgebra::Vector3::x_axis(),
                    std::f64::consts::PI,
                );
                (g.inverse() * p.rotation).angle()
            })
            .collect();
        let (k, a) = angles
            .iter()
            .enumerate()
            .min_by(|x, y| x.1.total_cmp(y.1))
            .unwrap();
        assert!(
            a.to_degrees() < 60.0,
            "{}° from the nearest grasp",
            a.to_degrees()
        );
        angle_sum += a.to_degrees() / n as f64;
        per_k[k] += 1;
    }
    assert!(
        sum[0].abs() < 0.002 && sum[1].abs() < 0.002,
        "mean offset {sum:?}"
    );
    for (a, m) in sq.iter().enumerate() {
        assert!(
            (m.sqrt() - 0.02).abs() < 0.002,
            "rms offset on axis {a}: {}",
            m.sqrt()
        );
    }
    // Three independent N(0, 10°) angles: a mean rotation of 10° · √(8/π) ≈ 16°.
    assert!((angle_sum - 16.0).abs() < 1.5, "mean angle {angle_sum}°");
    assert!(per_k.iter().all(|&c| c > n / 5), "{per_k:?}");
    // Through draw_pose and the exact cLf: most goal draws, few of the paper's, below V_η = 0.1.
    let (model, ur, scene) = one_cube_scene(cube);
    let goals = grasp_goals(&[cube], true);
    // (2 cm on each axis is 20 · 3 · 0.02² = 0.024 of V_η on average, three 10° angles
    // 4 (1 − cos 16°) ≈ 0.16.)
    let shares = |cfg: &DatasetConfig| {
        let values: Vec<f64> = (0..400u64)
            .map(|i| {
                let d = draw_pose(cfg, ViewKind::Local, &model.chain, &ur, &scene, i, 0).unwrap();
                clf::clf::evaluate(&model.chain, &d.theta, &goals, &ClfParams::default())
                    .unwrap()
                    .value_weighted
            })
            .collect();
        let below = |v: f64| values.iter().filter(|&&x| x < v).count() as f64 / 400.0;
        [below(0.1), below(0.25)]
    };
    let goal = shares(&cfg);
    cfg.local.goal_fraction = 0.0;
    let paper = shares(&cfg);
    assert!(goal[0] > 0.15 && goal[1] > 0.6, "goal draws: {goal:?}");
    assert!(
        paper[0] < 0.05 && paper[1] < 0.15,
        "the paper's draws: {paper:?}"
    );
    // Bad values are refused by name.
    let e = cpu_config_error_after("[local]", "goal_fraction = 2.0");
    assert!(e.contains("local.goal_fraction"), "{e}");
    let e = cpu_config_error_after("[local]", "goal_sigma = 0.0");
    assert!(e.contains("local.goal_sigma"), "{e}");
}

#[test]
fn a_bad_config_is_refused_before_anything_is_written_so_the_corrected_rerun_runs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("data");
    let mut bad = tiny();
    bad.views.size = 0;
    let e = generate(&bad, &opts(ViewKind::Global, &out))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("views.size") && e.contains("0 is not allowed"),
        "{e}"
    );
    assert!(
        !out.join("dataset.json").exists(),
        "nothing written before validation"
    );
    generate(&tiny(), &opts(ViewKind::Global, &out)).unwrap();
    assert!(out.join("dataset.json").exists());
}

#[test]
fn distractors_in_a_dataset_change_the_images_never_the_labels_and_are_reproducible() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = tiny();
    cfg.dataset.global_samples = 64;
    cfg.dataset.shard_size = 32;
    let plain = dir.path().join("plain");
    generate(&cfg, &opts(ViewKind::Global, &plain)).unwrap();
    cfg.dataset.max_distractors = 3;
    let with = dir.path().join("with");
    generate(&cfg, &opts(ViewKind::Global, &with)).unwrap();
    let again = dir.path().join("again");
    generate(&cfg, &opts(ViewKind::Global, &again)).unwrap();
    // The same config gives the same bytes.
    assert_eq!(files(&with), files(&again));
    let (a, b) = (
        Dataset::open(&plain).unwrap(),
        Dataset::open(&with).unwrap(),
    );
    let (mut differ, mut n) = (0, 0);
    for k in 0..a.manifest.shards.len() {
        let (sa, sb) = (a.shard(k).unwrap(), b.shard(k).unwrap());
        assert_eq!(
            sa.value, sb.value,
            "a distractor is no goal: the labels stay"
        );
        assert_eq!(sa.gradient, sb.gradient);
        for i in 0..sa.len {
            n += 1;
            differ += usize::from(sa.image(i) != sb.image(i));
        }
    }
    // Scenes draw 0..=3 distractors: most images show some.
    assert!(differ > n / 2, "{differ} of {n} images changed");
    // Left out of the config (and its hash) when 0; bounded.
    assert!(!toml::to_string(&tiny())
        .unwrap()
        .contains("max_distractors"));
    let mut bad = tiny();
    bad.dataset.max_distractors = 9;
    let e = DatasetConfig::from_toml_str(&toml::to_string(&bad).unwrap(), Path::new("d.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("d.toml: dataset.max_distractors: 9 is more than 8"),
        "{e}"
    );
}

#[test]
fn a_shift_in_a_dataset_draws_a_fraction_of_the_images_through_it_never_the_labels() {
    // dataset.shift = "realistic" on half the samples of a local set: those images change
    // (the true camera off its calibration, the lens, the sensor, the light), the others and
    // every label stay; the same config gives the same bytes; a fraction of 0 is the set
    // without it, byte for byte.
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = tiny();
    cfg.dataset.local_samples = 64;
    cfg.dataset.shard_size = 32;
    let plain = dir.path().join("plain");
    generate(&cfg, &opts(ViewKind::Local, &plain)).unwrap();
    cfg.dataset.shift = "realistic".into();
    let zero = dir.path().join("zero");
    generate(&cfg, &opts(ViewKind::Local, &zero)).unwrap();
    cfg.dataset.shift_fraction = 0.5;
    let with = dir.path().join("with");
    generate(&cfg, &opts(ViewKind::Local, &with)).unwrap();
    let again = dir.path().join("again");
    generate(&cfg, &opts(ViewKind::Local, &again)).unwrap();
    assert_eq!(files(&with), files(&again));
    let (a, z, b) = (
        Dataset::open(&plain).unwrap(),
        Dataset::open(&zero).unwrap(),
        Dataset::open(&with).unwrap(),
    );
    let (mut differ, mut n) = (0, 0);
    for k in 0..a.manifest.shards.len() {
        let (sa, sz, sb) = (
            a.shard(k).unwrap(),
            z.shard(k).unwrap(),
            b.shard(k).unwrap(),
        );
        assert_eq!(sa.value, sb.value, "the labels are the true ones");
        assert_eq!(sa.gradient, sb.gradient);
        for i in 0..sa.len {
            n += 1;
            assert_eq!(sa.image(i), sz.image(i), "fraction 0: no shift");
            differ += usize::from(sa.image(i) != sb.image(i));
        }
    }
    assert!(
        (n / 4..=3 * n / 4).contains(&differ),
        "{differ} of {n} images changed at fraction 0.5"
    );
    // Left out of the config (and its hash) when unused; a bad SPEC or fraction is refused.
    assert!(!toml::to_string(&tiny()).unwrap().contains("shift"));
    let e = refused_tiny(&|c| c.dataset.shift_fraction = 1.5);
    assert!(
        e.contains("d.toml: dataset.shift_fraction: 1.5 is not in [0, 1]"),
        "{e}"
    );
    let e = refused_tiny(&|c| c.dataset.shift = "camera_mm=banana".into());
    assert!(
        e.contains("dataset.shift") && e.contains("camera_mm"),
        "{e}"
    );
    let e = refused_tiny(&|c| c.dataset.shift_fraction = 0.5);
    assert!(
        e.contains("dataset.shift: is \"none\" while dataset.shift_fraction is 0.5"),
        "{e}"
    );
}

/// An episode folder as `clf servo --out` writes it: two cubes, and a trace whose reach rows
/// alternate between the networks (`theta[0]` tells the rows apart).
fn write_episode(dir: &Path, shift: f64) {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(
        dir.join("scene.toml"),
        "lighting = \"night\"\n[[cubes]]\nposition = [0.45, 0.10]\nyaw_deg = 10.0\n\
         [[cubes]]\nposition = [0.52, 0.21]\nyaw_deg = -30.0\n",
    )
    .unwrap();
    let mut trace = String::new();
    for k in 0..25 {
        let mut theta = clf::HOME_THETA;
        theta[0] += shift + 0.01 * k as f64;
        let network = if k < 5 { "global" } else { "local" };
        let phase = if k < 24 { "reach" } else { "grasp" };
        trace.push_str(&format!(
            "{{\"t\":{},\"phase\":\"{phase}\",\"network\":\"{network}\",\"theta\":{theta:?}}}\n",
            k as f64 * 0.03
        ));
    }
    std::fs::write(dir.join("trace.jsonl"), trace).unwrap();
}

#[test]
fn visited_states_become_a_fraction_of_the_poses_labelled_in_their_own_scene() {
    // dataset.visits: every visit_every-th reach step under the view's network, and the last,
    // of each episode under the folder, drawn into visit_fraction of the samples in the
    // episode's scene and labelled by eq. (5) there; the other samples are the set without
    // visits byte for byte, and other visits are another dataset.
    let dir = tempfile::tempdir().unwrap();
    let episodes = dir.path().join("episodes");
    write_episode(&episodes.join("a"), 0.0);
    write_episode(&episodes.join("deeper/b"), 0.5);
    let mut cfg = tiny();
    cfg.dataset.local_samples = 64;
    cfg.dataset.shard_size = 32;
    let plain = dir.path().join("plain");
    generate(&cfg, &opts(ViewKind::Local, &plain)).unwrap();
    cfg.dataset.visits = episodes.to_string_lossy().into_owned();
    cfg.dataset.visit_fraction = 0.5;
    cfg.dataset.visit_every = 4;
    let with = dir.path().join("with");
    generate(&cfg, &opts(ViewKind::Local, &with)).unwrap();
    // Local rows k = 5..=23 of each episode: k − 5 ∈ {0, 4, 8, 12, 16} and the last (18).
    let visited: Vec<f32> = [0.0, 0.5]
        .iter()
        .flat_map(|s| {
            [5, 9, 13, 17, 21, 23].map(|k| (clf::HOME_THETA[0] + s + 0.01 * k as f64) as f32)
        })
        .collect();
    let cubes = [
        Cube {
            position_xy: [0.45, 0.10],
            yaw: 10f64.to_radians(),
            edge: cfg.world.cube_edge,
        },
        Cube {
            position_xy: [0.52, 0.21],
            yaw: (-30f64).to_radians(),
            edge: cfg.world.cube_edge,
        },
    ];
    let labeller = Labeller::new(common::ur5().chain, ClfParams { eta: cfg.clf.eta }, true);
    let (a, b) = (
        Dataset::open(&plain).unwrap(),
        Dataset::open(&with).unwrap(),
    );
    let (mut visits, mut seen) = (0, std::collections::BTreeSet::new());
    for k in 0..a.manifest.shards.len() {
        let (sa, sb) = (a.shard(k).unwrap(), b.shard(k).unwrap());
        for i in 0..sb.len {
            let theta = sb.theta(i);
            let Some(v) = visited.iter().position(|q| *q == theta[0]) else {
                assert_eq!(
                    sa.image(i),
                    sb.image(i),
                    "a sample that is no visit is as before"
                );
                assert_eq!(sa.theta(i), theta);
                continue;
            };
            visits += 1;
            seen.insert(v);
            assert_eq!(sb.lighting[i], 1, "the episode's lighting");
            let l = labeller
                .label(&cubes, &JointAngles::from(theta.map(f64::from)))
                .unwrap();
            assert!((l.value as f32 - sb.value[i]).abs() < 1e-4 * (1.0 + l.value as f32));
            assert_eq!(
                l.cube as i32, sb.target_cube[i],
                "the target is the cube descended to"
            );
            let want = [
                [0.45, 0.10, 10f32.to_radians()],
                [0.52, 0.21, (-30f32).to_radians()],
            ];
            assert_eq!(sb.cubes(i)[..], want[..], "the episode's cubes");
        }
    }
    assert!(
        (16..=48).contains(&visits),
        "{visits} of 64 samples are visits"
    );
    assert!(seen.len() >= 6, "visits drawn from both episodes: {seen:?}");
    // Other visits under the same folder name: another dataset (its hash differs), and the
    // global view takes the global network's rows.
    write_episode(&episodes.join("deeper/b"), 0.6);
    let again = dir.path().join("again");
    generate(&cfg, &opts(ViewKind::Local, &again)).unwrap();
    let hash = |d: &Path| Dataset::open(d).unwrap().manifest.config_hash;
    assert_ne!(hash(&with), hash(&again));
    // Left out of the config (and its hash) when unset; bad settings are named.
    assert!(!toml::to_string(&tiny()).unwrap().contains("visit"));
    let e = refused_tiny(&|c| c.dataset.visit_fraction = 0.3);
    assert!(
        e.contains("d.toml: dataset.visits: is empty while dataset.visit_fraction is 0.3"),
        "{e}"
    );
    let e = refused_tiny(&|c| c.dataset.visit_fraction = 1.5);
    assert!(
        e.contains("dataset.visit_fraction: 1.5 is not in [0, 1]"),
        "{e}"
    );
    let e = refused_tiny(&|c| c.dataset.visit_every = 0);
    assert!(e.contains("dataset.visit_every: must be at least 1"), "{e}");
    let mut few = cfg.clone();
    few.world.max_cubes = 1;
    let e = generate(&few, &opts(ViewKind::Local, &dir.path().join("few")))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("dataset.visits") && e.contains("2 cubes, more than world.max_cubes = 1"),
        "{e}"
    );
    let empty = dir.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    cfg.dataset.visits = empty.to_string_lossy().into_owned();
    let e = generate(&cfg, &opts(ViewKind::Local, &dir.path().join("none")))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("empty") && e.contains("holds no episode folder"),
        "{e}"
    );
}

#[test]
fn a_late_frames_arm_is_drawn_behind_the_loops_command_while_the_labels_take_theta() {
    // dataset.motion_s / motion_fraction: the chosen samples draw the arm at θ − τθ̇ (θ̇ the
    // loop's command at θ on the exact cLf); θ, the labels and the cubes are the set's without
    // it, and so is every other sample, byte for byte.
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = tiny();
    cfg.dataset.local_samples = 48;
    cfg.dataset.shard_size = 48;
    let plain = dir.path().join("plain");
    generate(&cfg, &opts(ViewKind::Local, &plain)).unwrap();
    cfg.dataset.motion_s = 0.09;
    cfg.dataset.motion_fraction = 0.5;
    let moved = dir.path().join("moved");
    generate(&cfg, &opts(ViewKind::Local, &moved)).unwrap();
    let (a, b) = (
        Dataset::open(&plain).unwrap(),
        Dataset::open(&moved).unwrap(),
    );
    assert_ne!(a.manifest.config_hash, b.manifest.config_hash);
    let (sa, sb) = (a.shard(0).unwrap(), b.shard(0).unwrap());
    let chain = common::ur5().chain;
    let (mut chosen, mut differ, mut still) = (0, 0, 0);
    for i in 0..sb.len {
        assert_eq!(sa.theta(i), sb.theta(i), "θ is the set's");
        assert_eq!(sa.value[i], sb.value[i], "the label takes θ");
        assert_eq!(sa.gradient[6 * i..6 * i + 6], sb.gradient[6 * i..6 * i + 6]);
        assert_eq!(sa.cubes(i), sb.cubes(i));
        let Some(tau) = sample_motion(&cfg, ViewKind::Local, i as u64) else {
            assert_eq!(
                sa.image(i),
                sb.image(i),
                "a sample outside the fraction is as before"
            );
            continue;
        };
        chosen += 1;
        assert!((0.0..=0.09).contains(&tau));
        let g = nalgebra::Vector6::from_fn(|k, _| sb.gradient[6 * i + k] as f64);
        let step = loop_command(&chain, sb.value[i] as f64, &g) * tau;
        if step.amax() > 2e-3 {
            differ += (sa.image(i) != sb.image(i)) as usize;
        } else {
            still += 1;
        }
    }
    assert!((12..=36).contains(&chosen), "{chosen} of 48 chosen");
    assert!(
        differ + still == chosen && differ >= chosen / 3,
        "{differ} of {chosen} differ, {still} barely move"
    );
    // Left out of the config (and its hash) when unset; bad settings are named.
    assert!(!toml::to_string(&tiny()).unwrap().contains("motion"));
    let e = refused_tiny(&|c| c.dataset.motion_fraction = 0.3);
    assert!(
        e.contains("d.toml: dataset.motion_s: is 0 while dataset.motion_fraction is 0.3"),
        "{e}"
    );
    let e = refused_tiny(&|c| c.dataset.motion_fraction = 1.5);
    assert!(
        e.contains("dataset.motion_fraction: 1.5 is not in [0, 1]"),
        "{e}"
    );
    let e = refused_tiny(&|c| c.dataset.motion_s = 0.8);
    assert!(
        e.contains("dataset.motion_s: 0.8 s is not in [0, 0.5]"),
        "{e}"
    );
}

#[test]
fn the_loops_command_descends_within_the_speed_and_stopping_limits() {
    // Eq. (3)'s direction −∂V, no joint beyond the default speed limits, the fastest no faster
    // than it can stop from within the distance V and ∂V leave (4 rad/s² after 0.09 s + one
    // period at 35 Hz).
    let chain = common::ur5().chain;
    let servo = clf::servo::ServoConfig::default();
    let limits = chain.velocity_limits() * servo.control.velocity_scale;
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(11);
    for _ in 0..500 {
        let value: f64 = rng.random_range(0.0..3.0);
        let g = nalgebra::Vector6::from_fn(|_, _| rng.random_range(-4.0..4.0));
        let c = loop_command(&chain, value, &g);
        let cos = -c.dot(&g) / (c.norm() * g.norm());
        assert!(
            c.norm() == 0.0 || (cos - 1.0).abs() < 1e-12,
            "along −∂V: {cos}"
        );
        assert!(c
            .iter()
            .zip(limits.iter())
            .all(|(v, l)| v.abs() <= l * (1.0 + 1e-12)));
        let s =
            clf::clf::stopping_speed(value, &g, servo.safety.max_acceleration, 0.09 + 1.0 / 35.0);
        assert!(c.amax() <= s * (1.0 + 1e-12), "{} > {s}", c.amax());
    }
}
