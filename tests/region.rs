//! Drawing only the part of a view that a network reads (`SceneRenderer::render_view` with a
//! region, the servo's path): the same bytes there as the whole view, so the same estimate.

mod common;

use clf::dataset::DatasetConfig;
use clf::estimator::ClfEstimator;
use clf::net::CenterCrop;
use clf::render::{
    Appearance, GlobalFrame, SceneRenderer, SceneState, SimConfig, Surface, View, ViewKind,
};
use clf::robot::{JointAngles, RobotModel};
use clf::scene::{Lighting, SceneSpec};

fn demo_cubes() -> Vec<clf::clf::Cube> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/scenes/demo.toml");
    SceneSpec::from_file(path).unwrap().cubes()
}

/// The CPU recipe's set-up (configs/cpu.toml): the global view in two workspace bands at
/// 192 px, the local one at 160 px.
fn cpu_views() -> SimConfig {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/cpu.toml");
    let sim = DatasetConfig::from_file(path).unwrap().sim();
    assert_eq!((sim.views.global_n(), sim.views.size), (192, 160));
    assert_eq!(sim.views.global, GlobalFrame::Workspace);
    sim
}

/// The appearances the region must hold under: the day preset, a randomised night with the
/// reality-gap surfaces (shadows, texture, highlights), and one with a JPEG round trip.
fn appearances() -> Vec<(&'static str, Appearance)> {
    let mut rng = common::rng(3);
    let mut rough = Appearance::randomized(Lighting::Night, &mut rng);
    rough.surface = Surface::drawn(1.0, 0.3, 0.4, 5);
    let mut jpeg = Appearance::preset_seeded(Lighting::Day, 2);
    jpeg.sensor.jpeg_quality = Some(70);
    vec![
        ("day", Appearance::preset_seeded(Lighting::Day, 1)),
        ("night, surfaces", rough),
        ("jpeg", jpeg),
    ]
}

/// Whether `a` and `b` (N × N RGB8 views) agree on every pixel of `[x0, y0, x1, y1)`, and
/// whether they differ anywhere outside it.
fn compare(a: &[u8], b: &[u8], n: usize, [x0, y0, x1, y1]: [usize; 4]) -> (bool, bool) {
    let (mut inside_equal, mut outside_differs) = (true, false);
    for y in 0..n {
        for x in 0..n {
            let i = 3 * (y * n + x);
            let equal = a[i..i + 3] == b[i..i + 3];
            if (x0..x1).contains(&x) && (y0..y1).contains(&y) {
                inside_equal &= equal;
            } else {
                outside_differs |= !equal;
            }
        }
    }
    (inside_equal, outside_differs)
}

#[test]
fn a_region_of_a_view_has_the_bytes_of_the_whole_view() {
    let cubes = demo_cubes();
    let theta = JointAngles::new(0.2, -1.4, 1.5, -1.7, -1.5, 0.3);
    let from = JointAngles::new(0.25, -1.35, 1.45, -1.7, -1.5, 0.3);
    // A local view half outside the raw frame: the arm far to one side.
    let aside = JointAngles::new(1.3, -1.2, 1.2, -1.6, -1.5, 0.3);
    for (sim_name, sim) in [("paper", SimConfig::default()), ("cpu", cpu_views())] {
        let r = SceneRenderer::new(RobotModel::ur5(), sim.clone()).unwrap();
        for (app_name, app) in appearances() {
            for (view, kind) in [
                (View::Global, ViewKind::Global),
                (View::Local, ViewKind::Local),
            ] {
                let n = sim.views.size_of(kind);
                let centre = CenterCrop::new(n, 180.0 / 224.0).source_rect();
                let odd = [3, n / 2 + 1, n / 2 + 7, n - 5];
                for (t, exposure) in [(&theta, None), (&theta, Some((&from, 3))), (&aside, None)] {
                    let state = SceneState {
                        theta: t,
                        cubes: &cubes,
                        gripper_opening: 0.04,
                        appearance: &app,
                        distractors: &[],
                    };
                    let whole = r.render_view(&state, view, t, exposure, None).image;
                    for region in [centre, odd] {
                        let part = r.render_view(&state, view, t, exposure, Some(region));
                        let (equal, differs) = compare(&whole.data, &part.image.data, n, region);
                        let case =
                            format!("{sim_name} {app_name} {view:?} {exposure:?} {region:?}");
                        assert!(
                            equal,
                            "{case}: the region's pixels differ from the whole view's"
                        );
                        // The JPEG's blocks cross the region's border: such views are drawn
                        // whole; every other view is drawn in its region only.
                        assert_eq!(differs, app_name != "jpeg", "{case}");
                    }
                }
            }
        }
    }
}

#[test]
fn the_shipped_networks_estimate_the_same_from_their_region_as_from_the_whole_view() {
    let root = env!("CARGO_MANIFEST_DIR");
    let cubes = demo_cubes();
    let app = Appearance::preset_seeded(Lighting::Night, 4);
    let sim = cpu_views();
    let r = SceneRenderer::new(RobotModel::ur5(), sim).unwrap();
    let theta = JointAngles::new(0.2, -1.4, 1.5, -1.7, -1.5, 0.3);
    let state = SceneState {
        theta: &theta,
        cubes: &cubes,
        gripper_opening: 0.04,
        appearance: &app,
        distractors: &[],
    };
    for (name, view) in [("global", View::Global), ("local", View::Local)] {
        let net =
            ClfEstimator::load(format!("{root}/models/cpu/{name}-siamese.safetensors").as_ref())
                .unwrap();
        let region = net.view_region();
        assert!(
            region[0] > 0 && region[2] < net.input_size,
            "{name}: {region:?}"
        );
        let whole = r.render_view(&state, view, &theta, None, None).image;
        let part = r
            .render_view(&state, view, &theta, None, Some(region))
            .image;
        assert_ne!(whole.data, part.data, "{name}: the region was drawn alone");
        let (a, b) = (
            net.infer(&whole, &theta).unwrap(),
            net.infer(&part, &theta).unwrap(),
        );
        assert_eq!(a.value.to_bits(), b.value.to_bits(), "{name}: V-hat");
        for k in 0..6 {
            assert_eq!(
                a.gradient[k].to_bits(),
                b.gradient[k].to_bits(),
                "{name}: dV-hat {k}"
            );
        }
    }
}
