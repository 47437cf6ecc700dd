//! The CPU recipe's pose draws, each absent from the paper's configs: close pairs, poses
//! between two cubes, around a distractor, low and beyond a cube, near a grasp frame; and a
//! bad recipe refused before anything is written.

mod common;

use std::path::Path;

use clf::clf::{grasp_goals, ClfParams, Cube};
use clf::dataset::{
    between_centre, distractor_centre, draw_far_pose, draw_pose, draw_tool_pose, generate,
    scenario, scene_distractors, stream_rng, DatasetConfig,
};
use clf::render::ViewKind;
use clf::robot::UrGeometry;
use common::dataset::{opts, tiny};
use rand::Rng;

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
fn hard_negative_colours_are_drawn_only_when_asked_and_refused_without_distractors() {
    let cpu = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/cpu.toml");
    let mut cfg = DatasetConfig::from_file(cpu).unwrap();
    assert!(!serde_json::to_string(&cfg).unwrap().contains("hue_gap"));
    cfg.dataset.max_distractors = 2;
    let colours = |cfg: &DatasetConfig| -> Vec<[f32; 3]> {
        (0..40)
            .flat_map(|s| {
                let sc = scenario(cfg, ViewKind::Global, s);
                scene_distractors(cfg, ViewKind::Global, sc.index, &sc.cubes)
            })
            .map(|d| d.albedo)
            .collect()
    };
    let plain = colours(&cfg);
    assert!(plain
        .iter()
        .all(|c| clf::scene::DISTRACTOR_COLOURS.contains(c)));
    cfg.dataset.distractor_hue_gap_deg = 30.0;
    assert!(serde_json::to_string(&cfg).unwrap().contains("hue_gap"));
    let hard = colours(&cfg);
    // The same scenes, the same count of distractors; about half of them off the palette.
    assert_eq!(hard.len(), plain.len());
    let off = hard
        .iter()
        .filter(|c| !clf::scene::DISTRACTOR_COLOURS.contains(c))
        .count();
    assert!(
        off * 4 >= hard.len() && off * 4 <= 3 * hard.len(),
        "{off} of {}",
        hard.len()
    );
    let e = cpu_config_error("distractor_hue_gap_deg = 200");
    assert!(
        e.contains("distractor_hue_gap_deg") && e.contains("[0, 150]"),
        "{e}"
    );
    let e = cpu_config_error("distractor_hue_gap_deg = 30");
    assert!(e.contains("max_distractors is 0"), "{e}");
    // The band beyond the gap: within 180° with it, and only with a gap.
    cfg.dataset.distractor_hue_band_deg = 45.0;
    let banded = colours(&cfg);
    assert_eq!(banded.len(), hard.len());
    assert_ne!(banded, hard);
    let e = cpu_config_error(
        "max_distractors = 2\ndistractor_hue_gap_deg = 150\ndistractor_hue_band_deg = 40",
    );
    assert!(
        e.contains("distractor_hue_band_deg") && e.contains("[0, 30]"),
        "{e}"
    );
    let e = cpu_config_error("max_distractors = 2\ndistractor_hue_band_deg = 40");
    assert!(e.contains("distractor_hue_gap_deg is 0"), "{e}");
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
fn goal_poses_are_absent_from_the_paper_configs_and_bad_values_are_named() {
    let cfg =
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
    // Bad values are refused by name.
    let e = cpu_config_error_after("[local]", "goal_fraction = 2.0");
    assert!(e.contains("local.goal_fraction"), "{e}");
    let e = cpu_config_error_after("[local]", "goal_sigma = 0.0");
    assert!(e.contains("local.goal_sigma"), "{e}");
}

#[test]
fn goal_poses_lie_near_a_grasp_frame() {
    use std::f64::consts::FRAC_PI_2;
    let mut cfg =
        DatasetConfig::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/cpu.toml")).unwrap();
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
