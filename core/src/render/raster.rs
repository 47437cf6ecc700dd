//! The rasteriser: triangles → colour, depth and object-id buffers.
//!
//! Pipeline of [`Framebuffer::draw_mesh`]: object → camera frame (rigid transform) → clip
//! against the near plane → project (pinhole) → bounding box → barycentric edge functions →
//! depth test on 1/z (perspective-correct) → Lambert + ambient shading interpolated from the
//! vertices (Gouraud) → write.

use nalgebra::Vector3;

use super::camera::Camera;
use super::image::RgbImage;
use super::mesh::Mesh;
use super::span::{draw_span, Paint, Row};
use crate::se3::Pose;

/// Near clipping distance along the optical axis (m).
pub const NEAR: f32 = 0.01;

/// A directional light plus ambient term, in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Light {
    /// Unit vector from the scene towards the light.
    pub towards_light: Vector3<f32>,
    /// Diffuse (Lambert) and ambient intensities, and the light's RGB tint.
    pub diffuse: f32,
    pub ambient: f32,
    pub tint: [f32; 3],
}

/// What to draw a mesh with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Linear albedo in [0, 1].
    pub albedo: [f32; 3],
    /// Object id written to the id buffer (0 is the background).
    pub id: u16,
    /// Skip triangles facing away from the camera (closed meshes).
    pub cull_back_faces: bool,
}

/// Colour (RGB8), depth (1/z, 0 = nothing) and object-id buffers of one image.
#[derive(Debug, Clone)]
pub struct Framebuffer {
    pub width: usize,
    pub height: usize,
    pub color: Vec<u8>,
    pub inv_depth: Vec<f32>,
    pub ids: Vec<u16>,
    /// The pixels drawn, `[x0, y0, x1, y1)` (the whole image unless [`Self::set_clip`]).
    clip: [usize; 4],
    /// Ids under this are a pre-drawn layer's ([`Self::draw_over`]); 0: none.
    layer_below: u16,
}

#[derive(Clone, Copy)]
struct ClipVertex {
    p: Vector3<f32>, // camera frame
    shade: Vector3<f32>,
}

impl Framebuffer {
    /// A framebuffer cleared to `background`.
    pub fn new(width: usize, height: usize, background: [u8; 3]) -> Self {
        Framebuffer {
            width,
            height,
            color: background.repeat(width * height),
            inv_depth: vec![0.0; width * height],
            ids: vec![0; width * height],
            clip: [0, 0, width, height],
            layer_below: 0,
        }
    }

    /// Puts `layer`'s pixels (the same size; its objects with ids in 1..`below`) inside the
    /// clip, to draw over: from now on a triangle also takes a layer pixel whose 1/z it ties.
    /// Drawing objects A over a layer of objects B then writes the bytes that drawing A and
    /// then B into an empty framebuffer does, where a tie keeps the first drawn (A):
    /// B's winner at a pixel is the same with or without A before it, and it stays only
    /// where it is strictly nearer than A's. (Every id of A must be `below` or more.)
    pub fn draw_over(&mut self, layer: &Framebuffer, below: u16) {
        assert!(layer.width == self.width && layer.height == self.height);
        let [x0, y0, x1, y1] = self.clip;
        for y in y0..y1 {
            let (a, e) = (y * self.width + x0, y * self.width + x1);
            self.inv_depth[a..e].copy_from_slice(&layer.inv_depth[a..e]);
            self.ids[a..e].copy_from_slice(&layer.ids[a..e]);
            self.color[3 * a..3 * e].copy_from_slice(&layer.color[3 * a..3 * e]);
        }
        self.layer_below = below;
    }

    /// Draws only the pixels in `[x0, y0, x1, y1)` (clamped to the image) from now on; the
    /// rest keep the background. Each pixel drawn gets the same arithmetic, so the same
    /// bytes, as without the clip: the rows are independent, and a row's running
    /// barycentrics are still summed from where the triangle's span starts.
    pub fn set_clip(&mut self, [x0, y0, x1, y1]: [usize; 4]) {
        let (x1, y1) = (x1.min(self.width), y1.min(self.height));
        self.clip = [x0.min(x1), y0.min(y1), x1, y1];
    }

    /// The colour buffer as an image and the id buffer (moves, no copy).
    pub fn into_parts(self) -> (RgbImage, Vec<u16>) {
        let image = RgbImage {
            width: self.width,
            height: self.height,
            data: self.color,
        };
        (image, self.ids)
    }

    /// The colour buffer as an image (moves, no copy).
    pub fn into_image(self) -> RgbImage {
        RgbImage {
            width: self.width,
            height: self.height,
            data: self.color,
        }
    }

    /// Whether a ball of `radius` (m) about `centre` (base frame) lies wholly outside what
    /// this framebuffer draws through `camera`: behind the near plane, or beyond one side of
    /// the pyramid through the clip rectangle widened by [`CULL_MARGIN_PX`]. Every point of
    /// such a ball, and so every triangle inside it and every polygon the near-plane clip cuts
    /// from one, projects outside the clip, so drawing it writes nothing: skipping it leaves
    /// every byte as it was. The margin covers the f32 rounding of the raster's projections.
    pub fn ball_outside(
        &self,
        camera: &Camera,
        centre: &nalgebra::Point3<f64>,
        radius: f64,
    ) -> bool {
        let c = camera.camera_in_base.inverse() * centre;
        let r = radius * (1.0 + 1e-6) + 1e-6;
        if c.z + r < NEAR as f64 {
            return true;
        }
        let [x0, y0, x1, y1] = self.clip.map(|v| v as f64);
        let m = CULL_MARGIN_PX;
        // Inside the side through pixel column (row) e: f·x − (e − c₀)·z ≥ 0 (left, top) or
        // ≤ 0 (right, bottom) for z > 0; the ball is beyond it if its centre's signed distance
        // to that plane through the optical centre is more than r on the outside.
        let beyond = |f: f64, p: f64, z: f64, e: f64, c0: f64, outside_sign: f64| {
            let a = e - c0;
            outside_sign * (f * p - a * z) > r * (f * f + a * a).sqrt()
        };
        beyond(camera.fx, c.x, c.z, x0 - m, camera.cx, -1.0)
            || beyond(camera.fx, c.x, c.z, x1 + m, camera.cx, 1.0)
            || beyond(camera.fy, c.y, c.z, y0 - m, camera.cy, -1.0)
            || beyond(camera.fy, c.y, c.z, y1 + m, camera.cy, 1.0)
    }

    /// Draws `mesh` placed at `mesh_in_base`, seen by `camera` (matte: Lambert + ambient).
    pub fn draw_mesh(
        &mut self,
        camera: &Camera,
        mesh: &Mesh,
        mesh_in_base: &Pose,
        material: &Material,
        light: &Light,
    ) {
        self.draw_mesh_glossy(camera, mesh, mesh_in_base, material, light, [0.0, 1.0]);
    }

    /// [`Self::draw_mesh`] with a Blinn–Phong highlight `k_s (n·h)^m` of `[k_s, m]` added at
    /// each vertex in the light's tint (h: the half vector of the light and the direction to
    /// the camera); `k_s = 0` is exactly `draw_mesh`.
    pub fn draw_mesh_glossy(
        &mut self,
        camera: &Camera,
        mesh: &Mesh,
        mesh_in_base: &Pose,
        material: &Material,
        light: &Light,
        [ks, shininess]: [f32; 2],
    ) {
        let cam_from_mesh = camera.camera_in_base.inverse() * mesh_in_base;
        let r = cam_from_mesh.rotation.matrix().cast::<f32>();
        let t = cam_from_mesh.translation.vector.cast::<f32>();
        let r_base = mesh_in_base.rotation.matrix().cast::<f32>();
        let t_base = mesh_in_base.translation.vector.cast::<f32>();
        let eye = camera.camera_in_base.translation.vector.cast::<f32>();
        let albedo = Vector3::from(material.albedo);
        let tint = Vector3::from(light.tint);
        let verts: Vec<ClipVertex> = mesh
            .positions
            .iter()
            .zip(&mesh.normals)
            .map(|(p, n)| {
                let n_base = r_base * n;
                let lambert = n_base.dot(&light.towards_light).max(0.0);
                let k = light.ambient + light.diffuse * lambert;
                let mut shade = albedo.component_mul(&tint) * k * 255.0;
                if ks > 0.0 && lambert > 0.0 {
                    let to_eye = (eye - (r_base * p + t_base)).normalize();
                    let h = (light.towards_light + to_eye).normalize();
                    shade += tint * (ks * n_base.dot(&h).max(0.0).powf(shininess) * 255.0);
                }
                ClipVertex {
                    p: r * p + t,
                    shade,
                }
            })
            .collect();
        let cam = (
            camera.fx as f32,
            camera.fy as f32,
            camera.cx as f32,
            camera.cy as f32,
        );
        for tri in &mesh.triangles {
            let v = [
                verts[tri[0] as usize],
                verts[tri[1] as usize],
                verts[tri[2] as usize],
            ];
            if material.cull_back_faces {
                // Back face: the triangle's outward normal points away from the optical centre.
                let n = (v[1].p - v[0].p).cross(&(v[2].p - v[0].p));
                if n.dot(&v[0].p) >= 0.0 {
                    continue;
                }
            }
            let inside = v.iter().filter(|x| x.p.z >= NEAR).count();
            match inside {
                3 => self.raster(cam, &v, material.id),
                0 => {}
                _ => {
                    let poly = clip_near(&v);
                    for k in 1..poly.len() - 1 {
                        self.raster(cam, &[poly[0], poly[k], poly[k + 1]], material.id);
                    }
                }
            }
        }
    }

    /// Rasterises one triangle that lies entirely in front of the near plane.
    fn raster(&mut self, (fx, fy, cx, cy): (f32, f32, f32, f32), v: &[ClipVertex; 3], id: u16) {
        // Screen position (pixels) and 1/z of each vertex.
        let s: [[f32; 3]; 3] = std::array::from_fn(|i| {
            let w = 1.0 / v[i].p.z;
            [fx * v[i].p.x * w + cx, fy * v[i].p.y * w + cy, w]
        });
        let edge = |a: &[f32; 3], b: &[f32; 3], x: f32, y: f32| {
            (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0])
        };
        let area = edge(&s[0], &s[1], s[2][0], s[2][1]);
        if area.abs() < 1e-12 {
            return;
        }
        let inv_area = 1.0 / area;
        let min_x = s.iter().map(|p| p[0]).fold(f32::INFINITY, f32::min);
        let max_x = s.iter().map(|p| p[0]).fold(f32::NEG_INFINITY, f32::max);
        let min_y = s.iter().map(|p| p[1]).fold(f32::INFINITY, f32::min);
        let max_y = s.iter().map(|p| p[1]).fold(f32::NEG_INFINITY, f32::max);
        // Pixels whose centres (x + 0.5, y + 0.5) may be covered.
        let x0 = ceil(min_x - 0.5).max(0.0) as i64;
        let x1 = (floor(max_x - 0.5) as i64).min(self.width as i64 - 1);
        let [cx0, cy0, cx1, cy1] = self.clip.map(|c| c as i64);
        let y0 = (ceil(min_y - 0.5).max(0.0) as i64).max(cy0);
        let y1 = (floor(max_y - 0.5) as i64).min(cy1 - 1);
        if x0 > x1 || y0 > y1 || cx0.max(x0) > x1.min(cx1 - 1) {
            return;
        }
        // Barycentric weights are affine in (x, y): b_i = a_i x + b_i y + c_i (normalised).
        let coef = |a: &[f32; 3], b: &[f32; 3]| {
            let ex = -(b[1] - a[1]) * inv_area;
            let ey = (b[0] - a[0]) * inv_area;
            let e0 = edge(a, b, 0.0, 0.0) * inv_area;
            (ex, ey, e0)
        };
        let l = [coef(&s[1], &s[2]), coef(&s[2], &s[0]), coef(&s[0], &s[1])];
        let w = [s[0][2], s[1][2], s[2][2]];
        let paint = Paint::new(w, [v[0].shade, v[1].shade, v[2].shade], id);
        let db = l.map(|(ex, _, _)| ex);
        for y in y0..=y1 {
            let py = y as f32 + 0.5;
            // Barycentrics at the centre of pixel 0 of this row; b_i(x) = b0_i + db_i (x + 0.5).
            let b0 = l.map(|(ex, ey, e0)| ey * py + e0 + 0.5 * ex);
            let Some((lo, hi)) = covered_span(b0, db, x0, x1) else {
                continue;
            };
            let row = y as usize * self.width;
            // The clip's columns: drawn from `start`; the running sums still start at `lo`.
            let (start, mut hi) = (lo.max(cx0 as usize), hi.min(cx1 as usize - 1));
            if start > hi {
                continue;
            }
            // The pixels at the span's end that already hold something nearer than the
            // triangle can be anywhere on it would fail the depth test: the span stops before
            // them, and a span of such pixels only is not visited. (Its start stays, so the
            // running barycentrics are summed from the same pixel; the bound holds from `lo`.)
            // (Over a layer the cut is not made: there a tie with the layer is drawn.)
            if self.layer_below == 0 && hi - start + 1 >= OCCLUSION_MIN_SPAN {
                let nearest = row_inv_z_bound(b0, db, w, lo, hi);
                match last_below(&self.inv_depth[row + start..=row + hi], nearest) {
                    Some(k) => hi = start + k,
                    None => continue,
                }
            }
            let xf = lo as f32;
            let mut b = [b0[0] + db[0] * xf, b0[1] + db[1] * xf, b0[2] + db[2] * xf];
            for _ in lo..start {
                b[0] += db[0];
                b[1] += db[1];
                b[2] += db[2];
            }
            let (a, e) = (row + start, row + hi + 1);
            let pixels = Row {
                depth: &mut self.inv_depth[a..e],
                ids: &mut self.ids[a..e],
                color: &mut self.color[3 * a..3 * e],
            };
            draw_span(b, db, &paint, pixels, self.layer_below);
        }
    }
}

/// Pixels by which [`Framebuffer::ball_outside`] widens the clip rectangle.
pub const CULL_MARGIN_PX: f64 = 2.0;

/// Spans shorter than this are drawn without the occlusion test of [`row_inv_z_bound`]: the
/// test would cost more than the pixels.
const OCCLUSION_MIN_SPAN: usize = 16;

/// An upper bound on every 1/z that [`Framebuffer::raster`] computes on a row's covered pixels
/// in `lo..=hi`, from the row's barycentrics at pixel 0 (`b0`), their step `db` and the vertices'
/// 1/z `w`. The raster loop sets b_i(lo) = b0_i + db_i·lo and adds db_i once per pixel, in f32;
/// the exact affine β_i(x) = b0_i + db_i·x differs from that by at most ε(|b0_i| + 2|db_i| hi)
/// plus ε·max|β_i| per step. At a covered pixel every b_i ≥ 0, so its 1/z = Σ b_i w_i (3
/// roundings) is at most the affine Σ β_i w_i, whose largest value on the span is at one of its
/// ends (computed in f64), plus w_i times those errors. The bound takes each error twice.
fn row_inv_z_bound(b0: [f32; 3], db: [f32; 3], w: [f32; 3], lo: usize, hi: usize) -> f64 {
    let eps = f32::EPSILON as f64;
    let (lo, hi) = (lo as f64, hi as f64);
    let steps = hi - lo + 2.0;
    let beta = |i: usize, x: f64| b0[i] as f64 + db[i] as f64 * x;
    let z = |x: f64| (0..3).map(|i| beta(i, x) * w[i] as f64).sum::<f64>();
    let mut bound = z(lo).max(z(hi));
    for i in 0..3 {
        let big = beta(i, lo).abs().max(beta(i, hi).abs());
        let err = eps * ((b0[i] as f64).abs() + 2.0 * (db[i] as f64).abs() * hi + steps * big);
        bound += 2.0 * w[i] as f64 * (err + 3.0 * eps * (big + err));
    }
    bound + 1e-9 * bound.abs()
}

/// The index of the last entry of `d` below `bound`, if any: eight entries at a time from the
/// end, so a run of entries at or above it costs a compare per lane. An f32 is below the f64
/// `bound` exactly when it is below the least f32 at or above `bound` ([`f32_at_or_above`]), so
/// the lanes compare in f32.
#[inline]
fn last_below(d: &[f32], bound: f64) -> Option<usize> {
    let c = f32_at_or_above(bound);
    let below = |x: f32| x < c;
    let tail = d.len() % 8;
    if let Some(k) = d[d.len() - tail..].iter().rposition(|&x| below(x)) {
        return Some(d.len() - tail + k);
    }
    for (c, chunk) in d[..d.len() - tail].chunks_exact(8).enumerate().rev() {
        if chunk.iter().fold(false, |any, &x| any | below(x)) {
            return chunk.iter().rposition(|&x| below(x)).map(|k| 8 * c + k);
        }
    }
    None
}

/// The least f32 at or above `v` (+∞ above the largest f32, NaN for NaN).
fn f32_at_or_above(v: f64) -> f32 {
    let f = v as f32;
    if (f as f64) >= v || f.is_nan() {
        return f;
    }
    // f < v: the next f32 up (f is finite here, or −∞ below the least f32).
    if f == f32::NEG_INFINITY {
        f32::MIN
    } else if f == 0.0 {
        f32::from_bits(1)
    } else if f > 0.0 {
        f32::from_bits(f.to_bits() + 1)
    } else {
        f32::from_bits(f.to_bits() - 1)
    }
}

/// The pixel columns of a row in [x0, x1] that may be inside the triangle, from the three
/// affine barycentrics b_i(x) = b0_i + db_i x (one pixel of slack each side; the per-pixel
/// test stays exact).
#[inline]
fn covered_span(b0: [f32; 3], db: [f32; 3], x0: i64, x1: i64) -> Option<(usize, usize)> {
    let (mut lo, mut hi) = (x0 as f32, x1 as f32);
    for i in 0..3 {
        if db[i] > 0.0 {
            lo = lo.max(floor(-b0[i] / db[i]) - 1.0);
        } else if db[i] < 0.0 {
            hi = hi.min(ceil(-b0[i] / db[i]) + 1.0);
        } else if b0[i] < 0.0 {
            return None;
        }
    }
    (lo <= hi).then_some((lo as usize, hi as usize))
}

/// Every f32 of magnitude 2²³ or more is an integer.
const INTEGRAL: f32 = 8_388_608.0;

/// `v.floor()` without the call into libm that x86-64's baseline instruction set needs: the
/// same value (a zero's sign aside), by truncation where |v| < 2²³ (NaN and ±∞ pass through).
#[inline(always)]
fn floor(v: f32) -> f32 {
    if v.abs() < INTEGRAL {
        let t = v as i32 as f32;
        if t > v {
            t - 1.0
        } else {
            t
        }
    } else {
        v
    }
}

/// `v.ceil()` as [`floor`] gives `v.floor()`.
#[inline(always)]
fn ceil(v: f32) -> f32 {
    if v.abs() < INTEGRAL {
        let t = v as i32 as f32;
        if t < v {
            t + 1.0
        } else {
            t
        }
    } else {
        v
    }
}

/// Sutherland–Hodgman clip of a triangle against z ≥ NEAR (camera frame).
fn clip_near(v: &[ClipVertex; 3]) -> Vec<ClipVertex> {
    let mut out = Vec::with_capacity(4);
    for i in 0..3 {
        let (a, b) = (v[i], v[(i + 1) % 3]);
        let (ina, inb) = (a.p.z >= NEAR, b.p.z >= NEAR);
        if ina {
            out.push(a);
        }
        if ina != inb {
            let t = (NEAR - a.p.z) / (b.p.z - a.p.z);
            out.push(ClipVertex {
                p: a.p + (b.p - a.p) * t,
                shade: a.shade + (b.shade - a.shade) * t,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ball_culled_as_outside_the_clip_draws_nothing_there_and_balls_in_view_are_kept() {
        use crate::render::{Camera, CameraConfig, Mesh};
        use nalgebra::{Point3, Vector3};
        let camera = Camera::from_config(&CameraConfig::default());
        let light = Light {
            towards_light: Vector3::new(0.3, 0.2, 0.9).normalize(),
            diffuse: 0.7,
            ambient: 0.3,
            tint: [1.0; 3],
        };
        let material = Material {
            albedo: [0.8, 0.2, 0.2],
            id: 7,
            cull_back_faces: false,
        };
        let sphere = Mesh::sphere(0.05, 12);
        let (centre, radius) = sphere.bounding_ball();
        let clip = [500, 300, 700, 450];
        let (mut culled, mut kept) = (0, 0);
        // A grid of ball positions over and around the workspace, some behind the camera.
        for i in 0..21 {
            for j in 0..21 {
                for z in [-0.3, 0.0, 0.4, 2.0] {
                    let at = Pose::translation(-1.0 + 0.15 * i as f64, -1.5 + 0.15 * j as f64, z);
                    let mut fb = Framebuffer::new(camera.width, camera.height, [0; 3]);
                    fb.set_clip(clip);
                    let ball_centre = at * Point3::from(centre);
                    let outside = fb.ball_outside(&camera, &ball_centre, radius);
                    fb.draw_mesh(&camera, &sphere, &at, &material, &light);
                    let drawn = fb.ids.contains(&7);
                    if outside {
                        culled += 1;
                        assert!(!drawn, "culled ball at {:?} drew pixels", at.translation);
                    } else if drawn {
                        kept += 1;
                    }
                    // Never culled when its centre projects into the clip.
                    if let Some([u, v]) = camera.project(&ball_centre) {
                        let inside = (500.0..700.0).contains(&u) && (300.0..450.0).contains(&v);
                        assert!(!(inside && outside), "{u} {v}");
                    }
                }
            }
        }
        // Most of the grid lies outside the 200 × 150 px clip; some of it draws there.
        assert!(culled > 1000 && kept > 10, "culled {culled}, kept {kept}");
    }

    #[test]
    fn floor_and_ceil_equal_libm_on_every_kind_of_value() {
        let mut values = vec![0.0, -0.0, 0.5, -0.5, 1.0, -1.0, 2.5, -2.5, 1e-30, -1e-30];
        values.extend([
            INTEGRAL,
            -INTEGRAL,
            INTEGRAL - 0.5,
            0.5 - INTEGRAL,
            1e20,
            -1e20,
        ]);
        values.extend([f32::MAX, f32::MIN, f32::INFINITY, f32::NEG_INFINITY]);
        let mut x = 0x1234_5678u32;
        for _ in 0..100_000 {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            let v = f32::from_bits(x);
            if v.is_finite() {
                values.push(v);
                values.push(v.rem_euclid(4096.0) - 2048.0);
            }
        }
        for v in values {
            assert_eq!(floor(v), v.floor(), "floor({v:e})");
            assert_eq!(ceil(v), v.ceil(), "ceil({v:e})");
        }
        assert!(floor(f32::NAN).is_nan() && ceil(f32::NAN).is_nan());
    }

    #[test]
    fn last_below_is_the_last_index_under_the_bound() {
        for len in 0..40 {
            for hole in 0..=len {
                // All entries at the bound except (when hole < len) one below it at `hole`.
                let mut d = vec![1.0f32; len];
                if hole < len {
                    d[hole] = 0.5;
                }
                let want = (hole < len).then_some(hole);
                assert_eq!(last_below(&d, 1.0), want, "len {len}, hole {hole}");
                assert_eq!(last_below(&d, 1.0 + 1e-9), (len > 0).then(|| len - 1));
            }
        }
    }

    /// An f32 is below an f64 exactly when it is below the f32 bound, on values within a few
    /// f32 steps of each other, both signs, zeros, subnormals and the ends of the range.
    #[test]
    fn the_f32_bound_orders_f32s_as_the_f64_bound_does() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let specials = [
            0.0,
            -0.0,
            1e-45,
            -1e-45,
            1e-39,
            f64::MAX,
            -f64::MAX,
            f64::INFINITY,
        ];
        let mut bounds: Vec<f64> = specials.to_vec();
        bounds.push(f32::MAX as f64 * (1.0 + 1e-12));
        bounds.push(f32::MIN as f64 * (1.0 + 1e-12));
        for _ in 0..20_000 {
            let v: f64 = rng.random_range(-4.0..4.0) * 10f64.powi(rng.random_range(-3..4));
            bounds.push(v);
            bounds.push(v as f32 as f64);
        }
        for &v in &bounds {
            let c = f32_at_or_above(v);
            assert!(c as f64 >= v, "{v}: {c}");
            let f = v as f32;
            for k in -3i32..=3 {
                for x in [f, c, -f, f32::MIN, f32::MAX, 0.0, -0.0] {
                    let x = if x.is_finite() && x != 0.0 {
                        f32::from_bits((x.to_bits() as i64 + k as i64).max(0) as u32)
                    } else {
                        x
                    };
                    assert_eq!(
                        (x as f64) < v,
                        x < c,
                        "x {x:e}, bound {v:e}, f32 bound {c:e}"
                    );
                }
            }
        }
        assert!(f32_at_or_above(f64::NAN).is_nan());
    }

    #[test]
    fn the_row_bound_holds_over_the_rasters_own_running_sums() {
        // Long spans of steep and shallow barycentrics, in the order the raster loop adds.
        let mut x = 0x9e37_79b9u32;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            (x as f32 / u32::MAX as f32) * 2.0 - 1.0
        };
        for _ in 0..2000 {
            let scale = 10f32.powf(3.0 * next());
            let b0 = [next() * scale, next() * scale, next() * scale];
            let db = [next() * 0.05, next() * 0.05, next() * 0.05];
            let w = [next().abs() * 100.0, next().abs() * 2.0, next().abs()];
            let lo = (next().abs() * 500.0) as usize;
            let hi = lo + (next().abs() * 1500.0) as usize;
            let bound = row_inv_z_bound(b0, db, w, lo, hi);
            let xf = lo as f32;
            let mut b = [b0[0] + db[0] * xf, b0[1] + db[1] * xf, b0[2] + db[2] * xf];
            for _ in lo..=hi {
                if b.iter().all(|&v| v >= 0.0) {
                    let inv_z = b[0] * w[0] + b[1] * w[1] + b[2] * w[2];
                    assert!((inv_z as f64) <= bound, "{inv_z} > {bound}");
                }
                for i in 0..3 {
                    b[i] += db[i];
                }
            }
        }
    }
}
