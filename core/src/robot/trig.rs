//! sin and cos of the six joint angles at once, for forward kinematics.
//!
//! glibc's `sincos` is a function call per angle with its own range reduction for any
//! argument (≈ 15 ns each here); FK needs six, of angles within a few turns of zero. This is
//! fdlibm's method for |x| below 2²⁰·π/2 without the call or the branches: Cody–Waite
//! reduction by the nearest multiple k of π/2 (π/2 split into three parts whose products with
//! k are exact), then fdlibm's minimax polynomials `__kernel_sin` / `__kernel_cos` on
//! |r| ≤ π/4 and the quadrant k mod 4 picked with selects, so the six lanes vectorise.
//! Accuracy: within 1 ulp of the correctly rounded value on the tested range (tests/kinematics.rs
//! compares it with `f64::sin_cos`); arguments beyond the bound, infinities and NaN take
//! `f64::sin_cos`.

/// Above this |x| the three-part reduction is no longer exact: `f64::sin_cos` takes over.
const REDUCTION_LIMIT: f64 = 1.0e5;

/// (sin qᵢ, cos qᵢ) for six angles (rad).
#[inline]
pub fn sin_cos6(q: &[f64; 6]) -> ([f64; 6], [f64; 6]) {
    if !q.iter().all(|x| x.abs() <= REDUCTION_LIMIT) {
        let sc: [(f64, f64); 6] = std::array::from_fn(|i| q[i].sin_cos());
        return (sc.map(|p| p.0), sc.map(|p| p.1));
    }
    let mut s = [0.0; 6];
    let mut c = [0.0; 6];
    for i in 0..6 {
        (s[i], c[i]) = sin_cos_reduced(q[i]);
    }
    (s, c)
}

/// sin and cos of |x| ≤ [`REDUCTION_LIMIT`], branch-free.
#[inline(always)]
fn sin_cos_reduced(x: f64) -> (f64, f64) {
    // π/2 = P1 + P2 + P3: P1 and P2 hold 33 bits each, so k·P1 and k·P2 are exact for
    // |k| < 2²⁰ (fdlibm's pio2_1, pio2_2, pio2_2t).
    const P1: f64 = 1.570_796_326_734_125_6;
    const P2: f64 = 6.077_100_506_303_966e-11;
    const P3: f64 = 2.022_266_248_795_950_6e-21;
    // Adding 1.5·2⁵² rounds to the nearest integer, which the low mantissa bits then hold.
    const ROUND: f64 = 6_755_399_441_055_744.0;
    const S: [f64; 6] = [
        -1.666_666_666_666_663_2e-1,
        8.333_333_333_322_49e-3,
        -1.984_126_982_985_795e-4,
        2.755_731_370_707_007e-6,
        -2.505_076_025_340_686_3e-8,
        1.589_690_995_211_55e-10,
    ];
    const C: [f64; 6] = [
        4.166_666_666_666_66e-2,
        -1.388_888_888_887_411e-3,
        2.480_158_728_947_673e-5,
        -2.755_731_435_139_066_3e-7,
        2.087_572_321_298_175e-9,
        -1.135_964_755_778_819_5e-11,
    ];
    let kf = x * std::f64::consts::FRAC_2_PI + ROUND;
    let quadrant = kf.to_bits();
    let k = kf - ROUND;
    let r = ((x - k * P1) - k * P2) - k * P3;
    let z = r * r;
    let sin_r = r + r * z * (S[0] + z * (S[1] + z * (S[2] + z * (S[3] + z * (S[4] + z * S[5])))));
    let cos_r = 1.0 - 0.5 * z
        + z * z * (C[0] + z * (C[1] + z * (C[2] + z * (C[3] + z * (C[4] + z * C[5])))));
    // sin(r + kπ/2), cos(r + kπ/2) for k mod 4 = 0, 1, 2, 3:
    // (s, c), (c, −s), (−s, −c), (−c, s).
    let (a, b) = if quadrant & 1 == 0 {
        (sin_r, cos_r)
    } else {
        (cos_r, sin_r)
    };
    let sin_sign = ((quadrant >> 1) & 1) << 63;
    let cos_sign = (((quadrant + 1) >> 1) & 1) << 63;
    (
        f64::from_bits(a.to_bits() ^ sin_sign),
        f64::from_bits(b.to_bits() ^ cos_sign),
    )
}
