//! The geometric grasp criterion: after the servo converges the gripper closes, and the grasp
//! succeeds when the cube ends squarely between the finger pads.
//!
//! All tests are in the tool frame {H} (z the approach direction, x the closing direction),
//! with the finger pads taken from the URDF (their box visuals):
//!
//! 1. **Alignment.** The closing axis must be within `max_axis_angle_deg` (15°) of the
//!    normal of a cube face: a parallel gripper squares a cube up below that and slips off
//!    a corner above it. This is the yaw misalignment modulo 90° when the tool points down.
//!    The approach axis must be within `max_tilt_deg` (20°) of vertical.
//! 2. **Clearance.** The open fingers must pass beside the cube: its centre offset along the
//!    closing axis plus its half extent along that axis plus `clearance` must not exceed
//!    the open finger's inner face (70 mm with the 140 mm stroke); closing then pushes the
//!    cube to the centre and stops on two opposite faces.
//! 3. **Contact.** The cube's extent must overlap the pads by at least `min_width_overlap`
//!    (15 mm) across them (the pads are 35 mm wide) and `min_depth_overlap` (15 mm) along
//!    the approach axis (the pads are 110 mm long and end 10 mm beyond {H}).
//! 4. **Table.** The fingertips may not be more than `max_table_penetration` (1 cm, the
//!    compliance of the pads and the table) below the table top.
//!
//! Other cubes are not checked for collision with the fingers.

use nalgebra::{Point3, Vector3};
use serde::Serialize;

use super::config::GraspConfig;
use crate::clf::Cube;
use crate::robot::{Geometry, RobotModel};
use crate::se3::Pose;
use crate::{Error, Result};

/// The parallel gripper as the criterion needs it, in the tool frame {H}.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripperGeometry {
    /// The largest per-finger opening (m): the inner face's distance from the centre.
    pub max_opening: f64,
    /// Pad half width across the closing direction (m, along {H}'s y).
    pub pad_half_width: f64,
    /// Pad extent along the approach axis (m, {H}'s z; positive is beyond {H}).
    pub pad_z: [f64; 2],
    /// Pad thickness along the closing direction (m).
    pub pad_thickness: f64,
    /// Where the inner face is at finger position q = 0 (m along the closing direction).
    pub inner_offset: f64,
}

impl GripperGeometry {
    /// From the model's master finger joint and its box visual (the URDF's finger link).
    /// The finger must move along {H}'s x.
    pub fn from_model(model: &RobotModel) -> Result<Self> {
        let chain = &model.chain;
        let tool_in_joint6 = chain.flange_in_joint6() * chain.tool_in_flange();
        let missing = |m: &str| Error::UrdfStructure {
            source_name: model.name.clone(),
            message: format!("gripper: {m}"),
        };
        let a = model
            .attachments
            .iter()
            .find(|a| a.finger.as_ref().is_some_and(|f| f.mimic.is_none()) && a.chain_frame == 6)
            .ok_or_else(|| missing("no prismatic finger joint on the wrist"))?;
        let f = a.finger.as_ref().expect("filtered on finger");
        let v = model
            .visuals
            .iter()
            .find(|v| v.link == a.link && matches!(v.geometry, Geometry::Box { .. }))
            .ok_or_else(|| missing(&format!("finger link '{}' has no box visual", a.link)))?;
        let Geometry::Box { size } = v.geometry else {
            unreachable!("matched a box")
        };
        let finger_in_tool = tool_in_joint6.inverse() * a.offset * f.origin;
        let axis = finger_in_tool.rotation * f.axis.into_inner();
        if (axis - Vector3::x()).norm() > 1e-6 {
            return Err(missing(&format!(
                "finger '{}' moves along {axis:?} in the tool frame; clf expects +x",
                f.name
            )));
        }
        // The pad box's corners in {H} at q = 0.
        let mut lo = Vector3::repeat(f64::INFINITY);
        let mut hi = Vector3::repeat(f64::NEG_INFINITY);
        for k in 0..8 {
            let c = Vector3::new(
                if k & 1 == 0 { -0.5 } else { 0.5 } * size[0],
                if k & 2 == 0 { -0.5 } else { 0.5 } * size[1],
                if k & 4 == 0 { -0.5 } else { 0.5 } * size[2],
            );
            let p = finger_in_tool * v.origin * Point3::from(c);
            lo = lo.inf(&p.coords);
            hi = hi.sup(&p.coords);
        }
        Ok(GripperGeometry {
            max_opening: f.upper + lo.x,
            pad_half_width: 0.5 * (hi.y - lo.y),
            pad_z: [lo.z, hi.z],
            pad_thickness: hi.x - lo.x,
            inner_offset: lo.x,
        })
    }
}

/// The criterion's measurements and verdict.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GraspCheck {
    pub success: bool,
    /// Why it failed (empty on success).
    pub reasons: Vec<String>,
    /// Angle between the closing axis and the nearest face normal (deg).
    pub axis_angle_deg: f64,
    /// Tilt of the approach axis from vertical (deg).
    pub tilt_deg: f64,
    /// Cube centre in {H} (m).
    pub cube_in_tool: [f64; 3],
    /// Room left beside the cube for each open finger (m; negative: a finger lands on it).
    pub clearance_m: f64,
    /// Overlaps of cube and pads across and along the pads (m).
    pub width_overlap_m: f64,
    pub depth_overlap_m: f64,
    /// Lowest fingertip above the table top (m).
    pub fingertip_height_m: f64,
    /// The per-finger opening at which the fingers stop on the cube (m).
    pub closed_opening_m: f64,
}

/// Applies the criterion to a cube for the tool at `tool_in_base` with the fingers open.
pub fn check_grasp(
    geometry: &GripperGeometry,
    cfg: &GraspConfig,
    max_table_penetration: f64,
    tool_in_base: &Pose,
    cube: &Cube,
) -> GraspCheck {
    let r_h = tool_in_base.rotation.matrix();
    let cube_in_tool = tool_in_base.inverse() * Point3::from(cube.centre());
    let c = cube_in_tool.coords;
    // Cube face normals in {H}.
    let (s, co) = cube.yaw.sin_cos();
    let normals_base = [
        Vector3::new(co, s, 0.0),
        Vector3::new(-s, co, 0.0),
        Vector3::z(),
    ];
    let normals: Vec<Vector3<f64>> = normals_base.iter().map(|n| r_h.transpose() * n).collect();
    let half_extent = |u: &Vector3<f64>| -> f64 {
        0.5 * cube.edge * normals.iter().map(|n| n.dot(u).abs()).sum::<f64>()
    };
    let (hx, hy, hz) = (
        half_extent(&Vector3::x()),
        half_extent(&Vector3::y()),
        half_extent(&Vector3::z()),
    );
    let best = normals
        .iter()
        .map(|n| n.x.abs())
        .fold(0.0f64, f64::max)
        .min(1.0);
    let axis_angle_deg = best.acos().to_degrees();
    let tilt_deg = (-r_h[(2, 2)]).clamp(-1.0, 1.0).acos().to_degrees();
    let clearance_m = geometry.max_opening - (c.x.abs() + hx + cfg.clearance);
    let overlap = |a: [f64; 2], b: [f64; 2]| a[1].min(b[1]) - a[0].max(b[0]);
    let width_overlap_m = overlap(
        [-geometry.pad_half_width, geometry.pad_half_width],
        [c.y - hy, c.y + hy],
    );
    let depth_overlap_m = overlap(geometry.pad_z, [c.z - hz, c.z + hz]);
    let fingertip_height_m = fingertip_height(geometry, tool_in_base, geometry.max_opening);
    let mut reasons = Vec::new();
    if axis_angle_deg > cfg.max_axis_angle_deg {
        reasons.push(format!(
            "closing axis {axis_angle_deg:.1}° from the nearest face normal (max {:.0}°)",
            cfg.max_axis_angle_deg
        ));
    }
    if tilt_deg > cfg.max_tilt_deg {
        reasons.push(format!(
            "approach axis tilted {tilt_deg:.1}° from vertical (max {:.0}°)",
            cfg.max_tilt_deg
        ));
    }
    if clearance_m < 0.0 {
        reasons.push(format!(
            "a finger lands on the cube (cube {:.1} cm off centre along the closing axis)",
            100.0 * c.x.abs()
        ));
    }
    if width_overlap_m < cfg.min_width_overlap {
        reasons.push(format!(
            "pads overlap the cube by {:.1} mm across (min {:.0} mm)",
            1e3 * width_overlap_m,
            1e3 * cfg.min_width_overlap
        ));
    }
    if depth_overlap_m < cfg.min_depth_overlap {
        reasons.push(format!(
            "pads overlap the cube by {:.1} mm in depth (min {:.0} mm)",
            1e3 * depth_overlap_m,
            1e3 * cfg.min_depth_overlap
        ));
    }
    if fingertip_height_m < -max_table_penetration {
        reasons.push(format!(
            "fingertips {:.1} cm into the table (max {:.1} cm)",
            -100.0 * fingertip_height_m,
            100.0 * max_table_penetration
        ));
    }
    GraspCheck {
        success: reasons.is_empty(),
        reasons,
        axis_angle_deg,
        tilt_deg,
        cube_in_tool: c.into(),
        clearance_m,
        width_overlap_m,
        depth_overlap_m,
        fingertip_height_m,
        closed_opening_m: hx.min(geometry.max_opening),
    }
}

/// The lowest fingertip's height above the table top (m) for the tool at `tool_in_base` with
/// the fingers' inner faces at `inner_face` (m) from the centre.
pub fn fingertip_height(geometry: &GripperGeometry, tool_in_base: &Pose, inner_face: f64) -> f64 {
    geometry
        .fingertip_points(inner_face)
        .iter()
        .map(|p| (tool_in_base * p).z)
        .fold(f64::INFINITY, f64::min)
}

impl GripperGeometry {
    /// The eight corners of the two pads' tips (the end beyond {H}) in the tool frame {H} (m),
    /// with the inner faces at `inner_face` from the centre along the closing axis x.
    pub fn fingertip_points(&self, inner_face: f64) -> [Point3<f64>; 8] {
        let (x0, x1, w) = (
            inner_face,
            inner_face + self.pad_thickness,
            self.pad_half_width,
        );
        let corners = [(x0, -w), (x0, w), (x1, -w), (x1, w)];
        std::array::from_fn(|k| {
            let side = if k < 4 { -1.0 } else { 1.0 };
            let (x, y) = corners[k % 4];
            Point3::new(side * x, y, self.pad_z[1])
        })
    }
}
