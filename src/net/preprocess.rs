//! The network's input preprocessing: one bilinear warp (a square crop of the view, rotated
//! and resized to the network's N × N, then a colour map). Inference takes the centre crop
//! ([`center_view`]); training's augmentation (`train::augment`, section IV-B) draws random
//! crops, rotations and colour jitter through the same [`warp`].

/// The evaluation-time counterpart of [`crate::train::augment`]'s random crop: the *centre* crop of
/// `crop_fraction` of the side, resized back to N, no rotation or colour change (as
/// torchvision's random-crop training is paired with a centre crop at test time). Without
/// it a network trained on crops sees every test image zoomed out by 1 / crop_fraction.
pub fn center_view(src: &[u8], n: usize, crop_fraction: f64, out: &mut [u8]) {
    let nf = n as f64;
    let c = (nf * crop_fraction).clamp(1.0, nf);
    let o = 0.5 * (nf - c);
    warp(src, n, [o, o, c], 0.0, &Colour::NEUTRAL, out);
}

/// [`center_view`] as a table of bilinear taps, built once for a network's N and crop: with
/// no rotation the warp's source column depends on the output column only and its row on the
/// output row only, so each output pixel is four table look-ups and the same arithmetic as
/// [`warp`] (the same f32 operations in the same order: the bytes are identical). ≈ 10×
/// faster than [`center_view`], which recomputes the coordinates of every pixel; the servo
/// crops every frame.
#[derive(Debug, Clone)]
pub struct CenterCrop {
    n: usize,
    /// Per output column: source columns x0, x1 (clamped) and the weight of x1.
    cols: Vec<(usize, usize, f32)>,
    /// Per output row: source rows y0, y1 (clamped) and the weight of y1.
    rows: Vec<(usize, usize, f32)>,
}

impl CenterCrop {
    pub fn new(n: usize, crop_fraction: f64) -> Self {
        let nf = n as f64;
        let c = (nf * crop_fraction).clamp(1.0, nf);
        let o = 0.5 * (nf - c);
        let scale = (c / nf) as f32;
        let centre = (o + 0.5 * c) as f32;
        let half = 0.5 * n as f32;
        let last = n as i64 - 1;
        // As `warp` with a = 0: sin 0 = 0 and cos 0 = 1 leave sx = (cx + dx) − 0.5 exactly.
        let taps = (0..n)
            .map(|i| {
                let d = (i as f32 + 0.5 - half) * scale;
                let s = centre + d - 0.5;
                let si = (s + 16.0) as i64 - 16;
                let t = s - si as f32;
                (
                    si.clamp(0, last) as usize,
                    (si + 1).clamp(0, last) as usize,
                    t,
                )
            })
            .collect::<Vec<_>>();
        CenterCrop {
            n,
            cols: taps.clone(),
            rows: taps,
        }
    }

    /// The source pixels the crop reads, `[x0, y0, x1, y1)`: every tap of every output pixel
    /// (a tap of weight 0 included), so a view whose pixels agree there gives the same crop.
    pub fn source_rect(&self) -> [usize; 4] {
        let span = |taps: &[(usize, usize, f32)]| {
            let lo = taps.iter().map(|t| t.0.min(t.1)).min().unwrap_or(0);
            let hi = taps.iter().map(|t| t.0.max(t.1) + 1).max().unwrap_or(0);
            (lo, hi)
        };
        let ((x0, x1), (y0, y1)) = (span(&self.cols), span(&self.rows));
        [x0, y0, x1, y1]
    }

    /// `src` (N × N RGB8, row-major) → `out`, as `center_view(src, n, crop_fraction, out)`.
    pub fn apply(&self, src: &[u8], out: &mut [u8]) {
        let mut rows = RowBlends::new(self.n);
        for (y, row) in out.chunks_exact_mut(3 * self.n).take(self.n).enumerate() {
            self.row(src, y, &mut rows, row);
        }
    }

    /// The crop straight into the network's normalised planar input [3, N, N] (`norm`'s
    /// values of the same bytes [`Self::apply`] writes). Plane by plane: a row's vertical
    /// blends rounded to their bytes four or eight at a time, then the bytes' values looked
    /// up in `norm`'s table.
    pub fn apply_planar(&self, src: &[u8], norm: &Normaliser, out: &mut [f32]) {
        let n = self.n;
        let mut rows = RowBlends::new(n);
        let mut bytes = vec![0i32; n];
        for y in 0..n {
            let (h0, h1, ty) = self.source_rows(src, y, &mut rows);
            for (k, lut) in norm.lut.iter().enumerate() {
                let plane = k * n..(k + 1) * n;
                for ((q, a), b) in bytes.iter_mut().zip(&h0[plane.clone()]).zip(&h1[plane]) {
                    *q = byte_of((1.0 - ty) * a + ty * b);
                }
                let row = &mut out[k * n * n + y * n..k * n * n + (y + 1) * n];
                for (o, &q) in row.iter_mut().zip(&bytes) {
                    *o = lut[q as usize & 255];
                }
            }
        }
    }

    /// Output row `y` (3N bytes): each pixel `warp`'s bilinear blend of its four source
    /// pixels, rounded, computed as ((1 − t_y) h₀ + t_y h₁) with h = (1 − t_x) a + t_x b the
    /// horizontal blend of a source row: the same f32 operations in the same order as the
    /// per-pixel form, so the same bytes. The horizontal blends of the two source rows are
    /// kept in `rows` and reused by the next output row when it reads the same source rows.
    fn row(&self, src: &[u8], y: usize, rows: &mut RowBlends, out: &mut [u8]) {
        let n = self.n;
        let (h0, h1, ty) = self.source_rows(src, y, rows);
        for (i, px) in out.chunks_exact_mut(3).take(n).enumerate() {
            for (k, o) in px.iter_mut().enumerate() {
                *o = byte_of((1.0 - ty) * h0[k * n + i] + ty * h1[k * n + i]) as u8;
            }
        }
    }

    /// Output row `y`'s two source rows' horizontal blends (from `rows`, blended there if
    /// not held) and the weight t_y of the second.
    fn source_rows<'r>(
        &self,
        src: &[u8],
        y: usize,
        rows: &'r mut RowBlends,
    ) -> (&'r [f32], &'r [f32], f32) {
        let (y0, y1, ty) = self.rows[y];
        let (h0, h1) = rows.pair(y0, y1, |sy, h| self.blend_row(src, sy, h));
        (&rows.slots[h0], &rows.slots[h1], ty)
    }

    /// The horizontal blends (1 − t_x) a + t_x b of source row `sy`, 3N values in planes
    /// (N red, N green, N blue).
    fn blend_row(&self, src: &[u8], sy: usize, h: &mut [f32]) {
        let n = self.n;
        let line = &src[3 * sy * n..3 * (sy + 1) * n];
        let (red, rest) = h.split_at_mut(n);
        let (green, blue) = rest.split_at_mut(n);
        let planes = red.iter_mut().zip(green.iter_mut()).zip(blue.iter_mut());
        for (((r, g), b), &(x0, x1, tx)) in planes.zip(&self.cols) {
            let (p, q, s) = (
                &line[3 * x0..3 * x0 + 3],
                &line[3 * x1..3 * x1 + 3],
                1.0 - tx,
            );
            *r = s * p[0] as f32 + tx * q[0] as f32;
            *g = s * p[1] as f32 + tx * q[1] as f32;
            *b = s * p[2] as f32 + tx * q[2] as f32;
        }
    }
}

/// The byte `(v + 0.5) as u8` of a blend v of bytes. The blend lies in [0, 255] up to
/// rounding, so `v + 0.5` truncates to 0..=255 and the cast neither saturates nor wraps; the
/// unchecked conversion (one `cvttps2dq` for four values) is that truncation, where the
/// checked `as` is a scalar conversion and two branches a value.
#[inline(always)]
fn byte_of(v: f32) -> i32 {
    let r = v + 0.5;
    debug_assert!((0.0..256.0).contains(&r), "a blend of bytes: {v}");
    // SAFETY: r is finite and within i32's range (0 ≤ r < 256 above).
    unsafe { r.to_int_unchecked::<i32>() }
}

/// The horizontal blends of the last two source rows a crop read (two slots of 3N values).
struct RowBlends {
    slots: [Vec<f32>; 2],
    source: [usize; 2],
}

impl RowBlends {
    fn new(n: usize) -> Self {
        RowBlends {
            slots: [vec![0.0; 3 * n], vec![0.0; 3 * n]],
            source: [usize::MAX; 2],
        }
    }

    /// The slots holding source rows `y0` and `y1`; a row not held is filled by `fill` into
    /// the slot that does not hold the other.
    fn pair(&mut self, y0: usize, y1: usize, fill: impl Fn(usize, &mut [f32])) -> (usize, usize) {
        let held = |s: &[usize; 2], sy: usize| s.iter().position(|&v| v == sy);
        let i0 = held(&self.source, y0).unwrap_or_else(|| {
            let k = held(&self.source, y1).map_or(0, |j| 1 - j);
            fill(y0, &mut self.slots[k]);
            self.source[k] = y0;
            k
        });
        let i1 = held(&self.source, y1).unwrap_or_else(|| {
            let k = 1 - i0;
            fill(y1, &mut self.slots[k]);
            self.source[k] = y1;
            k
        });
        (i0, i1)
    }
}

/// The networks' input normalisation of a byte, (b / 255 − mean) / std per channel (ImageNet's
/// mean and standard deviation, as `ClfNet::prepare_images` computes it in f32), as a table.
#[derive(Debug, Clone)]
pub struct Normaliser {
    lut: [[f32; 256]; 3],
}

impl Default for Normaliser {
    fn default() -> Self {
        let mean = super::IMAGE_MEAN.map(|m| m as f32);
        let std = super::IMAGE_STD.map(|s| s as f32);
        Normaliser {
            lut: std::array::from_fn(|k| {
                std::array::from_fn(|b| (b as f32 / 255.0 - mean[k]) / std[k])
            }),
        }
    }
}

impl Normaliser {
    /// An N × N RGB8 image (HWC) → the normalised planar input [3, N, N].
    pub fn planar(&self, hwc: &[u8], out: &mut [f32]) {
        let plane = hwc.len() / 3;
        for (p, px) in hwc.chunks_exact(3).enumerate() {
            for k in 0..3 {
                out[k * plane + p] = self.lut[k][px[k] as usize];
            }
        }
    }
}

/// Colour jitter factors (1, 1, 1, 0 is neutral).
#[derive(Clone, Copy)]
pub struct Colour {
    pub bright: f32,
    pub contrast: f32,
    pub sat: f32,
    /// Hue rotation (rad).
    pub hue: f64,
}

impl Colour {
    /// No colour change.
    pub const NEUTRAL: Colour = Colour {
        bright: 1.0,
        contrast: 1.0,
        sat: 1.0,
        hue: 0.0,
    };
}

/// One bilinear warp (the square `crop` = [x0, y0, side] of the source, rotated by `a` rad,
/// resized to N) followed by the colour map.
pub fn warp(src: &[u8], n: usize, crop: [f64; 3], a: f64, colour_jitter: &Colour, out: &mut [u8]) {
    let nf = n as f64;
    let [ox, oy, c] = crop;
    let Colour {
        bright,
        contrast,
        sat,
        hue,
    } = *colour_jitter;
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
                lum += wk * v;
                out[o + k] = (v + 0.5) as u8; // round half up; v >= 0
            }
            lum_sum += lum as f64;
        }
    }
    if bright == 1.0 && contrast == 1.0 && sat == 1.0 && hue == 0.0 {
        return; // the colour map is the identity
    }
    // Pass 2: brightness, contrast about the mean grey, saturation and hue (a rotation of
    // the YIQ chroma plane) are all linear, so they compose into one affine map p ↦ M p + c,
    // applied with a single clamp at the end.
    let mean = bright * (lum_sum / (n * n) as f64) as f32;
    let to_yiq = [
        [0.299f32, 0.587, 0.114],
        [0.596, -0.274, -0.322],
        [0.211, -0.523, 0.312],
    ];
    // The exact inverse of `to_yiq` (so the neutral map is the identity).
    let inv = nalgebra::Matrix3::from_fn(|i, j| to_yiq[i][j])
        .try_inverse()
        .expect("YIQ is invertible");
    let from_yiq: [[f32; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| inv[(i, j)]));
    let chroma = [
        [1.0f32, 0.0, 0.0],
        [0.0, ch * sat, -sh * sat],
        [0.0, sh * sat, ch * sat],
    ];
    let mul = |a: &[[f32; 3]; 3], b: &[[f32; 3]; 3]| -> [[f32; 3]; 3] {
        std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
    };
    let colour = mul(&from_yiq, &mul(&chroma, &to_yiq));
    // p' = colour · (contrast · bright · p + (1 − contrast) · mean · 1)
    let m: [[f32; 3]; 3] =
        std::array::from_fn(|i| std::array::from_fn(|j| colour[i][j] * contrast * bright));
    let c: [f32; 3] = std::array::from_fn(|i| {
        (1.0 - contrast) * mean * (colour[i][0] + colour[i][1] + colour[i][2])
    });
    for p in out[..3 * n * n].chunks_exact_mut(3) {
        let q = [p[0] as f32, p[1] as f32, p[2] as f32];
        for i in 0..3 {
            let v = m[i][0] * q[0] + m[i][1] * q[1] + m[i][2] * q[2] + c[i];
            p[i] = (v.clamp(0.0, 255.0) + 0.5) as u8;
        }
    }
}
