//! The CPU renderer: the paper's second-person camera, a small explicit rasteriser, lighting
//! presets and randomisation, and the raw, global and local views (sections III-D, IV).

mod appearance;
mod camera;
mod font;
mod image;
mod mesh;
mod plot;
mod raster;
mod scene_renderer;
mod sensor;

pub use appearance::{add_noise, Appearance, CUBE_COLOUR};
pub use camera::{Camera, CameraConfig};
pub use font::{draw_text, text_width};
pub use image::RgbImage;
pub use mesh::{Mesh, ROUND_SEGMENTS};
pub use plot::{line, put, Chart, Series};
pub use raster::{Framebuffer, Light, Material, NEAR};
pub use scene_renderer::{
    global_bands, global_view_of_frame, ids, workspace_rect, GlobalBand, GlobalFrame,
    GlobalViewSpec, Rendered, SceneRenderer, SceneState, SimConfig, View, ViewConfig, ViewMode,
};
pub use sensor::{Lens, Sensor};
