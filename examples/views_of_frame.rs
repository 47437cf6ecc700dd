//! The hardware path's views of a camera frame timed in-process: the local crop upscaled
//! (130 → 160 px) and the global view's two workspace bands area-resized (192 px), from a
//! rendered 1280 × 768 frame. `cargo run --release --example views_of_frame -- ROUNDS`
use clf::render::{global_bands, global_view_of_frame, SceneRenderer, View};
use std::time::Instant;

fn main() {
    let rounds: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(9);
    let sim = clf::dataset::DatasetConfig::from_file("configs/cpu.toml")
        .expect("run from the repository root")
        .sim();
    let r = SceneRenderer::new(clf::robot::RobotModel::ur5(), sim.clone()).unwrap();
    let inputs = clf::bench::RenderBenchInputs::default();
    let frame = r.render(&inputs.state(), View::Raw).image;
    let bands = global_bands(&r.camera, &sim.world, &sim.views);
    let [ox, oy] = r.local_crop_origin(&inputs.theta).unwrap();
    let time = |f: &dyn Fn()| {
        let mut v: Vec<f64> = (0..rounds)
            .map(|_| {
                let t = Instant::now();
                for _ in 0..100 {
                    f();
                }
                t.elapsed().as_secs_f64() * 1e3 / 100.0
            })
            .collect();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let local = time(&|| {
        std::hint::black_box(frame.crop_upscale(ox, oy, sim.views.local_crop, sim.views.size));
    });
    let global = time(&|| {
        std::hint::black_box(global_view_of_frame(&frame, &bands, sim.views.global_n()));
    });
    println!("local crop_upscale {local:.3} ms, global bands {global:.3} ms (medians of {rounds})");
}
