//! FNV-1a hashes of many renders (views, poses, appearances, surfaces, lens), one line each:
//! a byte-identity check of renderer changes. `cargo run --release --example render_hashes`.
use clf::bench::RenderBenchInputs;
use clf::render::{Appearance, SceneRenderer, SceneState, Surface, View};
use clf::robot::JointAngles;
use clf::scene::Lighting;

fn fnv(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
    })
}

fn main() {
    clf::alloc::keep_frame_buffers();
    let r = SceneRenderer::ur5_default().unwrap();
    let inputs = RenderBenchInputs::default();
    for k in 0..24 {
        let mut theta = inputs.theta;
        for j in 0..6 {
            theta[j] += 0.15 * (((k * 7 + j * 3) % 11) as f64 - 5.0) / 5.0;
        }
        let light = if k % 2 == 0 {
            Lighting::Day
        } else {
            Lighting::Night
        };
        let mut a: Appearance = Appearance::preset_seeded(light, k as u64);
        if k % 4 == 3 {
            a.lens.k1 = -0.05;
            a.lens.focal_scale = 1.02;
        }
        if k % 3 == 1 {
            a.surface = Surface::drawn(1.0, 0.3, 0.4, k as u64);
        }
        let s = SceneState {
            theta: &theta,
            cubes: &inputs.cubes,
            gripper_opening: 0.01 * (k % 8) as f64,
            appearance: &a,
            distractors: &[],
        };
        for view in [View::Raw, View::Global, View::Local] {
            let out = r.render(&s, view);
            let ids: Vec<u8> = out.ids.iter().flat_map(|x| x.to_le_bytes()).collect();
            println!(
                "{k} {view:?} {:016x} {:016x}",
                fnv(&out.image.data),
                fnv(&ids)
            );
        }
    }
    let _ = JointAngles::from(clf::HOME_THETA);
}
