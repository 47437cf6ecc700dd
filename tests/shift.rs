//! The reality-gap shifts (`--shift`): the spec's parsing and errors, the per-trial draws,
//! the lens model against its inverse and against the rendered image, the arm's lag against
//! the analytic first-order response, latency and encoder offsets seen through a recording
//! policy, distractors placed apart from the cubes and drawn, the sensor's gains and JPEG,
//! and the local view cut from the camera's own pixels.

use std::path::Path;

use clf::clf::Cube;
use clf::estimator::Estimate;
use clf::render::{ids, Appearance, Camera, Lens, SceneRenderer, SceneState, View};
use clf::robot::{JointAngles, RobotModel};
use clf::scene::{
    hsv_to_rgb, hue_deg, place_distractors, place_distractors_in, DistractorColours, Lighting,
    SceneSpec, WorldConfig, DISTRACTOR_COLOURS,
};
use clf::servo::{
    run_episode, EpisodeSetup, Network, Observation, OraclePolicy, Period, Seen, ServoConfig,
    ServoPolicy, ShiftSpec, TrialShift,
};
use nalgebra::{Point3, Vector6};

#[test]
fn realistic_and_custom_specs_parse_and_print_back() {
    let r = ShiftSpec::parse("realistic", "--shift").unwrap();
    assert_eq!(r, ShiftSpec::realistic());
    let usb = ShiftSpec::parse("realistic,raw_pixels=1", "x").unwrap();
    assert!(usb.raw_pixels && !r.raw_pixels);
    assert_eq!(ShiftSpec::parse(&usb.to_string(), "x").unwrap(), usb);
    assert_eq!(ShiftSpec::parse(&r.to_string(), "x").unwrap(), r);
    let c = ShiftSpec::parse("camera_mm=8, camera_deg=0.8,latency_ms=50,jpeg=70", "x").unwrap();
    assert_eq!(
        (c.camera_mm, c.camera_deg, c.latency_ms, c.jpeg),
        (8.0, 0.8, 50.0, 70)
    );
    assert_eq!(c.lag_ms, 0.0);
    assert_eq!(ShiftSpec::parse(&c.to_string(), "x").unwrap(), c);
    let over = ShiftSpec::parse("realistic,latency_ms=100", "x").unwrap();
    assert_eq!(over.latency_ms, 100.0);
    assert_eq!(over.camera_mm, ShiftSpec::realistic().camera_mm);
    assert!(ShiftSpec::parse("none", "x").unwrap().is_none());
    assert_eq!(ShiftSpec::none().to_string(), "none");
}

#[test]
fn bad_specs_are_refused_naming_the_flag_key_value_and_what_is_allowed() {
    let err = |s: &str| ShiftSpec::parse(s, "--shift").unwrap_err().to_string();
    let e = err("camera_mm=5,fov=3");
    assert!(
        e.starts_with("--shift: fov: unknown shift; allowed: camera_mm"),
        "{e}"
    );
    let e = err("latency_ms=-5");
    assert!(
        e.contains("latency_ms") && e.contains("-5") && e.contains("[0, 500]"),
        "{e}"
    );
    let e = err("shadows=1.5");
    assert!(
        e.contains("shadows: 1.5 is outside the allowed range [0, 1]"),
        "{e}"
    );
    let e = err("raw_pixels=2");
    assert!(
        e.contains("raw_pixels: 2 is outside the allowed range [0, 1]"),
        "{e}"
    );
    let e = err("raw_pixels=0.5");
    assert!(e.contains("raw_pixels: 0.5 is not a whole number"), "{e}");
    let e = err("jpeg=85.5");
    assert!(e.contains("jpeg: 85.5 is not a whole number"), "{e}");
    let e = err("noise=loud");
    assert!(e.contains("noise: 'loud' is not a number"), "{e}");
    let e = err("camera_mm");
    assert!(e.contains("expected key=value"), "{e}");
    let e = err("distortion_k1=NaN");
    assert!(e.contains("distortion_k1"), "{e}");
    assert!(ShiftSpec::parse("distortion_k1=-0.1", "x").is_ok());
}

#[test]
fn a_trials_draw_depends_on_seed_and_index_and_its_directions_not_on_magnitudes() {
    let spec = |mm: f64, deg: f64| ShiftSpec {
        camera_mm: mm,
        camera_deg: deg,
        encoder_deg: deg,
        principal_px: mm,
        ..ShiftSpec::none()
    };
    let a = TrialShift::draw(&spec(5.0, 0.5), 2019, 3, 4.0);
    assert_eq!(a, TrialShift::draw(&spec(5.0, 0.5), 2019, 3, 4.0));
    assert_ne!(
        a.camera_error,
        TrialShift::draw(&spec(5.0, 0.5), 2019, 4, 4.0).camera_error
    );
    assert_ne!(
        a.camera_error,
        TrialShift::draw(&spec(5.0, 0.5), 2020, 3, 4.0).camera_error
    );
    // Magnitudes as specified.
    let t = a.camera_error.translation.vector;
    assert!((t.norm() - 0.005).abs() < 1e-12, "{}", t.norm());
    let angle = a.camera_error.rotation.angle();
    assert!((angle - 0.5f64.to_radians()).abs() < 1e-12, "{angle}");
    let pp = a.lens.principal_offset_px;
    assert!((pp[0].hypot(pp[1]) - 5.0).abs() < 1e-12);
    for x in a.arm.encoder_offset.iter() {
        assert!((x.abs() - 0.5f64.to_radians()).abs() < 1e-15);
    }
    // Twice the magnitude: the same directions, twice as far.
    let b = TrialShift::draw(&spec(10.0, 1.0), 2019, 3, 4.0);
    let tb = b.camera_error.translation.vector;
    assert!((tb - 2.0 * t).norm() < 1e-12);
    assert!((b.camera_error.rotation.angle() - 2.0 * angle).abs() < 1e-12);
    let axis = |s: &TrialShift| s.camera_error.rotation.axis().unwrap().into_inner();
    assert!((axis(&a) - axis(&b)).norm() < 1e-9);
    assert_eq!(b.arm.encoder_offset, 2.0 * a.arm.encoder_offset);
}

#[test]
fn the_lens_inverts_its_own_distortion_and_is_the_identity_at_k1_zero() {
    let cam = Camera::from_config(&Default::default());
    for k1 in [-0.2, -0.05, 0.05, 0.2] {
        let lens = Lens {
            k1,
            ..Lens::default()
        };
        for (u, v) in [(0.0, 0.0), (640.0, 384.0), (1280.0, 768.0), (100.0, 700.0)] {
            let p = lens.undistort_pixel(&cam, u, v);
            let q = lens.distort_pixel(&cam, p[0], p[1]);
            assert!(
                (q[0] - u).abs() < 1e-9 && (q[1] - v).abs() < 1e-9,
                "{k1}: {q:?}"
            );
        }
        // Barrel (k1 < 0) pulls the corners in; the centre stays.
        let corner = lens.distort_pixel(&cam, 0.0, 0.0);
        assert_eq!(corner[0] > 0.0, k1 < 0.0);
        assert_eq!(lens.distort_pixel(&cam, cam.cx, cam.cy), [cam.cx, cam.cy]);
    }
    let id = Lens::default();
    assert_eq!(id.undistort_pixel(&cam, 10.0, 20.0), [10.0, 20.0]);
}

/// The centroid (raw pixels) of the pixels that differ between two raw frames.
fn changed_centroid(a: &clf::render::RgbImage, b: &clf::render::RgbImage) -> [f64; 2] {
    let (mut s, mut n) = ([0.0; 2], 0.0);
    for y in 0..a.height {
        for x in 0..a.width {
            if a.pixel(x, y) != b.pixel(x, y) {
                s[0] += x as f64 + 0.5;
                s[1] += y as f64 + 0.5;
                n += 1.0;
            }
        }
    }
    assert!(n > 20.0, "the object is visible ({n} pixels)");
    [s[0] / n, s[1] / n]
}

#[test]
fn a_distorted_frame_shows_a_cube_where_the_lens_model_projects_it() {
    let r = SceneRenderer::ur5_default().unwrap();
    let theta = JointAngles::from(clf::HOME_THETA);
    // A cube near the frame's edge, where the distortion moves it most.
    let cube = Cube {
        position_xy: [0.35, 0.6],
        yaw: 0.0,
        edge: 0.05,
    };
    for k1 in [-0.25, 0.25] {
        let mut look = Appearance::preset(Lighting::Day);
        look.noise_amplitude = 0.0;
        look.lens.k1 = k1;
        let frame = |cubes: &[Cube]| {
            let state = SceneState {
                theta: &theta,
                cubes,
                gripper_opening: 0.07,
                appearance: &look,
                distractors: &[],
            };
            r.render(&state, View::Raw).image
        };
        let seen = changed_centroid(&frame(&[cube]), &frame(&[]));
        let c = cube.centre();
        let pinhole = r.camera.project(&Point3::new(c[0], c[1], c[2])).unwrap();
        let want = look.lens.distort_pixel(&r.camera, pinhole[0], pinhole[1]);
        let moved = (want[0] - pinhole[0]).hypot(want[1] - pinhole[1]);
        assert!(moved > 10.0, "the test must see the lens ({moved} px)");
        let err = (seen[0] - want[0]).hypot(seen[1] - want[1]);
        assert!(
            err < 2.0,
            "k1 {k1}: cube at {seen:?}, lens model {want:?} ({err} px)"
        );
    }
}

#[test]
fn the_lagged_arm_follows_a_step_as_the_first_order_response_and_the_acceleration_limit() {
    use clf::hw::sim::{ArmDynamics, SimClock, SimRobot};
    use clf::hw::Robot;
    let step = |lag: f64, amax: f64, v: f64, t_end: f64| -> f64 {
        let dynamics = ArmDynamics {
            lag_s: lag,
            max_acceleration: amax,
            ..ArmDynamics::default()
        };
        let mut arm =
            SimRobot::new(JointAngles::zeros(), SimClock::Fixed(0.01)).with_dynamics(dynamics);
        arm.read_state().unwrap();
        arm.command_velocity(&Vector6::repeat(v)).unwrap();
        let mut s = arm.read_state().unwrap();
        while s.t < t_end - 1e-9 {
            s = arm.read_state().unwrap();
        }
        s.theta_dot[0]
    };
    // Unlimited acceleration: v (1 − e^(−t/τ)) (1 ms Euler steps: within 1 %).
    for t in [0.03, 0.06, 0.1] {
        let got = step(0.03, f64::INFINITY, 0.2, t);
        let want = 0.2 * (1.0 - (-t / 0.03f64).exp());
        assert!((got - want).abs() < 0.01 * 0.2, "t {t}: {got} vs {want}");
    }
    // A big step under the acceleration limit: a ramp at the limit.
    let got = step(0.03, 4.0, 1.0, 0.05);
    assert!((got - 0.2).abs() < 1e-9, "{got}");
    // No lag: the command at once.
    assert_eq!(step(0.0, 4.0, 1.0, 0.01), 1.0);
}

#[test]
fn jitter_makes_steps_late_never_early_and_encoders_read_offset() {
    use clf::hw::sim::{ArmDynamics, SimClock, SimRobot};
    use clf::hw::Robot;
    let offset = Vector6::new(0.01, -0.01, 0.0, 0.02, 0.0, -0.02);
    let mut arm =
        SimRobot::new(JointAngles::zeros(), SimClock::Fixed(0.02)).with_dynamics(ArmDynamics {
            jitter_s: 0.003,
            encoder_offset: offset,
            seed: 9,
            ..ArmDynamics::default()
        });
    let mut last = arm.read_state().unwrap();
    assert_eq!(last.theta, offset);
    let mut late = Vec::new();
    for _ in 0..2000 {
        let s = arm.read_state().unwrap();
        let dt = s.t - last.t;
        assert!(dt >= 0.02 - 1e-12, "{dt}");
        late.push(dt - 0.02);
        last = s;
    }
    // The half-normal's mean: σ √(2/π).
    let mean = late.iter().sum::<f64>() / late.len() as f64;
    let want = 0.003 * (2.0 / std::f64::consts::PI).sqrt();
    assert!((mean - want).abs() < 0.1 * want, "{mean} vs {want}");
}

/// The oracle, recording what it was shown.
struct Recorder {
    oracle: OraclePolicy,
    seen: Vec<(f64, JointAngles, Option<Seen>)>,
}

impl ServoPolicy for Recorder {
    fn name(&self) -> &str {
        "recorder"
    }
    fn estimate(&mut self, n: Network, obs: &Observation) -> clf::Result<Estimate> {
        if n == Network::Global {
            self.seen.push((obs.t, *obs.theta, obs.seen.cloned()));
        }
        self.oracle.estimate(n, obs)
    }
}

fn record(spec: &ShiftSpec) -> Vec<(f64, JointAngles, Option<Seen>)> {
    let model = RobotModel::ur5();
    let world = WorldConfig::default();
    let renderer = SceneRenderer::ur5_default().unwrap();
    let scene =
        SceneSpec::from_toml_str("[[cubes]]\nposition = [0.45, 0.1]\n", Path::new("t.toml"))
            .unwrap();
    let mut cfg = ServoConfig::default();
    cfg.control.period_s = Period::Fixed(0.02);
    cfg.control.timeout_s = 1.0;
    let shift = TrialShift::draw(spec, 1, 0, cfg.safety.max_acceleration);
    let setup = EpisodeSetup {
        model: &model,
        world: &world,
        camera: &renderer.camera,
        scene: &scene,
        start: JointAngles::from(clf::HOME_THETA),
        appearance: Appearance::preset(Lighting::Day),
        config: &cfg,
        shift: Some(&shift),
    };
    let mut rec = Recorder {
        oracle: OraclePolicy::ur5(),
        seen: Vec::new(),
    };
    run_episode(&setup, &mut rec, &mut ()).unwrap();
    rec.seen
}

#[test]
fn a_late_frame_shows_the_arm_where_it_was_latency_ago_while_theta_is_read_now() {
    let rows = record(&ShiftSpec {
        latency_ms: 60.0,
        ..ShiftSpec::none()
    });
    assert!(rows.len() > 10);
    for (i, (t, theta, seen)) in rows.iter().enumerate() {
        let seen = seen.as_ref().expect("a shifted world is seen");
        // 60 ms = 3 periods of 20 ms ago (before the start: the start).
        let want = rows[i.saturating_sub(3)].1;
        assert!((seen.theta - want).norm() < 1e-12, "t {t}");
        if i > 3 {
            assert!((seen.theta - theta).norm() > 1e-6, "the arm moved in 60 ms");
        }
    }
}

#[test]
fn encoder_offsets_shift_the_theta_read_not_the_arm_the_camera_shows() {
    let spec = ShiftSpec {
        encoder_deg: 0.5,
        ..ShiftSpec::none()
    };
    let offset = TrialShift::draw(&spec, 1, 0, 4.0).arm.encoder_offset;
    for (_, theta, seen) in record(&spec) {
        let seen = seen.expect("a shifted world is seen");
        assert!((theta - seen.theta - offset).norm() < 1e-12);
    }
}

#[test]
fn distractors_keep_clear_of_the_cubes_are_not_red_and_are_drawn() {
    let world = WorldConfig::default();
    let mut rng: rand_chacha::ChaCha8Rng = rand::SeedableRng::seed_from_u64(3);
    let cubes = world.place_cubes(&mut rng, 3);
    for seed in 0..50u64 {
        let mut rng: rand_chacha::ChaCha8Rng = rand::SeedableRng::seed_from_u64(seed);
        let ds = place_distractors(&world, &cubes, 3, &mut rng);
        assert_eq!(ds.len(), 3);
        for d in &ds {
            assert!(DISTRACTOR_COLOURS.contains(&d.albedo));
            assert!(d.albedo[0] < 0.8 || d.albedo[1] > 0.5, "not the cubes' red");
            for c in &cubes {
                let gap = (c.position_xy[0] - d.position_xy[0])
                    .hypot(c.position_xy[1] - d.position_xy[1])
                    - d.footprint_radius()
                    - std::f64::consts::FRAC_1_SQRT_2 * c.edge;
                assert!(gap > 0.02, "{gap}");
            }
        }
    }
    let mut rng: rand_chacha::ChaCha8Rng = rand::SeedableRng::seed_from_u64(1);
    let ds = place_distractors(&world, &cubes, 2, &mut rng);
    let r = SceneRenderer::ur5_default().unwrap();
    let theta = JointAngles::from(clf::HOME_THETA);
    let look = Appearance::preset(Lighting::Day);
    let state = SceneState {
        theta: &theta,
        cubes: &cubes,
        gripper_opening: 0.07,
        appearance: &look,
        distractors: &ds,
    };
    let raw = r.render(&state, View::Raw);
    for i in 0..ds.len() as u16 {
        let n = raw
            .ids
            .iter()
            .filter(|&&id| id == ids::DISTRACTOR + i)
            .count();
        assert!(n > 20, "distractor {i}: {n} pixels");
    }
}

#[test]
fn distractor_hues_match_an_independent_hsv_and_hard_negatives_keep_their_gap() {
    // Python's colorsys: hsv_to_rgb(280/360, 0.71, 0.62), (45/360, 0.4, 0.9), (200/360, 0.9, 0.3).
    let cases = [
        ((280.0, 0.71, 0.62), [0.473267, 0.1798, 0.62]),
        ((45.0, 0.4, 0.9), [0.9, 0.81, 0.54]),
        ((200.0, 0.9, 0.3), [0.03, 0.21, 0.3]),
    ];
    for ((h, s, v), want) in cases {
        let got = hsv_to_rgb(h, s, v);
        for k in 0..3 {
            assert!((got[k] - want[k]).abs() < 1e-5, "{h} {s} {v}: {got:?}");
        }
        assert!((hue_deg(got) - h).abs() < 1e-3, "{h}: {}", hue_deg(got));
    }
    // colorsys.rgb_to_hsv: purple 283.64°, the cubes' red 1.60°, green 127.5°; a grey has none.
    assert!((hue_deg(DISTRACTOR_COLOURS[5]) - 283.636).abs() < 1e-2);
    assert!((hue_deg(clf::render::CUBE_COLOUR) - 1.6).abs() < 1e-2);
    assert!((hue_deg(DISTRACTOR_COLOURS[1]) - 127.5).abs() < 1e-2);
    assert_eq!(hue_deg([0.5, 0.5, 0.5]), 0.0);
    assert!((hue_deg(hsv_to_rgb(-20.0, 0.5, 0.5)) - 340.0).abs() < 1e-3);

    let world = WorldConfig::default();
    let mut rng: rand_chacha::ChaCha8Rng = rand::SeedableRng::seed_from_u64(3);
    let cubes = world.place_cubes(&mut rng, 2);
    let cube = hue_deg(clf::render::CUBE_COLOUR);
    let (mut palette, mut drawn, mut nearest) = (0, 0, 180.0f64);
    for seed in 0..60u64 {
        let rng = |s| -> rand_chacha::ChaCha8Rng { rand::SeedableRng::seed_from_u64(s) };
        // The palette mode is place_distractors, draw for draw.
        let plain = place_distractors(&world, &cubes, 3, &mut rng(seed));
        let same = place_distractors_in(
            &world,
            &cubes,
            3,
            DistractorColours::Palette,
            &mut rng(seed),
        );
        assert_eq!(plain, same);
        let hard = DistractorColours::Hues {
            min_gap_deg: 30.0,
            band_deg: 0.0,
        };
        for d in place_distractors_in(&world, &cubes, 3, hard, &mut rng(seed)) {
            if DISTRACTOR_COLOURS.contains(&d.albedo) {
                palette += 1;
                continue;
            }
            drawn += 1;
            let h = hue_deg(d.albedo);
            let gap = (h - cube).rem_euclid(360.0);
            nearest = nearest.min(gap.min(360.0 - gap));
            let max = d.albedo.iter().fold(0.0f32, |m, &x| m.max(x));
            assert!(
                (0.3..=0.9001).contains(&max),
                "value {max} of {:?}",
                d.albedo
            );
        }
    }
    assert!(nearest >= 30.0 - 1e-6, "a hue {nearest}° from the cube's");
    assert!(
        nearest < 40.0,
        "the band's edge is reached: nearest {nearest}°"
    );
    let share = drawn as f64 / (drawn + palette) as f64;
    assert!(
        (share - 0.5).abs() < 0.1,
        "{drawn} drawn, {palette} from the palette"
    );
}

#[test]
fn banded_hard_negatives_stay_within_their_band_on_both_sides_of_the_cubes_hue() {
    let world = WorldConfig::default();
    let mut rng: rand_chacha::ChaCha8Rng = rand::SeedableRng::seed_from_u64(5);
    let cubes = world.place_cubes(&mut rng, 2);
    let cube = hue_deg(clf::render::CUBE_COLOUR);
    let band = DistractorColours::Hues {
        min_gap_deg: 30.0,
        band_deg: 45.0,
    };
    let (mut above, mut below, mut widest) = (0, 0, 0.0f64);
    for seed in 0..200u64 {
        let mut r: rand_chacha::ChaCha8Rng = rand::SeedableRng::seed_from_u64(seed);
        for d in place_distractors_in(&world, &cubes, 3, band, &mut r) {
            if DISTRACTOR_COLOURS.contains(&d.albedo) {
                continue;
            }
            // The signed hue difference in (-180, 180], against the independent hue_deg.
            let mut diff = (hue_deg(d.albedo) - cube).rem_euclid(360.0);
            if diff > 180.0 {
                diff -= 360.0;
            }
            assert!(
                (30.0 - 1e-3..=75.0 + 1e-3).contains(&diff.abs()),
                "a hue {diff}° from the cube's"
            );
            widest = widest.max(diff.abs());
            if diff > 0.0 {
                above += 1;
            } else {
                below += 1;
            }
        }
    }
    // Both sides at even odds, and the band's far edge reached.
    let n = above + below;
    assert!(n > 100, "{n} drawn");
    assert!(
        (above as f64 / n as f64 - 0.5).abs() < 0.1,
        "{above} above, {below} below"
    );
    assert!(widest > 70.0, "widest {widest}°");
}

#[test]
fn the_tool_over_a_distractor_is_told_from_the_tool_over_a_cube() {
    let world = WorldConfig::default();
    let cubes = vec![Cube {
        position_xy: [0.4, 0.0],
        yaw: 0.0,
        edge: 0.05,
    }];
    let mut rng: rand_chacha::ChaCha8Rng = rand::SeedableRng::seed_from_u64(2);
    let d = place_distractors(&world, &cubes, 1, &mut rng);
    let p = d[0].position_xy;
    assert!(clf::eval::over_distractor([p[0], p[1], 0.05], &cubes, &d));
    assert!(!clf::eval::over_distractor([0.4, 0.0, 0.05], &cubes, &d));
}

#[test]
fn exposure_gains_scale_the_values_and_jpeg_costs_detail_with_quality() {
    let r = SceneRenderer::ur5_default().unwrap();
    let theta = JointAngles::from(clf::HOME_THETA);
    let view = |f: &dyn Fn(&mut Appearance)| {
        let mut look = Appearance::preset(Lighting::Night);
        look.noise_amplitude = 0.0;
        f(&mut look);
        one_cube_view(&r, View::Local, &theta, &look)
    };
    let base = view(&|_| {});
    let bright = view(&|a| a.sensor.gain = [2.0; 3]);
    for (b, v) in base.data.iter().zip(&bright.data) {
        assert_eq!(*v, ((*b as f32) * 2.0).min(255.0) as u8);
    }
    let q = |quality: u8| view(&|a| a.sensor.jpeg_quality = Some(quality)).mean_abs_diff(&base);
    let (q95, q10) = (q(95), q(10));
    assert!(q95 > 0.0 && q95 < 2.0, "{q95}");
    assert!(q10 > 2.0 * q95, "{q10} vs {q95}");
}

/// `view` of `theta` under `look` with one cube before the arm.
fn one_cube_view(
    r: &SceneRenderer,
    view: View,
    theta: &JointAngles,
    look: &Appearance,
) -> clf::render::RgbImage {
    let cubes = [Cube {
        position_xy: [0.45, 0.1],
        yaw: 0.3,
        edge: 0.05,
    }];
    let state = SceneState {
        theta,
        cubes: &cubes,
        gripper_opening: 0.07,
        appearance: look,
        distractors: &[],
    };
    r.render(&state, view).image
}

#[test]
fn raw_pixels_cut_the_local_view_from_an_antialiased_raw_frame_as_the_hardware_path_does() {
    let sim = clf::dataset::DatasetConfig::from_file(Path::new("configs/cpu.toml"))
        .unwrap()
        .sim();
    let r = SceneRenderer::new(RobotModel::ur5(), sim.clone()).unwrap();
    // The same camera with twice the pixels each way: its raw frame, box-filtered 2 × 2, is
    // the anti-aliased raw frame drawn independently of the crop's projection.
    let mut fine = sim.clone();
    fine.camera.width *= 2;
    fine.camera.height *= 2;
    let fine = SceneRenderer::new(RobotModel::ur5(), fine).unwrap();
    let mut look = Appearance::preset(Lighting::Day);
    look.noise_amplitude = 0.0;
    let mut pixels = look;
    pixels.sensor.raw_pixels = true;
    // The tool in the middle of the frame, and far to one side (its crop half outside).
    for theta in [
        JointAngles::new(0.2, -1.4, 1.5, -1.7, -1.5, 0.3),
        JointAngles::new(1.3, -1.2, 1.2, -1.6, -1.5, 0.3),
    ] {
        let [ox, oy] = r.local_crop_origin(&theta).unwrap();
        let raw = one_cube_view(&fine, View::Raw, &theta, &look).downsample_box(2);
        let want = raw.crop_upscale(ox, oy, sim.views.local_crop, sim.views.size);
        let got = one_cube_view(&r, View::Local, &theta, &pixels);
        let direct = one_cube_view(&r, View::Local, &theta, &look);
        let (d_got, d_direct) = (got.mean_abs_diff(&want), direct.mean_abs_diff(&want));
        // Equal but for a rounding at a few edges (the crop's projection is its own).
        assert!(d_got < 0.01, "raw pixels against the raw frame: {d_got}");
        // The direct view is sharper than the camera's pixels: measurably different.
        assert!(d_direct > 5.0 * d_got.max(0.01), "{d_direct} vs {d_got}");
    }
}

#[test]
fn raw_pixels_put_the_sensor_noise_on_the_cameras_pixels() {
    let sim = clf::dataset::DatasetConfig::from_file(Path::new("configs/cpu.toml"))
        .unwrap()
        .sim();
    let r = SceneRenderer::new(RobotModel::ur5(), sim).unwrap();
    let theta = JointAngles::new(0.2, -1.4, 1.5, -1.7, -1.5, 0.3);
    // The correlation of the noise of horizontally adjacent view pixels.
    let neighbours = |raw_pixels: bool| {
        let mut clean = Appearance::preset(Lighting::Day);
        clean.noise_amplitude = 0.0;
        clean.sensor.raw_pixels = raw_pixels;
        let mut noisy = clean;
        noisy.noise_amplitude = 8.0;
        let (a, b) = (
            one_cube_view(&r, View::Local, &theta, &clean),
            one_cube_view(&r, View::Local, &theta, &noisy),
        );
        let e: Vec<f64> = a
            .data
            .iter()
            .zip(&b.data)
            .map(|(x, y)| *y as f64 - *x as f64)
            .collect();
        let (mut xy, mut xx) = (0.0, 0.0);
        for row in e.chunks_exact(3 * a.width) {
            for k in 0..row.len() - 3 {
                xy += row[k] * row[k + 3];
                xx += row[k] * row[k];
            }
        }
        xy / xx
    };
    let (direct, pixels) = (neighbours(false), neighbours(true));
    assert!(direct.abs() < 0.1, "direct view: {direct}");
    assert!(pixels > 0.3, "raw pixels: {pixels}");
}
