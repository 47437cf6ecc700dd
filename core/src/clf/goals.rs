//! Grasp goals {G_j} from cubes on the table.

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{Rotation3, Translation3};
use serde::Serialize;

use crate::se3::Pose;

/// A cube resting on the table (z = 0 of the base frame is the table top).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Cube {
    /// Centre of the cube's footprint in the base frame (m).
    pub position_xy: [f64; 2],
    /// Rotation about the vertical (rad).
    pub yaw: f64,
    /// Edge length (m).
    pub edge: f64,
}

impl Cube {
    /// The cube's centre in the base frame (m).
    pub fn centre(&self) -> [f64; 3] {
        [self.position_xy[0], self.position_xy[1], 0.5 * self.edge]
    }
}

/// One grasp frame G_j: where the tool frame {H} must be to grasp a cube.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Goal {
    /// X_Gj in the base frame.
    pub goal_in_base: Pose,
    /// Index of the cube it belongs to.
    pub cube: usize,
    /// Which of the cube's four yaw-symmetric frames (0..4; always 0 without symmetry).
    pub symmetry: u8,
}

/// The grasp frames of a set of cubes.
///
/// A cube's grasp frame has its origin at the cube centre, z along the approach direction
/// (straight down), and x along the fingers' closing direction, square to a cube face:
/// `R_G = Rz(yaw + k π/2) Rx(π)`. A cube looks the same turned by 90° about z, so with
/// `symmetric` each cube contributes its four frames k = 0..3 to the minimum of eq. (2);
/// without it only k = 0 (the paper's single frame per target).
pub fn grasp_goals(cubes: &[Cube], symmetric: bool) -> Vec<Goal> {
    let per_cube = if symmetric { 4 } else { 1 };
    let mut goals = Vec::with_capacity(cubes.len() * per_cube);
    for (ci, cube) in cubes.iter().enumerate() {
        let [x, y, z] = cube.centre();
        for k in 0..per_cube {
            let yaw = cube.yaw + k as f64 * FRAC_PI_2;
            let rotation = Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), yaw)
                * Rotation3::from_axis_angle(&nalgebra::Vector3::x_axis(), PI);
            goals.push(Goal {
                goal_in_base: Pose::from_parts(Translation3::new(x, y, z), rotation),
                cube: ci,
                symmetry: k as u8,
            });
        }
    }
    goals
}

/// The pose error ᴳX_H of Table II: translation in cm and roll, pitch, yaw in degrees
/// (fixed axes, `R = Rz(yaw) Ry(pitch) Rx(roll)`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct PoseError {
    pub x_cm: f64,
    pub y_cm: f64,
    pub z_cm: f64,
    pub roll_deg: f64,
    pub pitch_deg: f64,
    pub yaw_deg: f64,
}

impl PoseError {
    /// From ᴳX_H = X_G⁻¹ X_H.
    pub fn from_tool_in_goal(tool_in_goal: &Pose) -> Self {
        let t = tool_in_goal.translation.vector * 100.0;
        let [r, p, y] = crate::se3::rpy(tool_in_goal);
        PoseError {
            x_cm: t.x,
            y_cm: t.y,
            z_cm: t.z,
            roll_deg: r.to_degrees(),
            pitch_deg: p.to_degrees(),
            yaw_deg: y.to_degrees(),
        }
    }

    /// Euclidean position error (cm).
    pub fn distance_cm(&self) -> f64 {
        (self.x_cm.powi(2) + self.y_cm.powi(2) + self.z_cm.powi(2)).sqrt()
    }
}
