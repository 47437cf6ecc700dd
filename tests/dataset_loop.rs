//! Datasets and the world the loop meets: distractors and image shifts change a fraction of
//! the images and never the labels; the states a closed loop visited become labelled samples;
//! a late frame's arm is drawn behind the loop's command; the loop's command descends within
//! the speed and stopping limits.

mod common;

use std::path::Path;

use clf::clf::{ClfParams, Cube, Labeller};
use clf::dataset::{generate, loop_command, sample_motion, Dataset, DatasetConfig};
use clf::render::ViewKind;
use clf::robot::JointAngles;
use common::dataset::{files, opts, refused_tiny, tiny};
use rand::Rng;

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
}

#[test]
fn visits_are_left_out_of_the_config_when_unset_and_bad_settings_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let episodes = dir.path().join("episodes");
    write_episode(&episodes.join("a"), 0.0);
    let mut cfg = tiny();
    cfg.dataset.local_samples = 64;
    cfg.dataset.shard_size = 32;
    cfg.dataset.visits = episodes.to_string_lossy().into_owned();
    cfg.dataset.visit_fraction = 0.5;
    cfg.dataset.visit_every = 4;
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
