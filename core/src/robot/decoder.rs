//! The joint-angle decoder g(θ) of section III-A.

use super::kinematics::ChainFrames;

/// Length of g(θ): six joints × (9 rotation entries + 3 position entries).
pub const JOINT_DESCRIPTOR_LEN: usize = 72;

/// g(θ) = [vec(R_1), ξ_1ᵀ, …, vec(R_6), ξ_6ᵀ] ∈ R⁷² (section III-A), from the absolute joint
/// frames X_i = [R_i ξ_i; 0 1] in the base frame.
///
/// `vec` is the standard column-major vectorisation: for joint i the block is
/// `R[0,0] R[1,0] R[2,0] R[0,1] R[1,1] R[2,1] R[0,2] R[1,2] R[2,2] ξ_x ξ_y ξ_z`, i.e. the joint
/// frame's x axis, y axis and z axis (unit vectors in the base frame), then its origin in
/// metres. Entry 12·i + 6..12·i + 9 is therefore the direction of joint i's rotation axis
/// for the shipped UR5 (whose joints turn about their frames' z).
pub fn joint_descriptor(frames: &ChainFrames) -> [f64; JOINT_DESCRIPTOR_LEN] {
    let mut g = [0.0; JOINT_DESCRIPTOR_LEN];
    for (i, x) in frames.joints_in_base.iter().enumerate() {
        let block = &mut g[12 * i..12 * (i + 1)];
        // nalgebra matrices are column-major: as_slice() is vec(R).
        block[..9].copy_from_slice(x.rotation.matrix().as_slice());
        block[9..].copy_from_slice(x.translation.vector.as_slice());
    }
    g
}
