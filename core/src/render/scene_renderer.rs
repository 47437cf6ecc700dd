//! Draws the whole simulated scene — floor, table, cubes, the UR5 and its gripper — from the
//! paper's camera, as the raw frame, the global view and the local view (section III-D).

use nalgebra::{Point3, Translation3};

use super::appearance::{add_noise_in, Appearance};
use super::camera::Camera;
use super::image::RgbImage;
use super::layer::{LayerKey, StaticLayers};
use super::mesh::Mesh;
use super::raster::{Framebuffer, Material};
use super::sensor::bilinear_rgb;
use super::surface;
use super::views::{global_bands, global_view_of_frame, GlobalBand, SimConfig, View, ViewMode};
use super::world::{robot_parts, world_meshes, RobotPart};
use crate::clf::Cube;
use crate::robot::{JointAngles, RobotModel, UrGeometry};
use crate::scene::Distractor;
use crate::se3::Pose;
use crate::Result;

mod objects;
use objects::Placed;

/// Object ids in the id buffer.
pub mod ids {
    pub const BACKGROUND: u16 = 0;
    pub const FLOOR: u16 = 1;
    pub const TABLE: u16 = 2;
    /// Cube i has id `CUBE + i`.
    pub const CUBE: u16 = 10;
    /// Distractor i has id `DISTRACTOR + i`.
    pub const DISTRACTOR: u16 = 50;
    /// Robot link attachment k has id `ROBOT + k`.
    pub const ROBOT: u16 = 100;
}

/// The state to draw.
#[derive(Debug, Clone, Copy)]
pub struct SceneState<'a> {
    pub theta: &'a JointAngles,
    pub cubes: &'a [Cube],
    /// Per-finger opening (m).
    pub gripper_opening: f64,
    pub appearance: &'a Appearance,
    /// Objects on the table that are not goals (drawn, never grasped).
    pub distractors: &'a [Distractor],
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
    /// The static layers kept between drawings ([`Self::keep_static_layers`]), if any.
    layers: Option<StaticLayers>,
}

impl SceneRenderer {
    /// Builds the meshes once. Checks the world against the robot (reachability, see
    /// [`WorldConfig::validate`]).
    pub fn new(model: RobotModel, config: SimConfig) -> Result<Self> {
        if let Ok(ur) = UrGeometry::from_chain(&model.chain) {
            config.world.validate(&ur, "sim config [world]")?;
        }
        config.views.validate()?;
        let parts = robot_parts(&model);
        let (floor, table) = world_meshes(&config.world);
        let (floor, table) = (floor.compact(), table.compact());
        let gripper_attachments = model
            .attachments
            .iter()
            .map(|a| a.chain_frame == 6)
            .collect();
        let camera = Camera::from_config(&config.camera);
        Ok(SceneRenderer {
            model,
            cube: Mesh::cuboid([1.0, 1.0, 1.0]).compact(),
            camera,
            config,
            parts,
            floor,
            table,
            gripper_attachments,
            layers: None,
        })
    }

    /// Keeps each scene's static layer (cubes, distractors, table, floor) once drawn, and draws
    /// only the arm over it while the camera, scene and light stay the same: the same bytes,
    /// in less time where the scene is drawn again and again (the servo loop). Not worth it
    /// where each drawing is of a new scene (datasets): the layer is a drawing of its own.
    pub fn keep_static_layers(mut self) -> Self {
        self.layers = Some(StaticLayers::default());
        self
    }

    /// How many static layers are kept (0 unless [`Self::keep_static_layers`]).
    pub fn static_layers_kept(&self) -> usize {
        self.layers.as_ref().map_or(0, |l| l.len())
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

    /// The camera as it actually is for this appearance: nominal pose × jitter, and the
    /// true lens's pinhole intrinsics (its distortion is applied when drawing).
    pub fn actual_camera(&self, appearance: &Appearance) -> Camera {
        appearance
            .lens
            .apply(&self.camera.jittered(&appearance.camera_jitter))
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

    /// The bands of the global view with the nominal camera ([`global_bands`]).
    pub fn global_bands(&self) -> Vec<GlobalBand> {
        global_bands(&self.camera, &self.config.world, &self.config.views)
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

    /// Draws the scene into a framebuffer seen by `camera` (no noise), then the surface
    /// effects of the appearance, if any ([`super::surface`]).
    pub fn draw(&self, state: &SceneState, camera: &Camera) -> Framebuffer {
        self.draw_clipped(state, camera, None)
    }

    /// [`Self::draw`] of the pixels in `clip` (`[x0, y0, x1, y1)`) only: those are the same
    /// bytes as in the whole drawing ([`Framebuffer::set_clip`]), the rest the background.
    pub fn draw_clipped(
        &self,
        state: &SceneState,
        camera: &Camera,
        clip: Option<[usize; 4]>,
    ) -> Framebuffer {
        let a = state.appearance;
        let mut fb = Framebuffer::new(camera.width, camera.height, a.background);
        if let Some(c) = clip {
            fb.set_clip(c);
        }
        let gloss = a.surface.gloss();
        let layer = self.static_layer(state, camera);
        if let Some(l) = &layer {
            fb.draw_over(l, ids::ROBOT);
        }
        // Front to back (robot, cubes, distractors, table, floor), so the depth test rejects
        // hidden pixels before they are shaded.
        let mut objects = self.arm_objects(state);
        for (p, (mesh, pose, material)) in self.parts.iter().zip(&objects) {
            // A part of the arm wholly outside the view draws nothing
            // ([`Framebuffer::ball_outside`]); it still casts its shadow below.
            let (c, r) = p.ball;
            if fb.ball_outside(camera, &(pose * nalgebra::Point3::from(c)), r) {
                continue;
            }
            fb.draw_mesh_glossy(camera, mesh, pose, material, &a.light, gloss);
        }
        if layer.is_some() {
            return fb;
        }
        objects.extend(self.draw_static_objects(&mut fb, state, camera));
        if !a.surface.is_plain() {
            self.shade_planes(&mut fb, camera, a, &objects);
        }
        fb
    }

    /// The static layer of `state` seen by `camera` ([`StaticLayers::get`]), where layers are
    /// kept, the view has no surface effects (the arm shades the table there) and every static
    /// id is under the arm's.
    fn static_layer(
        &self,
        state: &SceneState,
        camera: &Camera,
    ) -> Option<std::sync::Arc<Framebuffer>> {
        let a = state.appearance;
        let ids_fit = ids::CUBE as usize + state.cubes.len() <= ids::DISTRACTOR as usize
            && ids::DISTRACTOR as usize + state.distractors.len() <= ids::ROBOT as usize;
        let layers = self
            .layers
            .as_ref()
            .filter(|_| a.surface.is_plain() && ids_fit)?;
        layers.get(LayerKey::new(state, camera), || {
            let mut fb = Framebuffer::new(camera.width, camera.height, a.background);
            self.draw_static_objects(&mut fb, state, camera);
            fb
        })
    }

    /// Draws [`Self::static_objects`] into `fb`, in their order, and returns them: the one
    /// drawing of them that a whole view and a static layer share (their bytes must agree).
    fn draw_static_objects<'m>(
        &'m self,
        fb: &mut Framebuffer,
        state: &SceneState,
        camera: &Camera,
    ) -> Vec<Placed<'m>> {
        let a = state.appearance;
        let objects = self.static_objects(state);
        for (mesh, pose, material) in &objects {
            fb.draw_mesh_glossy(camera, mesh, pose, material, &a.light, a.surface.gloss());
        }
        objects
    }

    /// The table top (z = 0) and the floor re-shaded with the appearance's textures,
    /// highlights and shadows. Everything above the table casts on it; that and the table
    /// cast on the floor.
    fn shade_planes(
        &self,
        fb: &mut Framebuffer,
        camera: &Camera,
        a: &Appearance,
        objects: &[Placed],
    ) {
        // The table and the floor are the last two objects; each receives the shadows of
        // everything drawn before it.
        let floor_z = -self.config.world.table_height;
        let n = objects.len();
        let planes = [
            (0.0, n - 2, a.surface.table_texture),
            (floor_z, n - 1, a.surface.floor_texture),
        ];
        let casters: Vec<(&Mesh, Pose)> =
            objects.iter().map(|(m, p, _)| (m.as_ref(), *p)).collect();
        for (z, k, texture) in planes {
            let Material { albedo, id, .. } = objects[k].2;
            if !fb.ids.contains(&id) {
                continue; // not in this view (the floor is outside most crops)
            }
            let mask = (a.surface.shadow > 0.0)
                .then(|| surface::shadow_mask(camera, z, &casters[..k], &a.light))
                .flatten();
            let plane = surface::Plane {
                z,
                id,
                albedo,
                texture,
            };
            surface::shade_plane(fb, camera, &plane, &a.light, &a.surface, mask.as_deref());
        }
    }

    /// Renders one view, with the appearance's camera jitter, lens, sensor and noise; the
    /// local crop is placed by θ of the state.
    pub fn render(&self, state: &SceneState, view: View) -> Rendered {
        self.render_placed(state, view, state.theta)
    }

    /// [`Self::render`] with the local crop placed by `place` (the θ the controller measures,
    /// projected through the calibrated camera) while the scene shows `state.theta`: what a
    /// real frame is when it shows the arm at another time or the encoders are off.
    pub fn render_placed(&self, state: &SceneState, view: View, place: &JointAngles) -> Rendered {
        self.render_view(state, view, place, None, None)
    }

    /// The view as [`Self::render_placed`] (or, with `exposure = (from, samples)`,
    /// [`Self::render_blurred`]), with only the view's pixels in `region` (`[x0, y0, x1, y1)`)
    /// drawn where it can: those are the bytes of the whole view; the rest is not a view's
    /// (drawn views leave it black; the supersampling's box filter, the sensor's gains and the
    /// noise act on the region only). What a network that reads a centre crop of its view
    /// needs: it sees the same input. Views through a distorting lens, `from_raw` views and
    /// views the sensor JPEG-compresses (its 8 × 8 blocks mix pixels across the region's
    /// border) are drawn whole.
    pub fn render_view(
        &self,
        state: &SceneState,
        view: View,
        place: &JointAngles,
        exposure: Option<(&JointAngles, usize)>,
        region: Option<[usize; 4]>,
    ) -> Rendered {
        let poses: Vec<JointAngles> = match exposure {
            None => Vec::new(),
            Some((from, samples)) => {
                let k = samples.max(2);
                (0..k)
                    .map(|i| from + (state.theta - from) * (i as f64 / (k - 1) as f64))
                    .collect()
            }
        };
        if view == View::Local
            && state.appearance.sensor.raw_pixels
            && self.config.views.mode == ViewMode::Direct
        {
            return self.render_local_pixels(state, place, &poses);
        }
        let region = region.filter(|_| state.appearance.sensor.jpeg_quality.is_none());
        let mut r = self.render_clean(state, view, place, &poses, region);
        self.finish_in(&mut r.image, state.appearance, region);
        r
    }

    /// A motion-blurred view: the mean of `samples` drawings with the arm moving linearly
    /// from `from` to `state.theta` over the exposure (the cubes still), seen through the
    /// lens once, then the sensor.
    pub fn render_blurred(
        &self,
        state: &SceneState,
        view: View,
        place: &JointAngles,
        from: &JointAngles,
        samples: usize,
    ) -> Rendered {
        self.render_view(state, view, place, Some((from, samples)), None)
    }

    /// The local view from the sensor's pixels ([`super::Sensor::raw_pixels`]): the raw
    /// pixels around the crop drawn (s × s samples each, box-filtered), with the one pixel
    /// beyond it each side that the upscale reads, out to the frame's 16-pixel grid so the
    /// JPEG's blocks fall where a camera's do; the sensor applied; blackened beyond the
    /// frame; then the crop upscaled to the view by [`RgbImage::crop_upscale`], as
    /// `NetworkPolicy` makes the view of a camera frame.
    fn render_local_pixels(
        &self,
        state: &SceneState,
        place: &JointAngles,
        poses: &[JointAngles],
    ) -> Rendered {
        let cam = self.actual_camera(state.appearance);
        let v = &self.config.views;
        let [ox, oy] = self.local_crop_origin(place).unwrap_or([0, 0]);
        // The bilinear upscale reads one pixel beyond the crop on each side.
        let grid = |a: i64| a.div_euclid(16) * 16;
        let side = v.local_crop as i64;
        let (x0, y0) = (grid(ox - 1), grid(oy - 1));
        let (x1, y1) = (grid(ox + side + 16), grid(oy + side + 16));
        let (w, h) = ((x1 - x0) as usize, (y1 - y0) as usize);
        let s = v.supersample;
        let rect = [x0, y0, w as i64, h as i64].map(|x| x as f64);
        let (drawn, ids, camera) = self.draw_rect(state, &cam, rect, [s * w, s * h], poses, None);
        let mut pixels = drawn.downsample_box(s);
        let origin = [x0 as f64, y0 as f64];
        self.finish(&mut pixels, state.appearance);
        pixels.mask_outside_frame(origin, 1.0, cam.width, cam.height);
        let image = pixels.crop_upscale(ox - x0, oy - y0, v.local_crop, v.size);
        Rendered {
            image,
            ids,
            ids_width: camera.width,
            camera,
        }
    }

    /// The sensor's gains, then the noise, then the JPEG round trip.
    fn finish(&self, image: &mut RgbImage, a: &Appearance) {
        self.finish_in(image, a, None);
    }

    /// [`Self::finish`] of the pixels in `region` only, where there is one (the gains and the
    /// noise act pixel by pixel, so those get the bytes of the whole image; a JPEG round trip
    /// mixes pixels, so views it compresses are drawn whole and come with no region).
    fn finish_in(&self, image: &mut RgbImage, a: &Appearance, region: Option<[usize; 4]>) {
        let r = region.unwrap_or([0, 0, image.width, image.height]);
        a.sensor.apply_gain_in(image, r);
        add_noise_in(
            &mut image.data,
            image.width,
            r,
            a.noise_amplitude,
            a.noise_seed,
        );
        a.sensor.compress(image);
    }

    /// One view before the sensor: drawn through the actual camera and lens, the mean over
    /// the arm at `poses` (empty: at `state.theta`), only `region` of it where it can.
    fn render_clean(
        &self,
        state: &SceneState,
        view: View,
        place: &JointAngles,
        poses: &[JointAngles],
        region: Option<[usize; 4]>,
    ) -> Rendered {
        let cam = self.actual_camera(state.appearance);
        let v = &self.config.views;
        let (s, n) = (v.supersample, v.size);
        let crop_origin = || self.local_crop_origin(place).unwrap_or([0, 0]);
        let whole = [0.0, 0.0, cam.width as f64, cam.height as f64];
        // The raw-frame rectangle to draw, at what size, and how its image becomes the view.
        // The region in the drawn image's pixels (a direct view is drawn at s× its size).
        let scaled = |k: usize| region.map(|r| r.map(|x| k * x));
        let (rect, size, post, clip) = match (view, v.mode) {
            (View::Raw, _) => (whole, [cam.width, cam.height], Post::None, region),
            (View::Global, ViewMode::Direct) => {
                return self.render_global_direct(state, &cam, poses, region)
            }
            (View::Local, ViewMode::Direct) => {
                let o = crop_origin().map(|x| x as f64);
                let side = v.local_crop as f64;
                let post = Post::MaskDownsample(o, side / (s * n) as f64);
                ([o[0], o[1], side, side], [s * n, s * n], post, scaled(s))
            }
            (View::Global, ViewMode::FromRaw) => (
                whole,
                [cam.width, cam.height],
                Post::ResizeArea(v.global_n()),
                None,
            ),
            (View::Local, ViewMode::FromRaw) => (
                whole,
                [cam.width, cam.height],
                Post::CropUpscale(crop_origin()),
                None,
            ),
        };
        let (mut image, ids, camera) = self.draw_rect(state, &cam, rect, size, poses, clip);
        let ids_width = camera.width;
        image = match post {
            Post::None => image,
            Post::MaskDownsample(origin, scale) => {
                image.mask_outside_frame(origin, scale, cam.width, cam.height);
                image.downsample_box_in(s, region.unwrap_or([0, 0, n, n]))
            }
            Post::ResizeArea(n) => global_view_of_frame(&image, &self.global_bands(), n),
            Post::CropUpscale(o) => image.crop_upscale(o[0], o[1], v.local_crop, n),
        };
        Rendered {
            image,
            ids,
            ids_width,
            camera,
        }
    }

    /// The raw-frame rectangle `[u0, v0, w, h]` of the actual camera `cam` drawn at
    /// `size` pixels: through the cropped pinhole, or, with lens distortion, by drawing the
    /// pinhole region the distorted rectangle sees and resampling it through the lens
    /// (bilinear; `ids` and `camera` are then the pinhole region's). With `poses`, the
    /// mean of the arm drawn at each ([`Self::draw_exposed`]). Through the pinhole, only the
    /// output pixels in `clip` are drawn ([`Self::draw_clipped`]); through a lens, all.
    fn draw_rect(
        &self,
        state: &SceneState,
        cam: &Camera,
        [u0, v0, w, h]: [f64; 4],
        [ow, oh]: [usize; 2],
        poses: &[JointAngles],
        clip: Option<[usize; 4]>,
    ) -> (RgbImage, Vec<u16>, Camera) {
        let lens = state.appearance.lens;
        if lens.k1 == 0.0 {
            let c = cam.crop(u0, v0, w, h, ow, oh);
            let (img, ids) = self.draw_exposed(state, &c, poses, clip);
            return (img, ids, c);
        }
        // Where the rectangle's pixels look in the pinhole image: with one radial term the
        // extremes lie on its border.
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        let k = 32;
        for i in 0..=k {
            let f = i as f64 / k as f64;
            for (u, v) in [
                (u0 + f * w, v0),
                (u0 + f * w, v0 + h),
                (u0, v0 + f * h),
                (u0 + w, v0 + f * h),
            ] {
                let p = lens.undistort_pixel(cam, u, v);
                for j in 0..2 {
                    lo[j] = lo[j].min(p[j]);
                    hi[j] = hi[j].max(p[j]);
                }
            }
        }
        let (pw, ph) = ((hi[0] - lo[0]).max(1.0), (hi[1] - lo[1]).max(1.0));
        let (sw, sh) = (
            ((ow as f64 * pw / w).ceil() as usize).clamp(1, 4 * ow),
            ((oh as f64 * ph / h).ceil() as usize).clamp(1, 4 * oh),
        );
        let c = cam.crop(lo[0], lo[1], pw, ph, sw, sh);
        let (pinhole, ids) = self.draw_exposed(state, &c, poses, None);
        let (ax, ay) = (sw as f64 / pw, sh as f64 / ph);
        // The map from output pixel to pinhole-image coordinates, exact on a grid every
        // `WARP_GRID` pixels and bilinear between (the lens is smooth: < 0.01 px error).
        let (gw, gh) = (ow.div_ceil(WARP_GRID) + 1, oh.div_ceil(WARP_GRID) + 1);
        let mut grid = Vec::with_capacity(gw * gh);
        for gy in 0..gh {
            let v = v0 + (gy * WARP_GRID) as f64 * h / oh as f64 + 0.5 * h / oh as f64;
            for gx in 0..gw {
                let u = u0 + (gx * WARP_GRID) as f64 * w / ow as f64 + 0.5 * w / ow as f64;
                let p = lens.undistort_pixel(cam, u, v);
                grid.push([(p[0] - lo[0]) * ax, (p[1] - lo[1]) * ay]);
            }
        }
        let mut img = RgbImage::new(ow, oh);
        let g = WARP_GRID as f64;
        for y in 0..oh {
            let (gy, fy) = (y / WARP_GRID, (y % WARP_GRID) as f64 / g);
            for x in 0..ow {
                let (gx, fx) = (x / WARP_GRID, (x % WARP_GRID) as f64 / g);
                let at = |i: usize, j: usize, k: usize| grid[(gy + j) * gw + gx + i][k];
                let m = |k| {
                    (1.0 - fy) * ((1.0 - fx) * at(0, 0, k) + fx * at(1, 0, k))
                        + fy * ((1.0 - fx) * at(0, 1, k) + fx * at(1, 1, k))
                };
                let px = bilinear_rgb(&pinhole, m(0), m(1));
                let o = 3 * (y * ow + x);
                img.data[o..o + 3].copy_from_slice(&px);
            }
        }
        (img, ids, c)
    }

    /// The mean of the scene drawn with the arm at each of `poses` (empty: one drawing at
    /// `state.theta`); `ids` are the last drawing's.
    fn draw_exposed(
        &self,
        state: &SceneState,
        camera: &Camera,
        poses: &[JointAngles],
        clip: Option<[usize; 4]>,
    ) -> (RgbImage, Vec<u16>) {
        if poses.is_empty() {
            return self.draw_clipped(state, camera, clip).into_parts();
        }
        let mut sum: Vec<u32> = Vec::new();
        let mut last = None;
        for theta in poses {
            let sub = SceneState { theta, ..*state };
            let (img, ids) = self.draw_clipped(&sub, camera, clip).into_parts();
            if sum.is_empty() {
                sum = vec![0; img.data.len()];
            }
            for (a, &b) in sum.iter_mut().zip(&img.data) {
                *a += b as u32;
            }
            last = Some((img, ids));
        }
        let (mut img, ids) = last.expect("at least one pose");
        let (k, half) = (poses.len() as u32, poses.len() as u32 / 2);
        for (v, a) in img.data.iter_mut().zip(&sum) {
            *v = ((a + half) / k) as u8;
        }
        (img, ids)
    }

    /// The direct global view: each band drawn through the actual camera cropped to its
    /// rectangle at s× its rows, box-filtered, stacked. `ids` are the bands' id buffers
    /// stacked the same way; `camera` is the first band's. With `region` (view pixels), each
    /// band draws only its part of it.
    fn render_global_direct(
        &self,
        state: &SceneState,
        cam: &Camera,
        poses: &[JointAngles],
        region: Option<[usize; 4]>,
    ) -> Rendered {
        let (s, n) = (self.config.views.supersample, self.config.views.global_n());
        let mut ids = Vec::new();
        let mut first = None;
        let parts: Vec<RgbImage> = self
            .global_bands()
            .iter()
            .map(|b| {
                let rect = b.rect.map(|x| x as f64);
                let size = [s * n, s * (b.rows[1] - b.rows[0])];
                // The region's rows that fall in this band, in the band's drawn pixels.
                let clip = region.map(|[x0, y0, x1, y1]| {
                    let rows = |y: usize| s * (y.clamp(b.rows[0], b.rows[1]) - b.rows[0]);
                    [s * x0, rows(y0), s * x1, rows(y1)]
                });
                let (img, band_ids, c) = self.draw_rect(state, cam, rect, size, poses, clip);
                ids.extend(band_ids);
                first.get_or_insert(c);
                let whole = [0, 0, n, b.rows[1] - b.rows[0]];
                img.downsample_box_in(s, clip.map_or(whole, |c| c.map(|v| v / s)))
            })
            .collect();
        Rendered {
            image: RgbImage::stack_rows(parts, n),
            ids,
            ids_width: s * n,
            camera: first.expect("at least one band"),
        }
    }
}

/// Spacing (output pixels) of the exact nodes of a lens warp ([`SceneRenderer::render`]).
const WARP_GRID: usize = 8;

/// What turns a drawn image into a view.
enum Post {
    None,
    MaskDownsample([f64; 2], f64),
    ResizeArea(usize),
    CropUpscale([i64; 2]),
}
