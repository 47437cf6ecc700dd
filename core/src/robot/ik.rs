//! Analytic inverse kinematics for UR-type arms (UR3/UR5/UR10 and their e-Series).
//!
//! The arm's DH parameters are not typed in: [`UrGeometry::from_chain`] measures them from the
//! URDF chain's joint axes at θ = 0 and then verifies that the standard UR DH model
//! (α = π/2, 0, 0, π/2, −π/2, 0) reproduces the chain's forward kinematics at many random θ,
//! so the solver applies exactly to the URDF it was built from, or refuses.
//!
//! The solution follows the usual geometric decomposition: θ1 from the wrist centre's
//! offset d4, θ5 from the flange's offset along the shoulder axis, θ6 from the orientation,
//! then a planar 3R problem for θ2, θ3, θ4. Up to 8 solutions.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use nalgebra::{Matrix3, Rotation3, Translation3, Vector3};

use super::chain::{Chain, JointAngles};
use crate::se3::{wrap_angle, Pose};
use crate::{Error, Result};

/// UR DH parameters (m) and the fixed frames that tie the DH model to a URDF chain.
#[derive(Debug, Clone, PartialEq)]
pub struct UrGeometry {
    pub d1: f64,
    pub a2: f64,
    pub a3: f64,
    pub d4: f64,
    pub d5: f64,
    pub d6: f64,
    /// UR's DH base frame in the chain's base frame (for the shipped model: Rz(π)).
    pub dh_base_in_base: Pose,
    /// The chain's flange in DH frame 6 (identity for the shipped model).
    pub flange_in_dh6: Pose,
    /// The tool frame {H} in the chain's flange.
    pub tool_in_flange: Pose,
    lower: [f64; 6],
    upper: [f64; 6],
}

/// Up to eight IK solutions, each within the joint limits.
#[derive(Debug, Clone, Copy)]
pub struct IkSolutions {
    solutions: [JointAngles; 8],
    len: usize,
}

impl IkSolutions {
    pub fn len(&self) -> usize {
        self.len
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    pub fn as_slice(&self) -> &[JointAngles] {
        &self.solutions[..self.len]
    }
    pub fn iter(&self) -> impl Iterator<Item = &JointAngles> {
        self.as_slice().iter()
    }
    /// The solution closest to `reference` (Euclidean in joint space), if any.
    pub fn nearest(&self, reference: &JointAngles) -> Option<JointAngles> {
        self.iter()
            .min_by(|a, b| {
                let da = (*a - reference).norm_squared();
                let db = (*b - reference).norm_squared();
                da.total_cmp(&db)
            })
            .copied()
    }
    fn push(&mut self, q: JointAngles) {
        self.solutions[self.len] = q;
        self.len += 1;
    }
}

const ALPHA: [f64; 6] = [FRAC_PI_2, 0.0, 0.0, FRAC_PI_2, -FRAC_PI_2, 0.0];

/// The standard DH link transform Rz(θ) Tz(d) Tx(a) Rx(α).
fn dh_link(theta: f64, d: f64, a: f64, alpha: f64) -> Pose {
    let (st, ct) = theta.sin_cos();
    let (sa, ca) = alpha.sin_cos();
    let r = Matrix3::new(ct, -st * ca, st * sa, st, ct * ca, -ct * sa, 0.0, sa, ca);
    Pose::from_parts(
        Translation3::new(a * ct, a * st, d),
        Rotation3::from_matrix_unchecked(r),
    )
}

impl UrGeometry {
    fn d(&self) -> [f64; 6] {
        [self.d1, 0.0, 0.0, self.d4, self.d5, self.d6]
    }
    fn a(&self) -> [f64; 6] {
        [0.0, self.a2, self.a3, 0.0, 0.0, 0.0]
    }

    /// DH frame 6 in the DH base frame (the UR controller's forward kinematics).
    pub fn dh_forward(&self, theta: &JointAngles) -> Pose {
        let (d, a) = (self.d(), self.a());
        (0..6).fold(Pose::identity(), |x, i| {
            x * dh_link(theta[i], d[i], a[i], ALPHA[i])
        })
    }

    /// The chain's flange in its base frame, computed through the DH model.
    pub fn flange_in_base(&self, theta: &JointAngles) -> Pose {
        self.dh_base_in_base * self.dh_forward(theta) * self.flange_in_dh6
    }

    /// Measures the UR DH parameters of `chain` and verifies them (see the module docs).
    pub fn from_chain(chain: &Chain) -> Result<Self> {
        let not_ur = |reason: String| Error::NotUrGeometry { reason };
        let frames = chain.forward_kinematics(&JointAngles::zeros());
        let axis =
            |i: usize| frames.joints_in_base[i].rotation * chain.joints[i].axis().into_inner();
        let point = |i: usize| frames.joints_in_base[i].translation.vector;
        let z0 = axis(0);
        let y0 = -axis(1);
        if z0.dot(&y0).abs() > 1e-6 {
            return Err(not_ur("joints 1 and 2 are not perpendicular".into()));
        }
        let x0 = y0.cross(&z0);
        let r0 = Matrix3::from_columns(&[x0, y0, z0]);
        let origin = point(0) - z0 * z0.dot(&point(0));
        let q = |p: Vector3<f64>| r0.transpose() * (p - origin);
        let d1 = q(point(1)).z;
        let a2 = q(point(2)).x - q(point(1)).x;
        let a3 = q(point(3)).x - q(point(2)).x;
        let d4 = -q(point(4)).y;
        let d5 = d1 - q(point(5)).z;
        // d6 is measured to the flange. Some URDFs put their flange link at the wrist centre
        // (d6 = 0), which the θ5 step cannot use; then measure to the tool origin's foot on
        // the joint-6 axis, or take a virtual 0.1 m. Any d6 ≠ 0 is exact: `flange_in_dh6`
        // absorbs the difference.
        let mut d6 = -q(frames.flange_in_base.translation.vector).y - d4;
        if d6.abs() < 1e-3 {
            d6 = -q(frames.tool_in_base.translation.vector).y - d4;
        }
        if d6.abs() < 1e-3 {
            d6 = 0.1;
        }
        let mut g = UrGeometry {
            d1,
            a2,
            a3,
            d4,
            d5,
            d6,
            dh_base_in_base: Pose::from_parts(
                Translation3::from(origin),
                crate::se3::nearest_rotation(&r0),
            ),
            flange_in_dh6: Pose::identity(),
            tool_in_flange: chain.tool_in_flange,
            lower: std::array::from_fn(|i| chain.joints[i].lower),
            upper: std::array::from_fn(|i| chain.joints[i].upper),
        };
        g.flange_in_dh6 = (g.dh_base_in_base * g.dh_forward(&JointAngles::zeros())).inverse()
            * frames.flange_in_base;
        // Verify on a fixed pseudo-random set of configurations.
        let mut s = 0x2545_f491_4f6c_dd1du64;
        for k in 0..64 {
            let theta = JointAngles::from_fn(|_, _| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s as f64 / u64::MAX as f64) * TAU - PI
            });
            let want = chain.forward_kinematics(&theta).flange_in_base;
            let got = g.flange_in_base(&theta);
            let err = (want.to_homogeneous() - got.to_homogeneous()).abs().max();
            if err > 1e-9 {
                return Err(not_ur(format!(
                    "the UR DH model (d1={d1:.5}, a2={a2:.5}, a3={a3:.5}, d4={d4:.5}, d5={d5:.5}, \
                     d6={d6:.5}) differs from the URDF chain by {err:.2e} at test configuration {k}"
                )));
            }
        }
        Ok(g)
    }

    /// All IK solutions (up to 8) for a tool-frame {H} pose in the base frame.
    pub fn solve_tool(&self, tool_in_base: &Pose) -> IkSolutions {
        self.solve_flange(&(tool_in_base * self.tool_in_flange.inverse()))
    }

    /// All IK solutions (up to 8) for a flange pose in the base frame, within joint limits.
    /// Angles are wrapped to (−π, π] and shifted by ±2π where that brings them into the
    /// limits. At a wrist singularity (sin θ5 = 0) θ6 is set to 0.
    pub fn solve_flange(&self, flange_in_base: &Pose) -> IkSolutions {
        let mut out = IkSolutions {
            solutions: [JointAngles::zeros(); 8],
            len: 0,
        };
        let t = self.dh_base_in_base.inverse() * flange_in_base * self.flange_in_dh6.inverse();
        let r = t.rotation.matrix();
        let p06 = t.translation.vector;
        let p05 = p06 - self.d6 * r.column(2);
        let rr = p05.x.hypot(p05.y);
        if rr < self.d4.abs() || rr < 1e-12 {
            return out;
        }
        let psi = p05.y.atan2(p05.x);
        let phi = (self.d4 / rr).asin();
        for theta1 in [psi + phi, psi + PI - phi] {
            let (s1, c1) = theta1.sin_cos();
            let c5 = (s1 * p06.x - c1 * p06.y - self.d4) / self.d6;
            let Some(c5) = clamp_unit(c5) else { continue };
            let base5 = c5.acos();
            for theta5 in [base5, -base5] {
                let s5 = theta5.sin();
                // y' = (−s1, c1, 0) expressed in frame 6 equals −(c6 s5, −s6 s5, c5).
                let w = r.transpose() * Vector3::new(-s1, c1, 0.0);
                let theta6 = if s5.abs() < 1e-10 {
                    0.0
                } else {
                    (w.y / s5).atan2(-w.x / s5)
                };
                let t01 = dh_link(theta1, self.d1, 0.0, ALPHA[0]);
                let t45 = dh_link(theta5, self.d5, 0.0, ALPHA[4]);
                let t56 = dh_link(theta6, self.d6, 0.0, ALPHA[5]);
                let t14 = t01.inverse() * t * t56.inverse() * t45.inverse();
                let (x, y) = (t14.translation.x, t14.translation.y);
                let c3 = (x * x + y * y - self.a2 * self.a2 - self.a3 * self.a3)
                    / (2.0 * self.a2 * self.a3);
                let Some(c3) = clamp_unit(c3) else { continue };
                let base3 = c3.acos();
                for theta3 in [base3, -base3] {
                    let s3 = theta3.sin();
                    let theta2 = y.atan2(x) - (self.a3 * s3).atan2(self.a2 + self.a3 * c3);
                    let m = t14.rotation.matrix();
                    let theta234 = m[(1, 0)].atan2(m[(0, 0)]);
                    let theta4 = theta234 - theta2 - theta3;
                    let raw = [theta1, theta2, theta3, theta4, theta5, theta6];
                    if let Some(q) = self.fit_limits(&raw) {
                        out.push(q);
                    }
                }
            }
        }
        out
    }

    /// Wraps each angle to (−π, π], then shifts it by ±2π if that is needed for the limits.
    fn fit_limits(&self, raw: &[f64; 6]) -> Option<JointAngles> {
        let mut q = JointAngles::zeros();
        for i in 0..6 {
            let w = wrap_angle(raw[i]);
            let pick = [w, w - TAU, w + TAU]
                .into_iter()
                .find(|c| *c >= self.lower[i] && *c <= self.upper[i])?;
            q[i] = pick;
        }
        Some(q)
    }
}

/// Clamps a cosine that round-off pushed just past ±1; `None` when truly out of range.
fn clamp_unit(c: f64) -> Option<f64> {
    if c.abs() <= 1.0 {
        Some(c)
    } else if c.abs() <= 1.0 + 1e-9 {
        Some(c.signum())
    } else {
        None
    }
}
