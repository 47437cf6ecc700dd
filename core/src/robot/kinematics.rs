//! Forward kinematics and velocity Jacobians (paper section II-A and II-C).

use nalgebra::{Matrix3, Matrix3x6, Matrix6, Rotation3, Translation3, Vector3};

use super::chain::{Chain, ChainJoint, JointAngles, SignedAxes, StepKind};
use super::trig::sin_cos6;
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
        let x = self.walk(theta, |i, x| joints_in_base[i] = x.pose());
        let flange = x.times(&Frame::of(&self.flange_in_joint6));
        ChainFrames {
            joints_in_base,
            flange_in_base: flange.pose(),
            tool_in_base: flange.times(&Frame::of(&self.tool_in_flange)).pose(),
        }
    }

    /// The tool frame in joint frame 6, `flange_in_joint6 · tool_in_flange`, as the body
    /// Jacobian's walk back starts from it ([`Chain`] keeps it).
    pub(crate) fn fixed_tool_offset(flange_in_joint6: &Pose, tool_in_flange: &Pose) -> Pose {
        Frame::of(flange_in_joint6)
            .times(&Frame::of(tool_in_flange))
            .pose()
    }

    /// The tool frame X_H(θ) alone.
    pub fn tool_in_base(&self, theta: &JointAngles) -> Pose {
        self.forward_kinematics(theta).tool_in_base
    }

    /// Base-frame ("spatial at the tool", RTB's `jacob0`) Jacobian of {H}: column i is
    /// (ω_i, v_i) with ω the angular velocity in the base frame (rad/s) and v the velocity of
    /// the tool origin in the base frame (m/s), per unit θ̇_i. Rows (Ω, V) order.
    pub fn jacobian_base(&self, theta: &JointAngles) -> Matrix6<f64> {
        let (columns, _) = self.base_columns(theta);
        let mut jac = Matrix6::zeros();
        for (i, (a, v)) in columns.iter().enumerate() {
            for k in 0..3 {
                jac[(k, i)] = a[k];
                jac[(k + 3, i)] = v[k];
            }
        }
        jac
    }

    /// Body-frame Jacobian J(θ) of {H} as the paper's section II-C uses it:
    /// (Ω, V)ᵀ = J(θ) θ̇ with Ω and V the angular and translational velocity of X_H expressed
    /// in the tool frame, i.e. X_H⁻¹ Ẋ_H = (J θ̇)^∧.
    ///
    /// A chain whose joints all turn about their z axes (every UR) walks back from the tool
    /// instead ([`Chain::body_walk_back`]); any other takes the base-frame columns and turns
    /// them into the tool frame.
    pub fn jacobian_body(&self, theta: &JointAngles) -> Matrix6<f64> {
        if self.joints.iter().all(|j| j.axis_is_z) {
            let sin_cos = sin_cos6(&std::array::from_fn(|i| theta[i]));
            let steps = self.joints.each_ref().map(|j| j.step);
            return if steps == UR_STEPS {
                self.body_walk_back(sin_cos, UR_STEPS)
            } else {
                self.body_walk_back(sin_cos, steps)
            };
        }
        let (columns, tool) = self.base_columns(theta);
        let mut jac = Matrix6::zeros();
        for (i, (a, v)) in columns.iter().enumerate() {
            for k in 0..3 {
                // Rᵀ x: the tool frame's columns dotted with x.
                let c = &tool.c[k];
                jac[(k, i)] = c[0] * a[0] + c[1] * a[1] + c[2] * a[2];
                jac[(k + 3, i)] = c[0] * v[0] + c[1] * v[1] + c[2] * v[2];
            }
        }
        jac
    }

    /// The base-frame Jacobian's columns, each joint's axis a_i and the tool origin's velocity
    /// a_i × (p_H − o_i) (base frame), and the tool frame, without the poses of
    /// [`Chain::forward_kinematics`]: what both Jacobians need.
    #[inline(always)]
    fn base_columns(&self, theta: &JointAngles) -> ([Column; 6], Frame) {
        let mut axes = [[0.0; 3]; 6];
        let mut origins = [[0.0; 3]; 6];
        let x = self.walk(theta, |i, x| {
            let j = &self.joints[i];
            axes[i] = if j.axis_is_z {
                x.c[2]
            } else {
                x.rotate(&[j.axis.x, j.axis.y, j.axis.z])
            };
            origins[i] = x.p;
        });
        let tool = x
            .times(&Frame::of(&self.flange_in_joint6))
            .times(&Frame::of(&self.tool_in_flange));
        let columns = std::array::from_fn(|i| {
            let r = std::array::from_fn(|k| tool.p[k] - origins[i][k]);
            (axes[i], cross(&axes[i], &r))
        });
        (columns, tool)
    }
}

impl Chain {
    /// The body Jacobian by a walk from the tool back to the base, for a chain whose axes are
    /// all z. With Y_i = X_i⁻¹ X_H (joint frame i to the tool: Y_5 = flange · tool, constant,
    /// and Y_(i−1) = origin_i Rz(θ_i) Y_i), joint i's axis in the tool frame is
    /// R_Yᵀ e_z, the third row of R_Y, and the tool origin's velocity
    /// R_Hᵀ (a_i × (p_H − o_i)) = R_Yᵀ (e_z × p_Y) = p_Y,x · row 1 − p_Y,y · row 0: no pose in
    /// the base frame and no rotation of the columns, and joint 0's step is never taken.
    #[inline(always)]
    fn body_walk_back(
        &self,
        (sin, cos): ([f64; 6], [f64; 6]),
        steps: [StepKind; 6],
    ) -> Matrix6<f64> {
        let mut y = Frame::of(&self.tool_in_joint6);
        let mut jac = Matrix6::zeros();
        macro_rules! joint {
            ($($i:literal)*) => {$(
                y.put_body_column(&mut jac, $i);
                y = y.step_back(&self.joints[$i], steps[$i], sin[$i], cos[$i]);
            )*};
        }
        joint!(5 4 3 2 1);
        y.put_body_column(&mut jac, 0);
        jac
    }
}

/// A base-frame Jacobian column: the joint's axis and the tool origin's velocity.
type Column = ([f64; 3], [f64; 3]);

#[inline]
fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// The step kinds of the shipped UR5 (models/ur5.urdf, whose origins are DH's Tx(a) Rx(α) Tz(d)
/// of each joint) and of any UR written the same way: the base's Rz(π), then Rx(π/2), I, I,
/// Rx(π/2), Rx(−π/2). A chain of exactly these takes a walk compiled for them.
const UR_STEPS: [StepKind; 6] = [
    StepKind::RzPi,
    StepKind::RxHalfPi,
    StepKind::Identity,
    StepKind::Identity,
    StepKind::RxHalfPi,
    StepKind::RxMinusHalfPi,
];

impl Chain {
    /// The joint frames X_1..X_6 in the base frame for θ, each handed to `visit` with its
    /// index as it is reached; returns X_6. A UR chain ([`UR_STEPS`]) takes a copy of the
    /// walk in which every step's kind is a constant, any other the same walk reading them.
    #[inline(always)]
    fn walk(&self, theta: &JointAngles, visit: impl FnMut(usize, &Frame)) -> Frame {
        let sin_cos = sin_cos6(&std::array::from_fn(|i| theta[i]));
        let steps = self.joints.each_ref().map(|j| j.step);
        if steps == UR_STEPS {
            self.walk_steps(theta, sin_cos, UR_STEPS, visit)
        } else {
            self.walk_steps(theta, sin_cos, steps, visit)
        }
    }

    #[inline(always)]
    fn walk_steps(
        &self,
        theta: &JointAngles,
        (sin, cos): ([f64; 6], [f64; 6]),
        steps: [StepKind; 6],
        mut visit: impl FnMut(usize, &Frame),
    ) -> Frame {
        let mut x = Frame::IDENTITY;
        macro_rules! joint {
            ($($i:literal)*) => {$(
                x = x.step(&self.joints[$i], steps[$i], theta[$i], sin[$i], cos[$i]);
                visit($i, &x);
            )*};
        }
        joint!(0 1 2 3 4 5);
        x
    }
}

/// R ← R Rz(q) from (sin q, cos q): mixes the first two columns; translation is unchanged.
#[inline]
fn rotate_about_z(x: &mut Pose, s: f64, c: f64) {
    let m = x.rotation.matrix_mut_unchecked();
    for r in 0..3 {
        let a = m[(r, 0)];
        let b = m[(r, 1)];
        m[(r, 0)] = c * a + s * b;
        m[(r, 1)] = -s * a + c * b;
    }
}

/// A pose as plain columns (rotation columns c, translation p): forward kinematics' working
/// form, which the compiler keeps in registers.
#[derive(Clone, Copy)]
struct Frame {
    c: [[f64; 3]; 3],
    p: [f64; 3],
}

impl Frame {
    const IDENTITY: Frame = Frame {
        c: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        p: [0.0; 3],
    };

    fn of(pose: &Pose) -> Frame {
        let m = pose.rotation.matrix();
        Frame {
            c: std::array::from_fn(|j| std::array::from_fn(|i| m[(i, j)])),
            p: std::array::from_fn(|i| pose.translation.vector[i]),
        }
    }

    #[inline]
    fn pose(&self) -> Pose {
        let [a, b, c] = self.c;
        let m = Matrix3::new(a[0], b[0], c[0], a[1], b[1], c[1], a[2], b[2], c[2]);
        Pose::from_parts(
            Translation3::new(self.p[0], self.p[1], self.p[2]),
            Rotation3::from_matrix_unchecked(m),
        )
    }

    /// R v for this frame's rotation R.
    #[inline]
    fn rotate(&self, v: &[f64; 3]) -> [f64; 3] {
        std::array::from_fn(|i| self.c[0][i] * v[0] + self.c[1][i] * v[1] + self.c[2][i] * v[2])
    }

    /// The point X v (the frame's origin plus R v).
    #[inline]
    fn apply(&self, v: &[f64; 3]) -> [f64; 3] {
        let r = self.rotate(v);
        std::array::from_fn(|i| self.p[i] + r[i])
    }

    /// The product X · Y.
    #[inline]
    fn times(&self, y: &Frame) -> Frame {
        Frame {
            c: [
                self.rotate(&y.c[0]),
                self.rotate(&y.c[1]),
                self.rotate(&y.c[2]),
            ],
            p: self.apply(&y.p),
        }
    }

    /// X · origin · R_axis(q) for joint `j` at angle q = `theta` (with its sin `s` and cos
    /// `c`): the next joint frame. The four named kinds pick X's columns at compile time;
    /// negating a column is the old form's multiplication by −1, so every kind computes the
    /// same bits as [`Frame::step_signed_axes_z`].
    #[inline(always)]
    fn step(&self, j: &ChainJoint, kind: StepKind, theta: f64, s: f64, c: f64) -> Frame {
        let [c0, c1, c2] = self.c;
        let n = match kind {
            StepKind::Identity => [c0, c1, c2],
            StepKind::RxHalfPi => [c0, c2, neg(c1)],
            StepKind::RxMinusHalfPi => [c0, neg(c2), c1],
            StepKind::RzPi => [neg(c0), neg(c1), c2],
            StepKind::Axes(axes) => return self.step_signed_axes_z(j, &axes, s, c),
            StepKind::General => return self.step_general(j, theta, s, c),
        };
        self.step_z(j, n, s, c)
    }

    /// X · origin · Rz(q) from n, the columns of X · origin's rotation.
    #[inline(always)]
    fn step_z(&self, j: &ChainJoint, n: [[f64; 3]; 3], s: f64, c: f64) -> Frame {
        let t = j.origin().translation.vector;
        Frame {
            c: [
                std::array::from_fn(|i| n[0][i] * c + n[1][i] * s),
                std::array::from_fn(|i| n[1][i] * c - n[0][i] * s),
                n[2],
            ],
            p: self.apply(&[t[0], t[1], t[2]]),
        }
    }

    /// The step for any origin and axis: the product of poses.
    #[cold]
    #[inline(never)]
    fn step_general(&self, j: &ChainJoint, theta: f64, s: f64, c: f64) -> Frame {
        let mut pose = self.pose() * j.origin();
        if j.axis_is_z {
            rotate_about_z(&mut pose, s, c);
        } else {
            pose.rotation *= Rotation3::from_axis_angle(&j.axis, theta);
        }
        Frame::of(&pose)
    }

    /// Rotation column `a` (0, 1 or 2), chosen by comparisons: an indexed load would send
    /// the frame through memory at every joint (2× the time of the whole step, measured).
    #[inline(always)]
    fn column(&self, a: usize) -> [f64; 3] {
        if a == 0 {
            self.c[0]
        } else if a == 1 {
            self.c[1]
        } else {
            self.c[2]
        }
    }

    /// X · origin · Rz(q) for an origin whose rotation is a signed permutation of axes: the
    /// product with the origin's rotation is a choice of X's columns and their signs.
    #[inline(never)]
    fn step_signed_axes_z(&self, j: &ChainJoint, axes: &SignedAxes, s: f64, c: f64) -> Frame {
        let n: [[f64; 3]; 3] =
            std::array::from_fn(|k| self.column(axes.axis[k]).map(|v| v * axes.sign[k]));
        self.step_z(j, n, s, c)
    }
}

impl Frame {
    /// Column `i` of the body Jacobian from this frame, Y_i = X_i⁻¹ X_H: the third row of
    /// R_Y (the axis) above p_Y,x · row 1 − p_Y,y · row 0 (the tool origin's velocity).
    #[inline(always)]
    fn put_body_column(&self, jac: &mut Matrix6<f64>, i: usize) {
        for k in 0..3 {
            // Entry k of R_Y's rows 0, 1 and 2: column k of R_Y.
            let col = self.c[k];
            jac[(k, i)] = col[2];
            jac[(k + 3, i)] = self.p[0] * col[1] - self.p[1] * col[0];
        }
    }

    /// origin · Rz(q) · Y for joint `j` (its axis z) at sin q = `s`, cos q = `c`, with Y this
    /// frame: the step of [`Frame::step`] taken from the left. Each column and the origin are
    /// turned by Rz(q), then by the origin's rotation (for the four named kinds a choice of
    /// entries and signs fixed at compile time), and the origin's translation is added.
    #[inline(always)]
    fn step_back(&self, j: &ChainJoint, kind: StepKind, s: f64, c: f64) -> Frame {
        let by: fn(&[f64; 3]) -> [f64; 3] = match kind {
            StepKind::Identity => |v| *v,
            StepKind::RxHalfPi => |v| [v[0], -v[2], v[1]],
            StepKind::RxMinusHalfPi => |v| [v[0], v[2], -v[1]],
            StepKind::RzPi => |v| [-v[0], -v[1], v[2]],
            StepKind::Axes(_) | StepKind::General => return self.step_back_any(j, s, c),
        };
        self.step_back_by(j, s, c, by)
    }

    /// [`Frame::step_back`] with the origin's rotation as `by`.
    #[inline(always)]
    fn step_back_by(
        &self,
        j: &ChainJoint,
        s: f64,
        c: f64,
        by: impl Fn(&[f64; 3]) -> [f64; 3],
    ) -> Frame {
        let turn = |v: &[f64; 3]| by(&[c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]]);
        let t = j.origin().translation.vector;
        let p = turn(&self.p);
        Frame {
            c: [turn(&self.c[0]), turn(&self.c[1]), turn(&self.c[2])],
            p: [p[0] + t[0], p[1] + t[1], p[2] + t[2]],
        }
    }

    /// [`Frame::step_back`] for any other origin: its rotation's product.
    #[inline(never)]
    fn step_back_any(&self, j: &ChainJoint, s: f64, c: f64) -> Frame {
        let origin = Frame::of(j.origin());
        self.step_back_by(j, s, c, |v| origin.rotate(v))
    }
}

/// −v, exactly v · (−1).
#[inline(always)]
fn neg(v: [f64; 3]) -> [f64; 3] {
    v.map(|x| -x)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::RobotModel;

    #[test]
    fn the_shipped_ur5_takes_the_walk_compiled_for_a_ur_and_it_equals_the_read_walk_bit_for_bit() {
        let chain = RobotModel::ur5().chain;
        assert_eq!(chain.joints.each_ref().map(|j| j.step), UR_STEPS);
        // The same walk with the kinds read at run time (a copy the optimiser cannot see
        // through), against the one with them as constants.
        let read = std::hint::black_box(UR_STEPS);
        for k in 0..200 {
            let theta = JointAngles::from_fn(|i, _| ((k * 6 + i) as f64 * 0.7371).sin() * 6.0);
            let sc = sin_cos6(&std::array::from_fn(|i| theta[i]));
            let mut a = Vec::new();
            let mut b = Vec::new();
            let xa = chain.walk_steps(&theta, sc, UR_STEPS, |_, x| a.push(x.pose()));
            let xb = chain.walk_steps(&theta, sc, read, |_, x| b.push(x.pose()));
            a.push(xa.pose());
            b.push(xb.pose());
            for (p, q) in a.iter().zip(&b) {
                let bits = |x: &Pose| x.to_homogeneous().map(f64::to_bits);
                assert_eq!(bits(p), bits(q), "θ = {theta:?}");
            }
        }
    }
}
