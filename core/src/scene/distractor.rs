//! Objects on the table that are not goals (`--shift distractors=N`): boxes and cylinders of
//! other sizes and colours, placed over the workspace like the cubes, never overlapping them.
//! A policy that converges onto one has failed the trial.

use std::f64::consts::PI;

use rand::Rng;

use super::WorldConfig;
use crate::clf::Cube;

/// The shape of a distractor.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DistractorShape {
    /// An axis-aligned box in its own frame: size along x, y, z (m).
    Box([f64; 3]),
    /// An upright cylinder: radius and height (m).
    Cylinder { radius: f64, height: f64 },
}

/// One distractor resting on the table top (z = 0 in the base frame).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Distractor {
    /// Centre of its footprint in the base frame (m).
    pub position_xy: [f64; 2],
    /// Rotation about the vertical (rad).
    pub yaw: f64,
    pub shape: DistractorShape,
    /// Linear albedo in [0, 1]; never the cubes' red.
    pub albedo: [f32; 3],
}

impl Distractor {
    /// Radius (m) of the circle around its centre that holds its footprint.
    pub fn footprint_radius(&self) -> f64 {
        match self.shape {
            DistractorShape::Box([x, y, _]) => 0.5 * x.hypot(y),
            DistractorShape::Cylinder { radius, .. } => radius,
        }
    }
}

/// Colours a cube is never drawn in: blue, green, yellow, white, dark grey, purple.
pub const DISTRACTOR_COLOURS: [[f32; 3]; 6] = [
    [0.10, 0.25, 0.80],
    [0.12, 0.60, 0.18],
    [0.90, 0.80, 0.12],
    [0.88, 0.88, 0.86],
    [0.12, 0.12, 0.13],
    [0.50, 0.18, 0.62],
];

/// How a distractor's colour is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DistractorColours {
    /// One of [`DISTRACTOR_COLOURS`], uniform: the evaluation's distractors
    /// (`--shift distractors=N`) and the training data's by default.
    Palette,
    /// Training data's hard negatives: at even odds a palette colour, else a colour of any
    /// hue at least `min_gap_deg` (degrees on the colour circle, of the albedo) from the
    /// cubes' ([`crate::render::CUBE_COLOUR`]), saturation uniform in [0.4, 0.9] and value
    /// in [0.3, 0.9]. The shipped networks take an object within about 55° (toward magenta)
    /// or 30° (toward orange) of the cube's rendered hue for a cube
    /// (reports/cpu/reality-gap/probes/README.md, "Which colours the networks take for a
    /// cube"); the palette holds one colour there, purple under the night light.
    /// `band_deg` > 0 keeps the drawn hues within `min_gap_deg + band_deg` of the cubes' (the
    /// band next to the cube's hue on either side, at even odds, uniform within it: the
    /// hardest of the negatives); 0 draws them from the whole circle beyond the gap.
    Hues { min_gap_deg: f64, band_deg: f64 },
}

impl DistractorColours {
    fn draw(self, rng: &mut impl Rng) -> [f32; 3] {
        let palette = DISTRACTOR_COLOURS[rng.random_range(0..DISTRACTOR_COLOURS.len())];
        match self {
            DistractorColours::Palette => palette,
            DistractorColours::Hues {
                min_gap_deg,
                band_deg,
            } => {
                if rng.random_bool(0.5) {
                    return palette;
                }
                let cube = hue_deg(crate::render::CUBE_COLOUR);
                let gap = min_gap_deg.clamp(0.0, 180.0);
                let u = rng.random_range(0.0..=1.0);
                let hue = if band_deg > 0.0 {
                    // One draw over both bands laid end to end: [gap, gap + band] above the
                    // cube's hue, then the same below it.
                    let band = band_deg.min(180.0 - gap);
                    let t = u * 2.0 * band;
                    if t <= band {
                        cube + gap + t
                    } else {
                        cube - gap - (t - band)
                    }
                } else {
                    cube + gap + u * (360.0 - 2.0 * gap)
                };
                let s = rng.random_range(0.4..=0.9);
                let v = rng.random_range(0.3..=0.9);
                hsv_to_rgb(hue, s, v)
            }
        }
    }
}

/// The hue (degrees in [0, 360)) of a linear RGB colour, as HSV defines it; 0 for a grey.
pub fn hue_deg(rgb: [f32; 3]) -> f64 {
    let [r, g, b] = rgb.map(f64::from);
    let max = r.max(g).max(b);
    let span = max - r.min(g).min(b);
    if span <= 0.0 {
        return 0.0;
    }
    let h = if max == r {
        (g - b) / span
    } else if max == g {
        2.0 + (b - r) / span
    } else {
        4.0 + (r - g) / span
    };
    (60.0 * h).rem_euclid(360.0)
}

/// The RGB colour of hue `hue_deg` (any real, taken modulo 360), saturation `s` and value `v`
/// (both in [0, 1]), as HSV defines it.
pub fn hsv_to_rgb(hue_deg: f64, s: f64, v: f64) -> [f32; 3] {
    let h = hue_deg.rem_euclid(360.0) / 60.0;
    let c = v * s;
    let x = c * (1.0 - (h % 2.0 - 1.0).abs());
    let (r, g, b) = match h as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [(r + m) as f32, (g + m) as f32, (b + m) as f32]
}

/// `count` distractors over `world`'s workspace, each at least 2 cm (footprint to footprint,
/// as circles) from every cube and from each other: boxes 3–8 cm a side and 2–10 cm tall, or
/// cylinders of radius 1.5–4 cm and 3–12 cm tall, in [`DISTRACTOR_COLOURS`].
pub fn place_distractors(
    world: &WorldConfig,
    cubes: &[Cube],
    count: usize,
    rng: &mut impl Rng,
) -> Vec<Distractor> {
    place_distractors_in(world, cubes, count, DistractorColours::Palette, rng)
}

/// [`place_distractors`] with the colours drawn as `colours` says (the same draws as it with
/// [`DistractorColours::Palette`]).
pub fn place_distractors_in(
    world: &WorldConfig,
    cubes: &[Cube],
    count: usize,
    colours: DistractorColours,
    rng: &mut impl Rng,
) -> Vec<Distractor> {
    let mut out: Vec<Distractor> = Vec::with_capacity(count);
    let cube_radius = |c: &Cube| std::f64::consts::FRAC_1_SQRT_2 * c.edge;
    // Bounded: a crowded workspace gives fewer distractors rather than a hang.
    for _ in 0..1000 * count.max(1) {
        if out.len() == count {
            break;
        }
        let shape = if rng.random_bool(0.5) {
            DistractorShape::Box([
                rng.random_range(0.03..0.08),
                rng.random_range(0.03..0.08),
                rng.random_range(0.02..0.10),
            ])
        } else {
            DistractorShape::Cylinder {
                radius: rng.random_range(0.015..0.04),
                height: rng.random_range(0.03..0.12),
            }
        };
        let d = Distractor {
            position_xy: [
                rng.random_range(world.workspace_x[0]..=world.workspace_x[1]),
                rng.random_range(world.workspace_y[0]..=world.workspace_y[1]),
            ],
            yaw: rng.random_range(-PI..PI),
            shape,
            albedo: colours.draw(rng),
        };
        let gap = |p: [f64; 2], r: f64| {
            (p[0] - d.position_xy[0]).hypot(p[1] - d.position_xy[1]) - r - d.footprint_radius()
        };
        let clear = cubes
            .iter()
            .all(|c| gap(c.position_xy, cube_radius(c)) > 0.02)
            && out
                .iter()
                .all(|o| gap(o.position_xy, o.footprint_radius()) > 0.02);
        if clear {
            out.push(d);
        }
    }
    out
}
