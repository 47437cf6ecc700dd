//! The room's surfaces (`--shift shadows=…,texture=…,specular=…`): cast shadows against an
//! independent ray–box test, textures within their contrast and periodic where they should
//! be, the highlight at the mirror point of the light, and nothing changed when all are off.

use clf::clf::Cube;
use clf::render::{
    ids, Appearance, Framebuffer, SceneRenderer, SceneState, Surface, Texture, TextureKind,
};
use clf::robot::JointAngles;
use clf::scene::Lighting;
use clf::servo::{ShiftSpec, TrialShift};
use nalgebra::{Point3, Rotation3, Vector3};

/// The base-frame point on the plane z = `z` seen through pixel (x, y), if that pixel shows
/// the plane's own face (its depth is the ray's distance to the plane). Written from the
/// pinhole model, not from the renderer's pass.
fn plane_point(
    r: &SceneRenderer,
    fb: &Framebuffer,
    x: usize,
    y: usize,
    z: f64,
) -> Option<Vector3<f64>> {
    let c = &r.camera;
    let d_cam = Vector3::new(
        (x as f64 + 0.5 - c.cx) / c.fx,
        (y as f64 + 0.5 - c.cy) / c.fy,
        1.0,
    );
    let d = c.camera_in_base.rotation * d_cam;
    let eye = c.camera_in_base.translation.vector;
    let t = (z - eye.z) / d.z;
    let depth = 1.0 / fb.inv_depth[y * fb.width + x] as f64;
    (t > 0.0 && (depth - t).abs() < 1e-3 * t).then(|| eye + d * t)
}

/// Whether the ray p + s·l (s > 0) meets the cube grown by `grow` (m) on every side: the
/// slab test in the cube's own frame.
fn ray_hits_cube(p: &Vector3<f64>, l: &Vector3<f64>, cube: &Cube, grow: f64) -> bool {
    let to_cube = Rotation3::from_axis_angle(&Vector3::z_axis(), -cube.yaw);
    let o = to_cube * (p - Vector3::from(cube.centre()));
    let d = to_cube * l;
    let h = 0.5 * cube.edge + grow;
    let (mut lo, mut hi) = (0.0f64, f64::INFINITY);
    for k in 0..3 {
        if d[k].abs() < 1e-12 {
            if o[k].abs() > h {
                return false;
            }
            continue;
        }
        let (a, b) = ((-h - o[k]) / d[k], (h - o[k]) / d[k]);
        lo = lo.max(a.min(b));
        hi = hi.min(a.max(b));
    }
    lo <= hi
}

fn scene(r: &SceneRenderer, app: &Appearance, cubes: &[Cube], theta: &JointAngles) -> Framebuffer {
    let state = SceneState {
        theta,
        cubes,
        gripper_opening: 0.04,
        appearance: app,
        distractors: &[],
    };
    r.draw(&state, &r.camera)
}

#[test]
fn a_cubes_shadow_on_the_table_is_where_the_ray_to_the_light_meets_the_cube() {
    let r = SceneRenderer::ur5_default().unwrap();
    let theta = JointAngles::from(clf::HOME_THETA);
    let cube = Cube {
        position_xy: [0.55, 0.3],
        yaw: 0.3,
        edge: 0.05,
    };
    let plain = Appearance::preset(Lighting::Day);
    let mut app = plain;
    app.light.towards_light = Vector3::new(-0.7, 0.3, 0.7).normalize();
    let lit = scene(&r, &app, &[cube], &theta);
    app.surface.shadow = 1.0;
    let shaded = scene(&r, &app, &[cube], &theta);
    let l = app.light.towards_light.cast::<f64>();
    // The table's colour under ambient light alone, from the shading formula.
    let ambient: [u8; 3] = std::array::from_fn(|k| {
        (app.table[k] * app.light.tint[k] * app.light.ambient * 255.0) as u8
    });
    let (mut inside, mut outside) = (0, 0);
    for y in 0..lit.height {
        for x in 0..lit.width {
            let i = y * lit.width + x;
            if lit.ids[i] != ids::TABLE {
                continue;
            }
            let Some(p) = plane_point(&r, &lit, x, y, 0.0) else {
                continue;
            };
            // Only near the cube, where no part of the arm casts.
            if (p.xy() - Vector3::from(cube.centre()).xy()).norm() > 0.15 {
                continue;
            }
            let px = &shaded.color[3 * i..3 * i + 3];
            if ray_hits_cube(&p, &l, &cube, -0.003) {
                inside += 1;
                for k in 0..3 {
                    assert!(
                        px[k].abs_diff(ambient[k]) <= 1,
                        "({x}, {y}): {px:?} vs {ambient:?}"
                    );
                }
            } else if !ray_hits_cube(&p, &l, &cube, 0.003) {
                outside += 1;
                assert_eq!(px, &lit.color[3 * i..3 * i + 3], "({x}, {y}) is lit");
            }
        }
    }
    assert!(
        inside > 200 && outside > 2000,
        "{inside} in shadow, {outside} lit"
    );
    // Nothing but the table and the floor changes.
    for (i, (&a, &b)) in lit.ids.iter().zip(&shaded.ids).enumerate() {
        assert_eq!(a, b);
        if a != ids::TABLE && a != ids::FLOOR {
            assert_eq!(lit.color[3 * i..3 * i + 3], shaded.color[3 * i..3 * i + 3]);
        }
    }
}

#[test]
fn a_plain_surface_renders_the_bytes_of_the_matte_scene_and_every_effect_changes_them() {
    let r = SceneRenderer::ur5_default().unwrap();
    let theta = JointAngles::from(clf::HOME_THETA);
    let cubes = [Cube {
        position_xy: [0.45, -0.1],
        yaw: 0.0,
        edge: 0.05,
    }];
    let plain = Appearance::preset(Lighting::Night);
    let reference = scene(&r, &plain, &cubes, &theta);
    // Drawn with all magnitudes 0, a trial's surface is plain, whatever its seed.
    let mut a = plain;
    a.surface = Surface::drawn(0.0, 0.0, 0.0, 77);
    assert!(a.surface.is_plain());
    assert_eq!(scene(&r, &a, &cubes, &theta).color, reference.color);
    for (shadow, texture, specular) in [(1.0, 0.0, 0.0), (0.0, 0.4, 0.0), (0.0, 0.0, 0.8)] {
        let mut a = plain;
        a.surface = Surface::drawn(shadow, texture, specular, 77);
        let changed = scene(&r, &a, &cubes, &theta)
            .color
            .chunks(3)
            .zip(reference.color.chunks(3))
            .filter(|(p, q)| p != q)
            .count();
        assert!(
            changed > 1000,
            "{shadow} {texture} {specular}: {changed} pixels changed"
        );
    }
}

#[test]
fn textures_stay_within_their_contrast_and_cloth_repeats_with_its_period() {
    for kind in [TextureKind::Wood, TextureKind::Cloth, TextureKind::Speckle] {
        let t = Texture {
            kind,
            contrast: 0.3,
            scale_m: 0.02,
            angle: 0.7,
            seed: 5,
        };
        let f: Vec<f32> = (0..4000)
            .map(|i| {
                t.factor(
                    0.2 + 0.0137 * (i % 71) as f64,
                    -0.3 + 0.0119 * (i / 71) as f64,
                )
            })
            .collect();
        let mean = f.iter().sum::<f32>() / f.len() as f32;
        let sd = (f.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / f.len() as f32).sqrt();
        assert!(f.iter().all(|x| (0.7..=1.3).contains(x)), "{kind:?}");
        assert!((mean - 1.0).abs() < 0.06, "{kind:?}: mean {mean}");
        assert!(
            sd > 0.06,
            "{kind:?}: sd {sd} (a texture that does not vary)"
        );
    }
    // Cloth is periodic along and across its grain.
    let t = Texture {
        kind: TextureKind::Cloth,
        contrast: 0.5,
        scale_m: 0.025,
        angle: 0.4,
        seed: 1,
    };
    let (s, c) = 0.4f64.sin_cos();
    for (x, y) in [(0.3, 0.1), (0.51, -0.22), (0.77, 0.35)] {
        let along = t.factor(x + 0.025 * c, y + 0.025 * s);
        let across = t.factor(x - 0.025 * s, y + 0.025 * c);
        assert!((along - t.factor(x, y)).abs() < 1e-4 && (across - t.factor(x, y)).abs() < 1e-4);
    }
}

#[test]
fn the_highlight_on_the_table_peaks_at_the_mirror_point_of_the_light() {
    let r = SceneRenderer::ur5_default().unwrap();
    // Arm folded up out of the way; no cube.
    let theta = JointAngles::from(clf::HOME_THETA);
    let eye = r.camera.camera_in_base.translation.vector;
    // The light that the table at q reflects into the camera: l_xy / l_z = (q − eye)_xy / eye_z.
    let q = Vector3::new(0.6, -0.25, 0.0);
    let mut app = Appearance::preset(Lighting::Day);
    app.light.towards_light = Vector3::new((q.x - eye.x) / eye.z, (q.y - eye.y) / eye.z, 1.0)
        .normalize()
        .cast::<f32>();
    let matte = scene(&r, &app, &[], &theta);
    // Weak enough that no channel clips, so the peak is one pixel.
    app.surface.specular = 0.12;
    // Sharp: the camera is far, so a pixel turns the view by only ≈ 1 mrad.
    app.surface.shininess = 20000.0;
    let glossy = scene(&r, &app, &[], &theta);
    let gain = |x: usize, y: usize| -> f64 {
        let i = y * matte.width + x;
        if matte.ids[i] != ids::TABLE {
            return 0.0; // the arm has highlights of its own
        }
        (0..3)
            .map(|k| glossy.color[3 * i + k] as f64 - matte.color[3 * i + k] as f64)
            .sum()
    };
    let pixels = || (0..matte.height).flat_map(|y| (0..matte.width).map(move |x| (x, y)));
    let best = pixels().map(|(x, y)| gain(x, y)).fold(0.0, f64::max);
    // The centroid of the highlight's upper half.
    let (mut sum, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for (x, y) in pixels() {
        let g = gain(x, y);
        if g >= 0.5 * best {
            (sum, sx, sy) = (
                sum + g,
                sx + g * (x as f64 + 0.5),
                sy + g * (y as f64 + 0.5),
            );
        }
    }
    let at = [sx / sum, sy / sum];
    let want = r.camera.project(&Point3::from(q)).unwrap();
    let miss = (at[0] - want[0]).hypot(at[1] - want[1]);
    let w_id = matte.ids[want[1] as usize * matte.width + want[0] as usize];
    assert_eq!(w_id, ids::TABLE, "the mirror point is hidden");
    assert!(best > 60.0, "the highlight adds {best}");
    assert!(
        miss < 6.0,
        "peak at {at:?}, mirror point at {want:?} ({miss:.1} px)"
    );
}

#[test]
fn surface_families_parse_and_leave_every_other_draw_of_a_trial_as_it_was() {
    let s = ShiftSpec::parse("realistic,shadows=1,texture=0.3,specular=0.5", "--shift").unwrap();
    assert_eq!((s.shadows, s.texture, s.specular), (1.0, 0.3, 0.5));
    assert_eq!(ShiftSpec::parse(&s.to_string(), "x").unwrap(), s);
    let base = ShiftSpec::realistic();
    let (a, b) = (
        TrialShift::draw(&base, 2019, 7, 4.0),
        TrialShift::draw(&s, 2019, 7, 4.0),
    );
    assert_eq!(
        (
            a.camera_error,
            a.lens,
            a.gain,
            a.light,
            a.distractor_seed,
            a.arm
        ),
        (
            b.camera_error,
            b.lens,
            b.gain,
            b.light,
            b.distractor_seed,
            b.arm
        )
    );
    assert!(a.surface.is_plain() && !b.surface.is_plain());
    let look = b.appearance(&Appearance::preset(Lighting::Day));
    assert_eq!(look.surface, b.surface);
    assert!(b.surface.table_texture.is_some() && b.surface.floor_texture.is_some());
}
