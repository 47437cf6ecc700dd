//! clf's own robot types. Nothing outside `robot::urdf` sees urdf-rs types.

use nalgebra::{Matrix3, Rotation3, Unit, Vector3, Vector6};

use crate::se3::Pose;
use crate::{Error, Result};

/// Joint angles θ ∈ R⁶ in radians, ordered from the base to the wrist.
pub type JointAngles = Vector6<f64>;

/// One revolute joint of the serial chain.
#[derive(Debug, Clone)]
pub struct ChainJoint {
    /// The URDF joint name, e.g. `shoulder_pan_joint`.
    pub name: String,
    /// The URDF child link of this joint (its frame is joint frame X_i).
    pub child_link: String,
    /// [`ChainJoint::origin`]; fixed at construction, since `step` is derived from it.
    origin: Pose,
    /// [`ChainJoint::axis`]; fixed at construction, since `axis_is_z` and `step` are derived
    /// from it.
    pub(crate) axis: Unit<Vector3<f64>>,
    /// `true` when `axis` is +z, which takes a faster path in forward kinematics.
    pub(crate) axis_is_z: bool,
    /// How forward kinematics steps through this joint, chosen once from `origin` and `axis`:
    /// when `origin`'s rotation is a signed permutation of axes (URDF rpy in multiples of π/2,
    /// as on every UR) and the axis is z, it permutes columns instead of multiplying matrices.
    pub(crate) step: StepKind,
    /// Lower and upper position limits (rad); ±∞ for continuous joints.
    pub lower: f64,
    pub upper: f64,
    /// Velocity limit (rad/s); ∞ when the URDF gives none.
    pub velocity_limit: f64,
}

/// The form of a joint's step X · origin · R_axis(q) that forward kinematics takes. The shipped
/// UR5's origins (DH's Tx(a) Rx(α) Tz(d), α ∈ {0, ±π/2}, and the base's Rz(π)) are each one of
/// the four named rotations, whose product with X is a fixed choice of X's columns and their
/// signs; any other signed permutation chooses them from its axes at run time, and any other
/// origin or axis takes the general product.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum StepKind {
    /// Origin rotation I, axis z.
    Identity,
    /// Origin rotation Rx(π/2): columns (e₀, e₂, −e₁), axis z.
    RxHalfPi,
    /// Origin rotation Rx(−π/2): columns (e₀, −e₂, e₁), axis z.
    RxMinusHalfPi,
    /// Origin rotation Rz(π): columns (−e₀, −e₁, e₂), axis z.
    RzPi,
    /// Another signed permutation of axes, axis z.
    Axes(SignedAxes),
    /// Any other origin rotation or axis.
    General,
}

impl StepKind {
    fn of(origin_axes: Option<SignedAxes>, axis_is_z: bool) -> Self {
        let Some(a) = origin_axes.filter(|_| axis_is_z) else {
            return StepKind::General;
        };
        match (a.axis, a.sign) {
            ([0, 1, 2], [1.0, 1.0, 1.0]) => StepKind::Identity,
            ([0, 2, 1], [1.0, 1.0, -1.0]) => StepKind::RxHalfPi,
            ([0, 2, 1], [1.0, -1.0, 1.0]) => StepKind::RxMinusHalfPi,
            ([0, 1, 2], [-1.0, -1.0, 1.0]) => StepKind::RzPi,
            _ => StepKind::Axes(a),
        }
    }
}

/// A rotation whose column j is `sign[j]` times the unit vector e_`axis[j]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SignedAxes {
    pub(crate) axis: [usize; 3],
    pub(crate) sign: [f64; 3],
}

impl SignedAxes {
    /// Entries this close to 0 or ±1 are read as exact: the float noise of rpy = ±π/2.
    const NOISE: f64 = 1e-14;

    /// `r` as signed axes, when each column is a signed unit vector up to [`Self::NOISE`].
    fn of(r: &Rotation3<f64>) -> Option<Self> {
        let m = r.matrix();
        let mut axis = [0; 3];
        let mut sign = [0.0; 3];
        for j in 0..3 {
            let col = m.column(j);
            let k = col.iamax();
            let ones = (col[k].abs() - 1.0).abs() <= Self::NOISE;
            let zeros = (0..3).all(|i| i == k || col[i].abs() <= Self::NOISE);
            if !(ones && zeros) {
                return None;
            }
            axis[j] = k;
            sign[j] = col[k].signum();
        }
        Some(SignedAxes { axis, sign })
    }

    /// The rotation matrix itself (exact zeros and ones).
    fn rotation(&self) -> Rotation3<f64> {
        let mut m = Matrix3::zeros();
        for j in 0..3 {
            m[(self.axis[j], j)] = self.sign[j];
        }
        Rotation3::from_matrix_unchecked(m)
    }
}

impl ChainJoint {
    /// A revolute joint without limits (set `lower`, `upper`, `velocity_limit` after);
    /// `origin` as in [`ChainJoint::origin`]. A rotation within float noise of a signed
    /// permutation of axes is stored as exactly that.
    pub fn new(name: String, child_link: String, origin: Pose, axis: Unit<Vector3<f64>>) -> Self {
        let origin_axes = SignedAxes::of(&origin.rotation);
        let origin = match origin_axes {
            Some(a) => Pose::from_parts(origin.translation, a.rotation()),
            None => origin,
        };
        let axis_is_z = (axis.into_inner() - Vector3::z()).norm() < 1e-12;
        ChainJoint {
            name,
            child_link,
            origin,
            axis_is_z,
            axis,
            step: StepKind::of(origin_axes, axis_is_z),
            lower: f64::NEG_INFINITY,
            upper: f64::INFINITY,
            velocity_limit: f64::INFINITY,
        }
    }

    /// Pose of the joint frame at θ_i = 0 relative to the previous joint frame (or the base
    /// frame for the first joint), fixed joints in between included.
    pub fn origin(&self) -> &Pose {
        &self.origin
    }

    /// Rotation axis, a unit vector in the joint frame.
    pub fn axis(&self) -> &Unit<Vector3<f64>> {
        &self.axis
    }
}

/// A serial chain of six revolute joints from the base frame to the tool frame {H}.
#[derive(Debug, Clone)]
pub struct Chain {
    pub base_link: String,
    pub flange_link: String,
    pub tool_link: String,
    pub joints: [ChainJoint; 6],
    /// Flange pose relative to joint frame 6 (fixed).
    pub(crate) flange_in_joint6: Pose,
    /// Tool frame {H} relative to the flange (fixed).
    pub(crate) tool_in_flange: Pose,
    /// Their product, the tool frame in joint frame 6, computed once as the body Jacobian's
    /// walk computes it (so the same bits): private, so it never goes stale.
    pub(crate) tool_in_joint6: Pose,
}

impl Chain {
    /// Flange pose relative to joint frame 6 (fixed).
    pub fn flange_in_joint6(&self) -> &Pose {
        &self.flange_in_joint6
    }

    /// Tool frame {H} relative to the flange (fixed).
    pub fn tool_in_flange(&self) -> &Pose {
        &self.tool_in_flange
    }
}

/// A visual primitive, in the frame of the link it belongs to.
#[derive(Debug, Clone, PartialEq)]
pub enum Geometry {
    /// Full edge lengths (m) along the link frame's x, y, z.
    Box {
        size: [f64; 3],
    },
    /// A cylinder along the link frame's z, centred on the origin.
    Cylinder {
        radius: f64,
        length: f64,
    },
    /// A capsule along z (cylinder of `length` with hemispherical caps).
    Capsule {
        radius: f64,
        length: f64,
    },
    Sphere {
        radius: f64,
    },
    /// A mesh file; kept so users know it is there, but the renderer draws primitives only.
    Mesh {
        filename: String,
        scale: [f64; 3],
    },
}

/// A coloured visual primitive placed in its link's frame.
#[derive(Debug, Clone)]
pub struct Visual {
    pub link: String,
    pub origin: Pose,
    pub geometry: Geometry,
    /// Linear RGBA in [0, 1]; a neutral grey when the URDF gives no colour.
    pub rgba: [f64; 4],
}

/// A movable joint that hangs off the chain (a gripper finger): prismatic along `axis`.
#[derive(Debug, Clone)]
pub struct FingerJoint {
    pub name: String,
    /// Pose of the joint frame at q = 0 relative to the parent link's frame.
    pub origin: Pose,
    pub axis: Unit<Vector3<f64>>,
    pub lower: f64,
    pub upper: f64,
    /// The joint it mimics (`q = multiplier · q_other + offset`), if any.
    pub mimic: Option<(String, f64, f64)>,
}

/// Where a link sits: rigidly on a chain frame, possibly behind one finger joint.
#[derive(Debug, Clone)]
pub struct Attachment {
    pub link: String,
    /// 0 for the base frame, i ∈ 1..=6 for joint frame X_i.
    pub chain_frame: usize,
    /// Fixed pose of the link (or of the finger joint's parent link) in that chain frame.
    pub offset: Pose,
    /// A prismatic finger joint between `offset` and the link, if any.
    pub finger: Option<FingerJoint>,
}

/// A robot loaded from a URDF: the kinematic chain plus what a renderer needs.
#[derive(Debug, Clone)]
pub struct RobotModel {
    pub name: String,
    pub chain: Chain,
    /// One entry per link that can be placed from the chain (every link, for a usable URDF).
    pub attachments: Vec<Attachment>,
    pub visuals: Vec<Visual>,
}

impl Chain {
    /// The six joint names, base to wrist.
    pub fn joint_names(&self) -> [&str; 6] {
        std::array::from_fn(|i| self.joints[i].name.as_str())
    }

    /// Velocity limits (rad/s) of the six joints.
    pub fn velocity_limits(&self) -> JointAngles {
        JointAngles::from_fn(|i, _| self.joints[i].velocity_limit)
    }

    /// Checked θ: returns an error naming the joint when an angle is outside its limits.
    pub fn check_limits(&self, theta: &JointAngles) -> Result<()> {
        for (j, &q) in self.joints.iter().zip(theta.iter()) {
            if !(j.lower..=j.upper).contains(&q) {
                return Err(Error::OutOfLimit {
                    joint: j.name.clone(),
                    position: q,
                    min: j.lower,
                    max: j.upper,
                });
            }
        }
        Ok(())
    }

    /// `true` when every angle is within its joint's limits.
    pub fn within_limits(&self, theta: &JointAngles) -> bool {
        self.joints
            .iter()
            .zip(theta.iter())
            .all(|(j, &q)| q >= j.lower && q <= j.upper)
    }

    /// θ clamped into the joint limits.
    pub fn clamp_to_limits(&self, theta: &JointAngles) -> JointAngles {
        JointAngles::from_fn(|i, _| theta[i].clamp(self.joints[i].lower, self.joints[i].upper))
    }
}

/// Checked conversion of user input to θ: exactly six finite numbers.
pub fn check_joint_angles(values: &[f64], what: &str) -> Result<JointAngles> {
    if values.len() != 6 {
        return Err(Error::SizeMismatch {
            what: what.to_string(),
            input: values.len(),
            required: 6,
        });
    }
    for (i, v) in values.iter().enumerate() {
        if !v.is_finite() {
            return Err(Error::NonFinite {
                context: what.to_string(),
                field: format!("theta[{i}]"),
                value: *v,
            });
        }
    }
    Ok(JointAngles::from_column_slice(values))
}
