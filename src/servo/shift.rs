//! Shifts between the world and the policy (`--shift SPEC`): what a real set-up does that
//! the renderer the networks were trained in does not — a camera off its calibration, a real
//! lens, late frames, an arm that follows commands through its dynamics, a different sensor
//! and light, other objects on the table, encoder offsets, cubes of another size, shadows,
//! textures and highlights.
//!
//! A [`ShiftSpec`] names each family's magnitude; [`TrialShift::draw`] turns it into the
//! concrete world of one trial, from the protocol's seed and the trial's index alone, so every
//! method and lighting of a Table II meets the same world (paired comparisons), and the
//! random directions do not depend on the magnitudes (a sweep's levels share them). What is
//! a property of the set-up (camera pose, lens, sensor, light, distractors, encoder offsets,
//! cube size) is fixed per trial; what is noise (frame timing, sensor noise) is drawn per
//! step. Everything clf computes from the camera (the local crop, the global bands) uses the
//! calibrated camera, as on hardware. `docs/reality-gap.md` documents each family and the
//! `realistic` preset's sources.

use std::fmt;

use nalgebra::{Rotation3, Translation3, Unit, Vector3, Vector6};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::Serialize;

use crate::clf::Cube;
use crate::hw::sim::ArmDynamics;
use crate::render::{Appearance, Lens, Surface};
use crate::scene::{place_distractors, Distractor, WorldConfig};
use crate::se3::Pose;
use crate::{Error, Result};

/// The magnitude of each shift family (0 = none). Units are in the key names; each is drawn
/// per trial as documented on the field.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct ShiftSpec {
    /// The true camera's optical centre this far (mm) from the calibrated one, in a uniformly
    /// random direction.
    pub camera_mm: f64,
    /// The true camera rotated by this angle (°) about a uniformly random axis.
    pub camera_deg: f64,
    /// True focal length (1 ± focal_pct / 100) × the calibrated one (random sign).
    pub focal_pct: f64,
    /// True principal point this far (raw pixels) from the calibrated one, random direction.
    pub principal_px: f64,
    /// Radial distortion k1 of the real lens (signed; negative = barrel), uncorrected by the
    /// pinhole calibration.
    pub distortion_k1: f64,
    /// The frame the policy gets at t shows the scene (arm and cubes) at t − latency; θ is
    /// read at t.
    pub latency_ms: f64,
    /// The joint velocity follows the command as a first-order lag with this time constant,
    /// within the servo config's `safety.max_acceleration`.
    pub lag_ms: f64,
    /// Each control period is late by |N(0, jitter)| (a step never runs early).
    pub jitter_ms: f64,
    /// Extra sensor noise amplitude (0..255 units), added to the lighting preset's.
    pub noise: f64,
    /// Exposure time (ms): the arm moves during it (motion blur).
    pub blur_ms: f64,
    /// JPEG quality 1–100 of each view (MJPEG transport); 0 = uncompressed.
    pub jpeg: u8,
    /// Exposure error (EV stops, random sign): gain 2^±EV.
    pub exposure_ev: f64,
    /// White-balance error: each channel's gain × (1 + U(−wb, wb)).
    pub white_balance: f64,
    /// The light's direction rotated by this angle (°) about a random horizontal axis
    /// (training varies it by ±20° per axis).
    pub light_deg: f64,
    /// Objects on the table that are not goals ([`crate::scene::Distractor`]).
    pub distractors: usize,
    /// Each joint's encoder reads the true angle plus ±encoder_deg (random sign per joint).
    pub encoder_deg: f64,
    /// The cubes' true edge is the configured one ± cube_mm (random sign).
    pub cube_mm: f64,
    /// Cast shadows on the table top and the floor, removing this fraction (0..1) of the
    /// direct light ([`crate::render::Surface`]).
    pub shadows: f64,
    /// Procedural textures (wood, cloth or speckle; kind, period and direction drawn per trial)
    /// on the table top and the floor, of this contrast (0..1).
    pub texture: f64,
    /// Specular highlights of this strength (0..1), exponent drawn per trial in [8, 64].
    pub specular: f64,
    /// The local view cut from the camera's own pixels (`raw_pixels=1`), as the hardware path
    /// cuts it from a frame: the sensor, JPEG included, at the raw frame's resolution, then
    /// the crop upscaled ([`crate::render::Sensor::raw_pixels`]).
    pub raw_pixels: bool,
}

/// The keys of a SPEC, their field and the unit they are read in (for errors and `Display`).
const KEYS: [(&str, &str); 21] = [
    ("camera_mm", "mm"),
    ("camera_deg", "°"),
    ("focal_pct", "%"),
    ("principal_px", "px"),
    ("distortion_k1", ""),
    ("latency_ms", "ms"),
    ("lag_ms", "ms"),
    ("jitter_ms", "ms"),
    ("noise", "0..255"),
    ("blur", "ms exposure"),
    ("jpeg", "quality 1-100, 0 = off"),
    ("exposure", "EV"),
    ("white_balance", "fraction"),
    ("light", "°"),
    ("distractors", "count"),
    ("encoder_deg", "°"),
    ("cube_mm", "mm"),
    ("shadows", "fraction of the direct light"),
    ("texture", "contrast"),
    ("specular", "strength"),
    ("raw_pixels", "0 or 1"),
];

/// The largest magnitude each key accepts (beyond it the scene leaves the camera's view or
/// the model stops meaning anything).
fn max_of(key: &str) -> f64 {
    match key {
        "camera_mm" => 200.0,
        "camera_deg" => 10.0,
        "focal_pct" => 20.0,
        "principal_px" => 100.0,
        "distortion_k1" => 0.3,
        "latency_ms" | "lag_ms" => 500.0,
        "jitter_ms" => 100.0,
        "noise" => 60.0,
        "blur" => 100.0,
        "jpeg" => 100.0,
        "exposure" => 3.0,
        "white_balance" => 0.5,
        "light" => 90.0,
        "distractors" => 8.0,
        "encoder_deg" => 5.0,
        "cube_mm" => 20.0,
        "shadows" | "texture" | "specular" | "raw_pixels" => 1.0,
        _ => 0.0,
    }
}

impl ShiftSpec {
    /// No shift: the simulator the networks were trained in.
    pub fn none() -> Self {
        Self::default()
    }

    /// What a user meets with a calibrated UR5 and a USB camera (docs/reality-gap.md gives
    /// each level's source): camera 5 mm / 0.5° off, focal 1 %, principal point 4 px,
    /// k1 −0.05, 60 ms camera latency, 30 ms arm lag, 3 ms jitter, noise +3, 10 ms exposure,
    /// JPEG 85, ±0.3 EV, white balance ±5 %, light 30° off, 2 distractors, encoders ±0.02°,
    /// cubes ±1 mm. The later families (surfaces, `raw_pixels`) stay out of it, so its
    /// reported tables stay comparable: `realistic,raw_pixels=1` adds the camera's pixels.
    pub fn realistic() -> Self {
        ShiftSpec {
            camera_mm: 5.0,
            camera_deg: 0.5,
            focal_pct: 1.0,
            principal_px: 4.0,
            distortion_k1: -0.05,
            latency_ms: 60.0,
            lag_ms: 30.0,
            jitter_ms: 3.0,
            noise: 3.0,
            blur_ms: 10.0,
            jpeg: 85,
            exposure_ev: 0.3,
            white_balance: 0.05,
            light_deg: 30.0,
            distractors: 2,
            encoder_deg: 0.02,
            cube_mm: 1.0,
            shadows: 0.0,
            texture: 0.0,
            specular: 0.0,
            raw_pixels: false,
        }
    }

    /// `true` when nothing is shifted.
    pub fn is_none(&self) -> bool {
        *self == Self::none()
    }

    /// Parses `realistic`, `none`, or `key=value,…` (keys: [`KEYS`]; `realistic,key=value`
    /// starts from the preset). `flag` names the option in errors.
    pub fn parse(text: &str, flag: &str) -> Result<Self> {
        let mut spec = Self::none();
        let bad = |field: &str, message: String| Error::InvalidArgument {
            flag: flag.into(),
            field: field.into(),
            message,
        };
        for (i, part) in text.split(',').map(str::trim).enumerate() {
            if part.is_empty() {
                return Err(bad("SPEC", format!("'{text}' has an empty item")));
            }
            if i == 0 && (part == "realistic" || part == "none") {
                if part == "realistic" {
                    spec = Self::realistic();
                }
                continue;
            }
            let Some((key, value)) = part.split_once('=') else {
                return Err(bad(
                    part,
                    "expected key=value (or `realistic` / `none` first)".into(),
                ));
            };
            let key = key.trim();
            if !KEYS.iter().any(|(k, _)| *k == key) {
                let names: Vec<&str> = KEYS.iter().map(|(k, _)| *k).collect();
                return Err(bad(
                    key,
                    format!("unknown shift; allowed: {}", names.join(", ")),
                ));
            }
            let v: f64 = value
                .trim()
                .parse()
                .map_err(|_| bad(key, format!("'{}' is not a number", value.trim())))?;
            let max = max_of(key);
            let signed = key == "distortion_k1";
            let lo = if signed { -max } else { 0.0 };
            if !v.is_finite() || v < lo || v > max {
                return Err(bad(
                    key,
                    format!("{v} is outside the allowed range [{lo}, {max}]"),
                ));
            }
            let count = |v: f64| -> Result<f64> {
                if v.fract() != 0.0 {
                    return Err(bad(key, format!("{v} is not a whole number")));
                }
                Ok(v)
            };
            spec.set(
                key,
                if matches!(key, "jpeg" | "distractors" | "raw_pixels") {
                    count(v)?
                } else {
                    v
                },
            );
        }
        Ok(spec)
    }

    fn set(&mut self, key: &str, v: f64) {
        match key {
            "camera_mm" => self.camera_mm = v,
            "camera_deg" => self.camera_deg = v,
            "focal_pct" => self.focal_pct = v,
            "principal_px" => self.principal_px = v,
            "distortion_k1" => self.distortion_k1 = v,
            "latency_ms" => self.latency_ms = v,
            "lag_ms" => self.lag_ms = v,
            "jitter_ms" => self.jitter_ms = v,
            "noise" => self.noise = v,
            "blur" => self.blur_ms = v,
            "jpeg" => self.jpeg = v as u8,
            "exposure" => self.exposure_ev = v,
            "white_balance" => self.white_balance = v,
            "light" => self.light_deg = v,
            "distractors" => self.distractors = v as usize,
            "encoder_deg" => self.encoder_deg = v,
            "cube_mm" => self.cube_mm = v,
            "shadows" => self.shadows = v,
            "texture" => self.texture = v,
            "specular" => self.specular = v,
            "raw_pixels" => self.raw_pixels = v != 0.0,
            _ => unreachable!("keys are checked against KEYS"),
        }
    }

    /// Each key's value, in [`KEYS`] order.
    pub fn values(&self) -> [f64; 21] {
        [
            self.camera_mm,
            self.camera_deg,
            self.focal_pct,
            self.principal_px,
            self.distortion_k1,
            self.latency_ms,
            self.lag_ms,
            self.jitter_ms,
            self.noise,
            self.blur_ms,
            self.jpeg as f64,
            self.exposure_ev,
            self.white_balance,
            self.light_deg,
            self.distractors as f64,
            self.encoder_deg,
            self.cube_mm,
            self.shadows,
            self.texture,
            self.specular,
            self.raw_pixels as u8 as f64,
        ]
    }
}

impl fmt::Display for ShiftSpec {
    /// `none`, or the non-zero keys as `key=value,…` (parses back to the same spec).
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        let parts: Vec<String> = KEYS
            .iter()
            .zip(self.values())
            .filter(|(_, v)| *v != 0.0)
            .map(|((k, _), v)| format!("{k}={v}"))
            .collect();
        if parts.is_empty() {
            write!(f, "none")
        } else {
            write!(f, "{}", parts.join(","))
        }
    }
}

/// One trial's concrete world under a [`ShiftSpec`].
#[derive(Debug, Clone, PartialEq)]
pub struct TrialShift {
    pub spec: ShiftSpec,
    /// The true camera in the calibrated camera's frame.
    pub camera_error: Pose,
    pub lens: Lens,
    pub gain: [f32; 3],
    /// The light direction's rotation.
    pub light: Rotation3<f32>,
    /// The cubes' true edge minus the configured one (m).
    pub cube_edge_delta: f64,
    /// Seed of the distractors' placement.
    pub distractor_seed: u64,
    /// The room's shadows, textures and highlights.
    pub surface: Surface,
    pub arm: ArmDynamics,
    /// Latency (s) and exposure time (s) of each frame.
    pub latency_s: f64,
    pub exposure_s: f64,
}

/// A unit vector uniform on the sphere.
fn unit(rng: &mut impl Rng) -> Unit<Vector3<f64>> {
    loop {
        let v = Vector3::from_fn(|_, _| StandardNormal.sample(rng));
        if v.norm() > 1e-6 {
            return Unit::new_normalize(v);
        }
    }
}

fn sign(rng: &mut impl Rng) -> f64 {
    if rng.random_bool(0.5) {
        1.0
    } else {
        -1.0
    }
}

impl TrialShift {
    /// Trial `index` of the protocol seeded `seed` under `spec`; `max_acceleration` is the
    /// servo config's (rad/s²). Every random quantity is drawn, in a fixed order, whatever
    /// the magnitudes: the same trial under two levels differs only in magnitude.
    pub fn draw(spec: &ShiftSpec, seed: u64, index: usize, max_acceleration: f64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(
            seed.wrapping_mul(0xd1b5_4a32_d192_ed03) ^ (index as u64) ^ 0x5a1f_7000_0000_0000,
        );
        let translation = unit(&mut rng).into_inner() * spec.camera_mm * 1e-3;
        let axis = unit(&mut rng);
        let rotation = Rotation3::from_axis_angle(&axis, spec.camera_deg.to_radians());
        let focal_sign = sign(&mut rng);
        let pp_angle: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        let ev_sign = sign(&mut rng);
        let wb: [f64; 3] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
        let light_axis: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        let joint_signs: [f64; 6] = std::array::from_fn(|_| sign(&mut rng));
        let cube_sign = sign(&mut rng);
        let distractor_seed: u64 = rng.random();
        let jitter_seed: u64 = rng.random();
        // Drawn last, so the trials of every earlier family are as they were before it.
        let surface_seed: u64 = rng.random();
        let ev = (2.0f64).powf(ev_sign * spec.exposure_ev);
        let horizontal = Unit::new_normalize(Vector3::new(light_axis.cos(), light_axis.sin(), 0.0));
        TrialShift {
            spec: *spec,
            camera_error: Pose::from_parts(Translation3::from(translation), rotation),
            lens: Lens {
                focal_scale: 1.0 + focal_sign * spec.focal_pct / 100.0,
                principal_offset_px: [
                    spec.principal_px * pp_angle.cos(),
                    spec.principal_px * pp_angle.sin(),
                ],
                k1: spec.distortion_k1,
            },
            gain: std::array::from_fn(|c| (ev * (1.0 + spec.white_balance * wb[c])) as f32),
            light: Rotation3::from_axis_angle(
                &Unit::new_normalize(horizontal.into_inner().cast::<f32>()),
                spec.light_deg.to_radians() as f32,
            ),
            cube_edge_delta: cube_sign * spec.cube_mm * 1e-3,
            distractor_seed,
            surface: Surface::drawn(spec.shadows, spec.texture, spec.specular, surface_seed),
            arm: ArmDynamics {
                lag_s: spec.lag_ms * 1e-3,
                max_acceleration,
                jitter_s: spec.jitter_ms * 1e-3,
                encoder_offset: Vector6::from_fn(|i, _| {
                    joint_signs[i] * spec.encoder_deg.to_radians()
                }),
                seed: jitter_seed,
            },
            latency_s: spec.latency_ms * 1e-3,
            exposure_s: spec.blur_ms * 1e-3,
        }
    }

    /// The look of the trial: `base` (a lighting preset) with the camera error, lens, sensor
    /// gains and compression, extra noise, the rotated light and the room's surfaces.
    pub fn appearance(&self, base: &Appearance) -> Appearance {
        let mut a = *base;
        a.camera_jitter = base.camera_jitter * self.camera_error;
        a.lens = self.lens;
        a.sensor.gain = self.gain;
        a.sensor.jpeg_quality = (self.spec.jpeg > 0).then_some(self.spec.jpeg);
        a.sensor.raw_pixels = self.spec.raw_pixels;
        a.noise_amplitude += self.spec.noise as f32;
        a.light.towards_light = (self.light * a.light.towards_light).normalize();
        a.surface = self.surface;
        a
    }

    /// The distractors of the trial among `cubes` (the scene's first cubes).
    pub fn distractors(&self, world: &WorldConfig, cubes: &[Cube]) -> Vec<Distractor> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.distractor_seed);
        place_distractors(world, cubes, self.spec.distractors, &mut rng)
    }
}
