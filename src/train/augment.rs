//! On-the-fly augmentation (section IV-B): a random crop of `crop_fraction` of the side
//! (paper: 180/224), resized back to N, rotated uniformly within ±`rotation_deg` (paper: 3°),
//! then brightness, contrast, saturation and hue jitter (paper: up to 10 %). One bilinear warp
//! does crop, rotation and resize.

use crate::checkpoint::AugmentConfig;
use crate::net::preprocess::{warp, Colour};
use rand::Rng;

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
    let colour = Colour {
        bright,
        contrast,
        sat,
        hue,
    };
    warp(src, n, [ox, oy, c], a, &colour, out);
}
