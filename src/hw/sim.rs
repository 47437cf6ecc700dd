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

/// How the simulated arm follows commands and how its steps are timed, beyond the ideal
/// arm (`--shift lag_ms, jitter_ms, encoder_deg`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmDynamics {
    /// First-order time constant of the joint velocity (s); 0 = the command at once.
    pub lag_s: f64,
    /// Acceleration limit of the leading joint while following a command with a lag
    /// (rad/s²; the others scaled with it, as speedj does).
    pub max_acceleration: f64,
    /// σ of the half-normal lateness of each fixed step (s): a step never runs early.
    pub jitter_s: f64,
    /// Encoder offsets: the θ read is the true θ plus this (rad).
    pub encoder_offset: Vector6<f64>,
    /// Seed of the per-step jitter.
    pub seed: u64,
}

impl Default for ArmDynamics {
    /// The ideal arm.
    fn default() -> Self {
        ArmDynamics {
            lag_s: 0.0,
            max_acceleration: f64::INFINITY,
            jitter_s: 0.0,
            encoder_offset: Vector6::zeros(),
            seed: 0,
        }
    }
}

/// A velocity-controlled arm: θ += θ̇ dt between reads, with θ̇ the command (ideal) or the
/// command followed through [`ArmDynamics`].
pub struct SimRobot {
    theta: JointAngles,
    theta_dot: Vector6<f64>,
    commanded: Vector6<f64>,
    t: f64,
    clock: SimClock,
    last_read: Option<Instant>,
    published: Arc<Mutex<JointAngles>>,
    max_step: f64,
    dynamics: ArmDynamics,
    rng: rand_chacha::ChaCha8Rng,
}

impl SimRobot {
    pub fn new(start: JointAngles, clock: SimClock) -> Self {
        SimRobot {
            theta: start,
            theta_dot: Vector6::zeros(),
            commanded: Vector6::zeros(),
            t: 0.0,
            clock,
            last_read: None,
            published: Arc::new(Mutex::new(start)),
            max_step: f64::INFINITY,
            dynamics: ArmDynamics::default(),
            rng: rand::SeedableRng::seed_from_u64(0),
        }
    }

    /// Follows commands through `dynamics` instead of at once.
    pub fn with_dynamics(mut self, dynamics: ArmDynamics) -> Self {
        self.dynamics = dynamics;
        self.rng = rand::SeedableRng::seed_from_u64(dynamics.seed);
        self
    }

    /// Advances the true state by `dt` (s): ideal, or the first-order lag within the
    /// leading joint's acceleration limit, integrated in steps of at most 1 ms.
    fn advance(&mut self, dt: f64) {
        let d = &self.dynamics;
        if d.lag_s <= 0.0 {
            self.theta_dot = self.commanded;
            self.theta += self.theta_dot * dt;
            return;
        }
        let n = (dt / 1e-3).ceil().max(1.0) as usize;
        let h = dt / n as f64;
        // The velocity change of a sub-step: towards the command at 1/lag (never past it),
        // scaled down as speedj does so that the leading joint changes at most a h.
        let k = (h / d.lag_s).min(1.0);
        for _ in 0..n {
            let mut delta = (self.commanded - self.theta_dot) * k;
            let lead = delta.amax();
            if lead > d.max_acceleration * h {
                delta *= d.max_acceleration * h / lead;
            }
            self.theta_dot += delta;
            self.theta += self.theta_dot * h;
        }
    }

    /// On the wall clock, never integrates more than `max_step` (s) between two reads: a step the host took
    /// longer over (a first network call, a descheduled process) moves the arm as if it had
    /// taken `max_step`, the deadline a real controller's watchdog enforces.
    pub fn with_max_step(mut self, max_step: f64) -> Self {
        self.max_step = max_step;
        self
    }

    /// The true θ as of the last read (without encoder offsets), for a [`SimCamera`] that
    /// follows this arm and for the world the simulator draws.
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
                SimClock::Fixed(p) => {
                    let late: f64 = rand_distr::Distribution::sample(
                        &rand_distr::StandardNormal,
                        &mut self.rng,
                    );
                    p + (late * self.dynamics.jitter_s).abs()
                }
                SimClock::Wall(min) => now
                    .duration_since(last)
                    .as_secs_f64()
                    .max(min)
                    .min(self.max_step),
            };
            self.advance(dt);
            self.t += dt;
        }
        self.last_read = Some(now);
        *self.published.lock().unwrap_or_else(|e| e.into_inner()) = self.theta;
        Ok(JointState {
            t: self.t,
            theta: self.theta + self.dynamics.encoder_offset,
            theta_dot: self.theta_dot,
        })
    }

    fn command_velocity(&mut self, theta_dot: &Vector6<f64>) -> Result<()> {
        self.commanded = *theta_dot;
        Ok(())
    }

    fn stop(&mut self) -> Result<()> {
        self.commanded = Vector6::zeros();
        if self.dynamics.lag_s <= 0.0 {
            self.theta_dot = Vector6::zeros();
        }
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
            distractors: &[],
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
