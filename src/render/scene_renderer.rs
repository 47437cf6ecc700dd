//! Draws the whole simulated scene — floor, table, cubes, the UR5 and its gripper — from the
//! paper's camera, as the raw frame, the global view and the local view (section III-D).

use std::path::Path;

use nalgebra::{Point3, Translation3, Vector3};
use serde::{Deserialize, Serialize};

use super::appearance::{add_noise, Appearance};
use super::camera::{Camera, CameraConfig};
use super::image::RgbImage;
use super::mesh::Mesh;
use super::raster::{Framebuffer, Material};
use crate::clf::Cube;
use crate::robot::{JointAngles, RobotModel, UrGeometry};
use crate::scene::WorldConfig;
use crate::se3::Pose;
use crate::{Error, Result};

/// Object ids in the id buffer.
pub mod ids {
    pub const BACKGROUND: u16 = 0;
    pub const FLOOR: u16 = 1;
    pub const TABLE: u16 = 2;
    /// Cube i has id `CUBE + i`.
    pub const CUBE: u16 = 10;
    /// Robot link attachment k has id `ROBOT + k`.
    pub const ROBOT: u16 = 100;
}

/// How the global and local views are made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ViewMode {
    /// Render each view directly through an adjusted projection, supersampled (fast).
    #[default]
    Direct,
    /// Render the raw frame, then resize it (global) or crop and upscale it (local): the
    /// paper's definition, about 10× slower.
    FromRaw,
}

/// Network input views.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ViewConfig {
    /// N of the N × N network input (paper: 224).
    pub size: usize,
    /// Side of the square local crop in raw pixels (paper: 130).
    pub local_crop: usize,
    /// Supersampling factor of direct rendering (1 = none).
    pub supersample: usize,
    pub mode: ViewMode,
}

impl Default for ViewConfig {
    fn default() -> Self {
        ViewConfig {
            size: 224,
            local_crop: 130,
            supersample: 2,
            mode: ViewMode::Direct,
        }
    }
}

/// The simulation's fixed set-up: world geometry, camera and views (`configs/sim.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    pub world: WorldConfig,
    pub camera: CameraConfig,
    pub views: ViewConfig,
}

impl SimConfig {
    /// Reads a TOML file; missing tables and keys take their defaults.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        crate::io::parse_toml(&text, path)
    }
}

/// Which image to make.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum View {
    /// The full camera frame (1280 × 768 by default).
    Raw,
    /// The whole frame at N × N.
    Global,
    /// The `local_crop` square centred on the projected tool frame, at N × N.
    Local,
}

/// The state to draw.
#[derive(Debug, Clone, Copy)]
pub struct SceneState<'a> {
    pub theta: &'a JointAngles,
    pub cubes: &'a [Cube],
    /// Per-finger opening (m).
    pub gripper_opening: f64,
    pub appearance: &'a Appearance,
}

/// A rendered view with its buffers.
#[derive(Debug, Clone)]
pub struct Rendered {
    pub image: RgbImage,
    /// Object ids per pixel (see [`ids`]); at the rendered resolution before supersampling
    /// is resolved, so `ids.len() = (s·w) · (s·h)`, with `ids_width` the row length.
    pub ids: Vec<u16>,
    pub ids_width: usize,
    /// The camera that produced the image (before supersampling).
    pub camera: Camera,
}

struct RobotPart {
    attachment: usize,
    mesh: Mesh,
    albedo: [f32; 3],
}

/// Renders scenes for one robot, world and camera.
pub struct SceneRenderer {
    pub model: RobotModel,
    pub config: SimConfig,
    pub camera: Camera,
    parts: Vec<RobotPart>,
    floor: Mesh,
    table: Mesh,
    cube: Mesh,
    /// Which attachments hang below the flange (the gripper).
    gripper_attachments: Vec<bool>,
}

impl SceneRenderer {
    /// Builds the meshes once. Checks the world against the robot (reachability, see
    /// [`WorldConfig::validate`]).
    pub fn new(model: RobotModel, config: SimConfig) -> Result<Self> {
        if let Ok(ur) = UrGeometry::from_chain(&model.chain) {
            config.world.validate(&ur, "sim config [world]")?;
        }
        let v = &config.views;
        if v.size == 0 || v.local_crop == 0 || v.supersample == 0 || v.supersample > 8 {
            return Err(Error::InvalidFile {
                path: "sim config [views]".into(),
                field: "size/local_crop/supersample".into(),
                message: format!("{v:?}: sizes must be positive, supersample in 1..=8"),
            });
        }
        let mut parts = Vec::new();
        for vis in &model.visuals {
            let Some(attachment) = model.attachments.iter().position(|a| a.link == vis.link) else {
                continue;
            };
            let Some(mesh) = Mesh::from_geometry(&vis.geometry) else {
                continue;
            };
            parts.push(RobotPart {
                attachment,
                mesh: mesh.transformed(&vis.origin),
                albedo: [vis.rgba[0] as f32, vis.rgba[1] as f32, vis.rgba[2] as f32],
            });
        }
        let w = &config.world;
        let floor_z = -w.table_height;
        let floor = Mesh::cuboid([12.0, 12.0, 0.02]).transformed(&Pose::translation(
            0.5,
            0.0,
            floor_z - 0.01,
        ));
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
        let gripper_attachments = model
            .attachments
            .iter()
            .map(|a| a.chain_frame == 6)
            .collect();
        let camera = Camera::from_config(&config.camera);
        Ok(SceneRenderer {
            model,
            cube: Mesh::cuboid([1.0, 1.0, 1.0]),
            camera,
            config,
            parts,
            floor,
            table,
            gripper_attachments,
        })
    }

    /// The shipped UR5 in the default world.
    pub fn ur5_default() -> Result<Self> {
        Self::new(RobotModel::ur5(), SimConfig::default())
    }

    /// `true` when an id belongs to the gripper (a link below the flange).
    pub fn is_gripper_id(&self, id: u16) -> bool {
        id >= ids::ROBOT
            && self
                .gripper_attachments
                .get((id - ids::ROBOT) as usize)
                .copied()
                .unwrap_or(false)
    }

    /// `true` when an id belongs to the robot.
    pub fn is_robot_id(&self, id: u16) -> bool {
        id >= ids::ROBOT
    }

    /// The camera as it actually is for this appearance (nominal pose × jitter).
    pub fn actual_camera(&self, appearance: &Appearance) -> Camera {
        self.camera.jittered(&appearance.camera_jitter)
    }

    /// Pixel coordinates of the tool frame's origin in the raw frame, projected with the
    /// nominal (calibrated) camera, as the paper does to place the local crop.
    pub fn tool_pixel(&self, theta: &JointAngles) -> Option<[f64; 2]> {
        let x_h = self.model.chain.tool_in_base(theta);
        self.camera.project(&Point3::from(x_h.translation.vector))
    }

    /// Top-left corner (raw pixels) of the local crop for θ: the crop's centre is the
    /// projected tool point, rounded to whole pixels.
    pub fn local_crop_origin(&self, theta: &JointAngles) -> Option<[i64; 2]> {
        let uv = self.tool_pixel(theta)?;
        let half = self.config.views.local_crop as f64 / 2.0;
        Some([(uv[0] - half).round() as i64, (uv[1] - half).round() as i64])
    }

    /// Link poses in the base frame, one per attachment.
    fn link_poses(&self, theta: &JointAngles, opening: f64) -> Vec<Pose> {
        let frames = self.model.chain.forward_kinematics(theta);
        let mut master = std::collections::HashMap::new();
        for a in &self.model.attachments {
            if let Some(f) = &a.finger {
                if f.mimic.is_none() {
                    master.insert(f.name.clone(), opening.clamp(f.lower, f.upper));
                }
            }
        }
        self.model
            .attachments
            .iter()
            .map(|a| {
                let frame = if a.chain_frame == 0 {
                    Pose::identity()
                } else {
                    frames.joints_in_base[a.chain_frame - 1]
                };
                let mut pose = frame * a.offset;
                if let Some(f) = &a.finger {
                    let q = match &f.mimic {
                        Some((m, mul, off)) => {
                            master.get(m).copied().unwrap_or(opening) * mul + off
                        }
                        None => opening,
                    }
                    .clamp(f.lower, f.upper);
                    pose = pose * f.origin * Translation3::from(f.axis.into_inner() * q);
                }
                pose
            })
            .collect()
    }

    /// Draws the scene into a framebuffer seen by `camera` (no noise).
    pub fn draw(&self, state: &SceneState, camera: &Camera) -> Framebuffer {
        let a = state.appearance;
        let mut fb = Framebuffer::new(camera.width, camera.height, a.background);
        let light = a.light;
        let opaque = |albedo: [f32; 3], id: u16| Material {
            albedo,
            id,
            cull_back_faces: true,
        };
        // Front to back (robot, cubes, table, floor), so the depth test rejects hidden pixels
        // before they are shaded.
        let poses = self.link_poses(state.theta, state.gripper_opening);
        for p in &self.parts {
            let albedo = [0, 1, 2].map(|k| (p.albedo[k] * a.robot_tint[k]).min(1.0));
            let m = opaque(albedo, ids::ROBOT + p.attachment as u16);
            fb.draw_mesh(camera, &p.mesh, &poses[p.attachment], &m, &light);
        }
        for (i, c) in state.cubes.iter().enumerate() {
            let [x, y, z] = c.centre();
            let yaw = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), c.yaw);
            let pose = Pose::from_parts(Translation3::new(x, y, z), yaw);
            let scaled = scale_mesh(&self.cube, c.edge as f32);
            let m = opaque(a.cube, ids::CUBE + i as u16);
            fb.draw_mesh(camera, &scaled, &pose, &m, &light);
        }
        let id = Pose::identity();
        fb.draw_mesh(
            camera,
            &self.table,
            &id,
            &opaque(a.table, ids::TABLE),
            &light,
        );
        fb.draw_mesh(
            camera,
            &self.floor,
            &id,
            &opaque(a.floor, ids::FLOOR),
            &light,
        );
        fb
    }

    /// Renders one view, with the appearance's camera jitter and noise.
    pub fn render(&self, state: &SceneState, view: View) -> Rendered {
        let cam = self.actual_camera(state.appearance);
        let v = &self.config.views;
        let (s, n) = (v.supersample, v.size);
        let crop_origin = || self.local_crop_origin(state.theta).unwrap_or([0, 0]);
        // The camera to draw with, and how its image becomes the view.
        let (camera, post) = match (view, v.mode) {
            (View::Raw, _) => (cam, Post::None),
            (View::Global, ViewMode::Direct) => {
                let (w, h) = (cam.width as f64, cam.height as f64);
                (cam.crop(0.0, 0.0, w, h, s * n, s * n), Post::Downsample)
            }
            (View::Local, ViewMode::Direct) => {
                let o = crop_origin().map(|x| x as f64);
                let size = v.local_crop as f64;
                let c = cam.crop(o[0], o[1], size, size, s * n, s * n);
                (c, Post::MaskDownsample(o, size / (s * n) as f64))
            }
            (View::Global, ViewMode::FromRaw) => (cam, Post::ResizeArea),
            (View::Local, ViewMode::FromRaw) => (cam, Post::CropUpscale(crop_origin())),
        };
        let (mut image, ids) = self.draw(state, &camera).into_parts();
        let ids_width = camera.width;
        image = match post {
            Post::None => image,
            Post::Downsample => image.downsample_box(s),
            Post::MaskDownsample(origin, scale) => {
                mask_outside_raw(&mut image, origin, scale, cam.width, cam.height);
                image.downsample_box(s)
            }
            Post::ResizeArea => image.resize_area(n, n),
            Post::CropUpscale(o) => image.crop_upscale(o[0], o[1], v.local_crop, n),
        };
        let a = state.appearance;
        add_noise(&mut image.data, a.noise_amplitude, a.noise_seed);
        Rendered {
            image,
            ids,
            ids_width,
            camera,
        }
    }
}

/// What turns a drawn image into a view.
enum Post {
    None,
    Downsample,
    MaskDownsample([f64; 2], f64),
    ResizeArea,
    CropUpscale([i64; 2]),
}

/// The unit cube scaled to edge `e`.
fn scale_mesh(m: &Mesh, e: f32) -> Mesh {
    Mesh {
        positions: m.positions.iter().map(|p| p * e).collect(),
        normals: m.normals.clone(),
        triangles: m.triangles.clone(),
    }
}

/// Blackens the pixels of a cropped view that fall outside the raw frame, so a direct local
/// view matches cropping a raw frame that ends at its border. Crop pixel x covers raw
/// u = u0 + (x + 0.5) · scale at its centre.
fn mask_outside_raw(img: &mut RgbImage, origin: [f64; 2], scale: f64, raw_w: usize, raw_h: usize) {
    let (w, h) = (img.width, img.height);
    for y in 0..h {
        let v = origin[1] + (y as f64 + 0.5) * scale;
        for x in 0..w {
            let u = origin[0] + (x as f64 + 0.5) * scale;
            if u < 0.0 || v < 0.0 || u >= raw_w as f64 || v >= raw_h as f64 {
                let i = 3 * (y * w + x);
                img.data[i..i + 3].fill(0);
            }
        }
    }
}
