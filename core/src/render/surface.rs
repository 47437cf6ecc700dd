//! Surface effects of a real room that the paper's Gazebo scene had off: cast shadows on the
//! table top and the floor, procedural textures on both, and specular highlights (the
//! reality-gap families `shadows`, `texture` and `specular`; docs/reality-gap.md). All are off
//! by default, and a render without them is byte for byte what it was before they existed.
//!
//! The two planes are re-shaded per pixel after the meshes are drawn. A pixel belongs to a
//! plane when its id is the plane's and its depth is that of the ray's intersection with the
//! plane, so the table's sides and legs keep their mesh shading. Its colour is then
//! `255 · (a ⊙ t · T(p) · (k_a + k_d λ d) + k_s t (n·h)^m d)`, with the albedo a, the light's
//! tint t, the texture factor T at the base-frame point p, the ambient and diffuse intensities
//! k_a and k_d, λ = max(0, n·l), the Blinn–Phong half vector h, and d = 1 − σ·[p in shadow] for
//! shadow strength σ. With T = 1 and k_s = σ = 0 this is the mesh's own Lambert shading.
//!
//! Shadows are planar projections, exact for planar receivers and a directional light: each
//! occluder's vertices p move along the light l (unit, towards the light) onto the plane z = h
//! as p − max(0, p_z − h) / l_z · l. The projected triangles are rasterised through the view's
//! camera into a coverage mask, and that mask is the set of pixels whose plane point the light
//! cannot reach. Only the planes receive shadows: one object's shadow on another is not drawn.

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::camera::Camera;
use super::mesh::Mesh;
use super::raster::{Framebuffer, Light, Material};
use crate::se3::Pose;

/// Below this l_z (the light within ≈ 3° of the horizon) shadows are not drawn: they would
/// stretch to the horizon, and the direct light they remove is ≤ 5 % of the diffuse term.
const MIN_LIGHT_Z: f32 = 0.05;

/// The room's surfaces: shadow strength, textures of the two planes, and highlights.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Surface {
    /// Fraction σ of the direct light (diffuse and specular) a shadow removes, in [0, 1].
    pub shadow: f32,
    /// The table top's texture (`None`: plain).
    pub table_texture: Option<Texture>,
    /// The floor's texture (`None`: plain).
    pub floor_texture: Option<Texture>,
    /// Blinn–Phong specular strength k_s (0: matte, the default) and exponent m (a whole
    /// number on the planes).
    pub specular: f32,
    pub shininess: f32,
}

/// The pattern of a [`Texture`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TextureKind {
    /// Growth rings along a grain, warped by low-frequency noise.
    Wood,
    /// A plaid of soft stripes in two directions.
    Cloth,
    /// Blotches of two octaves of value noise.
    Speckle,
}

/// A procedural albedo pattern on a plane (base-frame x, y in metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Texture {
    pub kind: TextureKind,
    /// The albedo is multiplied by a factor in [1 − contrast, 1 + contrast].
    pub contrast: f32,
    /// The pattern's period (m): ring spacing, stripe period or blotch size.
    pub scale_m: f32,
    /// The grain's direction in the plane (rad).
    pub angle: f32,
    pub seed: u64,
}

impl Surface {
    /// The highlight `[k_s, shininess]` the rasteriser takes (`draw_mesh_glossy`).
    pub fn gloss(&self) -> [f32; 2] {
        [self.specular, self.shininess]
    }

    /// `true` when nothing differs from the plain Lambert scene.
    pub fn is_plain(&self) -> bool {
        self.shadow == 0.0
            && self.table_texture.is_none()
            && self.floor_texture.is_none()
            && self.specular == 0.0
    }

    /// One set-up's surfaces, drawn from `seed`: shadows of strength `shadow`; when
    /// `texture` > 0, a pattern of that contrast on the table and another on the floor, each
    /// of a random kind, period and direction; highlights of strength `specular` with an
    /// exponent log-uniform in [8, 64]. Every quantity is drawn whatever the magnitudes.
    pub fn drawn(shadow: f64, texture: f64, specular: f64, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5e1f_ace5_0000_0000);
        let pattern = |rng: &mut ChaCha8Rng| {
            let kind = [TextureKind::Wood, TextureKind::Cloth, TextureKind::Speckle]
                [rng.random_range(0..3usize)];
            let (lo, hi) = match kind {
                TextureKind::Wood => (0.01, 0.04),
                TextureKind::Cloth => (0.01, 0.03),
                TextureKind::Speckle => (0.005, 0.02),
            };
            let t = Texture {
                kind,
                contrast: texture as f32,
                scale_m: rng.random_range(lo..hi),
                angle: rng.random_range(0.0..std::f32::consts::PI),
                seed: rng.random(),
            };
            (texture > 0.0).then_some(t)
        };
        let table_texture = pattern(&mut rng);
        // A floor's boards, tiles or carpet are coarser than a table's grain.
        let floor_texture = pattern(&mut rng).map(|t| Texture {
            scale_m: 4.0 * t.scale_m,
            ..t
        });
        let shininess = (8.0f32 * 8.0f32.powf(rng.random_range(0.0..1.0))).round();
        Surface {
            shadow: shadow as f32,
            table_texture,
            floor_texture,
            specular: specular as f32,
            shininess,
        }
    }
}

impl Texture {
    /// The albedo factor at (x, y) (base frame, m): in [1 − contrast, 1 + contrast].
    pub fn factor(&self, x: f64, y: f64) -> f32 {
        self.oriented().factor(x, y)
    }

    /// [`Self::factor`] seen through a pixel whose footprint on the plane is `footprint_m`:
    /// the pattern fades to its mean (1) as the footprint grows from a quarter to three
    /// quarters of its period, instead of aliasing (a one-level mip-map).
    pub fn factor_filtered(&self, x: f64, y: f64, footprint_m: f64) -> f32 {
        self.oriented().factor_filtered(x, y, footprint_m)
    }

    /// The texture with its grain direction and period resolved once, for a pass over pixels.
    fn oriented(&self) -> Oriented {
        let (s, c) = (self.angle as f64).sin_cos();
        Oriented {
            texture: *self,
            along: [c, s],
            per_m: 1.0 / self.scale_m as f64,
        }
    }
}

/// A [`Texture`] with the unit vector along its grain and its inverse period.
#[derive(Clone, Copy)]
struct Oriented {
    texture: Texture,
    along: [f64; 2],
    per_m: f64,
}

impl Oriented {
    fn factor(&self, x: f64, y: f64) -> f32 {
        let t = &self.texture;
        let [c, s] = self.along;
        // Along the grain (u) and across it (v), in periods.
        let (u, v) = ((c * x + s * y) * self.per_m, (-s * x + c * y) * self.per_m);
        let noise = |u: f64, v: f64, salt: u64| value_noise(u, v, t.seed ^ salt);
        let f = match t.kind {
            TextureKind::Wood => {
                let warp = 1.5 * (noise(u / 6.0, v / 2.0, 1) - 0.5);
                let rings = (std::f64::consts::TAU * (v + warp)).sin();
                0.75 * rings + 0.25 * (2.0 * noise(u / 3.0, v * 4.0, 2) - 1.0)
            }
            TextureKind::Cloth => {
                // tanh(3 sin 2πt) by its (3, 2) Padé approximant, within 2 % and far faster.
                let stripe = |t: f64| {
                    let x = (3.0 * (std::f64::consts::TAU * t).sin()).clamp(-3.0, 3.0);
                    x * (27.0 + x * x) / (27.0 + 9.0 * x * x)
                };
                0.5 * (stripe(u) + stripe(v))
            }
            TextureKind::Speckle => {
                let n = 0.65 * noise(u, v, 3) + 0.35 * noise(2.7 * u, 2.7 * v, 4);
                (4.0 * (n - 0.5)).clamp(-1.0, 1.0)
            }
        };
        1.0 + t.contrast * f as f32
    }

    fn factor_filtered(&self, x: f64, y: f64, footprint_m: f64) -> f32 {
        let fade = (1.5 - 2.0 * footprint_m * self.per_m).clamp(0.0, 1.0) as f32;
        if fade == 0.0 {
            return 1.0;
        }
        1.0 + fade * (self.factor(x, y) - 1.0)
    }
}

/// Value noise in [0, 1): a hash per integer lattice point, blended with smoothstep weights.
fn value_noise(x: f64, y: f64, seed: u64) -> f64 {
    let (ix, iy) = (x.floor(), y.floor());
    let (fx, fy) = (x - ix, y - iy);
    let (ix, iy) = (ix as i64, iy as i64);
    let corner = |dx: i64, dy: i64| lattice_hash(ix + dx, iy + dy, seed);
    let smooth = |t: f64| t * t * (3.0 - 2.0 * t);
    let (sx, sy) = (smooth(fx), smooth(fy));
    let top = corner(0, 0) * (1.0 - sx) + corner(1, 0) * sx;
    let bottom = corner(0, 1) * (1.0 - sx) + corner(1, 1) * sx;
    top * (1.0 - sy) + bottom * sy
}

fn lattice_hash(x: i64, y: i64, seed: u64) -> f64 {
    let mut h = (x as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
        ^ (y as u64).wrapping_mul(0xc2b2_ae3d_27d4_eb4f)
        ^ seed;
    h = (h ^ (h >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    h = (h ^ (h >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    h ^= h >> 31;
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// A horizontal plane that receives shadows and textures: the table top or the floor.
#[derive(Debug, Clone, Copy)]
pub struct Plane {
    /// Height in the base frame (m).
    pub z: f64,
    /// The id its pixels carry in the framebuffer.
    pub id: u16,
    pub albedo: [f32; 3],
    pub texture: Option<Texture>,
}

/// The pixels of `camera`'s image whose point on the plane z = `z` lies in the shadow of one
/// of `occluders` (meshes placed in the base frame) under `light`; `None` when the light is
/// too near the horizon ([`MIN_LIGHT_Z`]) for shadows.
pub fn shadow_mask(
    camera: &Camera,
    z: f64,
    occluders: &[(&Mesh, Pose)],
    light: &Light,
) -> Option<Vec<bool>> {
    let l = light.towards_light;
    if l.z < MIN_LIGHT_Z {
        return None;
    }
    let mut shadow = Mesh::default();
    for (mesh, pose) in occluders {
        let mut projected = mesh.transformed(pose);
        for p in &mut projected.positions {
            *p -= (p.z - z as f32).max(0.0) / l.z * l;
        }
        shadow.append(&projected);
    }
    let mut fb = Framebuffer::new(camera.width, camera.height, [0, 0, 0]);
    let material = Material {
        albedo: [1.0; 3],
        id: 1,
        // The projection flips the winding of some triangles: draw both sides.
        cull_back_faces: false,
    };
    fb.draw_mesh(camera, &shadow, &Pose::identity(), &material, light);
    Some(fb.ids.iter().map(|&i| i == 1).collect())
}

/// Re-shades the pixels of `fb` (seen by `camera`) that show `plane`, with its texture,
/// the shadow `mask` (from [`shadow_mask`], of strength `surface.shadow`) and highlights.
pub fn shade_plane(
    fb: &mut Framebuffer,
    camera: &Camera,
    plane: &Plane,
    light: &Light,
    surface: &Surface,
    mask: Option<&[bool]>,
) {
    let r = camera.camera_in_base.rotation.matrix().cast::<f32>();
    let c = camera.camera_in_base.translation.vector.cast::<f32>();
    let l = light.towards_light;
    let tint = Vector3::from(light.tint);
    let base = Vector3::from(plane.albedo).component_mul(&tint);
    let lambert = l.z.max(0.0);
    // Below this n·h the highlight adds under half a level of 255: not computed.
    let cut = (-(510.0 * surface.specular.max(1e-6)).ln() / surface.shininess.max(1e-6)).exp();
    let shininess = surface.shininess.round() as i32;
    let (fx, fy, cx, cy) = (
        camera.fx as f32,
        camera.fy as f32,
        camera.cx as f32,
        camera.cy as f32,
    );
    let plane_z = plane.z as f32;
    let pattern = plane.texture.map(|t| t.oriented());
    for y in 0..fb.height {
        // The pixel's ray in the base frame, at camera depth 1: d(x) = d0 + x·dx.
        let d0 = r * Vector3::new((0.5 - cx) / fx, (y as f32 + 0.5 - cy) / fy, 1.0);
        let dx = r.column(0) / fx;
        for x in 0..fb.width {
            let i = y * fb.width + x;
            if fb.ids[i] != plane.id {
                continue;
            }
            let d = d0 + dx * x as f32;
            if d.z.abs() < 1e-9 {
                continue;
            }
            let t = (plane_z - c.z) / d.z;
            if t <= 0.0 || (fb.inv_depth[i] * t - 1.0).abs() > 1e-3 {
                continue; // not the plane's face (a side, a leg) at this pixel
            }
            let p = c + d * t;
            let norm = d.norm();
            let texture = pattern.map_or(1.0, |tx| {
                // The pixel's footprint on the plane: its angular size times the distance,
                // stretched by the grazing angle.
                let footprint = t * norm / (fx * (d.z / norm).abs().max(0.05));
                tx.factor_filtered(p.x as f64, p.y as f64, footprint as f64)
            });
            let direct = 1.0 - surface.shadow * mask.map_or(0.0, |m| m[i] as u8 as f32);
            let k = light.ambient + light.diffuse * lambert * direct;
            let mut rgb = base * (texture * k);
            if surface.specular > 0.0 && lambert > 0.0 {
                let h = l - d / norm;
                let cos = h.z / h.norm();
                if cos > cut {
                    rgb += tint * (surface.specular * cos.powi(shininess) * direct);
                }
            }
            let px = &mut fb.color[3 * i..3 * i + 3];
            for (o, v) in px.iter_mut().zip(rgb.iter()) {
                *o = (v * 255.0).clamp(0.0, 255.0) as u8;
            }
        }
    }
}
