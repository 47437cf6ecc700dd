//! The arm: a serial chain of six revolute joints loaded from a URDF, its forward kinematics
//! and Jacobians, the analytic UR inverse kinematics, and the joint-angle decoder g(θ).
//!
//! Frames (all SE(3), metres, radians):
//! - the **base frame** is the URDF's root link (for the shipped UR5: ROS `base_link`, z up,
//!   x from the base towards the workspace and the camera);
//! - the **joint frames** X_1..X_6 are the child-link frames of the six joints: origin on the
//!   joint axis, turning with the joint;
//! - the **flange** is UR's tool flange (DH frame 6, ROS `tool0`);
//! - the **tool frame** {H} is the paper's end-effector frame, between the gripper's fingers.

mod chain;
mod decoder;
mod ik;
mod kinematics;
mod trig;
mod urdf;

pub use chain::{
    check_joint_angles, Attachment, Chain, ChainJoint, FingerJoint, Geometry, JointAngles,
    RobotModel, Visual,
};
pub use decoder::{joint_descriptor, JOINT_DESCRIPTOR_LEN};
pub use ik::{IkSolutions, UrGeometry};
pub use kinematics::ChainFrames;
pub use trig::sin_cos6;

/// The UR5 + gripper URDF shipped with clf (`models/ur5.urdf`), embedded so the binary
/// works from any folder.
pub const UR5_URDF: &str = include_str!("../../../models/ur5.urdf");

impl RobotModel {
    /// The shipped UR5 with its two-finger gripper.
    pub fn ur5() -> Self {
        Self::from_urdf_str(UR5_URDF, "models/ur5.urdf")
            .expect("the embedded models/ur5.urdf is valid (tested)")
    }
}
