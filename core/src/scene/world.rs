//! The simulated world: the table the UR5 stands on, the floor, the workspace where cubes
//! go, and random scenes sampled as in the paper (section IV-A).

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{Rotation3, Translation3, Vector3};
use rand::Rng;
use serde::{Deserialize, Serialize};

use super::{CubeSpec, SceneSpec};
use crate::clf::Cube;
use crate::robot::{JointAngles, UrGeometry};
use crate::se3::Pose;
use crate::{Error, Result};

/// Geometry of the world around the robot (metres, robot base frame: z = 0 is the table top,
/// x points from the base towards the camera).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorldConfig {
    /// Height of the table top above the floor.
    pub table_height: f64,
    /// Table top extent along x and y.
    #[serde(with = "crate::io::exact")]
    pub table_x: [f64; 2],
    #[serde(with = "crate::io::exact")]
    pub table_y: [f64; 2],
    /// Thickness of the table top.
    pub table_thickness: f64,
    /// The workspace where random cubes are placed (paper: 1 m across × 0.4 m deep).
    #[serde(with = "crate::io::exact")]
    pub workspace_x: [f64; 2],
    #[serde(with = "crate::io::exact")]
    pub workspace_y: [f64; 2],
    /// Cube edge length.
    pub cube_edge: f64,
    /// Probability that each of the three cubes is present in a random scene.
    pub cube_probability: f64,
    /// Maximum number of cubes.
    pub max_cubes: usize,
}

impl Default for WorldConfig {
    fn default() -> Self {
        WorldConfig {
            table_height: 0.75,
            table_x: [-0.45, 0.95],
            table_y: [-0.8, 0.8],
            table_thickness: 0.05,
            workspace_x: [0.25, 0.65],
            workspace_y: [-0.5, 0.5],
            cube_edge: 0.05,
            cube_probability: 0.7,
            max_cubes: 3,
        }
    }
}

/// The corners of a cube's footprint (m, base frame).
fn footprint(c: &Cube) -> [[f64; 2]; 4] {
    let h = 0.5 * c.edge;
    let (s, co) = c.yaw.sin_cos();
    [[h, h], [-h, h], [-h, -h], [h, -h]].map(|[x, y]| {
        [
            c.position_xy[0] + co * x - s * y,
            c.position_xy[1] + s * x + co * y,
        ]
    })
}

/// `true` when two cubes' footprints intersect (separating-axis test on the two squares).
pub fn cubes_overlap(a: &Cube, b: &Cube) -> bool {
    let (fa, fb) = (footprint(a), footprint(b));
    for yaw in [a.yaw, a.yaw + FRAC_PI_2, b.yaw, b.yaw + FRAC_PI_2] {
        let axis = [yaw.cos(), yaw.sin()];
        let proj = |f: &[[f64; 2]; 4]| {
            f.iter()
                .map(|p| p[0] * axis[0] + p[1] * axis[1])
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                    (lo.min(v), hi.max(v))
                })
        };
        let ((a0, a1), (b0, b1)) = (proj(&fa), proj(&fb));
        if a1 < b0 || b1 < a0 {
            return false;
        }
    }
    true
}

impl WorldConfig {
    /// Checks that the numbers make sense and that every point of the workspace is
    /// reachable with the gripper pointing down at cube height, for every yaw (IK on a
    /// grid of 9 × 21 points × 8 yaws).
    pub fn validate(&self, ur: &UrGeometry, source: &str) -> Result<()> {
        let bad = |field: &str, message: String| Error::InvalidFile {
            path: source.into(),
            field: field.to_string(),
            message,
        };
        for (name, r) in [
            ("table_x", self.table_x),
            ("table_y", self.table_y),
            ("workspace_x", self.workspace_x),
            ("workspace_y", self.workspace_y),
        ] {
            if !(r[0].is_finite() && r[1].is_finite() && r[0] < r[1]) {
                return Err(bad(
                    name,
                    format!("{r:?} is not an increasing pair of finite numbers"),
                ));
            }
        }
        if !(self.cube_edge > 0.0 && self.cube_edge < 0.3) {
            return Err(bad(
                "cube_edge",
                format!("{} m is not in (0, 0.3)", self.cube_edge),
            ));
        }
        if !(0.0..=1.0).contains(&self.cube_probability) || self.cube_probability == 0.0 {
            return Err(bad(
                "cube_probability",
                format!("{} is not in (0, 1]", self.cube_probability),
            ));
        }
        if !(self.table_height > 0.0 && self.table_height.is_finite()) {
            return Err(bad(
                "table_height",
                format!("{} m must be positive", self.table_height),
            ));
        }
        if self.max_cubes == 0 || self.max_cubes > 16 {
            return Err(bad(
                "max_cubes",
                format!("{} is not in 1..=16", self.max_cubes),
            ));
        }
        if self.workspace_x[0] < self.table_x[0]
            || self.workspace_x[1] > self.table_x[1]
            || self.workspace_y[0] < self.table_y[0]
            || self.workspace_y[1] > self.table_y[1]
        {
            return Err(bad(
                "workspace_x",
                "the workspace must lie on the table".into(),
            ));
        }
        for i in 0..=8 {
            for k in 0..=20 {
                let x = self.workspace_x[0]
                    + (self.workspace_x[1] - self.workspace_x[0]) * i as f64 / 8.0;
                let y = self.workspace_y[0]
                    + (self.workspace_y[1] - self.workspace_y[0]) * k as f64 / 20.0;
                for yaw_k in 0..8 {
                    let yaw = -PI + yaw_k as f64 * PI / 4.0;
                    let pose = Pose::from_parts(
                        Translation3::new(x, y, 0.5 * self.cube_edge),
                        Rotation3::from_axis_angle(&Vector3::z_axis(), yaw)
                            * Rotation3::from_axis_angle(&Vector3::x_axis(), PI),
                    );
                    if ur.solve_tool(&pose).is_empty() {
                        return Err(bad(
                            "workspace_x",
                            format!("({x:.3}, {y:.3}) m with yaw {:.0}° is not reachable with the gripper pointing down", yaw.to_degrees()),
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    /// Reads a scene file and checks it against this world ([`Self::check_scene`]): the one
    /// way every command takes a scene, so each refuses the same files with the same error
    /// (the file and the field at fault).
    pub fn load_scene(&self, path: &std::path::Path) -> Result<SceneSpec> {
        let spec = SceneSpec::from_file(path)?;
        self.check_scene(&spec, &path.display().to_string())?;
        Ok(spec)
    }

    /// Checks a scene against the world: every cube on the table, no two overlapping, at the
    /// start and after each of its `[[events]]`.
    pub fn check_scene(&self, scene: &SceneSpec, source: &str) -> Result<()> {
        let cubes = scene.cubes_with_edge(self.cube_edge);
        let ids: Vec<usize> = (0..cubes.len()).collect();
        self.check_cubes(&cubes, &ids, source, &|i| format!("cubes[{i}].position"))?;
        let mut dynamic = super::DynamicScene::new(scene, self.cube_edge);
        for (k, e) in scene.events.iter().enumerate() {
            dynamic.advance(e.t);
            let (cubes, ids) = dynamic.cubes();
            self.check_cubes(&cubes, &ids, source, &|_| format!("events[{k}].position"))?;
        }
        Ok(())
    }

    /// Every cube on the table and no two overlapping; `ids` are the cubes' scene ids (for
    /// messages) and `field` names the file field at fault for cube id i.
    fn check_cubes(
        &self,
        cubes: &[Cube],
        ids: &[usize],
        source: &str,
        field: &dyn Fn(usize) -> String,
    ) -> Result<()> {
        for (i, c) in cubes.iter().enumerate() {
            for p in footprint(c) {
                if p[0] < self.table_x[0]
                    || p[0] > self.table_x[1]
                    || p[1] < self.table_y[0]
                    || p[1] > self.table_y[1]
                {
                    return Err(Error::InvalidFile {
                        path: source.into(),
                        field: field(ids[i]),
                        message: format!(
                            "cube {} at ({:.3}, {:.3}) m is off the table (x in {:?}, y in {:?})",
                            ids[i], c.position_xy[0], c.position_xy[1], self.table_x, self.table_y
                        ),
                    });
                }
            }
            for (j, d) in cubes.iter().enumerate().take(i) {
                if cubes_overlap(c, d) {
                    return Err(Error::InvalidFile {
                        path: source.into(),
                        field: field(ids[i]),
                        message: format!("cube {} overlaps cube {}", ids[i], ids[j]),
                    });
                }
            }
        }
        Ok(())
    }

    /// A random scene as in the paper: each of `max_cubes` cubes present with probability
    /// `cube_probability` (at least one), position uniform in the workspace, yaw uniform,
    /// no overlap (overlapping draws are redrawn).
    pub fn sample_cubes(&self, rng: &mut impl Rng) -> Vec<Cube> {
        let count = loop {
            let n = (0..self.max_cubes)
                .filter(|_| rng.random_bool(self.cube_probability))
                .count();
            if n > 0 {
                break n;
            }
        };
        self.place_cubes(rng, count)
    }

    /// `count` cubes, position uniform in the workspace, yaw uniform, no overlap (overlapping
    /// draws are redrawn).
    pub fn place_cubes(&self, rng: &mut impl Rng, count: usize) -> Vec<Cube> {
        let mut cubes: Vec<Cube> = Vec::with_capacity(count);
        while cubes.len() < count {
            let c = Cube {
                position_xy: [
                    rng.random_range(self.workspace_x[0]..=self.workspace_x[1]),
                    rng.random_range(self.workspace_y[0]..=self.workspace_y[1]),
                ],
                yaw: rng.random_range(-PI..PI),
                edge: self.cube_edge,
            };
            if cubes.iter().all(|d| !cubes_overlap(&c, d)) {
                cubes.push(c);
            }
        }
        cubes
    }

    /// A random scene file (cubes, lighting, the home pose).
    pub fn sample_scene(&self, rng: &mut impl Rng, lighting: super::Lighting) -> SceneSpec {
        let cubes = self.sample_cubes(rng);
        SceneSpec {
            cubes: cubes
                .iter()
                .map(|c| CubeSpec {
                    position: c.position_xy.map(|v| (v * 1e4).round() / 1e4),
                    yaw_deg: (c.yaw.to_degrees() * 100.0).round() / 100.0,
                })
                .collect(),
            lighting: Some(lighting),
            start_theta: Some(crate::HOME_THETA),
            cube_edge: Some(self.cube_edge),
            ..Default::default()
        }
    }

    /// The home pose as joint angles.
    pub fn home(&self) -> JointAngles {
        JointAngles::from(crate::HOME_THETA)
    }
}
