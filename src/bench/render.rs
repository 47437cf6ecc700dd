//! The renderer: the raw frame and the views of a three-cube scene.

use std::hint::black_box;
use std::time::Duration;

use super::{benchmark_cubes, time_ns, BenchResult};
use crate::clf::Cube;
use crate::render::{Appearance, SceneRenderer, SceneState, Surface, View};
use crate::robot::JointAngles;
use crate::scene::Lighting;

/// The inputs every render benchmark draws: the benchmark cubes, the arm at home, day
/// preset with noise seed 1, gripper open.
pub struct RenderBenchInputs {
    pub theta: JointAngles,
    pub cubes: [Cube; 3],
    pub appearance: Appearance,
}

impl Default for RenderBenchInputs {
    fn default() -> Self {
        RenderBenchInputs {
            theta: JointAngles::from(crate::HOME_THETA),
            cubes: benchmark_cubes(),
            appearance: Appearance::preset_seeded(Lighting::Day, 1),
        }
    }
}

impl RenderBenchInputs {
    /// The scene state to render.
    pub fn state(&self) -> SceneState<'_> {
        SceneState {
            theta: &self.theta,
            cubes: &self.cubes,
            gripper_opening: 0.07,
            appearance: &self.appearance,
            distractors: &[],
        }
    }
}

/// The side (px) of the peer's larger image in scripts/bench-peers: the supersampled global
/// view's 2 × 224 samples a side.
const PEER_LARGE: usize = 448;

/// Renderer benchmarks: the raw frame, the global and the local view of a three-cube scene,
/// the global view as two bands of the workspace (`render_global_bands`,
/// `views.global = "workspace"`, `global_bands = 2`; two crops drawn instead of one), and the
/// global and local views with the reality-gap surfaces on (`*_surfaces`: `shadows=1`,
/// `texture=0.3`, `specular=0.4`, drawn from seed 1), what the shadow masks and the per-pixel
/// plane pass cost, and the global view drawn as a plain renderer draws one
/// (`render_global_plain`: one sample per pixel, no sensor noise), the work PyBullet's
/// TinyRenderer does for a 224 × 224 image (scripts/bench-peers), and at 448 × 448
/// (`render_global_plain_448`: the pixels the supersampled view draws, as the peer draws
/// them at that size), and the local view cut from
/// the camera's own pixels (`render_local_raw_pixels`, `--shift raw_pixels=1`). `*_layered`:
/// the same views by a renderer that keeps the scene's static layer and draws the arm over it
/// (`SceneRenderer::keep_static_layers`, the servo's renderers), what a view costs in the loop
/// while the camera, the scene and (for the local view) the crop stay put.
pub fn run_render(renderer: &SceneRenderer, round: Duration) -> Vec<BenchResult> {
    let inputs = RenderBenchInputs::default();
    let state = inputs.state();
    let mut config = renderer.config.clone();
    config.views.global = crate::render::GlobalFrame::Workspace;
    config.views.global_bands = 2;
    let renderer_for =
        |config| SceneRenderer::new(renderer.model.clone(), config).expect("the same world");
    let bands = renderer_for(config.clone());
    let bands_layered = renderer_for(config).keep_static_layers();
    let layered = renderer_for(renderer.config.clone()).keep_static_layers();
    let mut config = renderer.config.clone();
    config.views.supersample = 1;
    let single = renderer_for(config.clone());
    let single_layered = renderer_for(config.clone()).keep_static_layers();
    config.views.size = PEER_LARGE;
    config.views.global_size = None;
    let single_large = renderer_for(config);
    let mut plain = inputs.appearance;
    plain.noise_amplitude = 0.0;
    let plain_state = SceneState {
        appearance: &plain,
        ..state
    };
    let mut rough = inputs.appearance;
    rough.surface = Surface::drawn(1.0, 0.3, 0.4, 1);
    let surfaces = SceneState {
        appearance: &rough,
        ..state
    };
    let mut camera = inputs.appearance;
    camera.sensor.raw_pixels = true;
    let pixels = SceneState {
        appearance: &camera,
        ..state
    };
    [
        ("render_raw", renderer, View::Raw, &state),
        ("render_global", renderer, View::Global, &state),
        ("render_global_bands", &bands, View::Global, &state),
        ("render_global_plain", &single, View::Global, &plain_state),
        (
            "render_global_plain_448",
            &single_large,
            View::Global,
            &plain_state,
        ),
        ("render_local", renderer, View::Local, &state),
        ("render_local_raw_pixels", renderer, View::Local, &pixels),
        ("render_global_surfaces", renderer, View::Global, &surfaces),
        ("render_local_surfaces", renderer, View::Local, &surfaces),
        ("render_global_layered", &layered, View::Global, &state),
        (
            "render_global_bands_layered",
            &bands_layered,
            View::Global,
            &state,
        ),
        (
            "render_global_plain_layered",
            &single_layered,
            View::Global,
            &plain_state,
        ),
        ("render_local_layered", &layered, View::Local, &state),
    ]
    .into_iter()
    .map(|(name, r, view, s)| BenchResult {
        name: name.to_string(),
        ns_per_call: time_ns(round, |_| {
            black_box(r.render(black_box(s), view));
        }),
        gflop: None,
    })
    .collect()
}
