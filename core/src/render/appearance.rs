//! Lighting and appearance: the `day` and `night` presets of the paper's experiments and a
//! seeded randomisation for training (light, colours, sensor/texture noise, camera jitter).

use nalgebra::{Rotation3, Translation3, Vector3};
use rand::Rng;
use rand_distr::{Distribution, Normal};

use super::raster::Light;
use super::sensor::{Lens, Sensor};
use super::surface::Surface;
use crate::scene::Lighting;
use crate::se3::Pose;

/// Everything about how a scene looks, apart from its geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Appearance {
    pub light: Light,
    pub background: [u8; 3],
    pub floor: [f32; 3],
    pub table: [f32; 3],
    pub cube: [f32; 3],
    /// Per-channel multiplier on the URDF's link colours.
    pub robot_tint: [f32; 3],
    /// Amplitude of the per-pixel noise, in 0..255 units (0 = none).
    pub noise_amplitude: f32,
    pub noise_seed: u64,
    /// Camera pose error (in the camera frame) applied when rendering; identity = nominal.
    pub camera_jitter: Pose,
    /// The true lens against the calibrated pinhole (identity: the calibration is exact).
    pub lens: Lens,
    /// The sensor's gains and compression (identity: none).
    pub sensor: Sensor,
    /// Shadows, textures and highlights (default: none, the paper's matte, shadowless scene).
    pub surface: Surface,
}

/// The default cube colour (a saturated red, linear RGB).
pub const CUBE_COLOUR: [f32; 3] = [0.85, 0.12, 0.10];

impl Appearance {
    /// The fixed look of a lighting preset.
    pub fn preset(lighting: Lighting) -> Self {
        match lighting {
            Lighting::Day => Appearance {
                light: Light {
                    towards_light: Vector3::new(0.35, 0.3, 1.0).normalize(),
                    diffuse: 0.55,
                    ambient: 0.5,
                    tint: [1.0, 0.98, 0.95],
                },
                background: [196, 202, 210],
                floor: [0.46, 0.46, 0.48],
                table: [0.66, 0.56, 0.43],
                cube: CUBE_COLOUR,
                robot_tint: [1.0; 3],
                noise_amplitude: 2.0,
                noise_seed: 0,
                camera_jitter: Pose::identity(),
                lens: Lens::default(),
                sensor: Sensor::default(),
                surface: Surface::default(),
            },
            Lighting::Night => Appearance {
                light: Light {
                    towards_light: Vector3::new(-0.15, 0.1, 1.0).normalize(),
                    diffuse: 0.5,
                    ambient: 0.2,
                    tint: [1.0, 0.86, 0.66],
                },
                background: [38, 40, 52],
                floor: [0.40, 0.40, 0.43],
                table: [0.62, 0.52, 0.40],
                cube: CUBE_COLOUR,
                robot_tint: [1.0; 3],
                noise_amplitude: 5.0,
                noise_seed: 0,
                camera_jitter: Pose::identity(),
                lens: Lens::default(),
                sensor: Sensor::default(),
                surface: Surface::default(),
            },
        }
    }

    /// The preset with only the noise seed set (deterministic evaluation renders).
    pub fn preset_seeded(lighting: Lighting, seed: u64) -> Self {
        Appearance {
            noise_seed: seed,
            ..Self::preset(lighting)
        }
    }

    /// A randomised look around a preset, for training: light direction within ±20° and
    /// intensities ×[0.8, 1.2]; floor, table and cube colours ±8 % per channel; link tint
    /// ±5 %; noise amplitude ×[0.5, 2]; camera jitter N(0, 3 mm) per axis and N(0, 0.3°)
    /// per axis of rotation.
    pub fn randomized(lighting: Lighting, rng: &mut impl Rng) -> Self {
        let mut a = Self::preset(lighting);
        let tilt = Rotation3::from_euler_angles(
            rng.random_range(-0.35..0.35f32),
            rng.random_range(-0.35..0.35f32),
            rng.random_range(-0.35..0.35f32),
        );
        a.light.towards_light = (tilt * a.light.towards_light).normalize();
        a.light.diffuse *= rng.random_range(0.8..1.2);
        a.light.ambient *= rng.random_range(0.8..1.2);
        let jitter = |c: [f32; 3], s: f32, rng: &mut dyn rand::RngCore| {
            c.map(|x| (x * rng.random_range(1.0 - s..1.0 + s)).clamp(0.0, 1.0))
        };
        a.floor = jitter(a.floor, 0.08, rng);
        a.table = jitter(a.table, 0.08, rng);
        a.cube = jitter(a.cube, 0.08, rng);
        a.robot_tint = jitter([1.0; 3], 0.05, rng);
        a.noise_amplitude *= rng.random_range(0.5..2.0);
        a.noise_seed = rng.random();
        let mm = Normal::new(0.0, 0.003).expect("valid normal");
        let rad = Normal::new(0.0, 0.3f64.to_radians()).expect("valid normal");
        a.camera_jitter = Pose::from_parts(
            Translation3::new(mm.sample(rng), mm.sample(rng), mm.sample(rng)),
            Rotation3::from_euler_angles(rad.sample(rng), rad.sample(rng), rad.sample(rng)),
        );
        a
    }
}

/// Adds seeded per-pixel noise in place: a luminance offset uniform in ±amplitude plus a
/// chroma offset of a quarter of that per channel (0..255 units), from a hash of the seed and
/// the pixel index (integer arithmetic, deterministic on every platform).
pub fn add_noise(data: &mut [u8], amplitude: f32, seed: u64) {
    if amplitude <= 0.0 {
        return;
    }
    let whole_pixels = data.len() / 3 * 3;
    noise_in_blocks(&mut data[..whole_pixels], 0, amplitude, seed, noise_block);
}

/// [`add_noise`] on the pixels of `[x0, y0, x1, y1)` of a `width`-pixel-wide image only
/// (clamped to the image): each of them gets the bytes `add_noise` gives it, since a pixel's
/// noise is a hash of its index alone; the others are left as they are.
pub fn add_noise_in(data: &mut [u8], width: usize, region: [usize; 4], amplitude: f32, seed: u64) {
    if amplitude <= 0.0 {
        return;
    }
    for_region_rows(data, width, region, |row, first| {
        noise_in_blocks(row, first, amplitude, seed, noise_block)
    });
}

/// Calls `f` with each row's run of pixels inside `[x0, y0, x1, y1)` (clamped to the
/// `width`-pixel-wide RGB8 image in `data`) and the index of the run's first pixel.
pub(crate) fn for_region_rows(
    data: &mut [u8],
    width: usize,
    [x0, y0, x1, y1]: [usize; 4],
    mut f: impl FnMut(&mut [u8], u64),
) {
    let height = if width == 0 {
        0
    } else {
        data.len() / (3 * width)
    };
    let (x1, y1) = (x1.min(width), y1.min(height));
    if x0 >= x1 {
        return;
    }
    for y in y0..y1 {
        let first = y * width + x0;
        f(&mut data[3 * first..3 * (y * width + x1)], first as u64);
    }
}

/// Runs `block_fn` on each block of the whole pixels in `data`, whose first is pixel `first`
/// of the image, with its first pixel's index, the hash key and the fixed-point amplitude
/// (offsets in 1/256 units; amplitudes above 64 are clamped, the i32 range).
fn noise_in_blocks(
    data: &mut [u8],
    first: u64,
    amplitude: f32,
    seed: u64,
    block_fn: impl Fn(&mut [u8], u64, u64, i32),
) {
    let amp = (amplitude.min(64.0) * 256.0) as i32;
    let key = splitmix64(seed);
    for (b, block) in data.chunks_mut(3 * NOISE_BLOCK).enumerate() {
        block_fn(block, first + (b * NOISE_BLOCK) as u64, key, amp);
    }
}

/// Pixels per block of [`add_noise`]: their hashes and byte offsets fit in the L1 cache.
const NOISE_BLOCK: usize = 64;

/// [`add_noise`] on the pixels `first`, `first` + 1, … of `block` (≤ [`NOISE_BLOCK`] of
/// them). Integer arithmetic, so every code path gives the same bytes; with AVX2 (checked at
/// run time) the compiler runs the 64-bit hash products and the offsets four or eight at once.
fn noise_block(block: &mut [u8], first: u64, key: u64, amp: i32) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked on the line above.
        return unsafe { noise_block_avx2(block, first, key, amp) };
    }
    noise_block_portable(block, first, key, amp)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn noise_block_avx2(block: &mut [u8], first: u64, key: u64, amp: i32) {
    noise_block_portable(block, first, key, amp)
}

#[inline(always)]
fn noise_block_portable(block: &mut [u8], first: u64, key: u64, amp: i32) {
    // Per pixel: a luminance offset o_l from the hash's top 16 bits and a chroma offset per
    // channel from its bytes 1..=3, in 1/256 units (o = o_l + o_c, the rounding's 128 in o_l);
    // a byte v becomes clamp(((v << 8) + o) >> 8) = clamp(v + (o >> 8)), since v << 8 is a
    // multiple of 256. With amp ≤ 64 · 256, |o| ≤ 16 384 + 4 096 + 128, so o >> 8 fits an i8:
    // the three of a pixel are packed into one u32, laid out in the bytes' order by
    // overlapping 4-byte writes (each pixel's fourth byte is the next one's first), then one
    // flat pass over the bytes. (Written channel by channel into i32s, as before 2026-12-25,
    // the interleaving did not vectorise: this is 1.3× faster with the same bytes.)
    let mut packed = [0u32; NOISE_BLOCK];
    for (k, p) in packed.iter_mut().enumerate() {
        let h = ((first + k as u64) ^ key).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        let h = (h ^ (h >> 29)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        let lum = ((((h >> 48) as i32 - 32768) * amp) >> 15) + 128;
        let bits = (h >> 8) as u32;
        for c in 0..3 {
            let chroma = ((((bits >> (8 * c)) & 0xff) as i32 - 128) * amp) >> 9;
            *p |= ((((lum + chroma) >> 8) as u32) & 0xff) << (8 * c);
        }
    }
    let mut deltas = [0u8; 3 * NOISE_BLOCK + 1];
    for (k, p) in packed.iter().enumerate() {
        deltas[3 * k..3 * k + 4].copy_from_slice(&p.to_le_bytes());
    }
    for (v, &d) in block.iter_mut().zip(&deltas) {
        *v = (*v as i16 + d as i8 as i16).clamp(0, 255) as u8;
    }
}

#[inline]
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The noise as first written, a pixel at a time: the reference for the blocked form.
    fn add_noise_per_pixel(data: &mut [u8], amplitude: f32, seed: u64) {
        let amp = (amplitude.min(64.0) * 256.0) as i32;
        let key = splitmix64(seed);
        for (i, px) in data.chunks_exact_mut(3).enumerate() {
            let h = ((i as u64) ^ key).wrapping_mul(0x9e37_79b9_7f4a_7c15);
            let h = (h ^ (h >> 29)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            let lum = (((h >> 48) as i32 - 32768) * amp) >> 15;
            let bits = (h >> 8) as u32;
            for (c, v) in px.iter_mut().enumerate() {
                let chroma = ((((bits >> (8 * c)) & 0xff) as i32 - 128) * amp) >> 9;
                *v = ((((*v as i32) << 8) + lum + chroma + 128) >> 8).clamp(0, 255) as u8;
            }
        }
    }

    #[test]
    fn blocked_noise_equals_the_per_pixel_reference_on_every_path() {
        // Lengths around the block size, one with a stray byte; bytes near 0 and 255 so the
        // clamps act; amplitudes inside and above the fixed-point clamp.
        for len in [0, 3, 189, 192, 195, 3 * 1000 + 1] {
            for (amplitude, seed) in [(6.0, 1), (0.7, 99), (200.0, 5)] {
                let input: Vec<u8> = (0..len).map(|i| (i * 37 % 256) as u8).collect();
                let mut want = input.clone();
                add_noise_per_pixel(&mut want, amplitude, seed);
                let mut got = input.clone();
                add_noise(&mut got, amplitude, seed);
                assert_eq!(got, want, "len {len}, amplitude {amplitude}");
                for (path, block_fn) in paths() {
                    let mut got = input.clone();
                    noise_in_blocks(&mut got[..len / 3 * 3], 0, amplitude, seed, block_fn);
                    assert_eq!(got, want, "{path} path, len {len}, amplitude {amplitude}");
                }
            }
        }
    }

    type BlockFn = fn(&mut [u8], u64, u64, i32);

    /// Every block kernel this CPU can run.
    fn paths() -> Vec<(&'static str, BlockFn)> {
        let mut paths: Vec<(&'static str, BlockFn)> = vec![("portable", noise_block_portable)];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: called only where AVX2 was detected, on the line above.
                paths.push(("avx2", |b, f, k, a| unsafe { noise_block_avx2(b, f, k, a) }));
            }
        }
        paths
    }

    #[test]
    fn noise_in_a_region_is_the_whole_images_noise_there_and_nothing_outside() {
        let (w, h) = (37, 11);
        let input: Vec<u8> = (0..3 * w * h).map(|i| (i * 53 % 256) as u8).collect();
        let mut whole = input.clone();
        add_noise(&mut whole, 6.0, 7);
        // Inside, a region whose rows start mid-block, one past the image, an empty one.
        for region in [[3, 2, 30, 9], [0, 0, w, h], [20, 5, 99, 99], [5, 5, 5, 9]] {
            let mut part = input.clone();
            add_noise_in(&mut part, w, region, 6.0, 7);
            let [x0, y0, x1, y1] = region;
            for (i, (&p, (&a, &b))) in part.iter().zip(whole.iter().zip(&input)).enumerate() {
                let (x, y) = (i / 3 % w, i / 3 / w);
                let inside = (x0..x1).contains(&x) && (y0..y1).contains(&y);
                assert_eq!(p, if inside { a } else { b }, "{region:?}: byte {i}");
            }
        }
    }
}
