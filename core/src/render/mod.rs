//! The CPU renderer: the paper's second-person camera, a small explicit rasteriser, lighting
//! presets and randomisation, and the raw, global and local views (sections III-D, IV).

mod appearance;
mod camera;
mod image;
mod layer;
mod mesh;
mod raster;
mod scene_renderer;
mod sensor;
mod span;
mod surface;
mod views;
mod world;

pub use appearance::{add_noise, add_noise_in, Appearance, CUBE_COLOUR};
pub use camera::{Camera, CameraConfig};
pub use image::RgbImage;
pub use mesh::{Mesh, ROUND_SEGMENTS};
pub use raster::{Framebuffer, Light, Material, NEAR};
pub use scene_renderer::{ids, Rendered, SceneRenderer, SceneState};
pub use sensor::{Lens, Sensor};
pub use surface::{Surface, Texture, TextureKind};
pub use views::{
    global_bands, global_view_of_frame, workspace_rect, GlobalBand, GlobalFrame, GlobalViewSpec,
    SimConfig, View, ViewConfig, ViewKind, ViewMode,
};
