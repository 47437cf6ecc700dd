//! The renderer: geometry of the camera, what pixels show, determinism, the local view at the
//! frame's border, the rasteriser, and bad scene input (the views the networks see, against
//! the paper's resize and crop and in workspace bands: tests/views.rs).

mod common;

use clf::clf::Cube;
use clf::render::{
    ids, Appearance, Camera, CameraConfig, Framebuffer, Light, Material, Mesh, SceneRenderer,
    SceneState, SimConfig, View, ViewMode,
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
