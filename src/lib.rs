#![doc = include_str!("lib.md")]

pub mod bench;
pub mod chart;
pub mod checkpoint;
pub mod clf;
pub mod dataset;
pub mod device;
mod error;
pub mod estimator;
pub mod eval;
pub mod hw;
pub mod infer;
pub mod interrupt;
pub mod io;
pub mod net;
pub mod render;
pub mod robot;
pub mod scene;
pub mod se3;
pub mod servo;
pub mod torch_info;
pub mod train;

pub use error::{Error, Result};

/// The home configuration: the gripper pointing straight down over the workspace side,
/// θ = (0, −π/2, π/2, −π/2, −π/2, 0) rad.
pub const HOME_THETA: [f64; 6] = [
    0.0,
    -std::f64::consts::FRAC_PI_2,
    std::f64::consts::FRAC_PI_2,
    -std::f64::consts::FRAC_PI_2,
    -std::f64::consts::FRAC_PI_2,
    0.0,
];
