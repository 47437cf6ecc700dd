//! A renderer that keeps each scene's static layer and draws only the arm over it
//! (`SceneRenderer::keep_static_layers`, the servo's renderers) draws the bytes of one that
//! draws the whole scene every time: every view, region, exposure and appearance, through an
//! arm walk that passes through the table and in front of the cubes, and a scene that
//! changes between drawings.

mod common;

use clf::dataset::DatasetConfig;
use clf::render::{Appearance, SceneRenderer, SceneState, SimConfig, Surface, View};
use clf::robot::{JointAngles, RobotModel};
use clf::scene::{Distractor, DistractorShape, Lighting};

fn cpu_views() -> SimConfig {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/cpu.toml");
    DatasetConfig::from_file(path).unwrap().sim()
}

/// Day, a randomised night (camera jitter, light, colours), a lens with distortion and an
/// offset principal point, and surfaces (shadows, texture, highlights: never layered).
fn appearances() -> Vec<(&'static str, Appearance)> {
    let mut rng = common::rng(11);
    let mut lens = Appearance::preset_seeded(Lighting::Day, 3);
    lens.lens.k1 = -0.08;
    lens.lens.principal_offset_px = [2.5, -1.0];
    let mut rough = Appearance::randomized(Lighting::Night, &mut rng);
    rough.surface = Surface::drawn(1.0, 0.3, 0.4, 5);
    vec![
        ("day", Appearance::preset_seeded(Lighting::Day, 1)),
        ("night", Appearance::randomized(Lighting::Night, &mut rng)),
        ("lens", lens),
        ("surfaces", rough),
    ]
}

/// Poses of a walk: above the cubes, low over them (the fingers at and through the table
/// top), far aside, and random ones.
fn walk() -> Vec<JointAngles> {
    let mut rng = common::rng(4);
    let mut out = vec![
        JointAngles::new(0.2, -1.4, 1.5, -1.7, -1.5, 0.3),
        JointAngles::new(0.2, -1.1, 1.9, -2.3, -1.5, 0.3),
        JointAngles::new(0.2, -0.9, 2.0, -2.6, -1.5, 0.3),
        JointAngles::new(1.3, -1.2, 1.2, -1.6, -1.5, 0.3),
    ];
    out.extend((0..4).map(|_| common::random_theta(&mut rng)));
    out
}

#[test]
fn a_renderer_keeping_static_layers_draws_the_bytes_of_one_that_does_not() {
    let demo = common::demo_scene().cubes();
    let mut moved = demo.clone();
    moved[0].position_xy[0] += 0.03;
    let distractors = [Distractor {
        position_xy: [0.5, -0.15],
        yaw: 0.4,
        shape: DistractorShape::Box([0.05, 0.03, 0.06]),
        albedo: [0.1, 0.25, 0.8],
    }];
    let mut compared = 0;
    for sim in [SimConfig::default(), cpu_views()] {
        let plain = SceneRenderer::new(RobotModel::ur5(), sim.clone()).unwrap();
        let layered = SceneRenderer::new(RobotModel::ur5(), sim.clone())
            .unwrap()
            .keep_static_layers();
        for (name, app) in appearances() {
            // The scene changes twice (a cube moved, then a distractor put down), as scene
            // events do: the layer must follow each.
            for (k, theta) in walk().iter().enumerate() {
                let (cubes, ds): (&[_], &[_]) = match k {
                    0..3 => (&demo, &[]),
                    3..6 => (&moved, &[]),
                    _ => (&moved, &distractors),
                };
                let from = theta + JointAngles::new(0.04, 0.03, -0.02, 0.0, 0.0, 0.0);
                let state = SceneState {
                    theta,
                    cubes,
                    gripper_opening: 0.04,
                    appearance: &app,
                    distractors: ds,
                };
                for view in [View::Raw, View::Global, View::Local] {
                    for exposure in [None, Some((&from, 3))] {
                        for region in [None, Some([5, 9, 101, 77])] {
                            let a = plain.render_view(&state, view, theta, exposure, region);
                            let b = layered.render_view(&state, view, theta, exposure, region);
                            let case = format!("{name} pose {k} {view:?} {exposure:?} {region:?}");
                            assert!(a.image.data == b.image.data, "{case}: image");
                            assert!(a.ids == b.ids, "{case}: ids");
                            compared += 1;
                        }
                    }
                }
            }
        }
        // Layers were kept (the surfaces' views have none), and no more than the cache holds.
        let kept = layered.static_layers_kept();
        assert!((1..=6).contains(&kept), "{kept} layers kept");
        assert_eq!(plain.static_layers_kept(), 0);
    }
    assert_eq!(compared, 2 * 4 * 8 * 3 * 2 * 2);
}
