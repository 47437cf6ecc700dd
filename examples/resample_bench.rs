//! Times the resamplings the servo runs on every frame, each the best of 15 rounds of 50
//! calls: the local view of a 1280 × 768 camera frame (`RgbImage::crop_upscale`, 130 → 160
//! px, what `NetworkPolicy` cuts on hardware and under `raw_pixels=1`), one band of the
//! global view of a frame (`RgbImage::resize_area_of`, 836 × 400 → 192 × 96), and the
//! networks' centre crops into their planar input (`CenterCrop::apply_planar`, 160 and 192
//! px). Build it at two commits to compare them.
//!
//! `cargo run --release --example resample_bench`

use clf::render::RgbImage;
use std::time::Instant;

fn best<F: FnMut()>(mut f: F) -> f64 {
    let mut best = f64::MAX;
    for _ in 0..15 {
        let t0 = Instant::now();
        for _ in 0..50 {
            f();
        }
        best = best.min(t0.elapsed().as_secs_f64() * 1e6 / 50.0);
    }
    best
}

fn main() {
    let (w, h) = (1280usize, 768usize);
    let data = (0..3 * w * h).map(|i| (i * 7 % 251) as u8).collect();
    let frame = RgbImage {
        width: w,
        height: h,
        data,
    };
    let t = best(|| {
        std::hint::black_box(frame.crop_upscale(600, 400, 130, 160));
    });
    println!("crop_upscale 130 -> 160 px: {t:.1} us");
    let t = best(|| {
        std::hint::black_box(frame.resize_area_of([200, 300, 836, 400], 192, 96));
    });
    println!("resize_area_of 836 x 400 -> 192 x 96: {t:.1} us");
    for (n, f) in [(160usize, 180.0 / 224.0), (192, 0.95)] {
        let crop = clf::net::CenterCrop::new(n, f);
        let norm = clf::net::Normaliser::default();
        let src: Vec<u8> = (0..3 * n * n).map(|i| (i * 7 % 251) as u8).collect();
        let mut x = vec![0f32; src.len()];
        let t = best(|| crop.apply_planar(std::hint::black_box(&src), &norm, &mut x));
        println!("centre crop of {f:.4} into the planar input, {n} px: {t:.1} us");
    }
}
