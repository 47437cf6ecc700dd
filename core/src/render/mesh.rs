//! Triangle meshes tessellated from URDF primitives and scene objects, in their own frame.
//! Triangles wind counter-clockwise seen from outside; normals point outwards.

use std::f32::consts::TAU;

use nalgebra::Vector3;

use crate::robot::Geometry;

/// A triangle mesh with per-vertex normals (metres, the object's own frame).
#[derive(Debug, Clone, Default)]
pub struct Mesh {
    pub positions: Vec<Vector3<f32>>,
    pub normals: Vec<Vector3<f32>>,
    pub triangles: Vec<[u32; 3]>,
}

/// Segments around a cylinder, sphere or capsule.
pub const ROUND_SEGMENTS: usize = 24;

impl Mesh {
    fn vertex(&mut self, p: Vector3<f32>, n: Vector3<f32>) -> u32 {
        self.positions.push(p);
        self.normals.push(n);
        (self.positions.len() - 1) as u32
    }

    /// Appends another mesh.
    pub fn append(&mut self, other: &Mesh) {
        let base = self.positions.len() as u32;
        self.positions.extend_from_slice(&other.positions);
        self.normals.extend_from_slice(&other.normals);
        self.triangles.extend(
            other
                .triangles
                .iter()
                .map(|t| [t[0] + base, t[1] + base, t[2] + base]),
        );
    }

    /// A quad (a, b, c, d counter-clockwise seen from outside) with a flat normal.
    fn quad(&mut self, a: Vector3<f32>, b: Vector3<f32>, c: Vector3<f32>, d: Vector3<f32>) {
        let n = (b - a).cross(&(c - a)).normalize();
        let i = [a, b, c, d].map(|p| self.vertex(p, n));
        self.triangles.push([i[0], i[1], i[2]]);
        self.triangles.push([i[0], i[2], i[3]]);
    }

    /// An axis-aligned box centred on the origin with full edge lengths `size`.
    pub fn cuboid(size: [f32; 3]) -> Mesh {
        let [hx, hy, hz] = size.map(|s| 0.5 * s);
        let v = |x: f32, y: f32, z: f32| Vector3::new(x * hx, y * hy, z * hz);
        let mut m = Mesh::default();
        m.quad(
            v(1., -1., -1.),
            v(1., 1., -1.),
            v(1., 1., 1.),
            v(1., -1., 1.),
        ); // +x
        m.quad(
            v(-1., 1., -1.),
            v(-1., -1., -1.),
            v(-1., -1., 1.),
            v(-1., 1., 1.),
        ); // −x
        m.quad(
            v(1., 1., -1.),
            v(-1., 1., -1.),
            v(-1., 1., 1.),
            v(1., 1., 1.),
        ); // +y
        m.quad(
            v(-1., -1., -1.),
            v(1., -1., -1.),
            v(1., -1., 1.),
            v(-1., -1., 1.),
        ); // −y
        m.quad(
            v(-1., -1., 1.),
            v(1., -1., 1.),
            v(1., 1., 1.),
            v(-1., 1., 1.),
        ); // +z
        m.quad(
            v(-1., 1., -1.),
            v(1., 1., -1.),
            v(1., -1., -1.),
            v(-1., -1., -1.),
        ); // −z
        m
    }

    /// A cylinder along z centred on the origin; smooth sides, flat caps.
    pub fn cylinder(radius: f32, length: f32, segments: usize) -> Mesh {
        let mut m = Mesh::default();
        let h = 0.5 * length;
        let dir = |k: usize| {
            let a = TAU * k as f32 / segments as f32;
            Vector3::new(a.cos(), a.sin(), 0.0)
        };
        for k in 0..segments {
            let (d0, d1) = (dir(k), dir(k + 1));
            let z = Vector3::z();
            let a = m.vertex(d0 * radius - z * h, d0);
            let b = m.vertex(d1 * radius - z * h, d1);
            let c = m.vertex(d1 * radius + z * h, d1);
            let d = m.vertex(d0 * radius + z * h, d0);
            m.triangles.push([a, b, c]);
            m.triangles.push([a, c, d]);
            for (sign, zz) in [(1.0f32, h), (-1.0, -h)] {
                let n = Vector3::new(0.0, 0.0, sign);
                let o = m.vertex(Vector3::new(0.0, 0.0, zz), n);
                let p0 = m.vertex(d0 * radius + Vector3::new(0.0, 0.0, zz), n);
                let p1 = m.vertex(d1 * radius + Vector3::new(0.0, 0.0, zz), n);
                m.triangles
                    .push(if sign > 0.0 { [o, p0, p1] } else { [o, p1, p0] });
            }
        }
        m
    }

    /// A UV sphere centred on `centre`, restricted to polar angles [phi0, phi1] (0 = +z).
    fn sphere_band(
        radius: f32,
        centre: Vector3<f32>,
        phi0: f32,
        phi1: f32,
        segments: usize,
    ) -> Mesh {
        let mut m = Mesh::default();
        let rings = segments / 2;
        let point = |i: usize, k: usize| {
            let phi = phi0 + (phi1 - phi0) * i as f32 / rings as f32;
            let th = TAU * k as f32 / segments as f32;
            Vector3::new(phi.sin() * th.cos(), phi.sin() * th.sin(), phi.cos())
        };
        for i in 0..rings {
            for k in 0..segments {
                let q = [
                    point(i, k),
                    point(i + 1, k),
                    point(i + 1, k + 1),
                    point(i, k + 1),
                ];
                let idx = q.map(|n| m.vertex(centre + n * radius, n));
                m.triangles.push([idx[0], idx[1], idx[2]]);
                m.triangles.push([idx[0], idx[2], idx[3]]);
            }
        }
        m
    }

    /// A sphere centred on the origin.
    pub fn sphere(radius: f32, segments: usize) -> Mesh {
        Self::sphere_band(
            radius,
            Vector3::zeros(),
            0.0,
            std::f32::consts::PI,
            segments,
        )
    }

    /// A capsule along z: a cylinder of `length` with hemispherical caps.
    pub fn capsule(radius: f32, length: f32, segments: usize) -> Mesh {
        let h = 0.5 * length;
        let mut m = Mesh::default();
        let mut side = Self::cylinder(radius, length, segments);
        // Drop the flat caps (every 4th..6th triangle of each segment).
        side.triangles = side
            .triangles
            .chunks(4)
            .flat_map(|c| c[..2].to_vec())
            .collect();
        m.append(&side);
        let half = std::f32::consts::FRAC_PI_2;
        m.append(&Self::sphere_band(
            radius,
            Vector3::new(0.0, 0.0, h),
            0.0,
            half,
            segments,
        ));
        m.append(&Self::sphere_band(
            radius,
            Vector3::new(0.0, 0.0, -h),
            half,
            std::f32::consts::PI,
            segments,
        ));
        m
    }

    /// The mesh of a URDF primitive; `None` for mesh files (not drawn).
    pub fn from_geometry(g: &Geometry) -> Option<Mesh> {
        Some(match *g {
            Geometry::Box { size } => Mesh::cuboid(size.map(|s| s as f32)),
            Geometry::Cylinder { radius, length } => {
                Mesh::cylinder(radius as f32, length as f32, ROUND_SEGMENTS)
            }
            Geometry::Capsule { radius, length } => {
                Mesh::capsule(radius as f32, length as f32, ROUND_SEGMENTS)
            }
            Geometry::Sphere { radius } => Mesh::sphere(radius as f32, ROUND_SEGMENTS),
            Geometry::Mesh { .. } => return None,
        })
    }

    /// The same triangles over the distinct vertices they use: vertices equal bit for bit
    /// in position and normal become one, and vertices no triangle uses are dropped (a
    /// tessellated cylinder repeats each side vertex in two segments and the cap's centre in
    /// every one). Every triangle keeps its corners' values and its place, so whatever is
    /// drawn from the mesh is the same bytes; only the per-vertex work shrinks.
    pub fn compact(&self) -> Mesh {
        let bits = |v: &Vector3<f32>| [v.x, v.y, v.z].map(f32::to_bits);
        let mut index = std::collections::HashMap::new();
        let mut out = Mesh::default();
        let mut remap = |i: u32, out: &mut Mesh| -> u32 {
            let (p, n) = (self.positions[i as usize], self.normals[i as usize]);
            *index
                .entry((bits(&p), bits(&n)))
                .or_insert_with(|| out.vertex(p, n))
        };
        for t in &self.triangles {
            let tri = t.map(|i| remap(i, &mut out));
            out.triangles.push(tri);
        }
        out
    }

    /// A ball holding every vertex: the centre of the vertices' bounding box and the largest
    /// distance from it (m, the mesh's frame; f64, rounded up).
    pub fn bounding_ball(&self) -> (Vector3<f64>, f64) {
        let (mut lo, mut hi) = (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        );
        for p in &self.positions {
            let p = p.cast::<f64>();
            lo = lo.inf(&p);
            hi = hi.sup(&p);
        }
        let centre = 0.5 * (lo + hi);
        let radius = self
            .positions
            .iter()
            .map(|p| (p.cast::<f64>() - centre).norm())
            .fold(0.0, f64::max);
        (centre, radius * (1.0 + 1e-9))
    }

    /// The same mesh with every vertex moved by a rigid transform.
    pub fn transformed(&self, pose: &crate::se3::Pose) -> Mesh {
        let r = pose.rotation.matrix().cast::<f32>();
        let t = pose.translation.vector.cast::<f32>();
        Mesh {
            positions: self.positions.iter().map(|p| r * p + t).collect(),
            normals: self.normals.iter().map(|n| r * n).collect(),
            triangles: self.triangles.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compact_keeps_every_triangle_corner_and_drops_repeats_and_unused_vertices() {
        let capsule = Mesh::capsule(0.04, 0.2, ROUND_SEGMENTS);
        for m in [
            Mesh::cylinder(0.06, 0.12, ROUND_SEGMENTS),
            capsule,
            Mesh::cuboid([0.1, 0.2, 0.3]),
        ] {
            let c = m.compact();
            assert_eq!(c.triangles.len(), m.triangles.len());
            let corner = |m: &Mesh, t: usize, k: usize| {
                let i = m.triangles[t][k] as usize;
                (m.positions[i], m.normals[i])
            };
            for t in 0..m.triangles.len() {
                for k in 0..3 {
                    let (a, b) = (corner(&m, t, k), corner(&c, t, k));
                    assert!(a
                        .0
                        .iter()
                        .chain(a.1.iter())
                        .zip(b.0.iter().chain(b.1.iter()))
                        .all(|(x, y)| x.to_bits() == y.to_bits()));
                }
            }
            // Every vertex is used, and no two are equal bit for bit.
            let mut used = vec![false; c.positions.len()];
            c.triangles
                .iter()
                .flatten()
                .for_each(|&i| used[i as usize] = true);
            assert!(used.iter().all(|&u| u));
            let keys: std::collections::HashSet<_> = (0..c.positions.len())
                .map(|i| {
                    (
                        c.positions[i].map(f32::to_bits),
                        c.normals[i].map(f32::to_bits),
                    )
                })
                .collect();
            assert_eq!(keys.len(), c.positions.len());
        }
        // A tessellated cylinder repeats its side and rim vertices: 240 become 102.
        let cyl = Mesh::cylinder(0.06, 0.12, ROUND_SEGMENTS);
        assert_eq!(
            (cyl.positions.len(), cyl.compact().positions.len()),
            (240, 102)
        );
    }

    #[test]
    fn the_bounding_ball_holds_every_vertex() {
        let m = Mesh::capsule(0.04, 0.2, ROUND_SEGMENTS)
            .transformed(&crate::se3::Pose::translation(0.3, -0.2, 0.1));
        let (c, r) = m.bounding_ball();
        assert!(m
            .positions
            .iter()
            .all(|p| (p.cast::<f64>() - c).norm() <= r));
        // The capsule's ball: centre (0.3, −0.2, 0.1), radius the half length plus the radius.
        assert!((c - Vector3::new(0.3, -0.2, 0.1)).norm() < 1e-6 && (r - 0.14).abs() < 1e-6);
    }
}
