//! RGB8 images: row-major, 3 bytes per pixel (HWC), the layout the dataset writer and tch use
//! directly (`Tensor::from_data_size(&img.data, &[h, w, 3], Kind::Uint8)`).

// Per-channel loops index several arrays in lockstep; indices read clearer than zips here.
#![allow(clippy::needless_range_loop)]

use std::path::Path;

use crate::{Error, Result};

/// An RGB8 image, row-major HWC.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbImage {
    pub width: usize,
    pub height: usize,
    pub data: Vec<u8>,
}

impl RgbImage {
    /// Blackens the pixels of this crop of a `raw_w` × `raw_h` frame that fall outside the
    /// frame, so a direct local view matches cropping a raw frame that ends at its border.
    /// Crop pixel (x, y) is centred at raw (u0 + (x + 0.5) · scale, v0 + (y + 0.5) · scale),
    /// `origin` = (u0, v0), `scale` > 0.
    pub fn mask_outside_frame(&mut self, origin: [f64; 2], scale: f64, raw_w: usize, raw_h: usize) {
        let w = self.width;
        // The test is separable: which columns and which rows sample inside the raw frame.
        // Along a row u rises with x, so the inside columns are one run [lo, hi): only the
        // columns outside it are cleared.
        let inside = |o: f64, i: usize, size: usize| {
            let u = o + (i as f64 + 0.5) * scale;
            u >= 0.0 && u < size as f64
        };
        let lo = (0..w).find(|&x| inside(origin[0], x, raw_w)).unwrap_or(w);
        let hi = (lo..w).find(|&x| !inside(origin[0], x, raw_w)).unwrap_or(w);
        for (y, row) in self.data.chunks_exact_mut(3 * w).enumerate() {
            if !inside(origin[1], y, raw_h) {
                row.fill(0);
                continue;
            }
            row[..3 * lo].fill(0);
            row[3 * hi..].fill(0);
        }
    }

    /// A black image.
    pub fn new(width: usize, height: usize) -> Self {
        RgbImage {
            width,
            height,
            data: vec![0; width * height * 3],
        }
    }

    /// The pixel at column `x`, row `y`.
    #[inline]
    pub fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        let i = 3 * (y * self.width + x);
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }

    /// Writes a PNG atomically (temporary file, then rename).
    pub fn save_png(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        let tmp = path.with_extension("png.tmp");
        image::save_buffer_with_format(
            &tmp,
            &self.data,
            self.width as u32,
            self.height as u32,
            image::ExtendedColorType::Rgb8,
            image::ImageFormat::Png,
        )
        .map_err(|e| Error::io(&tmp, std::io::Error::other(e)))?;
        std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
    }

    /// Averages `factor × factor` blocks (supersampling resolve). Dimensions must divide.
    pub fn downsample_box(&self, factor: usize) -> RgbImage {
        self.downsample_box_in(factor, [0, 0, usize::MAX, usize::MAX])
    }

    /// [`Self::downsample_box`]'s pixels in `[x0, y0, x1, y1)` of the output (clamped to it),
    /// the rest black: what a view drawn only in a region needs.
    pub fn downsample_box_in(&self, factor: usize, [x0, y0, x1, y1]: [usize; 4]) -> RgbImage {
        assert!(factor >= 1 && self.width % factor == 0 && self.height % factor == 0);
        if factor == 1 && x0 == 0 && y0 == 0 && x1 >= self.width && y1 >= self.height {
            return self.clone();
        }
        let (w, h) = (self.width / factor, self.height / factor);
        let (x1, y1) = (x1.min(w), y1.min(h));
        let mut out = RgbImage::new(w, h);
        if x0 >= x1 || y0 >= y1 {
            return out;
        }
        if factor == 2 {
            out.box_filter_2x2(self, [x0, y0, x1, y1]);
            return out;
        }
        let norm = (factor * factor) as u32;
        for y in y0..y1 {
            for x in x0..x1 {
                let mut acc = [0u32; 3];
                for dy in 0..factor {
                    let row = (y * factor + dy) * self.width;
                    for dx in 0..factor {
                        let i = 3 * (row + x * factor + dx);
                        acc[0] += self.data[i] as u32;
                        acc[1] += self.data[i + 1] as u32;
                        acc[2] += self.data[i + 2] as u32;
                    }
                }
                let o = 3 * (y * w + x);
                for c in 0..3 {
                    out.data[o + c] = ((acc[c] + norm / 2) / norm) as u8;
                }
            }
        }
        out
    }

    /// The common case of [`Self::downsample_box_in`], factor 2, into `self` (`src`'s half
    /// size; the region non-empty and inside it). Per output row: the two source rows summed
    /// into u16s, then each sum plus the one three bytes on (the next pixel's same channel),
    /// rounded, for every byte (two flat loops the compiler vectorises; the odd pixels' results
    /// are not needed), then the even pixels' three bytes picked by 4-byte copies that each
    /// overlap the next pixel's first byte. Integer sums, so the general case's bytes; 1.8×
    /// faster than a per-pixel loop over the sums (2026-12-25, a 320² image, AMD EPYC).
    fn box_filter_2x2(&mut self, src: &RgbImage, [x0, y0, x1, y1]: [usize; 4]) {
        let (stride, m) = (3 * src.width, x1 - x0);
        let (a, e) = (6 * x0, 6 * x1);
        let n = e - a;
        let mut sums = vec![0u16; n + 3];
        let mut q = vec![0u8; n + 1];
        for y in y0..y1 {
            let r0 = &src.data[2 * y * stride + a..2 * y * stride + e];
            let r1 = &src.data[(2 * y + 1) * stride + a..(2 * y + 1) * stride + e];
            for ((s, &p), &r) in sums[..n].iter_mut().zip(r0).zip(r1) {
                *s = p as u16 + r as u16;
            }
            for ((v, &s), &t) in q[..n].iter_mut().zip(&sums[..n]).zip(&sums[3..]) {
                *v = ((s + t + 2) >> 2) as u8;
            }
            let o = 3 * (y * self.width + x0);
            let row = &mut self.data[o..o + 3 * m];
            for k in 0..m - 1 {
                row[3 * k..3 * k + 4].copy_from_slice(&q[6 * k..6 * k + 4]);
            }
            row[3 * (m - 1)..].copy_from_slice(&q[6 * (m - 1)..6 * (m - 1) + 3]);
        }
    }

    /// Images of width `w` stacked top to bottom.
    pub fn stack_rows(parts: impl IntoIterator<Item = RgbImage>, w: usize) -> RgbImage {
        let mut out = RgbImage::new(w, 0);
        for p in parts {
            assert_eq!(p.width, w, "stacked images must share their width");
            out.height += p.height;
            out.data.extend_from_slice(&p.data);
        }
        out
    }

    /// The `w × h` sub-image whose top-left pixel is (x0, y0); the rectangle must lie inside.
    pub fn crop(&self, x0: usize, y0: usize, w: usize, h: usize) -> RgbImage {
        assert!(
            x0 + w <= self.width && y0 + h <= self.height,
            "crop outside the image"
        );
        let mut out = RgbImage::new(w, h);
        for y in 0..h {
            let src = 3 * ((y0 + y) * self.width + x0);
            out.data[3 * y * w..3 * (y + 1) * w].copy_from_slice(&self.data[src..src + 3 * w]);
        }
        out
    }

    /// Area-averaging resize to `w × h` (each output pixel is the mean of the input area it
    /// covers): the "whole raw frame resized to N × N" of the global view.
    pub fn resize_area(&self, w: usize, h: usize) -> RgbImage {
        self.resize_area_of([0, 0, self.width, self.height], w, h)
    }

    /// [`Self::resize_area`] of the rectangle `[x0, y0, rw, rh]` (inside the image), as of its
    /// crop, without the copy. Separable: each input row's horizontal means in f32, then the
    /// vertical means of those in f64, each sum taken over its taps in order.
    pub fn resize_area_of(&self, [x0, y0, rw, rh]: [usize; 4], w: usize, h: usize) -> RgbImage {
        assert!(
            x0 + rw <= self.width && y0 + rh <= self.height,
            "rectangle inside the image"
        );
        let (wx, wy) = (area_taps(w, rw), area_taps(h, rh));
        // The columns' taps in one array: column x's are taps[ends[x - 1]..ends[x]].
        let taps: Vec<(usize, f64)> = wx.iter().flatten().map(|&(i, g)| (3 * i, g)).collect();
        let ends: Vec<usize> = wx
            .iter()
            .scan(0, |end, ws| {
                *end += ws.len();
                Some(*end)
            })
            .collect();
        let mut tmp = vec![0f32; w * rh * 3];
        for (y, line) in tmp.chunks_exact_mut(3 * w).enumerate() {
            let at = 3 * ((y0 + y) * self.width + x0);
            let src = &self.data[at..at + 3 * rw];
            let mut start = 0;
            for (px, &end) in line.chunks_exact_mut(3).zip(&ends) {
                let mut acc = [0f64; 3];
                for &(i, wgt) in &taps[start..end] {
                    let s = &src[i..i + 3];
                    for c in 0..3 {
                        acc[c] += wgt * s[c] as f64;
                    }
                }
                start = end;
                for c in 0..3 {
                    px[c] = acc[c] as f32;
                }
            }
        }
        let mut out = RgbImage::new(w, h);
        let mut acc = vec![0f64; 3 * w];
        for (row, ws) in out.data.chunks_exact_mut(3 * w).zip(&wy) {
            acc.fill(0.0);
            for &(i, wgt) in ws {
                for (a, &t) in acc.iter_mut().zip(&tmp[3 * i * w..3 * (i + 1) * w]) {
                    *a += wgt * t as f64;
                }
            }
            for (o, &a) in row.iter_mut().zip(&acc) {
                *o = round_blend(a); // a mean of bytes, so within a byte
            }
        }
        out
    }

    /// Crops the `size × size` square whose top-left pixel is (`x0`, `y0`) (may extend past
    /// the border: those pixels are black) and upscales it bilinearly to `n × n`: the
    /// paper's local view. Each output pixel is (1 − t_y) h₀ + t_y h₁, h = (1 − t_x) a + t_x b
    /// the horizontal blend of a source row, in f64; the taps are computed once per column
    /// and row, and a source row's blends once for the output rows that read it (the same
    /// operations in the same order as blending each pixel's four samples: the same bytes).
    pub fn crop_upscale(&self, x0: i64, y0: i64, size: usize, n: usize) -> RgbImage {
        let mut out = RgbImage::new(n, n);
        let scale = size as f64 / n as f64;
        // Pixel centres: output centre o maps to input coordinate (o + 0.5) · scale − 0.5.
        let taps = |origin: i64| -> Vec<(i64, f64)> {
            (0..n)
                .map(|o| {
                    let f = (o as f64 + 0.5) * scale - 0.5;
                    (origin + f.floor() as i64, f - f.floor())
                })
                .collect()
        };
        let (cols, rows) = (taps(x0), taps(y0));
        let (w, h) = (self.width as i64, self.height as i64);
        // The source columns the taps read, lo..hi (the taps are in order, each reads x and
        // x + 1), and a source row's values there as f64, 0 outside the image.
        let lo = cols.first().map_or(0, |c| c.0);
        let hi = cols.last().map_or(0, |c| c.0 + 2);
        let mut samples = vec![0f64; 3 * (hi - lo) as usize];
        // The horizontal blends of source row `y` (black outside the image), 3n values.
        let mut blend = |y: i64, line: &mut [f64]| {
            samples.fill(0.0);
            if (0..h).contains(&y) {
                let (a, b) = (lo.clamp(0, w), hi.clamp(0, w));
                let row = &self.data[3 * (y * w + a) as usize..3 * (y * w + b) as usize];
                let at = 3 * (a - lo) as usize;
                for (s, &v) in samples[at..at + row.len()].iter_mut().zip(row) {
                    *s = v as f64;
                }
            }
            for (px, &(x, tx)) in line.chunks_exact_mut(3).zip(&cols) {
                let k = 3 * (x - lo) as usize;
                let (a, b) = (&samples[k..k + 3], &samples[k + 3..k + 6]);
                for c in 0..3 {
                    px[c] = (1.0 - tx) * a[c] + tx * b[c];
                }
            }
        };
        let (mut upper, mut lower) = (vec![0f64; 3 * n], vec![0f64; 3 * n]);
        let mut held = None;
        for (oy, &(y, ty)) in rows.iter().enumerate() {
            if held != Some(y) {
                if held == Some(y - 1) {
                    std::mem::swap(&mut upper, &mut lower);
                } else {
                    blend(y, &mut upper);
                }
                blend(y + 1, &mut lower);
                held = Some(y);
            }
            let row = &mut out.data[3 * oy * n..3 * (oy + 1) * n];
            for ((o, a), b) in row.iter_mut().zip(&upper).zip(&lower) {
                *o = round_blend((1.0 - ty) * a + ty * b);
            }
        }
        out
    }

    /// Mean absolute difference per channel value (0..255) between two images of one size.
    pub fn mean_abs_diff(&self, other: &RgbImage) -> f64 {
        assert_eq!((self.width, self.height), (other.width, other.height));
        let s: u64 = self
            .data
            .iter()
            .zip(&other.data)
            .map(|(a, b)| (*a as i32 - *b as i32).unsigned_abs() as u64)
            .sum();
        s as f64 / self.data.len() as f64
    }
}

/// `v.round() as u8` (half away from zero) for a blend v of bytes, 0 ≤ v ≤ 255 up to
/// rounding, without the call into libm that x86-64's baseline instruction set needs: v's
/// truncation t is 0..=255, the remainder v − t ≥ 0 is exact, and rounding adds 1 when it is
/// ≥ 0.5, which v < 255.5 keeps within a byte. With the unchecked conversion (one
/// `cvttpd2dq` for two values) a row of blends vectorises, where a general rounding and the
/// saturating cast are scalar and branch per value.
#[inline(always)]
fn round_blend(v: f64) -> u8 {
    debug_assert!((0.0..255.5).contains(&v), "a blend of bytes: {v}");
    // SAFETY: v is finite and within i32's range (above).
    let t = unsafe { v.to_int_unchecked::<i32>() };
    (t + (v - t as f64 >= 0.5) as i32) as u8
}

/// The input pixels each of `n_out` outputs covers when `n_in` pixels are resized to them,
/// with the fraction of the output each covers.
fn area_taps(n_out: usize, n_in: usize) -> Vec<Vec<(usize, f64)>> {
    let scale = n_in as f64 / n_out as f64;
    (0..n_out)
        .map(|o| {
            let (a, b) = (o as f64 * scale, (o as f64 + 1.0) * scale);
            let mut v = Vec::new();
            let mut i = a.floor() as usize;
            while (i as f64) < b && i < n_in {
                let lo = a.max(i as f64);
                let hi = b.min(i as f64 + 1.0);
                if hi > lo {
                    v.push((i, (hi - lo) / scale));
                }
                i += 1;
            }
            v
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn masking_outside_the_raw_frame_clears_exactly_the_pixels_whose_centres_fall_outside() {
        let (w, h, raw) = (40, 30, [100, 80]);
        for (origin, scale) in [
            ([10.0, 10.0], 1.0),
            ([-7.3, 2.0], 0.8),
            ([85.5, -12.25], 0.5),
            ([-300.0, 0.0], 1.0),
            ([20.0, 70.0], 1.3),
        ] {
            let mut img = RgbImage {
                width: w,
                height: h,
                data: (0..w * h * 3).map(|i| (i % 251) as u8 + 1).collect(),
            };
            let before = img.data.clone();
            img.mask_outside_frame(origin, scale, raw[0], raw[1]);
            for y in 0..h {
                for x in 0..w {
                    let (u, v) = (
                        origin[0] + (x as f64 + 0.5) * scale,
                        origin[1] + (y as f64 + 0.5) * scale,
                    );
                    let inside =
                        (0.0..raw[0] as f64).contains(&u) && (0.0..raw[1] as f64).contains(&v);
                    let i = 3 * (y * w + x);
                    let want = if inside {
                        &before[i..i + 3]
                    } else {
                        &[0, 0, 0][..]
                    };
                    assert_eq!(&img.data[i..i + 3], want, "{origin:?} x {x} y {y}");
                }
            }
        }
    }

    /// A `w` × `h` image whose byte `i` is `byte(i)`.
    fn patterned(w: usize, h: usize, byte: impl Fn(usize) -> u8) -> RgbImage {
        RgbImage {
            width: w,
            height: h,
            data: (0..w * h * 3).map(byte).collect(),
        }
    }

    #[test]
    fn a_region_of_a_downsampling_is_the_whole_ones_there_and_black_outside() {
        let (w, h) = (24, 18);
        let img = patterned(w, h, |i| (i * 7919 % 251 + 3) as u8);
        for f in [1, 2, 3] {
            let whole = img.downsample_box(f);
            for region in [[1, 2, 5, 4], [0, 0, 99, 99], [3, 1, 3, 5]] {
                let part = img.downsample_box_in(f, region);
                assert_eq!((part.width, part.height), (w / f, h / f));
                let [x0, y0, x1, y1] = region;
                for (i, (&p, &a)) in part.data.iter().zip(&whole.data).enumerate() {
                    let (x, y) = (i / 3 % (w / f), i / 3 / (w / f));
                    let inside = (x0..x1).contains(&x) && (y0..y1).contains(&y);
                    assert_eq!(p, if inside { a } else { 0 }, "f {f} {region:?} byte {i}");
                }
            }
        }
    }

    #[test]
    fn box_downsampling_is_the_rounded_mean_of_each_block() {
        let (w, h) = (18, 12);
        let img = patterned(w, h, |i| (i * 7919 % 256) as u8);
        for f in [1, 2, 3] {
            let out = img.downsample_box(f);
            assert_eq!((out.width, out.height), (w / f, h / f));
            for (y, x, c) in (0..h / f)
                .flat_map(|y| (0..w / f).flat_map(move |x| (0..3).map(move |c| (y, x, c))))
            {
                let sum: u32 = (0..f * f)
                    .map(|k| img.data[3 * ((y * f + k / f) * w + x * f + k % f) + c] as u32)
                    .sum();
                let n = (f * f) as u32;
                assert_eq!(
                    out.data[3 * (y * (w / f) + x) + c] as u32,
                    (sum + n / 2) / n,
                    "f {f} at {x},{y},{c}"
                );
            }
        }
    }
    /// A deterministic image of `w × h` with every byte value.
    fn noise_image(w: usize, h: usize, seed: u32) -> RgbImage {
        let mut x = seed | 1;
        let data = (0..3 * w * h)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 17;
                x ^= x << 5;
                (x >> 24) as u8
            })
            .collect();
        RgbImage {
            width: w,
            height: h,
            data,
        }
    }

    #[test]
    fn the_crop_upscale_is_each_pixels_bilinear_blend_of_its_four_samples() {
        // Each output pixel blended from its own four samples (black outside), as the
        // definition reads: the row-by-row form must give the same bytes.
        let direct = |img: &RgbImage, x0: i64, y0: i64, size: usize, n: usize| {
            let scale = size as f64 / n as f64;
            let sample = |x: i64, y: i64, c: usize| {
                if x < 0 || y < 0 || x >= img.width as i64 || y >= img.height as i64 {
                    0.0
                } else {
                    img.data[3 * (y as usize * img.width + x as usize) + c] as f64
                }
            };
            let mut out = RgbImage::new(n, n);
            for oy in 0..n {
                let fy = (oy as f64 + 0.5) * scale - 0.5;
                let (y, ty) = (y0 + fy.floor() as i64, fy - fy.floor());
                for ox in 0..n {
                    let fx = (ox as f64 + 0.5) * scale - 0.5;
                    let (x, tx) = (x0 + fx.floor() as i64, fx - fx.floor());
                    for c in 0..3 {
                        let v = (1.0 - ty)
                            * ((1.0 - tx) * sample(x, y, c) + tx * sample(x + 1, y, c))
                            + ty * ((1.0 - tx) * sample(x, y + 1, c)
                                + tx * sample(x + 1, y + 1, c));
                        out.data[3 * (oy * n + ox) + c] = v.round().clamp(0.0, 255.0) as u8;
                    }
                }
            }
            out
        };
        let img = noise_image(97, 61, 7);
        for (x0, y0, size, n) in [
            (10, 5, 40, 50),
            (-7, -3, 30, 64),
            (80, 50, 30, 37),
            (0, 0, 61, 61),
            (20, 10, 40, 23),
            (-50, 70, 20, 16),
            (-20, -40, 130, 160),
        ] {
            assert_eq!(
                img.crop_upscale(x0, y0, size, n),
                direct(&img, x0, y0, size, n),
                "crop at ({x0}, {y0}), {size} -> {n}"
            );
        }
    }
    #[test]
    fn the_area_resize_is_the_two_pass_mean_and_a_rectangle_resizes_as_its_crop() {
        // The two passes as first written: every output's taps, the horizontal means kept in
        // f32, then the vertical means in f64.
        let two_pass = |img: &RgbImage, w: usize, h: usize| {
            let (wx, wy) = (area_taps(w, img.width), area_taps(h, img.height));
            let mut tmp = vec![0f32; w * img.height * 3];
            for y in 0..img.height {
                for (x, ws) in wx.iter().enumerate() {
                    for c in 0..3 {
                        let mut acc = 0f64;
                        for &(i, wgt) in ws {
                            acc += wgt * img.data[3 * (y * img.width + i) + c] as f64;
                        }
                        tmp[3 * (y * w + x) + c] = acc as f32;
                    }
                }
            }
            let mut out = RgbImage::new(w, h);
            for (y, ws) in wy.iter().enumerate() {
                for x in 0..w {
                    for c in 0..3 {
                        let mut acc = 0f64;
                        for &(i, wgt) in ws {
                            acc += wgt * tmp[3 * (i * w + x) + c] as f64;
                        }
                        out.data[3 * (y * w + x) + c] = acc.round().clamp(0.0, 255.0) as u8;
                    }
                }
            }
            out
        };
        let img = noise_image(131, 77, 3);
        for (w, h) in [(20, 12), (64, 64), (131, 77), (200, 90), (7, 3)] {
            assert_eq!(img.resize_area(w, h), two_pass(&img, w, h), "{w} x {h}");
        }
        for rect in [[10, 5, 60, 40], [0, 0, 131, 77], [70, 30, 61, 47]] {
            let [x, y, rw, rh] = rect;
            assert_eq!(
                img.resize_area_of(rect, 32, 20),
                img.crop(x, y, rw, rh).resize_area(32, 20),
                "{rect:?}"
            );
        }
        // A flat image stays flat; each output is the mean of what it covers.
        let flat = RgbImage {
            width: 9,
            height: 6,
            data: [200, 100, 50].repeat(54),
        };
        assert!(flat
            .resize_area(4, 4)
            .data
            .chunks(3)
            .all(|p| p == [200, 100, 50]));
    }
    #[test]
    fn a_blend_rounds_to_its_byte_as_libm_rounds_it() {
        // Every byte, its halves and the f64 values either side of them, and random blends.
        let mut values = vec![0.0, 0.49999999999999994, 255.0, 255.49999999999997];
        for k in 0..=255 {
            let k = k as f64;
            for v in [k, k + 0.5, k + 0.25, k + 0.75] {
                values.extend([v, f64::from_bits(v.to_bits() + 1)]);
                if v > 0.0 {
                    values.push(f64::from_bits(v.to_bits() - 1));
                }
            }
        }
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..100_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            values.push((x >> 11) as f64 / (1u64 << 53) as f64 * 255.5);
        }
        for v in values.into_iter().filter(|v| *v < 255.5) {
            assert_eq!(round_blend(v), v.round() as u8, "round_blend({v:e})");
        }
    }
}
