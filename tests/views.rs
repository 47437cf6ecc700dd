//! The views the networks see: the direct views against the paper's resize and crop of the raw
//! frame, the global view in workspace bands (every cube whole, twice the columns), a global
//! view at its own size, and the workspace rectangle a view spec is bound to.

use clf::clf::Cube;
use clf::render::{
    global_bands, ids, workspace_rect, Appearance, Camera, GlobalFrame, GlobalViewSpec,
    SceneRenderer, SceneState, SimConfig, View, ViewMode,
};
use clf::robot::JointAngles;
use clf::scene::{Lighting, SceneSpec};
use nalgebra::Point3;
use std::path::Path;

fn renderer() -> SceneRenderer {
    SceneRenderer::ur5_default().unwrap()
}

#[test]
fn direct_views_match_the_papers_resize_and_crop() {
    let mut direct = renderer();
    direct.config.views.mode = ViewMode::Direct;
    let mut from_raw = renderer();
    from_raw.config.views.mode = ViewMode::FromRaw;
    let spec = SceneSpec::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/configs/scenes/demo.toml"
    ))
    .unwrap();
    let cubes = spec.cubes();
    let app = Appearance {
        noise_amplitude: 0.0,
        ..Appearance::preset(Lighting::Day)
    };
    for theta in [
        JointAngles::from(clf::HOME_THETA),
        JointAngles::new(0.4, -1.2, 1.7, -2.0, -1.6, 0.5),
    ] {
        let state = SceneState {
            theta: &theta,
            cubes: &cubes,
            gripper_opening: 0.07,
            appearance: &app,
            distractors: &[],
        };
        for view in [View::Global, View::Local] {
            let a = direct.render(&state, view).image;
            let b = from_raw.render(&state, view).image;
            let d = a.mean_abs_diff(&b);
            assert!(
                d < 4.0,
                "{view:?}: mean |direct − from raw| = {d:.2} of 255"
            );
        }
    }
}

fn workspace_bands(r: &mut SceneRenderer, bands: usize) {
    r.config.views.global = GlobalFrame::Workspace;
    r.config.views.global_bands = bands;
}

#[test]
fn the_workspace_view_in_bands_matches_from_raw_and_holds_every_cube_whole() {
    let (mut direct, mut from_raw) = (renderer(), renderer());
    for r in [&mut direct, &mut from_raw] {
        r.config.views.size = 128;
        workspace_bands(r, 2);
    }
    from_raw.config.views.mode = ViewMode::FromRaw;
    let w = direct.config.world.clone();
    // Cubes at the workspace's corners and on the seam between the bands, turned 45°.
    let (xm, ym) = (0.5 * (w.workspace_x[0] + w.workspace_x[1]), 0.0);
    let mut spots = vec![[xm, ym]];
    for x in w.workspace_x {
        for y in w.workspace_y {
            spots.push([x, y]);
        }
    }
    let bands = direct.global_bands();
    assert_eq!(bands.len(), 2);
    assert_eq!((bands[0].rows, bands[1].rows), ([0, 64], [64, 128]));
    assert!(
        bands[0].rect[0] + bands[0].rect[2] > bands[1].rect[0],
        "{bands:?}: no overlap"
    );
    for [x, y] in &spots {
        let cube = Cube {
            position_xy: [*x, *y],
            yaw: std::f64::consts::FRAC_PI_4,
            edge: w.cube_edge,
        };
        let h = 0.5 * cube.edge * std::f64::consts::SQRT_2;
        let whole = bands.iter().any(|b| {
            let [u0, v0, bw, bh] = b.rect.map(|v| v as f64);
            [-h, h].iter().all(|dx| {
                [-h, h].iter().all(|dy| {
                    [0.0, cube.edge].iter().all(|z| {
                        let p = Point3::new(x + dx, y + dy, *z);
                        let uv = direct.camera.project(&p).unwrap();
                        (u0..u0 + bw).contains(&uv[0]) && (v0..v0 + bh).contains(&uv[1])
                    })
                })
            })
        });
        assert!(
            whole,
            "a cube at ({x}, {y}) is whole in no band of {bands:?}"
        );
    }
    let app = Appearance {
        noise_amplitude: 0.0,
        ..Appearance::preset(Lighting::Day)
    };
    let theta = JointAngles::from(clf::HOME_THETA);
    let cubes: Vec<Cube> = spots[1..]
        .iter()
        .map(|p| Cube {
            position_xy: *p,
            yaw: 0.3,
            edge: w.cube_edge,
        })
        .collect();
    let state = SceneState {
        theta: &theta,
        cubes: &cubes,
        gripper_opening: 0.07,
        appearance: &app,
        distractors: &[],
    };
    let a = direct.render(&state, View::Global);
    let b = from_raw.render(&state, View::Global).image;
    assert_eq!((a.image.width, a.image.height), (128, 128));
    let d = a.image.mean_abs_diff(&b);
    assert!(d < 4.0, "mean |direct − from raw| = {d:.2} of 255");
    assert_eq!(a.ids.len(), a.ids_width * 2 * 128);
}

#[test]
fn a_global_size_renders_the_global_view_at_its_own_size_and_the_local_view_at_size() {
    // One renderer with views.size = 64 and global_size = 96 against two with one size each:
    // the same pixels, view by view.
    let with = |size: usize, global_size: Option<usize>| {
        let mut r = renderer();
        r.config.views.size = size;
        r.config.views.global_size = global_size;
        workspace_bands(&mut r, 2);
        r
    };
    let (both, at64, at96) = (with(64, Some(96)), with(64, None), with(96, None));
    let theta = JointAngles::from(clf::HOME_THETA);
    let cubes = [Cube {
        position_xy: [0.5, 0.1],
        yaw: 0.4,
        edge: both.config.world.cube_edge,
    }];
    let app = Appearance::preset(Lighting::Night);
    let state = SceneState {
        theta: &theta,
        cubes: &cubes,
        gripper_opening: 0.07,
        appearance: &app,
        distractors: &[],
    };
    let g = both.render(&state, View::Global).image;
    assert_eq!((g.width, g.height), (96, 96));
    assert_eq!(g.data, at96.render(&state, View::Global).image.data);
    let l = both.render(&state, View::Local).image;
    assert_eq!((l.width, l.height), (64, 64));
    assert_eq!(l.data, at64.render(&state, View::Local).image.data);
    assert_eq!(both.global_bands(), at96.global_bands());
    // Serialised only when given; a zero size is refused by field.
    let v = serde_json::to_value(&both.config.views).unwrap();
    assert_eq!(v["global_size"], 96);
    let mut c = SimConfig::default();
    c.views.global_size = Some(0);
    let e = SceneRenderer::new(both.model.clone(), c)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("global_size"), "{e}");
}

#[test]
fn two_workspace_bands_give_a_cube_twice_the_columns_of_the_papers_global_view() {
    let mut paper = renderer();
    paper.config.views.size = 128;
    let mut bands = renderer();
    bands.config.views.size = 128;
    workspace_bands(&mut bands, 2);
    let app = Appearance {
        noise_amplitude: 0.0,
        ..Appearance::preset(Lighting::Day)
    };
    let theta = JointAngles::from(clf::HOME_THETA);
    for (x, y) in [(0.3, -0.4), (0.45, 0.2), (0.6, 0.45)] {
        let cubes = [Cube {
            position_xy: [x, y],
            yaw: 0.0,
            edge: 0.05,
        }];
        let state = SceneState {
            theta: &theta,
            cubes: &cubes,
            gripper_opening: 0.07,
            appearance: &app,
            distractors: &[],
        };
        // Columns of the view (at the supersampled resolution) that show the cube.
        let columns = |r: &SceneRenderer| {
            let v = r.render(&state, View::Global);
            let mut cols: Vec<usize> = v
                .ids
                .iter()
                .enumerate()
                .filter(|(_, &id)| id == ids::CUBE)
                .map(|(i, _)| i % v.ids_width)
                .collect();
            cols.sort_unstable();
            cols.dedup();
            cols.len()
        };
        let (a, b) = (columns(&paper), columns(&bands));
        assert!(
            a > 0 && b >= 2 * a,
            "cube at ({x}, {y}): {a} columns in the paper's view, {b} in the bands"
        );
    }
}

#[test]
fn the_workspace_rectangle_holds_the_projected_workspace_and_a_spec_is_bound_to_it() {
    let r = renderer();
    let w = &r.config.world;
    let [u0, v0, rw, rh] = workspace_rect(&r.camera, w, 0.05).map(|v| v as f64);
    for x in w.workspace_x {
        for y in w.workspace_y {
            for z in [0.0, w.cube_edge] {
                let uv = r.camera.project(&Point3::new(x, y, z)).unwrap();
                assert!(
                    uv[0] > u0 && uv[0] < u0 + rw && uv[1] > v0 && uv[1] < v0 + rh,
                    "({x}, {y}, {z}) at {uv:?} outside {:?}",
                    [u0, v0, rw, rh]
                );
            }
        }
    }
    assert!(rw < 0.75 * 1280.0 && rh < 0.5 * 768.0, "{rw} x {rh}");
    // The paper's view has no spec; a workspace one carries the box it frames.
    let mut sim = SimConfig::default();
    assert_eq!(GlobalViewSpec::of(&sim.views, &sim.world), None);
    sim.views.global = GlobalFrame::Workspace;
    sim.views.global_bands = 2;
    let spec = GlobalViewSpec::of(&sim.views, &sim.world).unwrap();
    let mut other = SimConfig::default();
    spec.apply(&mut other, Path::new("g.safetensors")).unwrap();
    assert_eq!(other.views, sim.views);
    assert_eq!(
        global_bands(
            &Camera::from_config(&other.camera),
            &other.world,
            &other.views
        ),
        global_bands(&r.camera, w, &sim.views)
    );
    other.world.workspace_y = [-0.4, 0.4];
    let e = spec
        .apply(&mut other, Path::new("g.safetensors"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("g.safetensors") && e.contains("global_view.workspace"),
        "{e}"
    );
    // The paper's view serialises as before the framing existed (dataset config hashes of
    // earlier datasets still match); a workspace view names its framing.
    let paper = serde_json::to_value(SimConfig::default().views).unwrap();
    for k in ["global", "global_margin", "global_bands", "global_size"] {
        assert!(paper.get(k).is_none(), "{k} in {paper}");
    }
    let banded = serde_json::to_value(&sim.views).unwrap();
    assert_eq!(banded["global"], "workspace");
    assert_eq!(banded["global_bands"], 2);
    // Bad framing input is refused by field.
    for (bands, margin) in [(0, 0.05), (129, 0.05), (2, -0.1), (2, f64::NAN)] {
        let mut c = SimConfig::default();
        c.views.size = 128;
        c.views.global_bands = bands;
        c.views.global_margin = margin;
        let e = SceneRenderer::new(r.model.clone(), c)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("global_bands/global_margin"), "{e}");
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sim.toml");
    std::fs::write(&path, "[views]\nglobal = \"table\"\n").unwrap();
    let e = SimConfig::from_file(&path).unwrap_err().to_string();
    assert!(e.contains("sim.toml") && e.contains("global"), "{e}");
}
