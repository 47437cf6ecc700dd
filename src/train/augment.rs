//! On-the-fly augmentation (section IV-B): a random crop of `crop_fraction` of the side
//! (paper: 180/224), resized back to N, rotated uniformly within ±`rotation_deg` (paper: 3°),
//! then brightness, contrast, saturation and hue jitter (paper: up to 10 %). One bilinear warp
//! does crop, rotation and resize.

use rand::Rng;
use serde::{Deserialize, Serialize};

/// Augmentation parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AugmentConfig {
    pub enabled: bool,
    pub crop_fraction: f64,
    pub rotation_deg: f64,
    pub brightness: f64,
    pub contrast: f64,
    pub saturation: f64,
    /// Hue shift as a fraction of the colour circle (torchvision's convention).
    pub hue: f64,
}

impl Default for AugmentConfig {
    fn default() -> Self {
        AugmentConfig {
            enabled: true,
            crop_fraction: 180.0 / 224.0,
            rotation_deg: 3.0,
            brightness: 0.1,
            contrast: 0.1,
            saturation: 0.1,
            hue: 0.1,
        }
    }
}

/// Augments one N × N RGB8 image (HWC) into `out`.
pub fn augment(src: &[u8], n: usize, cfg: &AugmentConfig, rng: &mut impl Rng, out: &mut [u8]) {
    let nf = n as f64;
    let c = (nf * cfg.crop_fraction).clamp(1.0, nf);
    let ox = rng.random_range(0.0..=(nf - c));
    let oy = rng.random_range(0.0..=(nf - c));
    let a = rng
        .random_range(-cfg.rotation_deg..=cfg.rotation_deg)
        .to_radians();
    let (sa, ca) = a.sin_cos();
    let jitter = |m: f64, rng: &mut dyn rand::RngCore| {
        if m > 0.0 {
            rng.random_range(1.0 - m..=1.0 + m)
        } else {
            1.0
        }
    };
    let bright = jitter(cfg.brightness, rng);
    let contrast = jitter(cfg.contrast, rng);
    let sat = jitter(cfg.saturation, rng);
    let hue = if cfg.hue > 0.0 {
        rng.random_range(-cfg.hue..=cfg.hue)
    } else {
        0.0
    } * std::f64::consts::TAU;
    let (sh, ch) = hue.sin_cos();
    let scale = c / nf;
    let (cx, cy) = (ox + 0.5 * c, oy + 0.5 * c);
    let at = |x: i64, y: i64, k: usize| -> f64 {
        let (x, y) = (
            x.clamp(0, n as i64 - 1) as usize,
            y.clamp(0, n as i64 - 1) as usize,
        );
        src[3 * (y * n + x) + k] as f64
    };
    let mut lum_sum = 0.0;
    let mut rgb = vec![[0.0f64; 3]; n * n];
    for y in 0..n {
        for x in 0..n {
            // Output pixel centre → crop-relative → rotated → source coordinates.
            let (dx, dy) = (
                (x as f64 + 0.5 - 0.5 * nf) * scale,
                (y as f64 + 0.5 - 0.5 * nf) * scale,
            );
            let sx = cx + ca * dx - sa * dy - 0.5;
            let sy = cy + sa * dx + ca * dy - 0.5;
            let (x0, y0) = (sx.floor(), sy.floor());
            let (tx, ty) = (sx - x0, sy - y0);
            let (xi, yi) = (x0 as i64, y0 as i64);
            let mut p = [0.0; 3];
            for (k, v) in p.iter_mut().enumerate() {
                *v = (1.0 - ty) * ((1.0 - tx) * at(xi, yi, k) + tx * at(xi + 1, yi, k))
                    + ty * ((1.0 - tx) * at(xi, yi + 1, k) + tx * at(xi + 1, yi + 1, k));
                *v *= bright;
            }
            lum_sum += 0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2];
            rgb[y * n + x] = p;
        }
    }
    let mean = lum_sum / (n * n) as f64;
    for (i, p) in rgb.iter().enumerate() {
        // Contrast about the mean grey, saturation about the pixel's grey, hue as a rotation
        // of the chroma plane (YIQ).
        let q = p.map(|v| (v - mean) * contrast + mean);
        let yv = 0.299 * q[0] + 0.587 * q[1] + 0.114 * q[2];
        let iv = (0.596 * q[0] - 0.274 * q[1] - 0.322 * q[2]) * sat;
        let qv = (0.211 * q[0] - 0.523 * q[1] + 0.312 * q[2]) * sat;
        let (i2, q2) = (ch * iv - sh * qv, sh * iv + ch * qv);
        let r = yv + 0.956 * i2 + 0.621 * q2;
        let g = yv - 0.272 * i2 - 0.647 * q2;
        let b = yv - 1.106 * i2 + 1.703 * q2;
        for (k, v) in [r, g, b].into_iter().enumerate() {
            out[3 * i + k] = v.round().clamp(0.0, 255.0) as u8;
        }
    }
}
