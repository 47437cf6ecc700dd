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
    let neutral = Colour {
        bright: 1.0,
        contrast: 1.0,
        sat: 1.0,
        hue: 0.0,
    };
    warp(src, n, [o, o, c], 0.0, &neutral, out);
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
