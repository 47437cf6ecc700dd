//! The servo loop on the hardware interfaces ([`Robot`], [`FrameSource`]): a real UR arm and
//! camera, the fake controller, a recorded video, or the simulator behind the same traits.
//!
//! It is the one servo loop ([`super::control_loop`]) with the hardware's actuation: the
//! networks on views cut from the newest frame, and a safety layer that cannot be turned
//! off: joint velocities clamped to the URDF limits × `velocity_scale` and
//! `safety.max_joint_speed`, the change of θ̇ to `max_acceleration`, the control-barrier
//! filter (table, workspace, joint limits; [`super::BarrierFilter`]), joint limits looked
//! ahead, the workspace checks (table extent, height, table contact, camera view), a
//! deadline per step, divergence and non-finite outputs; every stop goes through
//! [`Robot::stop`] (`stopj`) and is reported with its reason.

use super::config::ServoConfig;
use super::control_loop::{run_loop, Actuation, Cubes, Deadline, LoopSpec, Workspace};
use super::grasp::GripperGeometry;
use super::policy::{warm_up_at, Observation, ServoPolicy};
use super::record::{Episode, Observer, Outcome};
use crate::clf::Cube;
use crate::hw::calib::Calibration;
use crate::hw::{FrameSource, Robot};
use crate::render::{Appearance, RgbImage};
use crate::robot::{JointAngles, RobotModel};
use crate::scene::WorldConfig;
use crate::Result;

/// What a robot run needs besides the robot, the camera and the policy.
#[derive(Debug, Clone)]
pub struct RobotRun<'a> {
    pub model: &'a RobotModel,
    pub world: &'a WorldConfig,
    /// The camera's calibration: the in-view check and the local crop.
    pub calibration: &'a Calibration,
    pub config: &'a ServoConfig,
    /// Cubes known in advance (a simulated scene, or measured): the oracle's goals and the
    /// trace's true cLf. Empty on hardware with a network policy (true V is then NaN).
    pub cubes: &'a [Cube],
    /// Stream state and frames and run the networks, but never command motion.
    pub dry_run: bool,
}

/// One untimed estimate of each network on a frame, to run before the robot connects:
/// libtorch initialises lazily and a first inference takes ~10× a normal one, which would
/// miss the step deadline (and the controller's watchdog) once the arm is live.
pub fn warm_up(
    policy: &mut dyn ServoPolicy,
    frame: &RgbImage,
    theta: &JointAngles,
    cubes: &[Cube],
) -> Result<()> {
    let appearance = Appearance::preset(crate::scene::Lighting::Day);
    let obs = Observation {
        t: 0.0,
        theta,
        cubes,
        appearance: &appearance,
        gripper_opening: 0.0,
        frame: Some(frame),
        seen: None,
    };
    warm_up_at(policy, &obs)
}

/// Runs the loop until convergence, divergence, a safety stop, the timeout or the end of
/// the frames; the arm is stopped in every case before this returns (errors included).
/// Start it right after connecting the robot (the controller's watchdog counts from the
/// program's start), with the camera streaming and the policy warmed up ([`warm_up`]).
pub fn run_robot(
    run: &RobotRun,
    robot: &mut dyn Robot,
    frames: &mut dyn FrameSource,
    policy: &mut dyn ServoPolicy,
    observer: &mut dyn Observer,
) -> Result<Episode> {
    let result = robot_episode(run, robot, frames, policy, observer);
    let stopped = robot.stop();
    match (result, stopped) {
        (Ok(e), Ok(())) => Ok(e),
        (Ok(_), Err(e)) => Err(e),
        (Err(e), _) => Err(e),
    }
}

fn robot_episode(
    run: &RobotRun,
    robot: &mut dyn Robot,
    frames: &mut dyn FrameSource,
    policy: &mut dyn ServoPolicy,
    observer: &mut dyn Observer,
) -> Result<Episode> {
    let cfg = run.config;
    cfg.validate_for_hardware(std::path::Path::new(""))
        .map_err(|e| match e {
            crate::Error::InvalidFile { field, message, .. } => crate::Error::InvalidSetting {
                what: "the servo config on hardware (docs/hardware.md gives the bounds)".into(),
                field,
                message,
            },
            e => e,
        })?;
    let geometry = GripperGeometry::from_model(run.model)?;
    let limits = (run.model.chain.velocity_limits() * cfg.control.velocity_scale)
        .map(|v| v.min(cfg.safety.max_joint_speed));
    let b = &cfg.barrier;
    observer.note(
        0.0,
        &format!(
            "robot {}; camera {}; safety: |θ̇| ≤ {:.2} × URDF limits and ≤ {} rad/s, |Δθ̇|/dt ≤ {} rad/s², deadline {} s, joint margin {} rad; barrier: fingertips ≥ {} m, wrist ≥ {} m above the table, for commands that act up to {} s (the watchdog's period){}",
            robot.describe(),
            frames.describe(),
            cfg.control.velocity_scale,
            cfg.safety.max_joint_speed,
            cfg.safety.max_acceleration,
            cfg.safety.deadline_s,
            cfg.safety.joint_margin_rad,
            b.fingertip_margin,
            b.arm_margin,
            1.0 / cfg.safety.watchdog_hz,
            if run.dry_run { "; DRY RUN: no motion" } else { "" }
        ),
    );
    let spec = LoopSpec {
        model: run.model,
        workspace: Workspace {
            model: run.model,
            world: run.world,
            camera: &run.calibration.camera,
            termination: &cfg.termination,
        },
        config: cfg,
        actuation: Actuation {
            speed_limits: limits,
            acceleration_clamp: true,
            deadline: Deadline::Stop,
            dry_run: run.dry_run,
            on_converge: Outcome::Converged,
        },
        opening: geometry.max_opening,
        appearance: Appearance::preset(crate::scene::Lighting::Day),
        vary_noise: false,
    };
    let mut cubes = Cubes::Known(run.cubes);
    let end = run_loop(
        &spec,
        &mut cubes,
        robot,
        Some(frames),
        None,
        policy,
        observer,
    )?;
    let s = &end.episode.summary;
    observer.note(s.sim_time_s, &format!("{:?}: {}", s.outcome, s.reason));
    Ok(end.episode)
}
