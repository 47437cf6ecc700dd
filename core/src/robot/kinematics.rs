//! Forward kinematics and velocity Jacobians (paper section II-A and II-C).

use nalgebra::{Matrix3, Matrix3x6, Matrix6, Rotation3, Vector3};

use super::chain::{Chain, JointAngles};
use crate::se3::Pose;

/// All frames of the chain for one θ, expressed in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainFrames {
    /// Joint frames X_1..X_6 (the child-link frames of the six joints).
    pub joints_in_base: [Pose; 6],
    /// UR's tool flange (DH frame 6, ROS `tool0`).
    pub flange_in_base: Pose,
    /// The tool frame X_H = X_H(θ) of the paper.
    pub tool_in_base: Pose,
}

impl Chain {
    /// Forward kinematics: the six joint frames, the flange and the tool frame X_H(θ), all in
    /// the base frame (metres, radians).
    pub fn forward_kinematics(&self, theta: &JointAngles) -> ChainFrames {
        let mut joints_in_base = [Pose::identity(); 6];
        let mut x = Pose::identity();
        for (i, j) in self.joints.iter().enumerate() {
            x *= j.origin;
            rotate_about_joint_axis(&mut x, j, theta[i]);
            joints_in_base[i] = x;
        }
        let flange_in_base = x * self.flange_in_joint6;
        ChainFrames {
            joints_in_base,
            flange_in_base,
            tool_in_base: flange_in_base * self.tool_in_flange,
        }
    }

    /// The tool frame X_H(θ) alone.
    pub fn tool_in_base(&self, theta: &JointAngles) -> Pose {
        self.forward_kinematics(theta).tool_in_base
    }

    /// Base-frame ("spatial at the tool", RTB's `jacob0`) Jacobian of {H}: column i is
    /// (ω_i, v_i) with ω the angular velocity in the base frame (rad/s) and v the velocity of
    /// the tool origin in the base frame (m/s), per unit θ̇_i. Rows (Ω, V) order.
    pub fn jacobian_base(&self, theta: &JointAngles) -> Matrix6<f64> {
        self.jacobian_base_at(&self.forward_kinematics(theta))
    }

    /// Body-frame Jacobian J(θ) of {H} as the paper's section II-C uses it:
    /// (Ω, V)ᵀ = J(θ) θ̇ with Ω and V the angular and translational velocity of X_H expressed
    /// in the tool frame, i.e. X_H⁻¹ Ẋ_H = (J θ̇)^∧.
    pub fn jacobian_body(&self, theta: &JointAngles) -> Matrix6<f64> {
        self.jacobian_body_at(&self.forward_kinematics(theta))
    }
}

#[inline]
fn rotate_about_joint_axis(x: &mut Pose, j: &super::chain::ChainJoint, q: f64) {
    if j.axis_is_z {
        // R ← R Rz(q): mix the first two columns; translation is unchanged.
        let (s, c) = q.sin_cos();
        let m = x.rotation.matrix_mut_unchecked();
        for r in 0..3 {
            let a = m[(r, 0)];
            let b = m[(r, 1)];
            m[(r, 0)] = c * a + s * b;
            m[(r, 1)] = -s * a + c * b;
        }
    } else {
        x.rotation *= Rotation3::from_axis_angle(&j.axis, q);
    }
}

/// Joint axes (unit, base frame) and the tool origin, shared by both Jacobians.
#[inline]
fn axes_in_base(chain: &Chain, frames: &ChainFrames) -> [Vector3<f64>; 6] {
    std::array::from_fn(|i| {
        let j = &chain.joints[i];
        if j.axis_is_z {
            frames.joints_in_base[i]
                .rotation
                .matrix()
                .column(2)
                .into_owned()
        } else {
            frames.joints_in_base[i].rotation * j.axis.into_inner()
        }
    })
}

impl Chain {
    /// [`Chain::jacobian_base`] from frames already computed for the same θ.
    pub fn jacobian_base_at(&self, frames: &ChainFrames) -> Matrix6<f64> {
        let axes = axes_in_base(self, frames);
        let p_tool = frames.tool_in_base.translation.vector;
        let mut jac = Matrix6::zeros();
        for (i, a) in axes.iter().enumerate() {
            let v = a.cross(&(p_tool - frames.joints_in_base[i].translation.vector));
            jac.fixed_view_mut::<3, 1>(0, i).copy_from(a);
            jac.fixed_view_mut::<3, 1>(3, i).copy_from(&v);
        }
        jac
    }

    /// [`Chain::jacobian_body`] from frames already computed for the same θ.
    pub fn jacobian_body_at(&self, frames: &ChainFrames) -> Matrix6<f64> {
        let axes = axes_in_base(self, frames);
        let rt: Matrix3<f64> = frames.tool_in_base.rotation.matrix().transpose();
        let p_tool = frames.tool_in_base.translation.vector;
        let mut jac = Matrix6::zeros();
        for (i, a) in axes.iter().enumerate() {
            let v = a.cross(&(p_tool - frames.joints_in_base[i].translation.vector));
            jac.fixed_view_mut::<3, 1>(0, i).copy_from(&(rt * a));
            jac.fixed_view_mut::<3, 1>(3, i).copy_from(&(rt * v));
        }
        jac
    }
}

impl Chain {
    /// Position Jacobian of a point rigidly attached to joint frame X_`frame` (1..=6; the
    /// flange and the tool frame move with X_6), at `point` in the base frame (m): column i is
    /// the point's velocity in the base frame (m/s) per unit θ̇_i, ω_i × (p − o_i) for the
    /// joints i ≤ `frame` that move it and zero for the others.
    pub fn point_jacobian_at(
        &self,
        frames: &ChainFrames,
        frame: usize,
        point: &Vector3<f64>,
    ) -> Matrix3x6<f64> {
        assert!(
            (1..=6).contains(&frame),
            "joint frame {frame} is not in 1..=6"
        );
        let axes = axes_in_base(self, frames);
        let mut jac = Matrix3x6::zeros();
        for (i, a) in axes.iter().enumerate().take(frame) {
            let v = a.cross(&(point - frames.joints_in_base[i].translation.vector));
            jac.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
        }
        jac
    }
}
