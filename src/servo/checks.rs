//! The checks before every control step: where the arm may be (joint limits, the table's
//! extent, the height limit, the table itself, the camera view) and the time limit. The last
//! line of defence behind the safety filter ([`super::barrier`]), which keeps θ away from all
//! but the camera view: reaching one of these ends the run.

use nalgebra::Point3;

use super::config::{ServoConfig, TerminationConfig};
use super::grasp::{fingertip_height, GripperGeometry};
use super::record::Outcome;
use crate::render::Camera;
use crate::robot::{JointAngles, RobotModel};
use crate::scene::WorldConfig;

/// The checks before a step: θ unsafe (→ diverged, see [`safety_violation`]) or the time
/// limit passed (→ timeout). `in_view`: whether the tool must be in the camera's view (not
/// while a retreat runs, which reads no camera: [`super::retreat`]).
pub(super) fn unsafe_or_late(
    workspace: &Workspace,
    geometry: &GripperGeometry,
    (theta, opening): (&JointAngles, f64),
    in_view: bool,
    t: f64,
    cfg: &ServoConfig,
) -> Option<(Outcome, String)> {
    if let Some(why) = safety_violation(workspace, geometry, theta, opening, in_view) {
        return Some((Outcome::Diverged, why));
    }
    late(t, cfg)
}

/// The time limit passed (→ timeout).
pub(super) fn late(t: f64, cfg: &ServoConfig) -> Option<(Outcome, String)> {
    (t > cfg.control.timeout_s).then(|| {
        (
            Outcome::Timeout,
            format!("no convergence within {} s", cfg.control.timeout_s),
        )
    })
}

/// Where the arm may be: the robot, the table's extent, the camera view and the limits.
pub(super) struct Workspace<'a> {
    pub model: &'a RobotModel,
    pub world: &'a WorldConfig,
    pub camera: &'a Camera,
    pub termination: &'a TerminationConfig,
}

/// Why θ is unsafe, if it is: joint limits, the workspace box, the table, the camera view.
/// The last line of defence behind the safety filter, which keeps θ away from all but the
/// camera view: reaching one of these ends the run as diverged.
fn safety_violation(
    setup: &Workspace,
    geometry: &GripperGeometry,
    theta: &JointAngles,
    opening: f64,
    in_view: bool,
) -> Option<String> {
    let chain = &setup.model.chain;
    if let Err(e) = chain.check_limits(theta) {
        return Some(format!("joint limit: {e}"));
    }
    let tool = chain.tool_in_base(theta);
    let p = tool.translation.vector;
    let w = setup.world;
    if p.x < w.table_x[0] || p.x > w.table_x[1] || p.y < w.table_y[0] || p.y > w.table_y[1] {
        return Some(format!(
            "tool at ({:.3}, {:.3}) m left the table's extent",
            p.x, p.y
        ));
    }
    let term = setup.termination;
    if p.z > term.max_tool_height {
        return Some(format!(
            "tool {:.3} m above the table (max {})",
            p.z, term.max_tool_height
        ));
    }
    let tip = fingertip_height(geometry, &tool, opening + geometry.inner_offset);
    if tip < -term.max_table_penetration {
        return Some(format!(
            "gripper hit the table (fingertips {:.1} cm below its top)",
            -100.0 * tip
        ));
    }
    match setup.camera.project(&Point3::from(p)) {
        _ if !in_view => None,
        Some(uv) if setup.camera.contains(uv) => None,
        _ => Some("tool left the camera view".into()),
    }
}
