//! One row's span of a triangle: the per-pixel coverage and depth test, and the depth, id and
//! colour writes where the triangle is nearest ([`draw_span`], called by the rasteriser).
//!
//! A pixel's barycentrics are its left neighbour's plus the row step, added in f32, so the
//! span is one chain of additions; everything else a pixel does is independent of the others.
//! On x86-64 four pixels go through SSE2 (part of the architecture's baseline) at a time: the
//! lanes hold pixels k..k+4, and adding the step four times, one addition after another,
//! gives pixels k+4..k+8: each lane's value is its pixel's left neighbour's plus the step,
//! as in the pixel-by-pixel loop. The coverage tests, 1/z, the depth test and the writes are
//! the same f32 operations in the same order, so every byte is the one [`draw_pixels`] writes
//! (the unit tests below compare the two on random spans).
//!
//! Over a pre-drawn layer (`below` > 0: pixels whose id is in 1..`below` hold the scene's
//! static objects, drawn before; [`super::Framebuffer::draw_over`]) a pixel is also taken on a
//! tie with the layer's 1/z. The layer's objects come after the arm in the renderer's order,
//! and there a tie keeps what was drawn first, the arm: so the arm drawn over the layer writes
//! the bytes the whole scene drawn in order does.

use nalgebra::Vector3;

/// What a triangle writes where it is nearest: its vertices' 1/z and shades (RGB, 0–255), its
/// id, and the one colour of a triangle whose three shades are equal.
pub(super) struct Paint {
    pub w: [f32; 3],
    pub sh: [Vector3<f32>; 3],
    pub flat: Option<[u8; 3]>,
    pub id: u16,
}

impl Paint {
    /// The paint of vertices with 1/z `w` and shades `sh`.
    pub fn new(w: [f32; 3], sh: [Vector3<f32>; 3], id: u16) -> Self {
        let flat = (sh[0] == sh[1] && sh[1] == sh[2])
            .then(|| [sh[0].x, sh[0].y, sh[0].z].map(|x| x.clamp(0.0, 255.0) as u8));
        Paint { w, sh, flat, id }
    }

    /// The Gouraud colour at barycentrics `b`.
    #[inline(always)]
    fn shade(&self, b: [f32; 3], rgb: &mut [u8]) {
        let sh = &self.sh;
        let c = sh[0] * b[0] + sh[1] * b[1] + sh[2] * b[2];
        rgb[0] = c.x.clamp(0.0, 255.0) as u8;
        rgb[1] = c.y.clamp(0.0, 255.0) as u8;
        rgb[2] = c.z.clamp(0.0, 255.0) as u8;
    }
}

/// A row's pixels of a span: 1/z depth, ids, and colour (RGB8, 3 bytes a pixel).
pub(super) struct Row<'a> {
    pub depth: &'a mut [f32],
    pub ids: &'a mut [u16],
    pub color: &'a mut [u8],
}

/// Draws a span whose first pixel has the running barycentrics `b`: a covered pixel (every
/// b_i ≥ 0) whose 1/z = Σ b_i w_i is more than the depth buffer's (or equal to it, where the
/// pixel's id is in 1..`below`: a pre-drawn layer's; `below` = 0: no layer) takes the
/// triangle's 1/z, id and colour; each next pixel's barycentrics are the previous one's plus
/// `db`.
#[inline]
pub(super) fn draw_span(b: [f32; 3], db: [f32; 3], paint: &Paint, row: Row, below: u16) {
    if below == 0 {
        span_as::<false>(b, db, paint, row, 0)
    } else {
        span_as::<true>(b, db, paint, row, below)
    }
}

#[inline(always)]
fn span_as<const OVER: bool>(b: [f32; 3], db: [f32; 3], paint: &Paint, mut row: Row, below: u16) {
    #[cfg(target_arch = "x86_64")]
    let (b, done) = sse2::draw_quads::<OVER>(b, db, paint, &mut row, below);
    #[cfg(not(target_arch = "x86_64"))]
    let done = 0;
    let rest = Row {
        depth: &mut row.depth[done..],
        ids: &mut row.ids[done..],
        color: &mut row.color[3 * done..],
    };
    pixels_as::<OVER>(b, db, paint, rest, below);
}

/// [`draw_span`] one pixel after another (what the quads are tested against).
#[cfg(test)]
pub(super) fn draw_pixels(b: [f32; 3], db: [f32; 3], paint: &Paint, row: Row, below: u16) {
    if below == 0 {
        pixels_as::<false>(b, db, paint, row, 0)
    } else {
        pixels_as::<true>(b, db, paint, row, below)
    }
}

#[inline(always)]
fn pixels_as<const OVER: bool>(mut b: [f32; 3], db: [f32; 3], paint: &Paint, row: Row, below: u16) {
    let w = paint.w;
    for ((d, pid), rgb) in row
        .depth
        .iter_mut()
        .zip(row.ids.iter_mut())
        .zip(row.color.chunks_exact_mut(3))
    {
        if b[0] >= 0.0 && b[1] >= 0.0 && b[2] >= 0.0 {
            let inv_z = b[0] * w[0] + b[1] * w[1] + b[2] * w[2];
            if inv_z > *d || (OVER && inv_z >= *d && *pid != 0 && *pid < below) {
                *d = inv_z;
                *pid = paint.id;
                match paint.flat {
                    Some(flat) => rgb.copy_from_slice(&flat),
                    None => paint.shade(b, rgb),
                }
            }
        }
        b[0] += db[0];
        b[1] += db[1];
        b[2] += db[2];
    }
}

#[cfg(target_arch = "x86_64")]
mod sse2 {
    use super::{Paint, Row};
    use std::arch::x86_64::*;

    /// The colour bytes of the pixels whose bits are set in a 4-bit mask: bytes 3j..3j+3 for
    /// pixel j.
    const BYTE_MASKS: [[u8; 16]; 16] = {
        let mut t = [[0u8; 16]; 16];
        let mut bits = 0;
        while bits < 16 {
            let mut j = 0;
            while j < 4 {
                if bits & (1 << j) != 0 {
                    t[bits][3 * j] = 0xff;
                    t[bits][3 * j + 1] = 0xff;
                    t[bits][3 * j + 2] = 0xff;
                }
                j += 1;
            }
            bits += 1;
        }
        t
    };

    /// Draws the span's first 4·⌊n/4⌋ pixels, four at a time, when it has at least 8 (a
    /// shorter one is left whole to [`super::draw_pixels`]); returns the running barycentrics
    /// of the first pixel not drawn, and how many were.
    pub(super) fn draw_quads<const OVER: bool>(
        b: [f32; 3],
        db: [f32; 3],
        paint: &Paint,
        row: &mut Row,
        below: u16,
    ) -> ([f32; 3], usize) {
        let n = row.depth.len();
        assert!(row.ids.len() == n && row.color.len() == 3 * n);
        if n < 8 {
            return (b, 0);
        }
        // Pixels 0..4's barycentrics, by the chain of additions.
        let mut lanes = [[0.0f32; 4]; 3];
        let mut c = b;
        for j in 0..4 {
            for ((lane, c), d) in lanes.iter_mut().zip(&mut c).zip(db) {
                lane[j] = *c;
                *c += d;
            }
        }
        let quads = n / 4;
        // SAFETY: SSE2 is in x86-64's baseline; every load and store below is of pixels
        // 4q..4q+4 with q < n / 4, inside the row's slices (asserted equal in length above),
        // through unaligned accesses.
        unsafe {
            let mut x = lanes.map(|l| _mm_loadu_ps(l.as_ptr()));
            let step = db.map(|d| _mm_set1_ps(d));
            let w = paint.w.map(|v| _mm_set1_ps(v));
            let zero = _mm_setzero_ps();
            let id = _mm_set1_epi16(paint.id as i16);
            let (below, zero_i) = (_mm_set1_epi32(below as i32), _mm_setzero_si128());
            let flat = paint.flat.map(|[r, g, b]| {
                _mm_loadu_si128(
                    [r, g, b, r, g, b, r, g, b, r, g, b, 0, 0, 0, 0]
                        .as_ptr()
                        .cast(),
                )
            });
            let depth = row.depth.as_mut_ptr();
            let ids = row.ids.as_mut_ptr();
            let color = row.color.as_mut_ptr();
            for q in 0..quads {
                let k = 4 * q;
                let inside = _mm_and_ps(
                    _mm_and_ps(_mm_cmpge_ps(x[0], zero), _mm_cmpge_ps(x[1], zero)),
                    _mm_cmpge_ps(x[2], zero),
                );
                let inv_z = _mm_add_ps(
                    _mm_add_ps(_mm_mul_ps(x[0], w[0]), _mm_mul_ps(x[1], w[1])),
                    _mm_mul_ps(x[2], w[2]),
                );
                let d = _mm_loadu_ps(depth.add(k));
                let p = ids.add(k).cast::<__m128i>();
                let old = _mm_loadl_epi64(p);
                let mut wins = _mm_cmpgt_ps(inv_z, d);
                if OVER {
                    // Ties too where the pixel holds the layer (an id in 1..below).
                    let id32 = _mm_unpacklo_epi16(old, zero_i);
                    let layer =
                        _mm_and_si128(_mm_cmpgt_epi32(id32, zero_i), _mm_cmplt_epi32(id32, below));
                    let tie = _mm_and_ps(_mm_cmpge_ps(inv_z, d), _mm_castsi128_ps(layer));
                    wins = _mm_or_ps(wins, tie);
                }
                let hit = _mm_and_ps(inside, wins);
                let bits = _mm_movemask_ps(hit);
                // A flat triangle's quads are written whatever the test gave (a quad that
                // failed it writes back what was there): a branch on it was mispredicted at
                // every edge of an occluder.
                if flat.is_some() || bits != 0 {
                    let nearer = _mm_or_ps(_mm_and_ps(hit, inv_z), _mm_andnot_ps(hit, d));
                    _mm_storeu_ps(depth.add(k), nearer);
                    let h16 = _mm_packs_epi32(_mm_castps_si128(hit), _mm_castps_si128(hit));
                    let new = _mm_or_si128(_mm_and_si128(h16, id), _mm_andnot_si128(h16, old));
                    _mm_storel_epi64(p, new);
                    let rgb = color.add(3 * k);
                    match flat {
                        Some(f) => blend_rgb12(rgb, f, bits as usize),
                        None => shade_lanes(rgb, &x, bits, paint),
                    }
                }
                for (x, s) in x.iter_mut().zip(&step) {
                    *x = _mm_add_ps(_mm_add_ps(_mm_add_ps(_mm_add_ps(*x, *s), *s), *s), *s);
                }
            }
            let next = x.map(|v| _mm_cvtss_f32(v));
            (next, 4 * quads)
        }
    }

    /// Writes `f`'s bytes over the 12 colour bytes at `rgb` where the mask `bits` says.
    ///
    /// # Safety
    /// `rgb..rgb + 12` must be writable.
    #[inline(always)]
    unsafe fn blend_rgb12(rgb: *mut u8, f: __m128i, bits: usize) {
        let m = _mm_loadu_si128(BYTE_MASKS[bits].as_ptr().cast());
        let lo = _mm_loadl_epi64(rgb.cast());
        let hi = _mm_cvtsi32_si128(rgb.add(8).cast::<i32>().read_unaligned());
        let old = _mm_unpacklo_epi64(lo, hi);
        let new = _mm_or_si128(_mm_and_si128(m, f), _mm_andnot_si128(m, old));
        _mm_storel_epi64(rgb.cast(), new);
        rgb.add(8)
            .cast::<i32>()
            .write_unaligned(_mm_cvtsi128_si32(_mm_srli_si128::<8>(new)));
    }

    /// The Gouraud colours of the lanes whose bits are set, pixel by pixel.
    ///
    /// # Safety
    /// `rgb..rgb + 12` must be writable.
    #[inline(always)]
    unsafe fn shade_lanes(rgb: *mut u8, x: &[__m128; 3], bits: i32, paint: &Paint) {
        let mut b = [[0.0f32; 4]; 3];
        for (b, x) in b.iter_mut().zip(x) {
            _mm_storeu_ps(b.as_mut_ptr(), *x);
        }
        for (j, ((&x0, &x1), &x2)) in b[0].iter().zip(&b[1]).zip(&b[2]).enumerate() {
            if bits & (1 << j) != 0 {
                let px = std::slice::from_raw_parts_mut(rgb.add(3 * j), 3);
                paint.shade([x0, x1, x2], px);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[derive(Clone)]
    struct Buffers {
        depth: Vec<f32>,
        ids: Vec<u16>,
        color: Vec<u8>,
    }

    impl Buffers {
        fn random(n: usize, rng: &mut impl Rng) -> Self {
            Buffers {
                // Some pixels empty (0), some nearer than any triangle, some farther.
                depth: (0..n)
                    .map(|_| match rng.random_range(0..3) {
                        0 => 0.0,
                        1 => 100.0,
                        _ => rng.random_range(0.2..5.0),
                    })
                    .collect(),
                // Ids on both sides of the layer's bound of 100 (the robot's first id).
                ids: (0..n).map(|_| rng.random_range(0..200)).collect(),
                color: (0..3 * n).map(|_| rng.random()).collect(),
            }
        }

        fn row(&mut self) -> Row<'_> {
            Row {
                depth: &mut self.depth,
                ids: &mut self.ids,
                color: &mut self.color,
            }
        }
    }

    /// Random spans that enter and leave the triangle (some barycentrics cross zero along the
    /// row), over pixels empty, nearer, farther and tied, along an edge, flat and Gouraud, of
    /// every length from 0 to 40, alone and over a layer (every third case: ids under 100 are
    /// the layer's): the quads and the pixel loop write the same bytes (1/z compared by bits).
    #[test]
    fn draw_span_writes_the_bytes_of_the_pixel_loop() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (mut hits, mut layer_ties) = (0, 0);
        for case in 0..6000 {
            let below = if case % 3 == 0 { 100 } else { 0 };
            let n = case % 41;
            let mut b: [f32; 3] = std::array::from_fn(|_| rng.random_range(-0.3..1.0));
            let mut db: [f32; 3] = std::array::from_fn(|_| rng.random_range(-0.05..0.05));
            if case % 8 == 1 {
                // A span along an edge: a barycentric exactly 0 all the way.
                let i = rng.random_range(0..3);
                (b[i], db[i]) = (0.0, 0.0);
            }
            let w: [f32; 3] = std::array::from_fn(|_| rng.random_range(0.3..3.0));
            let mut sh: [Vector3<f32>; 3] =
                std::array::from_fn(|_| Vector3::from_fn(|_, _| rng.random_range(-20.0..280.0)));
            if case % 2 == 0 {
                sh = [sh[0]; 3];
            }
            let paint = Paint::new(w, sh, rng.random());
            let mut a = Buffers::random(n, &mut rng);
            // Some pixels already hold the triangle's own 1/z there: a tie, not nearer.
            let mut c = b;
            for d in a.depth.iter_mut() {
                if rng.random_range(0..5) == 0 {
                    *d = c[0] * w[0] + c[1] * w[1] + c[2] * w[2];
                }
                (0..3).for_each(|i| c[i] += db[i]);
            }
            let mut r = a.clone();
            let before = r.ids.clone();
            let before_depth = r.depth.clone();
            draw_span(b, db, &paint, a.row(), below);
            draw_pixels(b, db, &paint, r.row(), below);
            let bits = |d: &[f32]| d.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a.depth), bits(&r.depth), "depth, case {case}");
            assert_eq!(a.ids, r.ids, "ids, case {case}");
            assert_eq!(a.color, r.color, "colour, case {case}");
            hits += r.ids.iter().zip(&before).filter(|(x, y)| x != y).count();
            // Layer pixels taken on a tie (1/z unchanged, id now the triangle's).
            layer_ties += (0..n)
                .filter(|&i| below > 0 && before[i] < below && before[i] != paint.id)
                .filter(|&i| r.ids[i] == paint.id && r.depth[i] == before_depth[i])
                .count();
        }
        // The spans did draw (the test would pass vacuously if nothing were ever nearer), and
        // over a layer some ties went to the triangle.
        assert!(hits > 10_000, "{hits} pixels drawn");
        assert!(layer_ties > 100, "{layer_ties} layer pixels taken on a tie");
    }
}
