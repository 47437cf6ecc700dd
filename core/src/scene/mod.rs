//! Scene files (TOML): the cubes on the table, the lighting and the arm's start pose.
//!
//! ```toml
//! lighting = "day"                 # or "night"; optional
//! start_theta = [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]   # rad; optional
//! cube_edge = 0.05                 # m; optional, default 0.05
//!
//! [[cubes]]
//! position = [0.45, 0.10]          # m, robot base frame; the cube rests on the table (z = 0)
//! yaw_deg = 30.0                   # rotation about the vertical, degrees
//!
//! [[events]]                       # optional: change the scene while the servo runs
//! t = 2.0                          # simulated seconds
//! action = "move"                  # "move" | "remove" | "add" (see `events`)
//! cube = 0
//! position = [0.50, 0.20]
//! ```

mod distractor;
mod events;
mod world;

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::clf::Cube;
use crate::robot::JointAngles;
use crate::{Error, Result};

pub use distractor::{
    hsv_to_rgb, hue_deg, place_distractors, place_distractors_in, Distractor, DistractorColours,
    DistractorShape, DISTRACTOR_COLOURS,
};
pub use events::{event_order, AppliedEvent, DynamicScene, EventAction, SceneEvent};
pub use world::{cubes_overlap, WorldConfig};

/// The default cube edge length (m).
pub const DEFAULT_CUBE_EDGE: f64 = 0.05;

/// Lighting presets (the paper tested day and night).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Lighting {
    #[default]
    Day,
    Night,
}

/// One cube as written in a scene file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CubeSpec {
    /// (x, y) of the cube's centre in the robot base frame (m).
    #[serde(with = "crate::io::exact")]
    pub position: [f64; 2],
    /// Yaw about the vertical (degrees).
    #[serde(default)]
    pub yaw_deg: f64,
}

/// A scene file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SceneSpec {
    #[serde(default)]
    pub cubes: Vec<CubeSpec>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lighting: Option<Lighting>,
    #[serde(
        with = "crate::io::exact_opt",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub start_theta: Option<[f64; 6]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cube_edge: Option<f64>,
    /// Cube colour, linear RGB in [0, 1] (default: red).
    #[serde(
        with = "crate::io::exact_opt",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub cube_color: Option<[f64; 3]>,
    /// Per-finger opening of the gripper (m, 0 closed .. 0.07 open; default open).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gripper_opening: Option<f64>,
    /// Scheduled changes (servo only): move, remove or add cubes at simulated times.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub events: Vec<SceneEvent>,
}

impl SceneSpec {
    /// Reads and validates a scene file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::from_toml_str(&text, path)
    }

    /// Parses and validates scene TOML; `path` names the source in errors.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Self> {
        let spec: SceneSpec = crate::io::parse_toml(text, path)?;
        spec.validate(path)?;
        Ok(spec)
    }

    fn validate(&self, path: &Path) -> Result<()> {
        let invalid = |field: String, message: String| Error::InvalidFile {
            path: path.to_path_buf(),
            field,
            message,
        };
        for (i, c) in self.cubes.iter().enumerate() {
            for (k, v) in c.position.iter().enumerate() {
                if !v.is_finite() {
                    return Err(invalid(
                        format!("cubes[{i}].position[{k}]"),
                        format!("{v} is not finite"),
                    ));
                }
            }
            if !c.yaw_deg.is_finite() {
                return Err(invalid(
                    format!("cubes[{i}].yaw_deg"),
                    format!("{} is not finite", c.yaw_deg),
                ));
            }
        }
        if let Some(t) = &self.start_theta {
            if let Some(k) = t.iter().position(|v| !v.is_finite()) {
                return Err(invalid(
                    format!("start_theta[{k}]"),
                    format!("{} is not finite", t[k]),
                ));
            }
        }
        if let Some(c) = &self.cube_color {
            if let Some(k) = c.iter().position(|v| !(0.0..=1.0).contains(v)) {
                return Err(invalid(
                    format!("cube_color[{k}]"),
                    format!("{} is not in [0, 1]", c[k]),
                ));
            }
        }
        if let Some(q) = self.gripper_opening {
            if !(0.0..=0.07).contains(&q) {
                return Err(invalid(
                    "gripper_opening".into(),
                    format!("{q} m is not in [0, 0.07]"),
                ));
            }
        }
        if let Some((k, field, message)) = events::check_events(self.cubes.len(), &self.events) {
            return Err(invalid(format!("events[{k}].{field}"), message));
        }
        if let Some(e) = self.cube_edge {
            if !(e.is_finite() && e > 0.0 && e < 0.5) {
                return Err(invalid(
                    "cube_edge".into(),
                    format!("{e} m is not in (0, 0.5)"),
                ));
            }
        }
        Ok(())
    }

    /// The cubes as cLf inputs (radians, metres).
    pub fn cubes(&self) -> Vec<Cube> {
        self.cubes_with_edge(DEFAULT_CUBE_EDGE)
    }

    /// The cubes, with `default_edge` where the file gives no `cube_edge`.
    pub fn cubes_with_edge(&self, default_edge: f64) -> Vec<Cube> {
        let edge = self.cube_edge.unwrap_or(default_edge);
        self.cubes
            .iter()
            .map(|c| Cube {
                position_xy: c.position,
                yaw: c.yaw_deg.to_radians(),
                edge,
            })
            .collect()
    }

    /// The start pose, if the file gives one.
    pub fn start_theta(&self) -> Option<JointAngles> {
        self.start_theta.map(|t| JointAngles::from_column_slice(&t))
    }

    /// Writes the scene as TOML.
    pub fn to_toml_string(&self) -> String {
        toml::to_string_pretty(self).expect("a SceneSpec always serialises")
    }
}
