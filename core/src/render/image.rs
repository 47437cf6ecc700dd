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
        assert!(factor >= 1 && self.width % factor == 0 && self.height % factor == 0);
        if factor == 1 {
            return self.clone();
        }
        let (w, h) = (self.width / factor, self.height / factor);
        let mut out = RgbImage::new(w, h);
        if factor == 2 {
            // The common case: each pair of rows summed into one row of u16 (a loop the
            // compiler vectorises), then each pair of pixels of that row; integer sums, so the
            // same bytes as the general case.
            let stride = 3 * self.width;
            let mut sums = vec![0u16; stride];
            for (y, orow) in out.data.chunks_exact_mut(3 * w).enumerate() {
                let r0 = &self.data[2 * y * stride..(2 * y + 1) * stride];
                let r1 = &self.data[(2 * y + 1) * stride..(2 * y + 2) * stride];
                for ((s, &a), &b) in sums.iter_mut().zip(r0).zip(r1) {
                    *s = a as u16 + b as u16;
                }
                for (o, p) in orow.chunks_exact_mut(3).zip(sums.chunks_exact(6)) {
                    for c in 0..3 {
                        o[c] = ((p[c] + p[c + 3] + 2) >> 2) as u8;
                    }
                }
            }
            return out;
        }
        let norm = (factor * factor) as u32;
        for y in 0..h {
            for x in 0..w {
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
        let sx = self.width as f64 / w as f64;
        let sy = self.height as f64 / h as f64;
        let weights = |n_out: usize, scale: f64, n_in: usize| -> Vec<Vec<(usize, f64)>> {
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
        };
        let wx = weights(w, sx, self.width);
        let wy = weights(h, sy, self.height);
        // Horizontal pass into f32, then vertical.
        let mut tmp = vec![0f32; w * self.height * 3];
        for y in 0..self.height {
            for (x, ws) in wx.iter().enumerate() {
                let mut acc = [0f64; 3];
                for &(i, wgt) in ws {
                    let p = 3 * (y * self.width + i);
                    for c in 0..3 {
                        acc[c] += wgt * self.data[p + c] as f64;
                    }
                }
                let o = 3 * (y * w + x);
                for c in 0..3 {
                    tmp[o + c] = acc[c] as f32;
                }
            }
        }
        let mut out = RgbImage::new(w, h);
        for (y, ws) in wy.iter().enumerate() {
            for x in 0..w {
                let mut acc = [0f64; 3];
                for &(i, wgt) in ws {
                    let p = 3 * (i * w + x);
                    for c in 0..3 {
                        acc[c] += wgt * tmp[p + c] as f64;
                    }
                }
                let o = 3 * (y * w + x);
                for c in 0..3 {
                    out.data[o + c] = acc[c].round().clamp(0.0, 255.0) as u8;
                }
            }
        }
        out
    }

    /// Crops the `size × size` square whose top-left pixel is (`x0`, `y0`) (may extend past
    /// the border: those pixels are black) and upscales it bilinearly to `n × n`: the
    /// paper's local view.
    pub fn crop_upscale(&self, x0: i64, y0: i64, size: usize, n: usize) -> RgbImage {
        let mut out = RgbImage::new(n, n);
        let scale = size as f64 / n as f64;
        let sample = |x: i64, y: i64, c: usize| -> f64 {
            if x < 0 || y < 0 || x >= self.width as i64 || y >= self.height as i64 {
                0.0
            } else {
                self.data[3 * (y as usize * self.width + x as usize) + c] as f64
            }
        };
        for oy in 0..n {
            // Pixel centres: output centre maps to input coordinate (o + 0.5) · scale − 0.5.
            let fy = (oy as f64 + 0.5) * scale - 0.5;
            let (y, ty) = (fy.floor(), fy - fy.floor());
            for ox in 0..n {
                let fx = (ox as f64 + 0.5) * scale - 0.5;
                let (x, tx) = (fx.floor(), fx - fx.floor());
                let (xi, yi) = (x0 + x as i64, y0 + y as i64);
                for c in 0..3 {
                    let v = (1.0 - ty)
                        * ((1.0 - tx) * sample(xi, yi, c) + tx * sample(xi + 1, yi, c))
                        + ty * ((1.0 - tx) * sample(xi, yi + 1, c)
                            + tx * sample(xi + 1, yi + 1, c));
                    out.data[3 * (oy * n + ox) + c] = v.round().clamp(0.0, 255.0) as u8;
                }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_downsampling_is_the_rounded_mean_of_each_block() {
        let (w, h) = (18, 12);
        let data = (0..w * h * 3).map(|i| (i * 7919 % 256) as u8).collect();
        let img = RgbImage {
            width: w,
            height: h,
            data,
        };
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
}
