use clf::bench::RenderBenchInputs;
use clf::render::{SceneRenderer, SimConfig, View};
use std::time::Instant;
fn main() {
    clf::alloc::keep_frame_buffers();
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(2000);
    let mut cfg = SimConfig::default();
    cfg.views.supersample = 1;
    let r = SceneRenderer::new(clf::robot::RobotModel::ur5(), cfg).unwrap();
    let inputs = RenderBenchInputs::default();
    let mut app = inputs.appearance;
    app.noise_amplitude = 0.0;
    let s = clf::render::SceneState {
        appearance: &app,
        ..inputs.state()
    };
    let t = Instant::now();
    for _ in 0..n {
        std::hint::black_box(r.render(std::hint::black_box(&s), View::Global));
    }
    println!("{:.1} us", t.elapsed().as_secs_f64() * 1e6 / n as f64);
}
