//! What the cameras' views are: the raw frame, the global view (the whole frame or the
//! workspace in bands) and the local crop around the tool ([`ViewConfig`], section III-D), and
//! the simulation config that holds them with the camera and the world ([`SimConfig`]).

use std::path::Path;

use nalgebra::Point3;
use serde::{Deserialize, Serialize};

use super::camera::{Camera, CameraConfig};
use super::image::RgbImage;
use crate::scene::WorldConfig;
use crate::{Error, Result};

/// Which view a network (and its dataset) works on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ViewKind {
    Global,
    Local,
}

impl From<ViewKind> for View {
    fn from(v: ViewKind) -> View {
        match v {
            ViewKind::Global => View::Global,
            ViewKind::Local => View::Local,
        }
    }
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
    /// What the global view frames (paper: the whole raw frame).
    #[serde(skip_serializing_if = "GlobalFrame::is_frame")]
    pub global: GlobalFrame,
    /// With `global = "workspace"`: the margin (m) added around the workspace on the table
    /// on each side before it is projected.
    #[serde(skip_serializing_if = "is_default_global_margin")]
    pub global_margin: f64,
    /// The global view as this many bands of its rectangle, side by side in the frame,
    /// stacked top to bottom in the view, each overlapping its neighbours by
    /// [`BAND_OVERLAP`] of its width ([`global_bands`]): 2 bands of the workspace give its
    /// cubes ≈ 2× the pixels across at the same N (1: the rectangle as it is).
    #[serde(skip_serializing_if = "is_one")]
    pub global_bands: usize,
    /// N of the global view when it differs from the local view's `size` (a view in
    /// workspace bands shows the cubes' yaw at 192 px but not at 128: docs/ablations.md "Framing the
    /// workspace at 192 px"). Absent: `size` for both (the paper).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub global_size: Option<usize>,
}

impl ViewConfig {
    /// Sizes and bands in range; errors name the field of the sim config's `[views]`.
    pub fn validate(&self) -> Result<()> {
        let v = self;
        for (field, value, ok, allowed) in [
            (
                "views.size",
                v.size,
                v.size > 0,
                "a positive number of pixels",
            ),
            (
                "views.global_size",
                v.global_n(),
                v.global_n() > 0,
                "a positive number of pixels",
            ),
            (
                "views.local_crop",
                v.local_crop,
                v.local_crop > 0,
                "a positive number of raw pixels",
            ),
            (
                "views.supersample",
                v.supersample,
                (1..=8).contains(&v.supersample),
                "1 to 8",
            ),
        ] {
            if !ok {
                return Err(Error::InvalidSetting {
                    what: "sim config [views]".into(),
                    field: field.into(),
                    message: format!("{value} is not allowed: must be {allowed}"),
                });
            }
        }
        let margin_ok = v.global_margin.is_finite() && v.global_margin >= 0.0;
        if v.global_bands == 0 || v.global_bands > v.global_n() || !margin_ok {
            return Err(Error::InvalidSetting {
            what: "sim config [views]".into(),
            field: "global_bands/global_margin".into(),
            message: format!(
                "{} bands, margin {} m: bands must be in 1..=the global view's size ({}), the margin ≥ 0",
                v.global_bands, v.global_margin, v.global_n()
            ),
        });
        }
        Ok(())
    }

    /// N of the N × N global view: `global_size`, else `size`.
    pub fn global_n(&self) -> usize {
        self.global_size.unwrap_or(self.size)
    }

    /// N of `view`'s N × N image (the raw frame is the camera's, not a view).
    pub fn size_of(&self, view: ViewKind) -> usize {
        match view {
            ViewKind::Global => self.global_n(),
            ViewKind::Local => self.size,
        }
    }
}

fn is_one(k: &usize) -> bool {
    *k == 1
}

/// How much of a band's width it shares with each neighbour ([`ViewConfig::global_bands`]):
/// enough for a cube on the seam to be whole in one band.
pub const BAND_OVERLAP: f64 = 0.075;

/// One band of the global view: the raw-frame rectangle `[u0, v0, w, h]` (pixels) it shows,
/// resized into the view's rows `rows[0]..rows[1]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct GlobalBand {
    pub rect: [i64; 4],
    pub rows: [usize; 2],
}

/// The bands of the global view for `camera` (nominal in simulation, the calibrated one for
/// hardware frames): the rectangle [`ViewConfig::global`] frames, cut into
/// `views.global_bands` vertical slices (each widened by [`BAND_OVERLAP`] on both sides,
/// within the frame), which fill the N rows of the view in equal parts, left slice on top.
pub fn global_bands(camera: &Camera, world: &WorldConfig, views: &ViewConfig) -> Vec<GlobalBand> {
    let [u0, v0, w, h] = match views.global {
        GlobalFrame::Frame => [0, 0, camera.width as i64, camera.height as i64],
        GlobalFrame::Workspace => workspace_rect(camera, world, views.global_margin),
    };
    let (k, n) = (views.global_bands.max(1), views.global_n());
    (0..k)
        .map(|i| {
            let slice = w as f64 / k as f64;
            let pad = if k > 1 { BAND_OVERLAP * slice } else { 0.0 };
            let a = (u0 as f64 + i as f64 * slice - pad).floor().max(0.0) as i64;
            let b = (u0 as f64 + (i + 1) as f64 * slice + pad)
                .ceil()
                .min(camera.width as f64) as i64;
            GlobalBand {
                rect: [a, v0, (b - a).max(1), h],
                rows: [n * i / k, n * (i + 1) / k],
            }
        })
        .collect()
}

/// The global view cut from a raw frame: each band's rectangle area-resized into its rows
/// (the paper's "whole frame resized to N × N" for one band of the whole frame).
pub fn global_view_of_frame(frame: &RgbImage, bands: &[GlobalBand], n: usize) -> RgbImage {
    let parts = bands.iter().map(|b| {
        let [u0, v0, w, h] = b.rect.map(|x| x as usize);
        let rows = b.rows[1] - b.rows[0];
        frame.resize_area_of([u0, v0, w, h], n, rows)
    });
    RgbImage::stack_rows(parts, n)
}

/// What part of the raw frame the global view resizes to N × N.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum GlobalFrame {
    /// The whole raw frame (the paper's global view, section III-D).
    #[default]
    Frame,
    /// The bounding rectangle of the cube workspace's projection ([`workspace_rect`]): the
    /// only part of the frame the global network needs to see, since θ is its other input.
    /// Alone it gives the cubes ≈ 1.5× the pixels across (the rectangle is 836 of the frame's
    /// 1280 px wide); in two bands ([`ViewConfig::global_bands`]) ≈ 2.6×.
    Workspace,
}

impl GlobalFrame {
    fn is_frame(&self) -> bool {
        *self == GlobalFrame::Frame
    }
}

const DEFAULT_GLOBAL_MARGIN: f64 = 0.05;

fn is_default_global_margin(m: &f64) -> bool {
    *m == DEFAULT_GLOBAL_MARGIN
}

/// The rectangle `[u0, v0, w, h]` (whole raw pixels of `camera`, inside its frame) that holds
/// the projection of the workspace box — `world.workspace_x` × `world.workspace_y` widened by
/// `margin` (m) on each side, from the table top to one cube edge above it — rounded
/// outwards. The global view of [`GlobalFrame::Workspace`]; hardware frames use the
/// calibrated camera, so the view frames the same part of the table.
pub fn workspace_rect(camera: &Camera, world: &WorldConfig, margin: f64) -> [i64; 4] {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for x in world.workspace_x {
        for y in world.workspace_y {
            for z in [0.0, world.cube_edge] {
                let sx = if x == world.workspace_x[0] { -1.0 } else { 1.0 };
                let sy = if y == world.workspace_y[0] { -1.0 } else { 1.0 };
                let p = Point3::new(x + sx * margin, y + sy * margin, z);
                if let Some(uv) = camera.project(&p) {
                    for k in 0..2 {
                        lo[k] = lo[k].min(uv[k]);
                        hi[k] = hi[k].max(uv[k]);
                    }
                }
            }
        }
    }
    let (w, h) = (camera.width as f64, camera.height as f64);
    if !(lo[0] < hi[0] && lo[1] < hi[1]) {
        return [0, 0, camera.width as i64, camera.height as i64];
    }
    let u0 = lo[0].floor().clamp(0.0, w - 1.0);
    let v0 = lo[1].floor().clamp(0.0, h - 1.0);
    let u1 = hi[0].ceil().clamp(u0 + 1.0, w);
    let v1 = hi[1].ceil().clamp(v0 + 1.0, h);
    [u0 as i64, v0 as i64, (u1 - u0) as i64, (v1 - v0) as i64]
}

impl Default for ViewConfig {
    fn default() -> Self {
        ViewConfig {
            size: 224,
            local_crop: 130,
            supersample: 2,
            mode: ViewMode::Direct,
            global: GlobalFrame::Frame,
            global_margin: DEFAULT_GLOBAL_MARGIN,
            global_bands: 1,
            global_size: None,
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

    /// Whether the TOML file at `path` sets `views.size` or `views.global_size` (rather than
    /// leaving them to their defaults).
    pub fn states_view_sizes(path: impl AsRef<Path>) -> Result<bool> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let value: toml::Table = crate::io::parse_toml(&text, path)?;
        Ok(value
            .get("views")
            .and_then(|v| v.as_table())
            .is_some_and(|v| v.contains_key("size") || v.contains_key("global_size")))
    }
}

/// Which image to make.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum View {
    /// The full camera frame (1280 × 768 by default).
    Raw,
    /// The whole frame (or the workspace's rectangle, [`GlobalFrame`]) at N × N.
    Global,
    /// The `local_crop` square centred on the projected tool frame, at N × N.
    Local,
}

/// How a global network's view framed the raw frame, as its checkpoint records it (from its
/// dataset's config): the servo must cut the same view. Absent from a checkpoint: the whole
/// frame in one band (the paper).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GlobalViewSpec {
    pub global: GlobalFrame,
    pub global_margin: f64,
    pub global_bands: usize,
    /// The dataset's workspace box (m, base frame) that a `workspace` view frames.
    pub workspace_x: [f64; 2],
    pub workspace_y: [f64; 2],
    pub cube_edge: f64,
}

impl GlobalViewSpec {
    /// The spec of a dataset's views; `None` for the paper's global view.
    pub fn of(views: &ViewConfig, world: &WorldConfig) -> Option<Self> {
        (views.global != GlobalFrame::Frame || views.global_bands > 1).then_some(GlobalViewSpec {
            global: views.global,
            global_margin: views.global_margin,
            global_bands: views.global_bands,
            workspace_x: world.workspace_x,
            workspace_y: world.workspace_y,
            cube_edge: world.cube_edge,
        })
    }

    /// Sets `sim`'s global view to this one. A `workspace` view frames the dataset's
    /// workspace box: a sim config with another box is refused (naming `source`), since the
    /// view would then show another part of the table than the network was trained on.
    pub fn apply(&self, sim: &mut SimConfig, source: &Path) -> Result<()> {
        let w = &sim.world;
        if self.global == GlobalFrame::Workspace
            && (w.workspace_x != self.workspace_x
                || w.workspace_y != self.workspace_y
                || w.cube_edge != self.cube_edge)
        {
            return Err(Error::InvalidFile {
                path: source.to_path_buf(),
                field: "global_view.workspace".into(),
                message: format!(
                    "the global network frames the workspace x {:?}, y {:?} (cube edge {}) of its dataset, \
                     but the sim config's world has x {:?}, y {:?} (cube edge {})",
                    self.workspace_x, self.workspace_y, self.cube_edge,
                    w.workspace_x, w.workspace_y, w.cube_edge
                ),
            });
        }
        sim.views.global = self.global;
        sim.views.global_margin = self.global_margin;
        sim.views.global_bands = self.global_bands;
        Ok(())
    }
}
