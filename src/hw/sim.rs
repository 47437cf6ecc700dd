//! The simulator behind the hardware interfaces: an arm that integrates commanded joint
//! velocities ([`SimRobot`]) and a camera that renders the scene at the arm's current θ
//! ([`SimCamera`]), so the robot loop runs unchanged without hardware.

use std::sync::{Arc, Mutex};
use std::time::Instant;

use nalgebra::Vector6;

use super::{Frame, FrameSource, JointState, Robot};
use crate::clf::Cube;
use crate::render::{Appearance, SceneRenderer, SceneState, View};
use crate::robot::JointAngles;
use crate::Result;

/// How simulated time advances per step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SimClock {
    /// A fixed step (s): deterministic.
    Fixed(f64),
    /// The wall time between reads, floored at the given controller cycle (s).
    Wall(f64),
}

/// An ideal velocity-controlled arm: θ += θ̇ dt between reads.
pub struct SimRobot {
    theta: JointAngles,
    theta_dot: Vector6<f64>,
    t: f64,
    clock: SimClock,
    last_read: Option<Instant>,
    published: Arc<Mutex<JointAngles>>,
    max_step: f64,
}

impl SimRobot {
    pub fn new(start: JointAngles, clock: SimClock) -> Self {
        SimRobot {
            theta: start,
            theta_dot: Vector6::zeros(),
            t: 0.0,
            clock,
            last_read: None,
            published: Arc::new(Mutex::new(start)),
            max_step: f64::INFINITY,
        }
    }

    /// On the wall clock, never integrates more than `max_step` (s) between two reads: a step the host took
    /// longer over (a first network call, a descheduled process) moves the arm as if it had
    /// taken `max_step`, the deadline a real controller's watchdog enforces.
    pub fn with_max_step(mut self, max_step: f64) -> Self {
        self.max_step = max_step;
        self
    }

    /// θ as of the last read, for a [`SimCamera`] that follows this arm.
    pub fn theta_source(&self) -> ThetaSource {
        let p = self.published.clone();
        Arc::new(move || *p.lock().unwrap_or_else(|e| e.into_inner()))
    }
}

impl Robot for SimRobot {
    fn describe(&self) -> String {
        match self.clock {
            SimClock::Fixed(p) => format!("sim (fixed step {p} s)"),
            SimClock::Wall(p) => format!("sim (wall clock, min step {p} s)"),
        }
    }

    fn read_state(&mut self) -> Result<JointState> {
        let now = Instant::now();
        if let Some(last) = self.last_read {
            let dt = match self.clock {
                SimClock::Fixed(p) => p,
                SimClock::Wall(min) => now
                    .duration_since(last)
                    .as_secs_f64()
                    .max(min)
                    .min(self.max_step),
            };
            self.theta += self.theta_dot * dt;
            self.t += dt;
        }
        self.last_read = Some(now);
        *self.published.lock().unwrap_or_else(|e| e.into_inner()) = self.theta;
        Ok(JointState {
            t: self.t,
            theta: self.theta,
            theta_dot: self.theta_dot,
        })
    }

    fn command_velocity(&mut self, theta_dot: &Vector6<f64>) -> Result<()> {
        self.theta_dot = *theta_dot;
        Ok(())
    }

    fn stop(&mut self) -> Result<()> {
        self.theta_dot = Vector6::zeros();
        Ok(())
    }

    fn period_s(&self) -> f64 {
        match self.clock {
            SimClock::Fixed(p) | SimClock::Wall(p) => p,
        }
    }
}

/// Where a simulated camera reads θ from (the sim arm, or a fake controller's state).
pub type ThetaSource = Arc<dyn Fn() -> JointAngles + Send + Sync>;

/// Renders raw camera frames of fixed cubes at the current θ, with fresh sensor noise per
/// frame.
pub struct SimCamera {
    renderer: SceneRenderer,
    cubes: Vec<Cube>,
    appearance: Appearance,
    gripper_opening: f64,
    theta: ThetaSource,
    started: Instant,
    index: u64,
}

impl SimCamera {
    pub fn new(
        renderer: SceneRenderer,
        cubes: Vec<Cube>,
        appearance: Appearance,
        gripper_opening: f64,
        theta: ThetaSource,
    ) -> Self {
        SimCamera {
            renderer,
            cubes,
            appearance,
            gripper_opening,
            theta,
            started: Instant::now(),
            index: 0,
        }
    }
}

impl FrameSource for SimCamera {
    fn describe(&self) -> String {
        let c = &self.renderer.camera;
        format!("sim camera {} x {}", c.width, c.height)
    }

    fn next_frame(&mut self) -> Result<Option<Frame>> {
        let theta = (self.theta)();
        let mut appearance = self.appearance;
        appearance.noise_seed = appearance.noise_seed.wrapping_add(self.index);
        let state = SceneState {
            theta: &theta,
            cubes: &self.cubes,
            gripper_opening: self.gripper_opening,
            appearance: &appearance,
        };
        let image = self.renderer.render(&state, View::Raw).image;
        let frame = Frame {
            image,
            t: self.started.elapsed().as_secs_f64(),
            index: self.index,
        };
        self.index += 1;
        Ok(Some(frame))
    }
}
