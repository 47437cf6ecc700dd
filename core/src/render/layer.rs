//! The scene's static layer, drawn once: the cubes, distractors, table and floor seen by one
//! camera, kept for the next drawings of the same scene, over which only the arm is drawn
//! ([`super::Framebuffer::draw_over`]: the same bytes as drawing everything in order).
//!
//! In the servo loop the camera, the cubes and the light stay put for a whole trial while the
//! arm moves, so every global view after the first (and every local view whose crop has not
//! moved) draws the arm alone. A key holds everything the layer's pixels depend on; a scene
//! event (a cube moved or removed), a new trial's camera or light, or another crop makes a
//! new key. A layer is drawn at a key's second drawing: the first is drawn whole. Views with
//! surface effects (shadows, textures, highlights: the arm shades the table there) are never
//! layered.

use std::sync::{Arc, Mutex};

use super::camera::Camera;
use super::raster::{Framebuffer, Light};
use super::scene_renderer::SceneState;
use crate::clf::Cube;
use crate::scene::Distractor;

/// Layers kept: the two bands of the global view, a local crop or two, the raw frame.
const CAPACITY: usize = 6;

/// What a static layer's pixels depend on beyond the renderer's own meshes.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct LayerKey {
    pub camera: Camera,
    pub cubes: Vec<Cube>,
    pub distractors: Vec<Distractor>,
    pub light: Light,
    /// Cube, table and floor albedos.
    pub albedos: [[f32; 3]; 3],
    pub background: [u8; 3],
    /// `[k_s, shininess]` of the highlights.
    pub gloss: [f32; 2],
}

impl LayerKey {
    /// The key of `state`'s static layer seen by `camera`.
    pub fn new(state: &SceneState, camera: &Camera) -> Self {
        let a = state.appearance;
        LayerKey {
            camera: *camera,
            cubes: state.cubes.to_vec(),
            distractors: state.distractors.to_vec(),
            light: a.light,
            albedos: [a.cube, a.table, a.floor],
            background: a.background,
            gloss: a.surface.gloss(),
        }
    }
}

/// The most recently used layers, newest first, and the keys last drawn without one.
#[derive(Default)]
pub(super) struct StaticLayers {
    kept: Mutex<Kept>,
}

#[derive(Default)]
struct Kept {
    layers: Vec<(LayerKey, Arc<Framebuffer>)>,
    /// Keys seen once: a layer is drawn on a key's second drawing, so a view whose key changes
    /// at every drawing (a local crop following the arm) never pays for one it cannot reuse.
    seen: Vec<LayerKey>,
}

impl StaticLayers {
    /// The layer of `key`: kept, or drawn now by `draw` if the key was seen before; `None` the
    /// first time a key is seen (draw the whole scene).
    pub fn get(
        &self,
        key: LayerKey,
        draw: impl FnOnce() -> Framebuffer,
    ) -> Option<Arc<Framebuffer>> {
        let lock = || self.kept.lock().unwrap_or_else(|p| p.into_inner());
        {
            let mut kept = lock();
            if let Some(i) = kept.layers.iter().position(|(k, _)| *k == key) {
                let hit = kept.layers.remove(i);
                let layer = hit.1.clone();
                kept.layers.insert(0, hit);
                return Some(layer);
            }
            match kept.seen.iter().position(|k| *k == key) {
                Some(i) => {
                    kept.seen.remove(i);
                }
                None => {
                    kept.seen.insert(0, key);
                    kept.seen.truncate(CAPACITY);
                    return None;
                }
            }
        }
        let layer = Arc::new(draw());
        let mut kept = lock();
        kept.layers.insert(0, (key, layer.clone()));
        kept.layers.truncate(CAPACITY);
        Some(layer)
    }

    /// How many layers are kept.
    pub fn len(&self) -> usize {
        self.kept.lock().map_or(0, |k| k.layers.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::CameraConfig;
    use nalgebra::Vector3;

    fn key(x: f64) -> LayerKey {
        LayerKey {
            camera: Camera::from_config(&CameraConfig::default()),
            cubes: vec![Cube {
                position_xy: [x, 0.0],
                yaw: 0.0,
                edge: 0.05,
            }],
            distractors: Vec::new(),
            light: Light {
                towards_light: Vector3::z(),
                diffuse: 0.7,
                ambient: 0.3,
                tint: [1.0; 3],
            },
            albedos: [[0.5; 3]; 3],
            background: [0; 3],
            gloss: [0.0, 1.0],
        }
    }

    /// A key's first drawing gets no layer, its second draws one, later ones reuse it; the
    /// least recently used layer goes when more than the capacity are kept.
    #[test]
    fn a_layer_is_drawn_at_a_keys_second_drawing_and_then_reused() {
        let layers = StaticLayers::default();
        let drawn = std::cell::Cell::new(0);
        let draw = || {
            drawn.set(drawn.get() + 1);
            Framebuffer::new(2, 2, [0; 3])
        };
        assert!(layers.get(key(0.4), draw).is_none());
        assert!(layers.get(key(0.4), draw).is_some());
        assert!(layers.get(key(0.4), draw).is_some());
        assert_eq!((drawn.get(), layers.len()), (1, 1));
        for k in 0..2 * CAPACITY {
            let x = 0.5 + 0.01 * k as f64;
            assert!(layers.get(key(x), draw).is_none());
            assert!(layers.get(key(x), draw).is_some());
        }
        assert_eq!((drawn.get(), layers.len()), (1 + 2 * CAPACITY, CAPACITY));
        // key(0.4) was the least recently used: gone, and seen afresh.
        assert!(layers.get(key(0.4), draw).is_none());
    }
}
