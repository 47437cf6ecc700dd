//! SE(3) and se(3) helpers in the paper's notation (section II-A, II-C).
//!
//! A pose `X` is an element of SE(3), stored as [`Pose`] (rotation matrix + translation,
//! metres). Twists are ordered (Ω, V) as in the paper: angular velocity first (rad/s), then
//! translational velocity (m/s).

use nalgebra::{Matrix3, Matrix4, Rotation3, Translation3, Vector3, Vector6};

/// An element of SE(3): `X = [R ξ; 0 1]` with R ∈ SO(3) and ξ ∈ R³ in metres.
pub type Pose = nalgebra::IsometryMatrix3<f64>;

/// A twist (Ω, V) ∈ R⁶: angular part first (rad or rad/s), translational part second (m, m/s).
pub type Twist = Vector6<f64>;

/// The skew-symmetric matrix `[ω]×` with `[ω]× v = ω × v`.
#[inline]
pub fn skew(w: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

/// The se(3) "hat" map of section II-C: (Ω, V) ↦ [[Ω]× V; 0 0] ∈ R⁴ˣ⁴.
pub fn hat(xi: &Twist) -> Matrix4<f64> {
    let w = Vector3::new(xi[0], xi[1], xi[2]);
    let mut m = Matrix4::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&skew(&w));
    m[(0, 3)] = xi[3];
    m[(1, 3)] = xi[4];
    m[(2, 3)] = xi[5];
    m
}

/// Builds a pose from a URDF-style origin: translation `xyz` (m) then fixed-axis
/// roll-pitch-yaw `rpy` (rad), i.e. `R = Rz(yaw) Ry(pitch) Rx(roll)`.
pub fn pose_from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Pose {
    Pose::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

/// Roll, pitch, yaw (rad) of a rotation, fixed axes x-y-z (`R = Rz(yaw) Ry(pitch) Rx(roll)`).
pub fn rpy(pose: &Pose) -> [f64; 3] {
    let (r, p, y) = pose.rotation.euler_angles();
    [r, p, y]
}

/// A pose as a row-major 4×4 array (for JSON output).
pub fn to_rows(pose: &Pose) -> [[f64; 4]; 4] {
    let m = pose.to_homogeneous();
    let mut rows = [[0.0; 4]; 4];
    for (i, row) in rows.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = m[(i, j)];
        }
    }
    rows
}

/// Reads a pose from 16 row-major numbers of a homogeneous matrix. The rotation block is
/// re-orthonormalised (nearest rotation); an input whose rotation block is far from SO(3)
/// or whose last row is not (0 0 0 1) is rejected.
pub fn pose_from_row_major(values: &[f64]) -> crate::Result<Pose> {
    if values.len() != 16 {
        return Err(crate::Error::SizeMismatch {
            what: "pose (row-major 4x4)".into(),
            input: values.len(),
            required: 16,
        });
    }
    for (i, v) in values.iter().enumerate() {
        if !v.is_finite() {
            return Err(crate::Error::NonFinite {
                context: "pose".into(),
                field: format!("element {i} (row {}, column {})", i / 4, i % 4),
                value: *v,
            });
        }
    }
    let m = Matrix4::from_row_slice(values);
    let bottom = [m[(3, 0)], m[(3, 1)], m[(3, 2)], m[(3, 3)]];
    if (bottom[0].abs() + bottom[1].abs() + bottom[2].abs() + (bottom[3] - 1.0).abs()) > 1e-6 {
        return Err(crate::Error::InvalidSetting {
            what: "pose".into(),
            field: "last row".into(),
            message: format!(
                "{bottom:?} must be [0, 0, 0, 1] (a homogeneous 4 x 4 matrix, row-major)"
            ),
        });
    }
    let r: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
    let orth = (r.transpose() * r - Matrix3::identity()).norm();
    if orth > 1e-3 || r.determinant() < 0.0 {
        return Err(crate::Error::InvalidSetting {
            what: "pose".into(),
            field: "rotation block".into(),
            message: format!(
                "not a rotation: |R^T R - 1| = {orth:.3e} (at most 1e-3 allowed) and det = {:.3} (must be +1)",
                r.determinant()
            ),
        });
    }
    let rot = if orth < 1e-12 {
        Rotation3::from_matrix_unchecked(r)
    } else {
        nearest_rotation(&r)
    };
    Ok(Pose::from_parts(
        Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
        rot,
    ))
}

/// The rotation nearest to `m` in the Frobenius norm (polar decomposition by SVD).
pub fn nearest_rotation(m: &Matrix3<f64>) -> Rotation3<f64> {
    let svd = m.svd(true, true);
    let (u, v_t) = (svd.u.expect("u requested"), svd.v_t.expect("v_t requested"));
    let mut d = Matrix3::identity();
    d[(2, 2)] = (u * v_t).determinant().signum();
    Rotation3::from_matrix_unchecked(u * d * v_t)
}

/// Wraps an angle into (−π, π].
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut x = a % two_pi;
    if x <= -std::f64::consts::PI {
        x += two_pi;
    } else if x > std::f64::consts::PI {
        x -= two_pi;
    }
    x
}

/// The rotation angle of `r` (rad, in [0, π]), robust near the identity where
/// `Rotation3::angle`'s acos of the trace can return NaN for a trace just above 3:
/// θ = 2 atan2(|q_v|, |q_w|) from the unit quaternion.
pub fn rotation_angle(r: &nalgebra::Rotation3<f64>) -> f64 {
    let q = nalgebra::UnitQuaternion::from_rotation_matrix(r);
    2.0 * q.imag().norm().atan2(q.scalar().abs())
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn hat_matches_cross_product() {
        let xi = Twist::new(0.1, -0.2, 0.3, 1.0, 2.0, 3.0);
        let p = nalgebra::Vector4::new(0.5, -0.7, 0.2, 1.0);
        let w = Vector3::new(0.1, -0.2, 0.3);
        let expected = w.cross(&Vector3::new(0.5, -0.7, 0.2)) + Vector3::new(1.0, 2.0, 3.0);
        let got = hat(&xi) * p;
        assert_relative_eq!(got.xyz(), expected, epsilon = 1e-15);
        assert_eq!(got.w, 0.0);
    }

    #[test]
    fn row_major_round_trip() {
        let pose = pose_from_xyz_rpy([0.1, 0.2, -0.3], [0.4, -0.5, 2.0]);
        let flat: Vec<f64> = to_rows(&pose).iter().flatten().copied().collect();
        let back = pose_from_row_major(&flat).unwrap();
        assert_relative_eq!(
            back.to_homogeneous(),
            pose.to_homogeneous(),
            epsilon = 1e-12
        );
        assert!(pose_from_row_major(&flat[..15]).is_err());
        let mut bad = flat.clone();
        bad[0] = f64::NAN;
        assert!(pose_from_row_major(&bad).is_err());
        let mut sheared = flat;
        sheared[1] += 0.5;
        assert!(pose_from_row_major(&sheared).is_err());
    }

    #[test]
    fn wrap_angle_range() {
        for k in -20..20 {
            let a = 0.37 * k as f64;
            let w = wrap_angle(a);
            assert!(w > -std::f64::consts::PI && w <= std::f64::consts::PI);
            assert_relative_eq!(w.sin(), a.sin(), epsilon = 1e-12);
            assert_relative_eq!(w.cos(), a.cos(), epsilon = 1e-12);
        }
    }
}
