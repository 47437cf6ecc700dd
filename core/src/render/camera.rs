//! The pinhole camera of the paper's set-up (section IV, Fig. 5) and its projection.
//!
//! Camera frame (OpenCV convention): origin at the optical centre, z along the optical axis
//! (forward), x to the right of the image, y down. Pixel coordinates (u, v): u to the right,
//! v down, (0, 0) the top-left corner of the top-left pixel, so pixel (i, j) covers
//! [i, i + 1) × [j, j + 1) and its centre is (i + 0.5, j + 0.5).

use nalgebra::{Matrix3, Point3, Rotation3, Translation3, Vector3};
use serde::{Deserialize, Serialize};

use crate::se3::Pose;

/// Where the camera is and how it sees, as written in a config (degrees, metres).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// Raw image size (pixels).
    pub width: usize,
    pub height: usize,
    /// Vertical field of view (degrees); square pixels, principal point at the centre.
    pub vfov_deg: f64,
    /// Optical centre in the robot base frame (m).
    #[serde(with = "crate::io::exact")]
    pub position: [f64; 3],
    /// Heading of the optical axis in the horizontal plane (degrees from +x about +z); 180
    /// looks from +x back towards the robot.
    pub heading_deg: f64,
    /// Downward pitch of the optical axis (degrees).
    pub pitch_deg: f64,
}

impl Default for CameraConfig {
    /// The paper's placement: 1280 × 768, 1.6 m above the floor (0.85 m above the table top,
    /// which is 0.75 m high), 1.7 m from the base joint along +x, pitched 21° down, facing
    /// the robot; vertical field of view 45° (fy = fx ≈ 927 px).
    fn default() -> Self {
        CameraConfig {
            width: 1280,
            height: 768,
            vfov_deg: 45.0,
            position: [1.7, 0.0, 0.85],
            heading_deg: 180.0,
            pitch_deg: 21.0,
        }
    }
}

/// A pinhole camera: intrinsics and pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub width: usize,
    pub height: usize,
    /// Focal lengths and principal point (pixels).
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// The camera frame in the robot base frame.
    pub camera_in_base: Pose,
}

impl Camera {
    /// Builds the camera of a config.
    pub fn from_config(c: &CameraConfig) -> Self {
        let f = 0.5 * c.height as f64 / (0.5 * c.vfov_deg.to_radians()).tan();
        let (heading, pitch) = (c.heading_deg.to_radians(), c.pitch_deg.to_radians());
        let forward = Vector3::new(
            heading.cos() * pitch.cos(),
            heading.sin() * pitch.cos(),
            -pitch.sin(),
        );
        let right = forward.cross(&Vector3::z()).normalize();
        let down = forward.cross(&right);
        let r = Matrix3::from_columns(&[right, down, forward]);
        Camera {
            width: c.width,
            height: c.height,
            fx: f,
            fy: f,
            cx: 0.5 * c.width as f64,
            cy: 0.5 * c.height as f64,
            camera_in_base: Pose::from_parts(
                Translation3::new(c.position[0], c.position[1], c.position[2]),
                Rotation3::from_matrix_unchecked(r),
            ),
        }
    }

    /// Projects a point given in the base frame to pixel coordinates (u, v). `None` when
    /// the point is not in front of the camera (closer than 1 mm along the optical axis).
    pub fn project(&self, point_in_base: &Point3<f64>) -> Option<[f64; 2]> {
        let p = self.camera_in_base.inverse_transform_point(point_in_base);
        if p.z < 1e-3 {
            return None;
        }
        Some([self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy])
    }

    /// `true` when (u, v) lies inside the image.
    pub fn contains(&self, uv: [f64; 2]) -> bool {
        uv[0] >= 0.0 && uv[1] >= 0.0 && uv[0] < self.width as f64 && uv[1] < self.height as f64
    }

    /// The camera that sees exactly the region [u0, u0 + w) × [v0, v0 + h) of this one's image,
    /// at `out_w × out_h` pixels (same pose): crop-and-resize done in the projection.
    pub fn crop(&self, u0: f64, v0: f64, w: f64, h: f64, out_w: usize, out_h: usize) -> Camera {
        let (sx, sy) = (out_w as f64 / w, out_h as f64 / h);
        Camera {
            width: out_w,
            height: out_h,
            fx: self.fx * sx,
            fy: self.fy * sy,
            cx: (self.cx - u0) * sx,
            cy: (self.cy - v0) * sy,
            camera_in_base: self.camera_in_base,
        }
    }

    /// The same camera moved by a small rigid motion expressed in the camera frame.
    pub fn jittered(&self, delta_in_camera: &Pose) -> Camera {
        Camera {
            camera_in_base: self.camera_in_base * delta_in_camera,
            ..*self
        }
    }
}
