//! `clf servo --robot ... --camera ...`: picks the robot (a UR over RTDE, the in-process
//! fake controller, or the simulated arm) and the camera (ffmpeg or the simulated one),
//! runs [`run_robot`], and writes trace.jsonl, summary.json, clf.png, servo.gif (the camera
//! frames with the tool point, the local crop and V̂) and final.png.

use std::cell::RefCell;
use std::path::PathBuf;
use std::rc::Rc;
use std::sync::Arc;

use super::hotswap::Network;
use super::output::{encode_gif, write_core_files};
use super::policy::{NetworkPolicy, OraclePolicy, ServoPolicy};
use super::record::{Episode, Observer, TraceRow};
use super::robot_loop::{run_robot, warm_up, RobotRun};
use super::session::{LiveLine, PolicyChoice, ServoOptions};
use super::Period;
use crate::chart::{draw_text, line};
use crate::clf::Cube;
use crate::hw::calib::Calibration;
use crate::hw::camera::{FfmpegRecorder, FfmpegSource};
use crate::hw::fake::{FakeController, Series, Stall};
use crate::hw::sim::{SimCamera, SimClock, SimRobot, ThetaSource};
use crate::hw::ur::{UrOptions, UrRobot};
use crate::hw::{Frame, FrameSource, Robot};
use crate::render::{Appearance, Camera, RgbImage, SceneRenderer};
use crate::robot::{JointAngles, RobotModel};
use crate::scene::SceneSpec;
use crate::{Error, Result};

/// Which arm.
#[derive(Debug, Clone, PartialEq)]
pub enum RobotChoice {
    /// The simulated arm (ideal velocity control).
    Sim,
    /// A fake UR controller started in-process on a free loopback address.
    Fake(Series),
    /// A UR controller at this host.
    Ur(String),
}

impl std::str::FromStr for RobotChoice {
    type Err = String;
    /// `sim`, `fake`, `fake:e-series`, `ur://HOST`.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "sim" => Ok(RobotChoice::Sim),
            "fake" => Ok(RobotChoice::Fake(Series::Cb3)),
            _ if s.starts_with("fake:") => Ok(RobotChoice::Fake(s[5..].parse()?)),
            _ if s.starts_with("ur://") && s.len() > 5 => {
                Ok(RobotChoice::Ur(s[5..].trim_end_matches('/').into()))
            }
            _ => Err(format!("'{s}': give sim, fake, fake:e-series or ur://HOST")),
        }
    }
}

/// Which camera.
#[derive(Debug, Clone, PartialEq)]
pub enum CameraChoice {
    /// Render the scene at the arm's current θ (needs a scene and a sim or fake arm).
    Sim,
    /// A video file, `rtsp://`, `http://` MJPEG or `/dev/videoN`, through ffmpeg.
    Source(String),
}

impl CameraChoice {
    pub fn parse(s: &str) -> Self {
        if s == "sim" {
            CameraChoice::Sim
        } else {
            CameraChoice::Source(s.into())
        }
    }
}

/// The hardware part of `clf servo`.
#[derive(Debug, Clone)]
pub struct HardwareOptions {
    pub robot: RobotChoice,
    pub camera: CameraChoice,
    /// Calibration file; default: the simulated camera (pinhole, no distortion).
    pub calib: Option<PathBuf>,
    pub dry_run: bool,
    /// Record every new camera frame to this video (for `--camera FILE` replay later).
    pub record: Option<PathBuf>,
    /// `--robot fake` only: stall the fake's state stream (late steps on demand).
    pub fake_stall: Option<Stall>,
}

/// The robot and what it needs alive while it runs.
struct Arm {
    robot: Box<dyn Robot>,
    theta: Option<ThetaSource>,
    _fake: Option<Arc<FakeController>>,
}

/// Opens the arm and points the simulated camera (if any) at it.
fn open_robot(
    hw: &HardwareOptions,
    start: JointAngles,
    opts: &ServoOptions,
    follow: Arc<std::sync::Mutex<Option<ThetaSource>>>,
) -> Result<Arm> {
    let arm = open_arm(hw, start, opts)?;
    *follow.lock().unwrap_or_else(|p| p.into_inner()) = arm.theta.clone();
    Ok(arm)
}

fn open_arm(hw: &HardwareOptions, start: JointAngles, opts: &ServoOptions) -> Result<Arm> {
    let dry_run = hw.dry_run;
    if hw.fake_stall.is_some() && !matches!(hw.robot, RobotChoice::Fake(_)) {
        return Err(Error::InvalidArgument {
            flag: "--fake-stall".into(),
            field: "robot".into(),
            message: "stalls are injected by the fake controller: use it with --robot fake".into(),
        });
    }
    Ok(match &hw.robot {
        RobotChoice::Sim => {
            let clock = match opts.config.control.period_s {
                Period::Fixed(p) => SimClock::Fixed(p),
                Period::Auto(_) => SimClock::Wall(opts.config.control.min_period_s),
            };
            let robot = SimRobot::new(start, clock);
            let theta = robot.theta_source();
            Arm {
                robot: Box::new(robot),
                theta: Some(theta),
                _fake: None,
            }
        }
        RobotChoice::Fake(series) => {
            let model = RobotModel::ur5();
            let fake = super::fake_arm::start_fake(*series, start, hw.fake_stall, &model)?;
            let mut o = UrOptions::new(&fake.host().to_string());
            o.dry_run = dry_run;
            o.acceleration = opts.config.safety.max_acceleration;
            o.watchdog_hz = opts.config.safety.watchdog_hz;
            let robot = UrRobot::connect(&o)?;
            let f = fake.clone();
            Arm {
                robot: Box::new(robot),
                theta: Some(Arc::new(move || JointAngles::from(f.state().q))),
                _fake: Some(fake),
            }
        }
        RobotChoice::Ur(host) => {
            let mut o = UrOptions::new(host);
            o.dry_run = dry_run;
            o.acceleration = opts.config.safety.max_acceleration;
            o.watchdog_hz = opts.config.safety.watchdog_hz;
            Arm {
                robot: Box::new(UrRobot::connect(&o)?),
                theta: None,
                _fake: None,
            }
        }
    })
}

/// Runs `clf servo` on the hardware interfaces.
pub fn run_hardware(opts: &ServoOptions, hw: &HardwareOptions) -> Result<Episode> {
    let model = RobotModel::ur5();
    let world = &opts.sim.world;
    let scene = hardware_scene(opts)?;
    let cubes: Vec<Cube> = scene
        .as_ref()
        .map(|s| s.cubes_with_edge(world.cube_edge))
        .unwrap_or_default();
    let start = scene
        .as_ref()
        .and_then(|s| s.start_theta())
        .unwrap_or_else(|| JointAngles::from(crate::HOME_THETA));
    model.chain.check_limits(&start)?;
    // Also the simulated camera's (`--camera sim`): the same scene frame after frame.
    let renderer = SceneRenderer::new(model.clone(), opts.sim.clone())?.keep_static_layers();
    let calibration = match &hw.calib {
        Some(p) => Calibration::from_file(p)?,
        None => Calibration::pinhole(renderer.camera),
    };
    // What a simulated camera follows: the arm, once it exists (start pose until then).
    let sim_theta_cell = Arc::new(std::sync::Mutex::new(None::<ThetaSource>));
    let sim_theta = simulated_camera_theta(&hw.robot, &sim_theta_cell, start);
    let mut policy = hardware_policy(opts, &model, &cubes, &calibration)?;
    // The camera first (its first frame can take a while), then the networks' warm-up on
    // that frame, and only then the arm: the controller's watchdog runs from the connection.
    let mut frames = open_camera(
        hw,
        scene.as_ref(),
        &cubes,
        renderer,
        sim_theta.clone(),
        &calibration,
        opts,
    )?;
    let first = frames.next_frame()?.ok_or_else(|| Error::Camera {
        source_name: frames.describe(),
        message: "no frame".into(),
    })?;
    warm_up(policy.as_mut(), &first.image, &start, &cubes)?;
    let mut arm = open_robot(hw, start, opts, sim_theta_cell)?;
    let run = RobotRun {
        model: &model,
        world,
        calibration: &calibration,
        config: &opts.config,
        cubes: &cubes,
        dry_run: hw.dry_run,
    };
    let mut live = LiveLine::new(opts.progress, opts.config.control.timeout_s);
    let last = Rc::new(RefCell::new(Some(first)));
    let video = match &hw.record {
        Some(p) => Some(start_recording(p, &calibration, &last)?),
        None => None,
    };
    let mut tap = Tap {
        inner: frames.as_mut(),
        last: last.clone(),
        video,
    };
    let local_side = opts.sim.views.local_crop as f64 * calibration.camera.fy
        / Camera::from_config(&opts.sim.camera).fy;
    let mut recorder = Recorder {
        live: &mut live,
        last: last.clone(),
        frames: Vec::new(),
        next_t: 0.0,
        period: 1.0 / opts.config.output.animation_fps,
        width: opts.config.output.animation_width,
        calibration: &calibration,
        local_side,
        enabled: opts.animate,
    };
    let episode = run_robot(
        &run,
        arm.robot.as_mut(),
        &mut tap,
        policy.as_mut(),
        &mut recorder,
    )?;
    let frames = std::mem::take(&mut recorder.frames);
    live.finish();
    if let Some(r) = tap.video.take() {
        let n = r.finish()?;
        eprintln!(
            "recorded {n} frames to {}",
            hw.record.as_ref().expect("recording").display()
        );
    }
    write_hardware_outputs(opts, &episode, &frames, &last, scene.as_ref())?;
    // The client goes first (it ends its program on the controller), so that the fake's
    // report covers the whole run, the stop included.
    drop(arm.robot);
    if let Some(fake) = &arm._fake {
        super::fake_arm::report_fake(fake, hw.fake_stall, &opts.out)?;
    }
    Ok(episode)
}

/// What the simulated camera of a fake or simulated arm follows: the arm's θ once it
/// exists (`cell`), `start` until then; `None` for a real UR (a real camera).
fn simulated_camera_theta(
    robot: &RobotChoice,
    cell: &Arc<std::sync::Mutex<Option<ThetaSource>>>,
    start: JointAngles,
) -> Option<ThetaSource> {
    match robot {
        RobotChoice::Ur(_) => None,
        _ => {
            let cell = cell.clone();
            Some(Arc::new(move || {
                let source = cell.lock().unwrap_or_else(|p| p.into_inner()).clone();
                source.map_or(start, |f| f())
            }))
        }
    }
}

/// The policy on hardware: the oracle (which needs the cube poses of a scene file) or the
/// networks, fed the calibrated camera's frames.
fn hardware_policy(
    opts: &ServoOptions,
    model: &RobotModel,
    cubes: &[Cube],
    calibration: &Calibration,
) -> Result<Box<dyn ServoPolicy>> {
    Ok(match &opts.policy {
        PolicyChoice::Oracle => {
            if cubes.is_empty() {
                return Err(Error::Robot(
                    "--policy oracle needs the cube poses: give --scene FILE".into(),
                ));
            }
            Box::new(OraclePolicy::ur5())
        }
        PolicyChoice::Network {
            global,
            local,
            fine,
        } => {
            let policy = NetworkPolicy::load(global, local, model, &opts.sim, false)?;
            let policy = match fine {
                Some(spec) => policy.with_fine(spec, model, &opts.sim, false)?,
                None => policy,
            };
            Box::new(policy.with_frame_camera(calibration.clone()))
        }
    })
}

/// `--record FILE`: the camera's frames through ffmpeg at 30 fps, from the first (`last`).
fn start_recording(
    path: &std::path::Path,
    calibration: &Calibration,
    last: &Rc<RefCell<Option<Frame>>>,
) -> Result<FfmpegRecorder> {
    let (w, h) = (calibration.camera.width, calibration.camera.height);
    let mut r = FfmpegRecorder::start(path, w, h, 30.0)?;
    if let Some(f) = last.borrow().as_ref() {
        r.push(&f.image)?;
    }
    Ok(r)
}

/// The scene on hardware: a file (the cubes as laid out, refused off the table), or none
/// (cubes only seen by the networks); random scenes are for simulation.
fn hardware_scene(opts: &ServoOptions) -> Result<Option<SceneSpec>> {
    let world = &opts.sim.world;
    Ok(match &opts.scene {
        super::SceneChoice::File(p) => {
            Some(world.load_scene(p)?)
        }
        super::SceneChoice::Seed(_) => {
            return Err(Error::InvalidArgument {
                flag: "--seed".into(),
                field: "scene".into(),
                message: "random scenes are for simulation; on hardware give --scene FILE (the cubes as laid out) or none".into(),
            })
        }
        super::SceneChoice::Unknown => None,
    })
}

/// The frame source: the simulated camera (following the simulated or fake arm; needs a
/// scene), or a video file, stream or device through ffmpeg at the calibrated size.
fn open_camera(
    hw: &HardwareOptions,
    scene: Option<&SceneSpec>,
    cubes: &[Cube],
    renderer: SceneRenderer,
    sim_theta: Option<ThetaSource>,
    calibration: &Calibration,
    opts: &ServoOptions,
) -> Result<Box<dyn FrameSource>> {
    Ok(match &hw.camera {
        CameraChoice::Sim => {
            let Some(theta) = sim_theta.clone() else {
                return Err(Error::Camera {
                    source_name: "sim".into(),
                    message: "a simulated camera needs a simulated or fake arm to follow".into(),
                });
            };
            if scene.is_none() {
                return Err(Error::Camera {
                    source_name: "sim".into(),
                    message: "a simulated camera needs --scene FILE".into(),
                });
            }
            let lighting = scene.as_ref().and_then(|s| s.lighting).unwrap_or_default();
            let appearance = Appearance::preset_seeded(lighting, opts.seed);
            let opening = crate::servo::GripperGeometry::from_model(&renderer.model)?.max_opening;
            Box::new(SimCamera::new(
                renderer,
                cubes.to_vec(),
                appearance,
                opening,
                theta,
            ))
        }
        CameraChoice::Source(s) => Box::new(FfmpegSource::open(
            s,
            calibration.camera.width,
            calibration.camera.height,
        )?),
    })
}

/// trace.jsonl, summary.json, clf.png; final.png and servo.gif from the recorded frames (or
/// the last camera frame); scene.toml when there was a scene.
fn write_hardware_outputs(
    opts: &ServoOptions,
    episode: &Episode,
    frames: &[RgbImage],
    last: &Rc<RefCell<Option<Frame>>>,
    scene: Option<&SceneSpec>,
) -> Result<()> {
    write_core_files(&opts.out, episode)?;
    if let Some(f) = frames.last() {
        f.save_png(opts.out.join("final.png"))?;
        crate::io::write_atomic(
            &opts.out.join("servo.gif"),
            &encode_gif(frames, opts.config.output.animation_fps)?,
        )?;
    } else if let Some(f) = last.borrow().as_ref() {
        f.image.save_png(opts.out.join("final.png"))?;
    }
    if let Some(s) = scene {
        crate::io::write_atomic(&opts.out.join("scene.toml"), s.to_toml_string().as_bytes())?;
    }
    Ok(())
}

/// Passes frames through and keeps the newest for the recorder.
struct Tap<'a> {
    inner: &'a mut dyn FrameSource,
    last: Rc<RefCell<Option<Frame>>>,
    video: Option<FfmpegRecorder>,
}

impl FrameSource for Tap<'_> {
    fn describe(&self) -> String {
        self.inner.describe()
    }
    fn next_frame(&mut self) -> Result<Option<Frame>> {
        let f = self.inner.next_frame()?;
        if let Some(f) = &f {
            if let Some(r) = &mut self.video {
                r.push(&f.image)?;
            }
            *self.last.borrow_mut() = Some(f.clone());
        }
        Ok(f)
    }
}

/// The live line, plus servo.gif: the camera frame of a step every 1/fps s, scaled to the
/// animation width, with the tool point (green cross, through the calibration), the local
/// crop (yellow, while the local network drives) and a status line.
struct Recorder<'a> {
    live: &'a mut LiveLine,
    last: Rc<RefCell<Option<Frame>>>,
    frames: Vec<RgbImage>,
    next_t: f64,
    period: f64,
    width: usize,
    calibration: &'a Calibration,
    local_side: f64,
    enabled: bool,
}

impl Observer for Recorder<'_> {
    fn step(&mut self, row: &TraceRow) {
        self.live.step(row);
        if !self.enabled || row.t + 1e-9 < self.next_t {
            return;
        }
        self.next_t = row.t + self.period;
        let Some(frame) = self.last.borrow().as_ref().map(|f| f.image.clone()) else {
            return;
        };
        let w = self.width;
        let h = (w as f64 * frame.height as f64 / frame.width as f64).round() as usize;
        let scale = w as f64 / frame.width as f64;
        let mut img = frame.resize_area(w, h);
        if let Some(p) = self
            .calibration
            .project(&nalgebra::Point3::from(row.tool_xyz))
        {
            let (x, y) = (p[0] * scale, p[1] * scale);
            let g = [40, 220, 40];
            line(&mut img, (x - 6.0, y), (x + 6.0, y), g);
            line(&mut img, (x, y - 6.0), (x, y + 6.0), g);
            if row.network == Network::Local {
                let s = self.local_side * scale / 2.0;
                let c = [255, 220, 0];
                for (a, b) in [
                    ((x - s, y - s), (x + s, y - s)),
                    ((x + s, y - s), (x + s, y + s)),
                    ((x + s, y + s), (x - s, y + s)),
                    ((x - s, y + s), (x - s, y - s)),
                ] {
                    line(&mut img, a, b, c);
                }
            }
        }
        let status = format!(
            "t {:5.2} s  V-hat {:7.4}  {}",
            row.t,
            row.value_hat,
            match row.network {
                Network::Global => "global",
                Network::Local => "local",
            }
        );
        draw_text(&mut img, 6, 6, &status, 1, [255, 255, 255]);
        self.frames.push(img);
    }

    fn note(&mut self, t: f64, message: &str) {
        self.live.note(t, message);
    }
}
