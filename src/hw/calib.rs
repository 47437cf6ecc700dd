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

/// A file's contents before the extrinsics are known to be there.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PartialFile {
    image_size: [usize; 2],
    camera_matrix: [[f64; 3]; 3],
    #[serde(default)]
    dist_coeffs: Vec<f64>,
    #[serde(default)]
    rvec: Option<[f64; 3]>,
    #[serde(default)]
    tvec: Option<[f64; 3]>,
    #[serde(default)]
    rms_px: Option<f64>,
    #[serde(default)]
    pairs: Option<usize>,
}

impl PartialFile {
    fn complete(&self) -> CalibrationFile {
        CalibrationFile {
            image_size: self.image_size,
            camera_matrix: self.camera_matrix,
            dist_coeffs: self.dist_coeffs.clone(),
            rvec: self.rvec.unwrap_or_default(),
            tvec: self.tvec.unwrap_or_default(),
            rms_px: self.rms_px,
            pairs: self.pairs,
        }
    }
}

fn read_file(path: &Path) -> Result<PartialFile> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    match path.extension().and_then(|e| e.to_str()) {
        Some("yaml" | "yml") => parse_opencv_yaml(&text, path),
        _ => crate::io::parse_toml(&text, path),
    }
}

/// Reads the camera model of an OpenCV FileStorage YAML file (`%YAML:1.0`, matrices tagged
/// `!!opencv-matrix` with `rows`, `cols`, `data`), as written by OpenCV's calibration
/// samples, or of a ROS `camera_info` YAML file (the same keys without tags). Keys:
/// `image_width`, `image_height`; `camera_matrix` (or `K`, `cameraMatrix`);
/// `distortion_coefficients` (or `dist_coeffs`, `D`, `distCoeffs`); optional `rvec`, `tvec`.
fn parse_opencv_yaml(text: &str, path: &Path) -> Result<PartialFile> {
    let bad = |field: &str, message: String| Error::InvalidFile {
        path: path.to_path_buf(),
        field: field.into(),
        message,
    };
    // Top-level entries: `key: inline value` plus the indented lines below it.
    let mut entries: Vec<(String, String)> = Vec::new();
    for line in text.lines() {
        let l = line.split('#').next().unwrap_or("");
        if l.trim().is_empty() || l.starts_with('%') || l.trim() == "---" {
            continue;
        }
        if !l.starts_with([' ', '\t']) {
            if let Some((k, v)) = l.split_once(':') {
                entries.push((k.trim().to_string(), v.trim().to_string()));
                continue;
            }
        }
        if let Some(last) = entries.last_mut() {
            last.1.push('\n');
            last.1.push_str(l.trim());
        }
    }
    let get = |names: &[&str]| {
        entries
            .iter()
            .find(|(k, _)| names.contains(&k.as_str()))
            .map(|(k, v)| (k.clone(), v.clone()))
    };
    let numbers = |key: &str, body: &str| -> Result<Vec<f64>> {
        let at = body
            .find("data:")
            .map(|i| i + 5)
            .or_else(|| body.find('[').filter(|_| !body.contains("rows")))
            .ok_or_else(|| bad(key, "no data: [...] list".into()))?;
        let rest = &body[at..];
        let open = rest
            .find('[')
            .ok_or_else(|| bad(key, "no data: [...] list".into()))?;
        let close = rest
            .find(']')
            .ok_or_else(|| bad(key, "unclosed data list".into()))?;
        rest[open + 1..close]
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|t| !t.is_empty())
            .map(|t| {
                t.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| bad(key, format!("'{t}' is not a finite number")))
            })
            .collect()
    };
    let int = |names: &[&str]| -> Result<usize> {
        let (k, v) = get(names).ok_or_else(|| bad(names[0], "missing".into()))?;
        v.parse()
            .map_err(|_| bad(&k, format!("'{v}' is not a whole number")))
    };
    let (kk, kb) = get(&["camera_matrix", "K", "cameraMatrix"])
        .ok_or_else(|| bad("camera_matrix", "missing".into()))?;
    let k = numbers(&kk, &kb)?;
    if k.len() != 9 {
        return Err(bad(&kk, format!("{} values; need 9 (3 x 3)", k.len())));
    }
    let dist = match get(&["distortion_coefficients", "dist_coeffs", "D", "distCoeffs"]) {
        Some((dk, db)) => numbers(&dk, &db)?,
        None => Vec::new(),
    };
    let vec3 = |names: &[&str]| -> Result<Option<[f64; 3]>> {
        match get(names) {
            None => Ok(None),
            Some((key, body)) => {
                let v = numbers(&key, &body)?;
                <[f64; 3]>::try_from(v.as_slice())
                    .map(Some)
                    .map_err(|_| bad(&key, format!("{} values; need 3", v.len())))
            }
        }
    };
    Ok(PartialFile {
        image_size: [int(&["image_width"])?, int(&["image_height"])?],
        camera_matrix: [[k[0], k[1], k[2]], [k[3], k[4], k[5]], [k[6], k[7], k[8]]],
        // Five coefficients at most matter (k1 k2 p1 p2 k3); ROS's plumb_bob has five.
        dist_coeffs: dist,
        rvec: vec3(&["rvec"])?,
        tvec: vec3(&["tvec"])?,
        rms_px: None,
        pairs: None,
    })
}

/// A calibration file's contents.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationFile {
    #[serde(with = "crate::io::exact")]
    pub image_size: [usize; 2],
    pub camera_matrix: [[f64; 3]; 3],
    #[serde(default)]
    pub dist_coeffs: Vec<f64>,
    #[serde(with = "crate::io::exact")]
    pub rvec: [f64; 3],
    #[serde(with = "crate::io::exact")]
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

    /// Reads and checks a calibration file; errors name the file and field. TOML in clf's
    /// format, or (`.yaml`/`.yml`) OpenCV FileStorage / ROS camera_info YAML, which must then
    /// also hold `rvec` and `tvec` (see [`Calibration::intrinsics_from_file`] otherwise).
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let f = read_file(path)?;
        if f.rvec.is_none() || f.tvec.is_none() {
            return Err(Error::InvalidFile {
                path: path.to_path_buf(),
                field: "rvec/tvec".into(),
                message: "no extrinsics: fit them with `clf calibrate --intrinsics` first".into(),
            });
        }
        Self::from_parts(&f.complete(), path)
    }

    /// The intrinsics of a calibration file (TOML, or OpenCV / ROS YAML); any extrinsics in
    /// it are ignored (the camera pose is set to the identity).
    pub fn intrinsics_from_file(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let mut f = read_file(path)?;
        f.rvec = Some([0.0; 3]);
        f.tvec = Some([0.0; 3]);
        Self::from_parts(&f.complete(), path)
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
        let n = f.dist_coeffs.len();
        if !(n == 0 || (4..=14).contains(&n)) {
            return Err(bad(
                "dist_coeffs",
                format!("{n} values; need 4 or 5 (k1, k2, p1, p2[, k3])"),
            ));
        }
        if f.dist_coeffs.iter().skip(5).any(|&v| v != 0.0) {
            return Err(bad(
                "dist_coeffs",
                "non-zero coefficients beyond k3 (OpenCV's rational / thin-prism / tilted models) are not supported: calibrate with the 5-coefficient model".into(),
            ));
        }
        let [w, h] = f.image_size;
        if w < 16 || h < 16 {
            return Err(bad("image_size", format!("{w} x {h} is too small")));
        }
        let mut dist = [0.0; 5];
        for (d, v) in dist.iter_mut().zip(&f.dist_coeffs) {
            *d = *v;
        }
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

    /// Whether the lens model distorts at all.
    pub fn has_distortion(&self) -> bool {
        self.dist.iter().any(|&v| v != 0.0)
    }

    /// Where in the (distorted) camera image the point seen at pinhole pixel (u, v) lies.
    pub fn distort_pixel(&self, u: f64, v: f64) -> [f64; 2] {
        let c = &self.camera;
        let (x, y) = ((u - c.cx) / c.fx, (v - c.cy) / c.fy);
        let [k1, k2, p1, p2, k3] = self.dist;
        let r2 = x * x + y * y;
        let radial = 1.0 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2;
        let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        [c.fx * xd + c.cx, c.fy * yd + c.cy]
    }

    /// The pinhole pixel of a (distorted) camera pixel: the inverse of [`Self::distort_pixel`].
    pub fn undistort_pixel(&self, u: f64, v: f64) -> [f64; 2] {
        let [x, y] = undistort(self, [u, v]);
        let c = &self.camera;
        [c.fx * x + c.cx, c.fy * y + c.cy]
    }

    /// The region `[u0, v0, w, h]`, i.e. [u0, u0 + w) × [v0, v0 + h), of the *undistorted*
    /// (pinhole) image, sampled from a distorted camera frame at `(out_w, out_h)` pixels: each output pixel averages
    /// `ss × ss` bilinear samples taken through the lens model (ss = 4 approximates the area
    /// filter of a downscale, ss = 1 is plain bilinear for an upscale). Outside the frame is
    /// black.
    pub fn undistorted_view(
        &self,
        frame: &crate::render::RgbImage,
        [u0, v0, w, h]: [f64; 4],
        (out_w, out_h): (usize, usize),
        ss: usize,
    ) -> crate::render::RgbImage {
        let mut out = crate::render::RgbImage::new(out_w, out_h);
        let (sx, sy) = (w / out_w as f64, h / out_h as f64);
        let px = |x: i64, y: i64, c: usize| -> f64 {
            if x < 0 || y < 0 || x >= frame.width as i64 || y >= frame.height as i64 {
                0.0
            } else {
                frame.data[3 * (y as usize * frame.width + x as usize) + c] as f64
            }
        };
        let n = (ss * ss) as f64;
        for oy in 0..out_h {
            for ox in 0..out_w {
                let mut acc = [0.0; 3];
                for j in 0..ss {
                    for i in 0..ss {
                        let u = u0 + (ox as f64 + (i as f64 + 0.5) / ss as f64) * sx;
                        let v = v0 + (oy as f64 + (j as f64 + 0.5) / ss as f64) * sy;
                        let [ud, vd] = self.distort_pixel(u, v);
                        // Pixel centres at integer + 0.5.
                        let (fx, fy) = (ud - 0.5, vd - 0.5);
                        let (x, y) = (fx.floor(), fy.floor());
                        let (tx, ty) = (fx - x, fy - y);
                        let (x, y) = (x as i64, y as i64);
                        for (c, a) in acc.iter_mut().enumerate() {
                            *a += (1.0 - ty) * ((1.0 - tx) * px(x, y, c) + tx * px(x + 1, y, c))
                                + ty * ((1.0 - tx) * px(x, y + 1, c) + tx * px(x + 1, y + 1, c));
                        }
                    }
                }
                for (c, a) in acc.iter().enumerate() {
                    out.data[3 * (oy * out_w + ox) + c] = (a / n).round().clamp(0.0, 255.0) as u8;
                }
            }
        }
        out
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
