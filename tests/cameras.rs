//! The camera side of the hardware path: ffmpeg file and HTTP MJPEG sources, the camera
//! calibration (a known pose recovered from synthetic pairs and from rendered images, the
//! file formats, `clf calibrate`), and lens distortion undone before the network's views.

mod common;

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use clf::hw::calib::{fit_extrinsics, Calibration, Correspondence};
use clf::hw::camera::FfmpegSource;
use clf::hw::{Frame, FrameSource};
use clf::render::{Appearance, Camera, CameraConfig, SceneRenderer, SimConfig};
use clf::robot::{JointAngles, RobotModel};
use clf::scene::{Lighting, WorldConfig};
use clf::servo::Network;
use nalgebra::{Point3, Rotation3, Translation3, Vector3};
use rand::Rng;

// ---- cameras ----

fn solid_video(path: &Path, rgb: &str, frames: usize) {
    let st = Command::new("ffmpeg")
        .args(["-hide_banner", "-loglevel", "error", "-y", "-f", "lavfi"])
        .args(["-i", &format!("color=c={rgb}:size=320x192:rate=25")])
        .args([
            "-frames:v",
            &frames.to_string(),
            "-c:v",
            "mjpeg",
            "-q:v",
            "2",
        ])
        .arg(path)
        .status()
        .unwrap();
    assert!(st.success());
}

fn mean_rgb(f: &Frame) -> [f64; 3] {
    let n = (f.image.width * f.image.height) as f64;
    let mut s = [0.0; 3];
    for px in f.image.data.chunks(3) {
        for k in 0..3 {
            s[k] += px[k] as f64;
        }
    }
    s.map(|v| v / n)
}

#[test]
fn a_video_file_is_read_frame_by_frame_at_the_calibrated_size() {
    let _one_at_a_time = common::real_time();
    common::ffmpeg_available();
    let dir = tempfile::tempdir().unwrap();
    let video = dir.path().join("blue.avi");
    solid_video(&video, "0x3366cc", 12);
    let mut src = FfmpegSource::open(video.to_str().unwrap(), 160, 96).unwrap();
    let mut frames = Vec::new();
    while let Some(f) = src.next_frame().unwrap() {
        frames.push(f);
    }
    assert!(frames.len() >= 6, "{} frames", frames.len());
    for f in &frames {
        assert_eq!((f.image.width, f.image.height), (160, 96));
        let m = mean_rgb(f);
        for (got, want) in m.iter().zip([0x33, 0x66, 0xcc]) {
            assert!((got - want as f64).abs() < 6.0, "{m:?}");
        }
    }
    assert!(frames.windows(2).all(|w| w[1].index > w[0].index));
    // A missing file names itself.
    let err = FfmpegSource::open("/no/such/video.mp4", 160, 96)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("/no/such/video.mp4"), "{err}");
}

/// Serves a video over HTTP MJPEG (multipart JPEG) with ffmpeg's own HTTP server.
fn serve_mjpeg(video: &Path, url: &str) -> Child {
    Command::new("ffmpeg")
        .args([
            "-hide_banner",
            "-loglevel",
            "error",
            "-re",
            "-stream_loop",
            "-1",
            "-i",
        ])
        .arg(video)
        .args([
            "-c:v", "mjpeg", "-q:v", "3", "-f", "mpjpeg", "-listen", "1", url,
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

#[test]
fn an_http_mjpeg_stream_served_by_ffmpeg_is_read_back() {
    let _one_at_a_time = common::real_time();
    common::ffmpeg_available();
    let dir = tempfile::tempdir().unwrap();
    let video = dir.path().join("green.avi");
    solid_video(&video, "0x22aa44", 25);
    let port = 18000 + (std::process::id() % 2000) as u16;
    let url = format!("http://127.0.0.1:{port}/cam.mjpg");
    let mut server = serve_mjpeg(&video, &url);
    // The server needs a moment to listen; retry opening.
    let mut got = None;
    for _ in 0..50 {
        std::thread::sleep(Duration::from_millis(100));
        let Ok(mut src) = FfmpegSource::open(&url, 320, 192) else {
            continue;
        };
        src.set_timeout(Duration::from_secs(3));
        let frames: Vec<Frame> = (0..5)
            .filter_map(|_| src.next_frame().ok().flatten())
            .collect();
        if frames.len() == 5 {
            got = Some(frames);
            break;
        }
    }
    server.kill().ok();
    server.wait().ok();
    let frames = got.expect("no frames from the MJPEG stream");
    for f in &frames {
        let m = mean_rgb(f);
        for (g, w) in m.iter().zip([0x22, 0xaa, 0x44]) {
            assert!((g - w as f64).abs() < 8.0, "{m:?}");
        }
    }
    // Newest-frame semantics: indices strictly increase.
    assert!(frames.windows(2).all(|w| w[1].index > w[0].index));
}

// ---- calibration ----

fn true_camera() -> Calibration {
    let mut cam = Camera::from_config(&CameraConfig::default());
    // Move the camera 4 cm and turn it 2° away from where the config says it is.
    let delta = clf::se3::Pose::from_parts(
        Translation3::new(0.03, -0.02, 0.02),
        Rotation3::from_euler_angles(0.02, -0.03, 0.01),
    );
    cam.camera_in_base *= delta;
    let mut c = Calibration::pinhole(cam);
    c.dist = [-0.08, 0.02, 0.001, -0.0005, 0.0];
    c
}

fn pairs(truth: &Calibration, n: usize, noise_px: f64, seed: u64) -> Vec<Correspondence> {
    let model = RobotModel::ur5();
    let mut rng = common::rng(seed);
    (0..n)
        .map(|_| {
            let theta = clf::servo::random_start(&model, &mut rng).unwrap();
            let p = model.chain.tool_in_base(&theta).translation.vector;
            let uv = truth.project(&Point3::from(p)).unwrap();
            let g = |rng: &mut rand_chacha::ChaCha8Rng| {
                // Box–Muller.
                let (a, b): (f64, f64) = (rng.random(), rng.random());
                (-2.0 * (1.0 - a).ln()).sqrt() * (std::f64::consts::TAU * b).cos()
            };
            Correspondence {
                point_in_base: p.into(),
                pixel: [
                    uv[0] + noise_px * g(&mut rng),
                    uv[1] + noise_px * g(&mut rng),
                ],
            }
        })
        .collect()
}

#[test]
fn calibration_recovers_a_known_camera_pose() {
    let _one_at_a_time = common::real_time();
    let truth = true_camera();
    let mut intrinsics = truth.clone();
    intrinsics.camera = Camera::from_config(&CameraConfig::default()); // nominal pose: ignored
    intrinsics.dist = truth.dist;
    // Exact pixels: the pose to micrometres.
    let fit = fit_extrinsics(&intrinsics, &pairs(&truth, 20, 0.0, 1)).unwrap();
    let d = truth
        .camera
        .camera_in_base
        .inv_mul(&fit.calibration.camera.camera_in_base);
    assert!(d.translation.vector.norm() < 1e-6, "{:?}", d.translation);
    assert!(clf::se3::rotation_angle(&d.rotation) < 1e-6);
    assert!(fit.rms_px < 1e-6);
    // Half-pixel noise on 40 pairs: within a few mm and 0.2°; RMS ≈ the noise.
    let fit = fit_extrinsics(&intrinsics, &pairs(&truth, 40, 0.5, 2)).unwrap();
    let d = truth
        .camera
        .camera_in_base
        .inv_mul(&fit.calibration.camera.camera_in_base);
    assert!(d.translation.vector.norm() < 0.005, "{:?}", d.translation);
    assert!(clf::se3::rotation_angle(&d.rotation).to_degrees() < 0.2);
    assert!(fit.rms_px > 0.4 && fit.rms_px < 0.9, "{}", fit.rms_px);
    // The tool point lands where the true camera sees it.
    let p = Point3::new(0.45, 0.1, 0.05);
    let (a, b) = (
        truth.project(&p).unwrap(),
        fit.calibration.project(&p).unwrap(),
    );
    assert!((a[0] - b[0]).hypot(a[1] - b[1]) < 1.0);
    // Too few pairs are refused.
    assert!(fit_extrinsics(&intrinsics, &pairs(&truth, 5, 0.0, 3)).is_err());
}

#[test]
fn calibration_files_round_trip_and_bad_ones_name_the_field() {
    let _one_at_a_time = common::real_time();
    let dir = tempfile::tempdir().unwrap();
    let truth = true_camera();
    let path = dir.path().join("calib.toml");
    truth.save(&path, Some(0.5), Some(40)).unwrap();
    let back = Calibration::from_file(&path).unwrap();
    let d = truth
        .camera
        .camera_in_base
        .inv_mul(&back.camera.camera_in_base);
    assert!(d.translation.vector.norm() < 1e-12 && clf::se3::rotation_angle(&d.rotation) < 1e-9);
    assert_eq!(back.dist, truth.dist);
    // The shipped simulated calibration is the simulator's camera.
    let shipped =
        Calibration::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/calib.toml")).unwrap();
    let sim = Camera::from_config(&CameraConfig::default());
    let d = sim.camera_in_base.inv_mul(&shipped.camera.camera_in_base);
    assert!(
        d.translation.vector.norm() < 1e-6 && clf::se3::rotation_angle(&d.rotation) < 1e-6,
        "{d:?}"
    );
    assert!((shipped.camera.fx - sim.fx).abs() < 1e-3);

    let good = std::fs::read_to_string(&path).unwrap();
    for (from, to, field) in [
        ("camera_matrix = [[", "camera_matrix = [[-", "camera_matrix"),
        (
            "dist_coeffs = [",
            "dist_coeffs = [1.0, 2.0, 3.0, 4.0, 5.0, ",
            "dist_coeffs",
        ),
        ("image_size = [", "image_size = [4, ", "image_size"),
    ] {
        let bad = good.replacen(from, to, 1);
        assert_ne!(bad, good);
        std::fs::write(&path, &bad).unwrap();
        let err = Calibration::from_file(&path).unwrap_err().to_string();
        assert!(err.contains(field) && err.contains("calib.toml"), "{err}");
    }
    std::fs::write(&path, "image_size = [1280, 768]\n").unwrap();
    let err = Calibration::from_file(&path).unwrap_err().to_string();
    assert!(err.contains("calib.toml"), "{err}");
}

#[test]
fn opencv_and_ros_yaml_intrinsics_are_read() {
    let _one_at_a_time = common::real_time();
    let dir = tempfile::tempdir().unwrap();
    let opencv = dir.path().join("opencv.yaml");
    std::fs::write(
        &opencv,
        "%YAML:1.0\n---\ncalibration_time: \"Sun Dec 13\"\nimage_width: 1280\nimage_height: 768\n\
         camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 9.2e+02, 0., 6.4e+02, 0.,\n       9.3e+02, 3.84e+02, 0., 0., 1. ]\n\
         distortion_coefficients: !!opencv-matrix\n   rows: 5\n   cols: 1\n   dt: d\n   data: [ -1.0e-01, 2.0e-02, 1.0e-03, -5.0e-04, 0. ]\n\
         avg_reprojection_error: 0.31\n",
    )
    .unwrap();
    let c = Calibration::intrinsics_from_file(&opencv).unwrap();
    assert_eq!((c.camera.width, c.camera.height), (1280, 768));
    assert_eq!(
        (c.camera.fx, c.camera.fy, c.camera.cx, c.camera.cy),
        (920.0, 930.0, 640.0, 384.0)
    );
    assert_eq!(c.dist, [-0.1, 0.02, 0.001, -0.0005, 0.0]);
    // Without rvec/tvec it cannot drive the servo: the error says what to do.
    let err = Calibration::from_file(&opencv).unwrap_err().to_string();
    assert!(
        err.contains("opencv.yaml") && err.contains("clf calibrate"),
        "{err}"
    );

    let ros = dir.path().join("camera_info.yml");
    std::fs::write(
        &ros,
        "image_width: 640\nimage_height: 480\ncamera_name: webcam\ncamera_matrix:\n  rows: 3\n  cols: 3\n\
         \x20 data: [500.0, 0.0, 320.0, 0.0, 501.0, 240.0, 0.0, 0.0, 1.0]\ndistortion_model: plumb_bob\n\
         distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0.1, -0.2, 0.0, 0.0, 0.05]\n\
         rvec: [0.1, 0.2, 0.3]\ntvec: [0.0, 0.1, 1.5]\n",
    )
    .unwrap();
    let c = Calibration::from_file(&ros).unwrap();
    assert_eq!((c.camera.fx, c.camera.fy), (500.0, 501.0));
    assert_eq!(c.dist, [0.1, -0.2, 0.0, 0.0, 0.05]);
    let base_to_camera = c.camera.camera_in_base.inverse();
    assert!((base_to_camera.translation.vector - Vector3::new(0.0, 0.1, 1.5)).norm() < 1e-12);
    // Bad data is named.
    std::fs::write(
        &ros,
        std::fs::read_to_string(&ros).unwrap().replace("501.0", "x"),
    )
    .unwrap();
    let err = Calibration::from_file(&ros).unwrap_err().to_string();
    assert!(
        err.contains("camera_matrix") && err.contains("'x'"),
        "{err}"
    );
    // A rational model is refused rather than silently truncated.
    let eight = dir.path().join("eight.yaml");
    std::fs::write(
        &eight,
        "image_width: 640\nimage_height: 480\nK: [500.0, 0.0, 320.0, 0.0, 500.0, 240.0, 0.0, 0.0, 1.0]\n\
         D: [0.1, 0.0, 0.0, 0.0, 0.0, 0.3, 0.0, 0.0]\n",
    )
    .unwrap();
    let err = Calibration::intrinsics_from_file(&eight)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("dist_coeffs") && err.contains("rational"),
        "{err}"
    );
}

#[test]
fn clf_calibrate_fits_pairs_from_a_csv_file() {
    let _one_at_a_time = common::real_time();
    let dir = tempfile::tempdir().unwrap();
    let truth = true_camera();
    let model = RobotModel::ur5();
    let mut rng = common::rng(9);
    let mut csv = String::from("# theta1..theta6 (rad), u, v (px)\n");
    for _ in 0..15 {
        let theta = clf::servo::random_start(&model, &mut rng).unwrap();
        let p = model.chain.tool_in_base(&theta).translation.vector;
        let uv = truth.project(&Point3::from(p)).unwrap();
        let t: Vec<String> = theta.iter().map(|v| format!("{v:.12}")).collect();
        csv.push_str(&format!("{},{:.6},{:.6}\n", t.join(","), uv[0], uv[1]));
    }
    let pairs = dir.path().join("pairs.csv");
    std::fs::write(&pairs, &csv).unwrap();
    let intr = dir.path().join("intrinsics.toml");
    let mut nominal = truth.clone();
    nominal.camera = Camera::from_config(&CameraConfig::default());
    nominal.save(&intr, None, None).unwrap();
    let out = dir.path().join("calib.toml");
    let clf = |args: &[&std::ffi::OsStr]| {
        Command::new(env!("CARGO_BIN_EXE_clf"))
            .args(args)
            .output()
            .unwrap()
    };
    let o = clf(&[
        "calibrate".as_ref(),
        "--pairs".as_ref(),
        pairs.as_os_str(),
        "--intrinsics".as_ref(),
        intr.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["rms_px"].as_f64().unwrap() < 1e-3, "{v}");
    let fitted = Calibration::from_file(&out).unwrap();
    let d = truth
        .camera
        .camera_in_base
        .inv_mul(&fitted.camera.camera_in_base);
    assert!(d.translation.vector.norm() < 1e-4);
    // A malformed line is named.
    std::fs::write(&pairs, format!("{csv}1,2,3\n")).unwrap();
    let o = clf(&[
        "calibrate".as_ref(),
        "--pairs".as_ref(),
        pairs.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("pairs.csv: line 17"), "{err}");
}

#[test]
fn lens_distortion_is_undone_before_the_network_views() {
    let _one_at_a_time = common::real_time();
    use clf::net::ModelConfig;
    use clf::render::{RgbImage, SceneState, View};
    use clf::servo::NetworkPolicy;
    let model = RobotModel::ur5();
    let calibration = Calibration::pinhole(Camera::from_config(&CameraConfig::default()));
    // A pose with the tool far from the image centre, where the lens bends most.
    let mut rng = common::rng(4);
    let cam = calibration.camera;
    let off_centre = |t: &JointAngles| {
        let p = model.chain.tool_in_base(t).translation.vector;
        let uv = cam.project(&Point3::from(p)).unwrap();
        (uv[0] - cam.cx).hypot(uv[1] - cam.cy)
    };
    let theta = (0..40)
        .map(|_| clf::servo::random_start(&model, &mut rng).unwrap())
        .max_by(|a, b| off_centre(a).total_cmp(&off_centre(b)))
        .unwrap();
    assert!(off_centre(&theta) > 200.0, "{}", off_centre(&theta));
    let renderer = SceneRenderer::new(model.clone(), SimConfig::default()).unwrap();
    let cubes = common::demo_scene().cubes_with_edge(WorldConfig::default().cube_edge);
    let appearance = Appearance::preset(Lighting::Day);
    let pinhole_frame = renderer
        .render(
            &SceneState {
                theta: &theta,
                cubes: &cubes,
                gripper_opening: 0.04,
                appearance: &appearance,
                distractors: &[],
            },
            View::Raw,
        )
        .image;
    // What a camera with barrel distortion would deliver: each distorted pixel shows the
    // pinhole pixel it comes from.
    let mut lens = calibration.clone();
    lens.dist = [-0.15, 0.03, 0.0, 0.0, 0.0];
    let (w, h) = (pinhole_frame.width, pinhole_frame.height);
    let mut distorted = RgbImage::new(w, h);
    for y in 0..h {
        for x in 0..w {
            let [u, v] = lens.undistort_pixel(x as f64 + 0.5, y as f64 + 0.5);
            let (xi, yi) = ((u - 0.5).round() as i64, (v - 0.5).round() as i64);
            if xi >= 0 && yi >= 0 && (xi as usize) < w && (yi as usize) < h {
                let s = 3 * (yi as usize * w + xi as usize);
                let d = 3 * (y * w + x);
                distorted.data[d..d + 3].copy_from_slice(&pinhole_frame.data[s..s + 3]);
            }
        }
    }
    let net = ModelConfig {
        width: 0.25,
        hidden: [64, 32],
        ..Default::default()
    };
    // The paper's views, and a global view in two bands of the workspace.
    let mut paper = SimConfig::default();
    paper.views.size = 128;
    let mut bands = paper.clone();
    bands.views.global = clf::render::GlobalFrame::Workspace;
    bands.views.global_bands = 2;
    for sim in [paper, bands] {
        let policy = || NetworkPolicy::untrained_in(&model, &net, &sim, tch::Device::Cpu).unwrap();
        let truth = policy().with_frame_camera(calibration.clone());
        let corrected = policy().with_frame_camera(lens.clone());
        let naive = policy().with_frame_camera(calibration.clone());
        for n in [Network::Global, Network::Local] {
            let want = truth.views_of_frame(n, &pinhole_frame, &theta).unwrap();
            let good = corrected.views_of_frame(n, &distorted, &theta).unwrap();
            let bad = naive.views_of_frame(n, &distorted, &theta).unwrap();
            let (e_good, e_bad) = (want.mean_abs_diff(&good), want.mean_abs_diff(&bad));
            let g = sim.views.global;
            assert!(
                e_good < 0.5 * e_bad,
                "{n:?} ({g:?}): corrected {e_good:.2} vs ignoring the lens {e_bad:.2}"
            );
            assert!(e_good < 4.0, "{n:?} ({g:?}): {e_good:.2}");
        }
    }
}

/// The tool point found in a rendered image: a green 1 cm marker sphere drawn at {H} (depth
/// tested against the arm), its pixels found by colour, their centroid. `None` when the arm
/// hides more than 5 % of it (a user would skip that pose).
fn marker_pixel(
    renderer: &SceneRenderer,
    camera: &Camera,
    theta: &JointAngles,
) -> Option<[f64; 2]> {
    use clf::render::{Framebuffer, Material, Mesh, SceneState};
    let appearance = Appearance::preset(Lighting::Day);
    let marker = Mesh::sphere(0.008, 16);
    let tool = renderer.model.chain.tool_in_base(theta);
    let material = Material {
        albedo: [0.05, 0.9, 0.05],
        id: 999,
        cull_back_faces: true,
    };
    let count = |fb: &Framebuffer| fb.ids.iter().filter(|&&i| i == 999).count();
    let mut alone = Framebuffer::new(camera.width, camera.height, [0, 0, 0]);
    alone.draw_mesh(camera, &marker, &tool, &material, &appearance.light);
    let state = SceneState {
        theta,
        cubes: &[],
        gripper_opening: 0.04,
        appearance: &appearance,
        distractors: &[],
    };
    let mut fb = renderer.draw(&state, camera);
    fb.draw_mesh(camera, &marker, &tool, &material, &appearance.light);
    if (count(&fb) as f64) < 0.95 * count(&alone) as f64 || count(&alone) < 10 {
        return None;
    }
    // Detection by colour only, as on a real image.
    let image = fb.into_image();
    let (mut su, mut sv, mut n) = (0.0, 0.0, 0.0);
    for y in 0..image.height {
        for x in 0..image.width {
            let [r, g, b] = image.pixel(x, y);
            if g > 60 && g as u32 > 2 * r as u32 && g as u32 > 2 * b as u32 {
                su += x as f64 + 0.5;
                sv += y as f64 + 0.5;
                n += 1.0;
            }
        }
    }
    (n > 0.0).then(|| [su / n, sv / n])
}

#[test]
fn calibration_from_rendered_images_recovers_the_true_camera() {
    let _one_at_a_time = common::real_time();
    let model = RobotModel::ur5();
    let renderer = SceneRenderer::new(model.clone(), SimConfig::default()).unwrap();
    let mut truth = true_camera();
    truth.dist = [0.0; 5]; // the renderer is a pinhole camera
    let mut rng = common::rng(11);
    let mut pairs = Vec::new();
    while pairs.len() < 25 {
        let theta = clf::servo::random_start(&model, &mut rng).unwrap();
        if let Some(px) = marker_pixel(&renderer, &truth.camera, &theta) {
            pairs.push(Correspondence {
                point_in_base: model.chain.tool_in_base(&theta).translation.vector.into(),
                pixel: px,
            });
        }
    }
    let nominal = Calibration::pinhole(Camera::from_config(&CameraConfig::default()));
    let fit = fit_extrinsics(&nominal, &pairs).unwrap();
    let d = truth
        .camera
        .camera_in_base
        .inv_mul(&fit.calibration.camera.camera_in_base);
    eprintln!(
        "from images: {} pairs, rms {:.3} px, pose error {:.2} mm / {:.3} deg",
        pairs.len(),
        fit.rms_px,
        d.translation.vector.norm() * 1e3,
        clf::se3::rotation_angle(&d.rotation).to_degrees()
    );
    // The nominal camera is 4 cm and ~2° off; the fit from images gets within 1 cm and 0.3°.
    let off = truth
        .camera
        .camera_in_base
        .inv_mul(&nominal.camera.camera_in_base);
    assert!(off.translation.vector.norm() > 0.03);
    assert!(d.translation.vector.norm() < 0.01, "{:?}", d.translation);
    assert!(clf::se3::rotation_angle(&d.rotation).to_degrees() < 0.3);
    assert!(fit.rms_px < 1.0, "rms {} px", fit.rms_px);
}
