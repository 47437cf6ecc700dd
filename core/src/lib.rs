//! clf's torch-free core: the robot model and its kinematics (section II), the multi-goal cLf
//! and its labels (eqs. 2, 5), scenes, the CPU renderer of the paper's scene, file I/O and the
//! one error type. The `clf` crate re-exports every module here under the same name
//! (`clf::robot`, `clf::render`, …), so users never name this crate; it exists so that the
//! commands that need no network (`clf --version`, `clf kin`, `clf label`, `clf render`) are a
//! binary that does not load libtorch (docs/architecture.md "Two binaries").

pub mod alloc;
pub mod choices;
pub mod clf;
mod error;
pub mod io;
pub mod render;
pub mod robot;
pub mod scene;
pub mod se3;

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
