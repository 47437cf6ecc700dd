//! The renderer: geometry of the camera, what pixels show, determinism, view equivalence,
//! and bad scene input.

mod common;

use clf::clf::Cube;
use clf::render::{
    global_bands, ids, workspace_rect, Appearance, Camera, CameraConfig, Framebuffer, GlobalFrame,
    GlobalViewSpec, Light, Material, Mesh, SceneRenderer, SceneState, SimConfig, View, ViewMode,
};
use clf::robot::{JointAngles, UrGeometry};
use clf::scene::{Lighting, SceneSpec, WorldConfig};
use clf::se3::Pose;
use nalgebra::{Point3, Rotation3, Translation3, Vector3};
use std::path::Path;

fn renderer() -> SceneRenderer {
    SceneRenderer::ur5_default().unwrap()
}

fn tool_down_at(x: f64, y: f64, z: f64, yaw: f64) -> Pose {
    Pose::from_parts(
        Translation3::new(x, y, z),
        Rotation3::from_axis_angle(&Vector3::z_axis(), yaw)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
    )
}

fn theta_for(r: &SceneRenderer, pose: &Pose) -> JointAngles {
    let ur = UrGeometry::from_chain(&r.model.chain).unwrap();
    ur.solve_tool(pose)
        .nearest(&JointAngles::from(clf::HOME_THETA))
        .expect("reachable")
}

fn id_at(rendered: &clf::render::Rendered, uv: [f64; 2]) -> u16 {
    rendered.ids[uv[1] as usize * rendered.ids_width + uv[0] as usize]
}

#[test]
fn camera_matches_the_paper_placement() {
    let cam = Camera::from_config(&CameraConfig::default());
    // Optical centre 1.6 m above the floor = 0.85 m above the 0.75 m table top, 1.7 m from
    // the base joint.
    let c = cam.camera_in_base.translation.vector;
    assert!((c - Vector3::new(1.7, 0.0, 0.85)).norm() < 1e-12);
    // Pitched 21° down, facing the robot.
    let forward = cam.camera_in_base.rotation.matrix().column(2).into_owned();
    assert!((forward.z + 21f64.to_radians().sin()).abs() < 1e-12 && forward.x < 0.0);
    // Base joint and table centre in the camera's vertical plane: they project to u = cx.
    let base = cam.project(&Point3::new(0.0, 0.0, 0.089159)).unwrap();
    let table_centre = cam.project(&Point3::new(0.25, 0.0, 0.0)).unwrap();
    assert!((base[0] - 640.0).abs() < 1e-9 && (table_centre[0] - 640.0).abs() < 1e-9);
    // A point on the optical axis projects to the principal point.
    let on_axis = cam.camera_in_base * Point3::new(0.0, 0.0, 2.0);
    let uv = cam.project(&on_axis).unwrap();
    assert!((uv[0] - 640.0).abs() < 1e-9 && (uv[1] - 384.0).abs() < 1e-9);
    // Vertical field of view 45°.
    assert!((cam.fy - 384.0 / 22.5f64.to_radians().tan()).abs() < 1e-9);
    // Behind the camera: no projection.
    assert!(cam.project(&Point3::new(3.0, 0.0, 0.85)).is_none());
}

#[test]
fn the_whole_workspace_and_the_arm_are_in_view() {
    let r = renderer();
    let w = &r.config.world;
    for x in w.workspace_x {
        for y in w.workspace_y {
            let uv = r.camera.project(&Point3::new(x, y, 0.0)).unwrap();
            assert!(
                r.camera.contains(uv),
                "workspace corner ({x}, {y}) at {uv:?}"
            );
        }
    }
    let f = r
        .model
        .chain
        .forward_kinematics(&JointAngles::from(clf::HOME_THETA));
    for x in f.joints_in_base.iter().chain([&f.tool_in_base]) {
        assert!(r.camera.contains(
            r.camera
                .project(&Point3::from(x.translation.vector))
                .unwrap()
        ));
    }
}

#[test]
fn crop_camera_is_crop_and_scale_of_the_projection() {
    let cam = Camera::from_config(&CameraConfig::default());
    let crop = cam.crop(600.0, 400.0, 130.0, 130.0, 224, 224);
    let p = Point3::new(0.4, 0.1, 0.2);
    let (a, b) = (cam.project(&p).unwrap(), crop.project(&p).unwrap());
    let s = 224.0 / 130.0;
    assert!((b[0] - (a[0] - 600.0) * s).abs() < 1e-9 && (b[1] - (a[1] - 400.0) * s).abs() < 1e-9);
}

#[test]
fn the_tool_point_is_inside_the_local_crop_and_on_the_gripper() {
    let r = renderer();
    let app = Appearance::preset(Lighting::Day);
    for (x, y, yaw) in [(0.45, 0.0, 0.3), (0.3, -0.35, 1.2), (0.6, 0.4, -0.7)] {
        let theta = theta_for(&r, &tool_down_at(x, y, 0.15, yaw));
        let state = SceneState {
            theta: &theta,
            cubes: &[],
            gripper_opening: 0.0,
            appearance: &app,
            distractors: &[],
        };
        let uv = r.tool_pixel(&theta).unwrap();
        let o = r.local_crop_origin(&theta).unwrap();
        let size = r.config.views.local_crop as f64;
        assert!(
            uv[0] >= o[0] as f64
                && uv[0] < o[0] as f64 + size
                && uv[1] >= o[1] as f64
                && uv[1] < o[1] as f64 + size
        );
        let raw = r.render(&state, View::Raw);
        let id = id_at(&raw, uv);
        assert!(
            r.is_gripper_id(id),
            "tool pixel {uv:?} shows id {id}, not the gripper"
        );
        // In the local view the tool point is the centre.
        let local = r.render(&state, View::Local);
        let c = local.ids_width as f64 / 2.0;
        assert!(r.is_gripper_id(id_at(&local, [c, c])));
    }
}

#[test]
fn a_visible_cube_shows_its_colour_and_the_arm_occludes_it_from_in_front() {
    let r = renderer();
    let app = Appearance::preset(Lighting::Day);
    let cube = Cube {
        position_xy: [0.3, 0.0],
        yaw: 0.2,
        edge: 0.05,
    };
    let centre = r.camera.project(&Point3::from(cube.centre())).unwrap();
    // Arm far to the side: the cube is visible and red.
    let aside = theta_for(&r, &tool_down_at(0.45, 0.45, 0.3, 0.0));
    let state = SceneState {
        theta: &aside,
        cubes: &[cube],
        gripper_opening: 0.07,
        appearance: &app,
        distractors: &[],
    };
    let raw = r.render(&state, View::Raw);
    assert_eq!(id_at(&raw, centre), ids::CUBE);
    let [red, green, blue] = raw.image.pixel(centre[0] as usize, centre[1] as usize);
    assert!(
        red as f64 > 2.0 * green as f64 && red as f64 > 2.0 * blue as f64,
        "{red} {green} {blue}"
    );
    // Gripper (closed, fingers across the view) on the line of sight between camera and cube.
    let cam = r.camera.camera_in_base.translation.vector;
    let c = Vector3::from(cube.centre());
    let t = (cam.x - 0.45) / (cam.x - c.x);
    let on_ray = cam + (c - cam) * t;
    let front = theta_for(
        &r,
        &tool_down_at(on_ray.x, on_ray.y, on_ray.z, std::f64::consts::FRAC_PI_2),
    );
    let state = SceneState {
        theta: &front,
        cubes: &[cube],
        gripper_opening: 0.0,
        appearance: &app,
        distractors: &[],
    };
    let raw = r.render(&state, View::Raw);
    let id = id_at(&raw, centre);
    assert!(
        r.is_robot_id(id),
        "cube centre shows id {id}, expected the arm in front"
    );
}

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ *b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// FNV-1a hashes of the raw, global and local views of the demo scene at a fixed θ, with the
/// night appearance randomised from `seed`.
fn state_hashes(seed: u64) -> [u64; 3] {
    let r = renderer();
    let spec = SceneSpec::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/configs/scenes/demo.toml"
    ))
    .unwrap();
    let cubes = spec.cubes();
    let theta = JointAngles::new(0.2, -1.4, 1.5, -1.7, -1.5, 0.3);
    let mut rng = common::rng(seed);
    let app = Appearance::randomized(Lighting::Night, &mut rng);
    let state = SceneState {
        theta: &theta,
        cubes: &cubes,
        gripper_opening: 0.05,
        appearance: &app,
        distractors: &[],
    };
    [View::Raw, View::Global, View::Local].map(|v| fnv1a(&r.render(&state, v).image.data))
}

#[test]
fn same_scene_theta_and_seed_give_byte_identical_images() {
    // Two renderers built independently, one of them on another thread, draw the same bytes;
    // the hashes differ between the three views, so a renderer that ignored its input would
    // fail here.
    let a = state_hashes(7);
    let b = std::thread::spawn(|| state_hashes(7)).join().unwrap();
    assert_eq!(a, b);
    assert!(a[0] != a[1] && a[1] != a[2] && a[0] != a[2], "{a:#x?}");
}

#[test]
fn another_appearance_seed_draws_another_image() {
    // Appearance::randomized draws from the rng: another seed, another image; the same seed
    // twice, the same image (the determinism datasets rely on).
    let global = |seed: u64| state_hashes(seed)[1];
    assert_eq!(global(7), global(7));
    assert_ne!(global(7), global(8));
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

#[test]
fn local_view_near_the_border_is_black_outside_the_frame() {
    let mut r = renderer();
    // Turn the camera 31° so the arm at home sits at the image's edge: part of the local
    // crop then lies outside the raw frame.
    r.camera = Camera::from_config(&CameraConfig {
        heading_deg: 211.0,
        ..Default::default()
    });
    let app = Appearance {
        noise_amplitude: 0.0,
        ..Appearance::preset(Lighting::Day)
    };
    let theta = JointAngles::from(clf::HOME_THETA);
    let uv = r.tool_pixel(&theta).unwrap();
    let size = r.config.views.local_crop as f64;
    assert!(
        uv[0] + size / 2.0 > 1280.0 || uv[0] < size / 2.0,
        "tool at {uv:?} is not near a border"
    );
    let state = SceneState {
        theta: &theta,
        cubes: &[],
        gripper_opening: 0.07,
        appearance: &app,
        distractors: &[],
    };
    for mode in [ViewMode::Direct, ViewMode::FromRaw] {
        r.config.views.mode = mode;
        let img = r.render(&state, View::Local).image;
        let corner = if uv[0] > 640.0 {
            img.pixel(img.width - 1, img.height / 2)
        } else {
            img.pixel(0, img.height / 2)
        };
        assert_eq!(corner, [0, 0, 0], "{mode:?}");
    }
}

#[test]
fn rasteriser_depth_test_is_order_independent_and_clips_the_near_plane() {
    let cam = Camera::from_config(&CameraConfig {
        width: 160,
        height: 96,
        ..Default::default()
    });
    let light = Light {
        towards_light: Vector3::z(),
        diffuse: 0.5,
        ambient: 0.5,
        tint: [1.0; 3],
    };
    let near = Mesh::cuboid([0.1, 0.1, 0.1]);
    let far = Mesh::cuboid([0.3, 0.3, 0.3]);
    let near_pose = Pose::translation(0.8, 0.0, 0.2);
    let far_pose = Pose::translation(0.2, 0.0, 0.1);
    let m = |id, albedo| Material {
        albedo,
        id,
        cull_back_faces: true,
    };
    let draw = |order: bool| {
        let mut fb = Framebuffer::new(160, 96, [0, 0, 0]);
        if order {
            fb.draw_mesh(&cam, &near, &near_pose, &m(1, [1.0, 0.0, 0.0]), &light);
            fb.draw_mesh(&cam, &far, &far_pose, &m(2, [0.0, 1.0, 0.0]), &light);
        } else {
            fb.draw_mesh(&cam, &far, &far_pose, &m(2, [0.0, 1.0, 0.0]), &light);
            fb.draw_mesh(&cam, &near, &near_pose, &m(1, [1.0, 0.0, 0.0]), &light);
        }
        fb
    };
    let (a, b) = (draw(true), draw(false));
    assert_eq!(a.color, b.color);
    assert_eq!(a.ids, b.ids);
    assert!(a.ids.contains(&1) && a.ids.contains(&2));
    // A big box around the camera: its inner faces are back faces (culled); drawn without
    // culling it crosses the near plane and must fill the image without panicking.
    let around = Mesh::cuboid([1.0, 1.0, 1.0]);
    let mut fb = Framebuffer::new(160, 96, [0, 0, 0]);
    let pose = Pose::from_parts(cam.camera_in_base.translation, Rotation3::identity());
    fb.draw_mesh(
        &cam,
        &around,
        &pose,
        &Material {
            albedo: [1.0; 3],
            id: 3,
            cull_back_faces: false,
        },
        &light,
    );
    assert!(fb.ids.iter().all(|&i| i == 3));
}

#[test]
fn a_box_covers_its_projected_area() {
    // A 0.2 m square facing the camera at 1 m covers (0.2 fx)² pixels.
    let cfg = CameraConfig {
        position: [0.0, 0.0, 0.0],
        heading_deg: 0.0,
        pitch_deg: 0.0,
        ..Default::default()
    };
    let cam = Camera::from_config(&cfg);
    let light = Light {
        towards_light: -Vector3::x(),
        diffuse: 0.0,
        ambient: 1.0,
        tint: [1.0; 3],
    };
    let mut fb = Framebuffer::new(cam.width, cam.height, [0, 0, 0]);
    let sq = Mesh::cuboid([0.001, 0.2, 0.2]);
    fb.draw_mesh(
        &cam,
        &sq,
        &Pose::translation(1.0, 0.0, 0.0),
        &Material {
            albedo: [1.0; 3],
            id: 1,
            cull_back_faces: true,
        },
        &light,
    );
    let covered = fb.ids.iter().filter(|&&i| i == 1).count() as f64;
    let expected = (0.2 * cam.fx / 0.9995).powi(2);
    assert!(
        (covered / expected - 1.0).abs() < 0.02,
        "{covered} vs {expected}"
    );
}

#[test]
fn random_scenes_follow_the_paper() {
    let world = WorldConfig::default();
    let mut rng = common::rng(30);
    let mut counts = [0usize; 4];
    for _ in 0..3000 {
        let cubes = world.sample_cubes(&mut rng);
        counts[cubes.len()] += 1;
        for (i, c) in cubes.iter().enumerate() {
            assert!(
                (0.25..=0.65).contains(&c.position_xy[0])
                    && (-0.5..=0.5).contains(&c.position_xy[1])
            );
            for d in &cubes[..i] {
                assert!(!clf::scene::cubes_overlap(c, d));
            }
        }
    }
    assert_eq!(counts[0], 0);
    // P(n | n ≥ 1) for n ~ Binomial(3, 0.7): 0.063, 0.430, 0.508.
    let total = 3000.0 * (1.0 - 0.027);
    for (n, p) in [(1, 0.189), (2, 0.441), (3, 0.343)] {
        let expected = 3000.0 * p / (1.0 - 0.027);
        let _ = total;
        assert!(
            (counts[n] as f64 - expected).abs() < 4.0 * expected.sqrt(),
            "{counts:?}"
        );
    }
}

#[test]
fn bad_scenes_are_rejected_with_the_field_named() {
    let world = WorldConfig::default();
    let check = |text: &str| {
        let spec = SceneSpec::from_toml_str(text, Path::new("bad.toml"))?;
        world.check_scene(&spec, "bad.toml")
    };
    let e = check("[[cubes]]\nposition = [1.2, 0.0]\n")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("bad.toml") && e.contains("cubes[0].position") && e.contains("off the table"),
        "{e}"
    );
    let e = check(
        "[[cubes]]\nposition = [0.4, 0.0]\n[[cubes]]\nposition = [0.42, 0.03]\nyaw_deg = 45\n",
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("cubes[1].position") && e.contains("overlaps cube 0"),
        "{e}"
    );
    assert!(check("[[cubes]]\nposition = [0.4, 0.0]\n[[cubes]]\nposition = [0.46, 0.0]\n").is_ok());
    let e = check("[[cubes]]\nposition = [0.4, 0.0]\ncolour = 1\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown field `colour`"), "{e}");
    let e = check("[[cubes]]\nposition = [0.4, nan]\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("cubes[0].position[1]"), "{e}");
    let e = check("cube_color = [1.5, 0, 0]\n[[cubes]]\nposition = [0.4, 0.0]\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("cube_color[0]"), "{e}");
}

#[test]
fn the_default_workspace_is_reachable_and_an_unreachable_one_is_refused() {
    let model = common::ur5();
    let ur = UrGeometry::from_chain(&model.chain).unwrap();
    WorldConfig::default().validate(&ur, "default").unwrap();
    let far = WorldConfig {
        workspace_x: [0.25, 0.93],
        ..Default::default()
    };
    let e = far.validate(&ur, "far.toml").unwrap_err().to_string();
    assert!(e.contains("not reachable"), "{e}");
    let e = SceneRenderer::new(
        model,
        SimConfig {
            world: far,
            ..Default::default()
        },
    )
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("not reachable"), "{e}");
}
