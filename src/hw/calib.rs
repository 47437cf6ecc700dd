//! Camera calibration: the file format (OpenCV-style intrinsics and extrinsics, TOML), the
//! projection with lens distortion, and the extrinsics fit from (θ, tool pixel) pairs.
//!
//! File format (`configs/calib.toml` is the simulated camera):
//!
//! ```toml
//! image_size = [1280, 768]                       # width, height (px)
//! camera_matrix = [[927.0, 0.0, 640.0],          # K, row-major, as OpenCV's calibrateCamera
//!                  [0.0, 927.0, 384.0],
//!                  [0.0, 0.0, 1.0]]
//! dist_coeffs = [0.0, 0.0, 0.0, 0.0, 0.0]        # k1, k2, p1, p2[, k3] (OpenCV order)
//! rvec = [1.93, -0.0, 0.0]                       # base → camera, as OpenCV's solvePnP:
//! tvec = [0.0, 0.3, 1.7]                         # x_cam = R(rvec) x_base + tvec (m)
//! ```
//!
//! `rvec`/`tvec` map points from the robot base frame into the camera frame (OpenCV
//! convention: x right, y down, z forward), exactly what `cv2.solvePnP` returns when given
//! base-frame points, so an OpenCV calibration can be pasted in.

use std::path::Path;

use nalgebra::{Matrix3, Point3, Rotation3, Translation3, Vector3, Vector6};
use serde::{Deserialize, Serialize};

use crate::render::Camera;
use crate::se3::Pose;
use crate::{Error, Result};

/// A calibration file's contents.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationFile {
    pub image_size: [usize; 2],
    pub camera_matrix: [[f64; 3]; 3],
    #[serde(default)]
    pub dist_coeffs: Vec<f64>,
    pub rvec: [f64; 3],
    pub tvec: [f64; 3],
    /// Filled by `clf calibrate`: RMS reprojection error (px) and number of pairs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rms_px: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pairs: Option<usize>,
}

/// A calibrated camera: pinhole intrinsics, distortion, and its pose in the base frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// Pinhole part (image size, fx, fy, cx, cy) and `camera_in_base`.
    pub camera: Camera,
    /// k1, k2, p1, p2, k3 (zeros when absent).
    pub dist: [f64; 5],
}

impl Calibration {
    /// A distortion-free calibration of a camera.
    pub fn pinhole(camera: Camera) -> Self {
        Calibration {
            camera,
            dist: [0.0; 5],
        }
    }

    /// Reads and checks a calibration file; errors name the file and field.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let f: CalibrationFile = crate::io::parse_toml(&text, path)?;
        Self::from_parts(&f, path)
    }

    fn from_parts(f: &CalibrationFile, path: &Path) -> Result<Self> {
        let bad = |field: &str, message: String| Error::InvalidFile {
            path: path.to_path_buf(),
            field: field.into(),
            message,
        };
        let k = f.camera_matrix;
        let all = k
            .iter()
            .flatten()
            .chain(&f.rvec)
            .chain(&f.tvec)
            .chain(&f.dist_coeffs);
        if let Some(v) = all.clone().find(|v| !v.is_finite()) {
            return Err(bad(
                "camera_matrix/rvec/tvec/dist_coeffs",
                format!("{v} is not finite"),
            ));
        }
        if !(k[0][0] > 0.0 && k[1][1] > 0.0) || k[1][0] != 0.0 || k[2] != [0.0, 0.0, 1.0] {
            return Err(bad(
                "camera_matrix",
                "must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0".into(),
            ));
        }
        if k[0][1] != 0.0 {
            return Err(bad("camera_matrix", "skew must be 0".into()));
        }
        if ![4, 5, 0].contains(&f.dist_coeffs.len()) {
            return Err(bad(
                "dist_coeffs",
                format!(
                    "{} values; need 4 or 5 (k1, k2, p1, p2[, k3])",
                    f.dist_coeffs.len()
                ),
            ));
        }
        let [w, h] = f.image_size;
        if w < 16 || h < 16 {
            return Err(bad("image_size", format!("{w} x {h} is too small")));
        }
        let mut dist = [0.0; 5];
        dist[..f.dist_coeffs.len()].copy_from_slice(&f.dist_coeffs);
        let base_to_camera = Pose::from_parts(
            Translation3::from(Vector3::from(f.tvec)),
            Rotation3::new(Vector3::from(f.rvec)),
        );
        Ok(Calibration {
            camera: Camera {
                width: w,
                height: h,
                fx: k[0][0],
                fy: k[1][1],
                cx: k[0][2],
                cy: k[1][2],
                camera_in_base: base_to_camera.inverse(),
            },
            dist,
        })
    }

    /// The file contents for this calibration.
    pub fn to_file(&self) -> CalibrationFile {
        let c = &self.camera;
        let base_to_camera = c.camera_in_base.inverse();
        CalibrationFile {
            image_size: [c.width, c.height],
            camera_matrix: [[c.fx, 0.0, c.cx], [0.0, c.fy, c.cy], [0.0, 0.0, 1.0]],
            dist_coeffs: self.dist.to_vec(),
            rvec: base_to_camera.rotation.scaled_axis().into(),
            tvec: base_to_camera.translation.vector.into(),
            rms_px: None,
            pairs: None,
        }
    }

    /// Writes the file atomically.
    pub fn save(&self, path: &Path, rms_px: Option<f64>, pairs: Option<usize>) -> Result<()> {
        let mut f = self.to_file();
        f.rms_px = rms_px;
        f.pairs = pairs;
        let text = format!(
            "# clf camera calibration (format: src/hw/calib.rs)\n{}",
            toml::to_string(&f).expect("a calibration serialises")
        );
        crate::io::write_atomic(path, text.as_bytes())
    }

    /// Projects a base-frame point to pixels through the lens model (OpenCV's radial +
    /// tangential distortion). `None` behind the camera.
    pub fn project(&self, point_in_base: &Point3<f64>) -> Option<[f64; 2]> {
        let c = &self.camera;
        let p = c.camera_in_base.inverse_transform_point(point_in_base);
        if p.z < 1e-3 {
            return None;
        }
        let (x, y) = (p.x / p.z, p.y / p.z);
        let [k1, k2, p1, p2, k3] = self.dist;
        let r2 = x * x + y * y;
        let radial = 1.0 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2;
        let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        Some([c.fx * xd + c.cx, c.fy * yd + c.cy])
    }
}

/// One observation for the extrinsics fit: the tool point (base frame, from FK at θ) and
/// where it appears in the image.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Correspondence {
    pub point_in_base: [f64; 3],
    pub pixel: [f64; 2],
}

/// The fit's result.
#[derive(Debug, Clone)]
pub struct ExtrinsicsFit {
    pub calibration: Calibration,
    /// RMS and largest reprojection error (px), and each pair's error.
    pub rms_px: f64,
    pub max_px: f64,
    pub residuals_px: Vec<f64>,
    pub iterations: usize,
}

/// Estimates the camera pose from ≥ 6 correspondences, given the intrinsics: a linear
/// (DLT) estimate on undistorted normalised coordinates, then Levenberg–Marquardt on the
/// reprojection error through the full lens model.
pub fn fit_extrinsics(intrinsics: &Calibration, pairs: &[Correspondence]) -> Result<ExtrinsicsFit> {
    if pairs.len() < 6 {
        return Err(Error::SizeMismatch {
            what: "calibration pairs".into(),
            input: pairs.len(),
            required: 6,
        });
    }
    let bad = |m: String| Error::Robot(format!("calibration: {m}"));
    let initial = dlt_pose(intrinsics, pairs).ok_or_else(|| {
        bad("the points are degenerate (coplanar or collinear): move the arm through more of the workspace".into())
    })?;
    let residuals = |base_to_camera: &Pose| -> Option<Vec<f64>> {
        let cal = with_pose(intrinsics, base_to_camera);
        let mut r = Vec::with_capacity(2 * pairs.len());
        for p in pairs {
            let uv = cal.project(&Point3::from(p.point_in_base))?;
            r.push(uv[0] - p.pixel[0]);
            r.push(uv[1] - p.pixel[1]);
        }
        Some(r)
    };
    let cost = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>();
    let mut pose = initial;
    let mut r = residuals(&pose)
        .ok_or_else(|| bad("initial estimate puts points behind the camera".into()))?;
    let mut lambda = 1e-3;
    let mut iterations = 0;
    for _ in 0..100 {
        iterations += 1;
        // Numerical Jacobian over a right-multiplied twist δ = (ρ, φ): pose · exp(δ).
        let h = 1e-7;
        let n = r.len();
        let mut j = nalgebra::DMatrix::<f64>::zeros(n, 6);
        for k in 0..6 {
            let mut d = Vector6::zeros();
            d[k] = h;
            let rk = residuals(&perturb(&pose, &d))
                .ok_or_else(|| bad("points behind the camera".into()))?;
            for i in 0..n {
                j[(i, k)] = (rk[i] - r[i]) / h;
            }
        }
        let rv = nalgebra::DVector::from_column_slice(&r);
        let jtj = j.transpose() * &j;
        let jtr = j.transpose() * rv;
        let mut improved = false;
        for _ in 0..10 {
            let mut a = jtj.clone();
            for k in 0..6 {
                a[(k, k)] *= 1.0 + lambda;
                a[(k, k)] += 1e-12;
            }
            let Some(step) = a.cholesky().map(|c| c.solve(&(-&jtr))) else {
                lambda *= 10.0;
                continue;
            };
            let d = Vector6::from_iterator(step.iter().copied());
            let candidate = perturb(&pose, &d);
            if let Some(rc) = residuals(&candidate) {
                if cost(&rc) < cost(&r) {
                    let converged =
                        d.norm() < 1e-12 || (cost(&r) - cost(&rc)) < 1e-14 * cost(&r).max(1e-30);
                    pose = candidate;
                    r = rc;
                    lambda = (lambda * 0.3).max(1e-9);
                    improved = !converged;
                    break;
                }
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    let residuals_px: Vec<f64> = r.chunks(2).map(|c| c[0].hypot(c[1])).collect();
    let rms_px = (residuals_px.iter().map(|e| e * e).sum::<f64>() / pairs.len() as f64).sqrt();
    let max_px = residuals_px.iter().cloned().fold(0.0, f64::max);
    Ok(ExtrinsicsFit {
        calibration: with_pose(intrinsics, &pose),
        rms_px,
        max_px,
        residuals_px,
        iterations,
    })
}

fn with_pose(intrinsics: &Calibration, base_to_camera: &Pose) -> Calibration {
    let mut c = intrinsics.clone();
    c.camera.camera_in_base = base_to_camera.inverse();
    c
}

fn perturb(pose: &Pose, d: &Vector6<f64>) -> Pose {
    let delta = Pose::from_parts(
        Translation3::new(d[0], d[1], d[2]),
        Rotation3::new(Vector3::new(d[3], d[4], d[5])),
    );
    delta * pose
}

/// Removes the lens distortion of a pixel (fixed-point iteration, as OpenCV's
/// undistortPoints) and returns normalised image coordinates (x/z, y/z).
fn undistort(c: &Calibration, uv: [f64; 2]) -> [f64; 2] {
    let cam = &c.camera;
    let (xd, yd) = ((uv[0] - cam.cx) / cam.fx, (uv[1] - cam.cy) / cam.fy);
    let [k1, k2, p1, p2, k3] = c.dist;
    let (mut x, mut y) = (xd, yd);
    for _ in 0..20 {
        let r2 = x * x + y * y;
        let radial = 1.0 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2;
        let dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        x = (xd - dx) / radial;
        y = (yd - dy) / radial;
    }
    [x, y]
}

/// The direct linear transform on normalised coordinates: P = [R | t] up to scale from the
/// null vector of the 2n × 12 system, then R projected onto SO(3).
fn dlt_pose(c: &Calibration, pairs: &[Correspondence]) -> Option<Pose> {
    // Normalise the 3-D points (centroid, scale) for conditioning.
    let n = pairs.len() as f64;
    let centroid = pairs
        .iter()
        .fold(Vector3::zeros(), |a, p| a + Vector3::from(p.point_in_base))
        / n;
    let spread = pairs
        .iter()
        .map(|p| (Vector3::from(p.point_in_base) - centroid).norm())
        .sum::<f64>()
        / n;
    if spread < 1e-6 {
        return None;
    }
    let s = 1.0 / spread;
    let mut a = nalgebra::DMatrix::<f64>::zeros(2 * pairs.len(), 12);
    for (i, p) in pairs.iter().enumerate() {
        let x = (Vector3::from(p.point_in_base) - centroid) * s;
        let [u, v] = undistort(c, p.pixel);
        let xh = [x.x, x.y, x.z, 1.0];
        for k in 0..4 {
            a[(2 * i, k)] = xh[k];
            a[(2 * i, 8 + k)] = -u * xh[k];
            a[(2 * i + 1, 4 + k)] = xh[k];
            a[(2 * i + 1, 8 + k)] = -v * xh[k];
        }
    }
    let svd = (a.transpose() * &a).symmetric_eigen();
    let (kmin, _) = svd
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|x, y| x.1.total_cmp(y.1))?;
    let p = svd.eigenvectors.column(kmin);
    let m = Matrix3::new(p[0], p[1], p[2], p[4], p[5], p[6], p[8], p[9], p[10]);
    let t = Vector3::new(p[3], p[7], p[11]);
    let msvd = m.svd(true, true);
    let scale = msvd.singular_values.mean();
    if scale < 1e-12 {
        return None;
    }
    let (u, vt) = (msvd.u?, msvd.v_t?);
    let mut r = u * vt;
    let mut t = t / scale;
    if r.determinant() < 0.0 {
        r = -r;
        t = -t;
    }
    // Points must lie in front: flip the overall sign if not (P and −P are both solutions).
    let front = pairs
        .iter()
        .filter(|p| (r * ((Vector3::from(p.point_in_base) - centroid) * s) + t).z > 0.0)
        .count();
    if front * 2 < pairs.len() {
        return None;
    }
    // Undo the normalisation: x_cam = R (s (X − c)) + t, scaled back by 1/s to metres.
    let t_m = (t - r * (centroid * s)) / s;
    Some(Pose::from_parts(
        Translation3::from(t_m),
        Rotation3::from_matrix(&r),
    ))
}
