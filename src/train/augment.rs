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

/// Augments one N × N RGB8 image (HWC) into `out` (f32 arithmetic, no allocation).
pub fn augment(src: &[u8], n: usize, cfg: &AugmentConfig, rng: &mut impl Rng, out: &mut [u8]) {
    let nf = n as f64;
    let c = (nf * cfg.crop_fraction).clamp(1.0, nf);
    let ox = rng.random_range(0.0..=(nf - c));
    let oy = rng.random_range(0.0..=(nf - c));
    let a = rng
        .random_range(-cfg.rotation_deg..=cfg.rotation_deg)
        .to_radians();
    let jitter = |m: f64, rng: &mut dyn rand::RngCore| {
        if m > 0.0 {
            rng.random_range(1.0 - m..=1.0 + m)
        } else {
            1.0
        }
    };
    let bright = jitter(cfg.brightness, rng) as f32;
    let contrast = jitter(cfg.contrast, rng) as f32;
    let sat = jitter(cfg.saturation, rng) as f32;
    let hue = if cfg.hue > 0.0 {
        rng.random_range(-cfg.hue..=cfg.hue)
    } else {
        0.0
    } * std::f64::consts::TAU;
    let (sh, ch) = (hue.sin() as f32, hue.cos() as f32);
    let (sa, ca) = (a.sin() as f32, a.cos() as f32);
    let scale = (c / nf) as f32;
    let (cx, cy) = ((ox + 0.5 * c) as f32, (oy + 0.5 * c) as f32);
    let half = 0.5 * n as f32;
    let last = n as i64 - 1;
    let px = |x: i64, y: i64| 3 * (y.clamp(0, last) as usize * n + x.clamp(0, last) as usize);
    // Pass 1: geometric warp (crop, rotation, resize) and brightness, into `out`; mean grey.
    let mut lum_sum = 0.0f64;
    for y in 0..n {
        let dy = (y as f32 + 0.5 - half) * scale;
        for x in 0..n {
            let dx = (x as f32 + 0.5 - half) * scale;
            let sx = cx + ca * dx - sa * dy - 0.5;
            let sy = cy + sa * dx + ca * dy - 0.5;
            // floor() without a libm call (baseline x86-64 has no SSE4.1 rounding): the
            // coordinates are > −16, so shift, truncate, shift back.
            let (xi, yi) = ((sx + 16.0) as i64 - 16, (sy + 16.0) as i64 - 16);
            let (tx, ty) = (sx - xi as f32, sy - yi as f32);
            let (p00, p10, p01, p11) = (
                px(xi, yi),
                px(xi + 1, yi),
                px(xi, yi + 1),
                px(xi + 1, yi + 1),
            );
            let o = 3 * (y * n + x);
            let mut lum = 0.0f32;
            for (k, wk) in [0.299f32, 0.587, 0.114].into_iter().enumerate() {
                let v = (1.0 - ty) * ((1.0 - tx) * src[p00 + k] as f32 + tx * src[p10 + k] as f32)
                    + ty * ((1.0 - tx) * src[p01 + k] as f32 + tx * src[p11 + k] as f32);
                let v = (v * bright).clamp(0.0, 255.0);
                lum += wk * v;
                out[o + k] = (v + 0.5) as u8; // round half up; v >= 0
            }
            lum_sum += lum as f64;
        }
    }
    let mean = (lum_sum / (n * n) as f64) as f32;
    // Pass 2: contrast about the mean grey, saturation about the pixel's grey, hue as a
    // rotation of the chroma plane (YIQ).
    for p in out[..3 * n * n].chunks_exact_mut(3) {
        let q = [p[0], p[1], p[2]].map(|v| (v as f32 - mean) * contrast + mean);
        let yv = 0.299 * q[0] + 0.587 * q[1] + 0.114 * q[2];
        let iv = (0.596 * q[0] - 0.274 * q[1] - 0.322 * q[2]) * sat;
        let qv = (0.211 * q[0] - 0.523 * q[1] + 0.312 * q[2]) * sat;
        let (i2, q2) = (ch * iv - sh * qv, sh * iv + ch * qv);
        let rgb = [
            yv + 0.956 * i2 + 0.621 * q2,
            yv - 0.272 * i2 - 0.647 * q2,
            yv - 1.106 * i2 + 1.703 * q2,
        ];
        for (d, v) in p.iter_mut().zip(rgb) {
            *d = (v.clamp(0.0, 255.0) + 0.5) as u8;
        }
    }
}
