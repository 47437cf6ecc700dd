//! The servo's views drawn whole and in the region its networks read, alternately:
//! `cargo run --release --example render_region -- ROUNDS` (the CPU recipe's views).
use clf::bench::RenderBenchInputs;
use clf::net::CenterCrop;
use clf::render::{SceneRenderer, View, ViewKind};
use std::time::Instant;

fn main() {
    clf::alloc::keep_frame_buffers();
    let rounds: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(9);
    let sim = clf::dataset::DatasetConfig::from_file("configs/cpu.toml")
        .expect("run from the repository root")
        .sim();
    let r = SceneRenderer::new(clf::robot::RobotModel::ur5(), sim.clone()).unwrap();
    let inputs = RenderBenchInputs::default();
    let s = inputs.state();
    let only = std::env::args().nth(2);
    for (view, kind) in [
        (View::Global, ViewKind::Global),
        (View::Local, ViewKind::Local),
    ] {
        if only.as_deref().is_some_and(|o| o != format!("{view:?}")) {
            continue;
        }
        let region = CenterCrop::new(sim.views.size_of(kind), 180.0 / 224.0).source_rect();
        let time = |region: Option<[usize; 4]>| {
            let t = Instant::now();
            for _ in 0..200 {
                std::hint::black_box(r.render_view(&s, view, s.theta, None, region));
            }
            t.elapsed().as_secs_f64() * 1e3 / 200.0
        };
        let (mut whole, mut part) = (Vec::new(), Vec::new());
        for _ in 0..rounds {
            whole.push(time(None));
            part.push(time(Some(region)));
        }
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let (w, p) = (median(&mut whole), median(&mut part));
        println!(
            "{view:?} {region:?}: whole {w:.3} ms, region {p:.3} ms, {:.2}x",
            w / p
        );
    }
}
