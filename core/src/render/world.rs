//! The meshes of the simulated world, built once per renderer: the robot's visuals, the
//! table with its legs, the floor, the cubes and the distractors (base frame, metres).

use super::mesh::Mesh;
use super::raster::Material;
use crate::robot::RobotModel;
use crate::scene::{Distractor, DistractorShape, WorldConfig};
use crate::se3::Pose;

/// One visual of the robot: its mesh in its attachment's frame and its albedo.
pub(super) struct RobotPart {
    pub attachment: usize,
    pub mesh: Mesh,
    pub albedo: [f32; 3],
    /// A ball holding the mesh ([`Mesh::bounding_ball`]: centre, radius; the mesh's frame).
    pub ball: (nalgebra::Vector3<f64>, f64),
}

/// The robot's visuals, each attached to its link's frame.
pub(super) fn robot_parts(model: &RobotModel) -> Vec<RobotPart> {
    let mut parts = Vec::new();
    for vis in &model.visuals {
        let Some(attachment) = model.attachments.iter().position(|a| a.link == vis.link) else {
            continue;
        };
        let Some(mesh) = Mesh::from_geometry(&vis.geometry) else {
            continue;
        };
        // Compacted once here: the same triangles over fewer vertices ([`Mesh::compact`]).
        let mesh = mesh.transformed(&vis.origin).compact();
        parts.push(RobotPart {
            attachment,
            ball: mesh.bounding_ball(),
            mesh,
            albedo: [vis.rgba[0] as f32, vis.rgba[1] as f32, vis.rgba[2] as f32],
        });
    }
    parts
}

/// The floor and the table with its four legs (base frame; the table top at z = 0).
pub(super) fn world_meshes(w: &WorldConfig) -> (Mesh, Mesh) {
    let floor_z = -w.table_height;
    let floor =
        Mesh::cuboid([12.0, 12.0, 0.02]).transformed(&Pose::translation(0.5, 0.0, floor_z - 0.01));
    let mut table = Mesh::cuboid([
        (w.table_x[1] - w.table_x[0]) as f32,
        (w.table_y[1] - w.table_y[0]) as f32,
        w.table_thickness as f32,
    ])
    .transformed(&Pose::translation(
        0.5 * (w.table_x[0] + w.table_x[1]),
        0.5 * (w.table_y[0] + w.table_y[1]),
        -0.5 * w.table_thickness,
    ));
    let leg_h = w.table_height - w.table_thickness;
    for x in [w.table_x[0] + 0.05, w.table_x[1] - 0.05] {
        for y in [w.table_y[0] + 0.05, w.table_y[1] - 0.05] {
            table.append(
                &Mesh::cuboid([0.05, 0.05, leg_h as f32]).transformed(&Pose::translation(
                    x,
                    y,
                    -w.table_thickness - 0.5 * leg_h,
                )),
            );
        }
    }
    (floor, table)
}

/// The mesh of a distractor in its own frame (centred, its base at −height/2) and its height.
pub(super) fn distractor_mesh(d: &Distractor) -> (Mesh, f64) {
    match d.shape {
        DistractorShape::Box([x, y, z]) => (Mesh::cuboid([x as f32, y as f32, z as f32]), z),
        DistractorShape::Cylinder { radius, height } => (
            Mesh::cylinder(radius as f32, height as f32, super::ROUND_SEGMENTS),
            height,
        ),
    }
}

/// The unit cube scaled to edge `e`.
pub(super) fn scale_mesh(m: &Mesh, e: f32) -> Mesh {
    Mesh {
        positions: m.positions.iter().map(|p| p * e).collect(),
        normals: m.normals.clone(),
        triangles: m.triangles.clone(),
    }
}

/// A closed mesh's material: back faces culled.
pub(super) fn opaque(albedo: [f32; 3], id: u16) -> Material {
    Material {
        albedo,
        id,
        cull_back_faces: true,
    }
}
