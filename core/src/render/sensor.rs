//! What a real camera does to a frame beyond the pinhole of the calibration: a lens whose
//! intrinsics differ from the calibrated ones and that bends straight lines (one radial term),
//! and a sensor with an exposure and white-balance error whose frames are JPEG-compressed
//! (MJPEG over USB). The identity of each is the simulation's ideal camera; the reality-gap
//! benchmark (`clf eval --table2 --shift`) sets them per trial.

use serde::Serialize;

use super::camera::Camera;
use super::image::RgbImage;

/// The real lens against the pinhole calibration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Lens {
    /// True focal lengths over the calibrated ones (1 = calibrated).
    pub focal_scale: f64,
    /// True principal point minus the calibrated one (raw pixels).
    pub principal_offset_px: [f64; 2],
    /// Radial distortion k1 of the true lens, on normalised image coordinates:
    /// x_d = x (1 + k1 r²), r² = x² + y² (negative: barrel).
    pub k1: f64,
}

impl Default for Lens {
    fn default() -> Self {
        Lens {
            focal_scale: 1.0,
            principal_offset_px: [0.0; 2],
            k1: 0.0,
        }
    }
}

impl Lens {
    /// The true pinhole part of `calibrated`: its focal lengths scaled, its principal point
    /// moved (same pose).
    pub fn apply(&self, calibrated: &Camera) -> Camera {
        Camera {
            fx: calibrated.fx * self.focal_scale,
            fy: calibrated.fy * self.focal_scale,
            cx: calibrated.cx + self.principal_offset_px[0],
            cy: calibrated.cy + self.principal_offset_px[1],
            ..*calibrated
        }
    }

    /// The pinhole pixel of `camera` (the true pinhole) that the distorted lens images at
    /// pixel (u, v): the inverse of x_d = x (1 + k1 r²), by Newton's method on the radius
    /// (monotone for 1 + 3 k1 r² > 0, far beyond a real lens over the frame).
    pub fn undistort_pixel(&self, camera: &Camera, u: f64, v: f64) -> [f64; 2] {
        let (xd, yd) = ((u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy);
        let rd = xd.hypot(yd);
        if rd == 0.0 || self.k1 == 0.0 {
            return [u, v];
        }
        // Newton on r + k1 r³ = r_d (radial only), from r = r_d.
        let mut r = rd;
        for _ in 0..8 {
            let f = r + self.k1 * r * r * r - rd;
            r -= f / (1.0 + 3.0 * self.k1 * r * r);
        }
        let s = r / rd;
        [
            camera.fx * xd * s + camera.cx,
            camera.fy * yd * s + camera.cy,
        ]
    }

    /// The pixel at which the distorted lens images what the pinhole `camera` shows at
    /// (u, v) (the forward model, for tests and projections).
    pub fn distort_pixel(&self, camera: &Camera, u: f64, v: f64) -> [f64; 2] {
        let (x, y) = ((u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy);
        let f = 1.0 + self.k1 * (x * x + y * y);
        [camera.fx * x * f + camera.cx, camera.fy * y * f + camera.cy]
    }
}

/// The sensor's response error and its compression.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sensor {
    /// Per-channel gain on the 8-bit values: exposure (2^EV) times white balance.
    pub gain: [f32; 3],
    /// JPEG quality 1–100 of a compress–decompress round trip, at the view's resolution;
    /// `None`: uncompressed.
    pub jpeg_quality: Option<u8>,
    /// The local view cut from the sensor's own pixels, as the hardware path cuts it from a
    /// camera frame: the crop drawn at the raw frame's resolution (each raw pixel the mean of
    /// its samples, as a sensor integrates over its area), the gains, noise and JPEG applied
    /// there (on the frame's 16 × 16 grid), then upscaled bilinearly to the view. `false`: the
    /// simulation's direct view, drawn at the view's resolution (above the raw frame's where
    /// the view has more pixels than its crop).
    pub raw_pixels: bool,
}

impl Default for Sensor {
    fn default() -> Self {
        Sensor {
            gain: [1.0; 3],
            jpeg_quality: None,
            raw_pixels: false,
        }
    }
}

impl Sensor {
    /// Applies the gains in place (rounded, clamped to 0..255).
    pub fn apply_gain(&self, img: &mut RgbImage) {
        self.apply_gain_in(img, [0, 0, img.width, img.height]);
    }

    /// [`Self::apply_gain`] on the pixels of `[x0, y0, x1, y1)` only (clamped to the image).
    pub fn apply_gain_in(&self, img: &mut RgbImage, region: [usize; 4]) {
        if self.gain == [1.0; 3] {
            return;
        }
        super::appearance::for_region_rows(&mut img.data, img.width, region, |row, _| {
            for px in row.chunks_exact_mut(3) {
                for (v, g) in px.iter_mut().zip(self.gain) {
                    *v = (*v as f32 * g).round().clamp(0.0, 255.0) as u8;
                }
            }
        });
    }

    /// The JPEG round trip, if any (baseline, 4:2:0 as `image`'s encoder writes it).
    pub fn compress(&self, img: &mut RgbImage) {
        let Some(q) = self.jpeg_quality else {
            return;
        };
        let mut buf = Vec::new();
        let enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut buf, q.clamp(1, 100));
        let ok = image::ImageEncoder::write_image(
            enc,
            &img.data,
            img.width as u32,
            img.height as u32,
            image::ExtendedColorType::Rgb8,
        );
        // Encoding RGB8 into memory cannot fail for a well-formed image.
        ok.expect("JPEG encoding of an RGB8 image");
        let decoded = image::load_from_memory_with_format(&buf, image::ImageFormat::Jpeg)
            .expect("decoding the JPEG just encoded")
            .to_rgb8();
        img.data = decoded.into_raw();
    }
}

/// Bilinear sample at continuous pixel coordinates (x, y) (pixel centres at i + 0.5),
/// rounded; outside the image is black.
pub(super) fn bilinear_rgb(img: &RgbImage, x: f64, y: f64) -> [u8; 3] {
    let (fx, fy) = (x - 0.5, y - 0.5);
    let (x0, y0) = (fx.floor(), fy.floor());
    let (tx, ty) = (fx - x0, fy - y0);
    let (x0, y0) = (x0 as i64, y0 as i64);
    let (w, h) = (img.width as i64, img.height as i64);
    let mut acc = [0.0f64; 3];
    for (dx, dy, wgt) in [
        (0, 0, (1.0 - tx) * (1.0 - ty)),
        (1, 0, tx * (1.0 - ty)),
        (0, 1, (1.0 - tx) * ty),
        (1, 1, tx * ty),
    ] {
        let (xi, yi) = (x0 + dx, y0 + dy);
        if xi < 0 || yi < 0 || xi >= w || yi >= h {
            continue;
        }
        let i = 3 * (yi as usize * img.width + xi as usize);
        for (a, &v) in acc.iter_mut().zip(&img.data[i..i + 3]) {
            *a += wgt * v as f64;
        }
    }
    acc.map(|v| v.round().clamp(0.0, 255.0) as u8)
}
