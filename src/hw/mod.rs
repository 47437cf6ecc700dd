//! Hardware: the two interfaces the servo loop runs on ([`Robot`], [`FrameSource`]), their
//! simulated implementations (the default), a UR controller over RTDE with a fake controller
//! to test it against, cameras through ffmpeg, and camera calibration.

pub mod calib;
pub mod camera;
pub mod fake;
pub mod probe;
pub mod rtde;
mod safety;
pub mod sim;
pub mod ur;
pub mod urscript;

pub use safety::SafetyConfig;

use nalgebra::Vector6;

use crate::render::RgbImage;
use crate::robot::JointAngles;
use crate::Result;

/// The arm's joint state at one controller cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointState {
    /// Controller time (s) of this state.
    pub t: f64,
    /// θ (rad) and θ̇ (rad/s).
    pub theta: JointAngles,
    pub theta_dot: Vector6<f64>,
}

/// An arm that takes joint-velocity commands.
pub trait Robot {
    /// A short description for reports (`sim`, `ur://127.0.0.7 (CB3 3.15.7, 125 Hz)`).
    fn describe(&self) -> String;
    /// The next joint state: blocks until a state newer than the last one read (hardware:
    /// the next controller cycle). Errors when the controller stopped the arm.
    fn read_state(&mut self) -> Result<JointState>;
    /// θ̇ (rad/s) to follow until the next command.
    fn command_velocity(&mut self, theta_dot: &Vector6<f64>) -> Result<()>;
    /// Brings the arm to rest (`stopj`) and returns once it is, or errors.
    fn stop(&mut self) -> Result<()>;
    /// The controller cycle (s).
    fn period_s(&self) -> f64;
}

/// One camera frame.
#[derive(Debug, Clone)]
pub struct Frame {
    pub image: RgbImage,
    /// Time of capture (s) since the source started, and its sequence number.
    pub t: f64,
    pub index: u64,
}

/// A camera: RGB frames in order.
pub trait FrameSource {
    fn describe(&self) -> String;
    /// The newest frame not yet returned (blocking until there is one); `None` at the end of
    /// a recording.
    fn next_frame(&mut self) -> Result<Option<Frame>>;
}
