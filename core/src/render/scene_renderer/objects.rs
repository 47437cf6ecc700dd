//! What [`SceneRenderer`] draws, placed in the base frame: the arm's parts, and the cubes,
//! distractors, table and floor (the static layer's objects), each with its material and id.

use std::borrow::Cow;

use nalgebra::{Translation3, Vector3};

use super::{ids, SceneRenderer, SceneState};
use crate::render::mesh::Mesh;
use crate::render::raster::Material;
use crate::render::world::{distractor_mesh, opaque, scale_mesh};
use crate::se3::Pose;

/// A mesh placed in the base frame (borrowed from the renderer, or built for this drawing),
/// with its material.
pub(super) type Placed<'m> = (Cow<'m, Mesh>, Pose, Material);

impl SceneRenderer {
    /// The arm's parts placed in the base frame, with their materials, in `self.parts`' order.
    pub(super) fn arm_objects<'m>(&'m self, state: &SceneState) -> Vec<Placed<'m>> {
        let a = state.appearance;
        let poses = self.link_poses(state.theta, state.gripper_opening);
        self.parts
            .iter()
            .map(|p| {
                let albedo = [0, 1, 2].map(|k| (p.albedo[k] * a.robot_tint[k]).min(1.0));
                let m = opaque(albedo, ids::ROBOT + p.attachment as u16);
                (Cow::Borrowed(&p.mesh), poses[p.attachment], m)
            })
            .collect()
    }

    /// The cubes, the distractors, the table and the floor, placed in the base frame, with
    /// their materials, in that order.
    pub(super) fn static_objects<'m>(&'m self, state: &SceneState) -> Vec<Placed<'m>> {
        let a = state.appearance;
        let mut out = Vec::new();
        for (i, c) in state.cubes.iter().enumerate() {
            let [x, y, z] = c.centre();
            let yaw = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), c.yaw);
            let pose = Pose::from_parts(Translation3::new(x, y, z), yaw);
            let scaled = scale_mesh(&self.cube, c.edge as f32);
            out.push((
                Cow::Owned(scaled),
                pose,
                opaque(a.cube, ids::CUBE + i as u16),
            ));
        }
        for (i, d) in state.distractors.iter().enumerate() {
            let (mesh, height) = distractor_mesh(d);
            let yaw = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), d.yaw);
            let [x, y] = d.position_xy;
            let pose = Pose::from_parts(Translation3::new(x, y, 0.5 * height), yaw);
            let m = opaque(d.albedo, ids::DISTRACTOR + i as u16);
            out.push((Cow::Owned(mesh), pose, m));
        }
        let id = Pose::identity();
        out.push((Cow::Borrowed(&self.table), id, opaque(a.table, ids::TABLE)));
        out.push((Cow::Borrowed(&self.floor), id, opaque(a.floor, ids::FLOOR)));
        out
    }
}
