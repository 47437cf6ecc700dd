//! Why batch-one inference takes longer inside the servo loop than back to back: the shipped
//! local network's `ClfEstimator::infer` timed alone, after a render of its view (what the
//! loop does), after 1.2 ms of sleep (the inference threads go idle), and after 1.2 ms of
//! arithmetic on the calling thread (time passes, no memory is touched). Rounds alternate
//! the four, so machine drift falls on all alike.
//!
//! `cargo run --release --example infer_in_loop [models/cpu/local-siamese.safetensors]`

use std::time::{Duration, Instant};

use clf::estimator::ClfEstimator;
use clf::render::{Appearance, SceneRenderer, SceneState, SimConfig, View};
use clf::robot::{JointAngles, RobotModel};
use clf::scene::{Lighting, WorldConfig};

fn spin(d: Duration) -> f64 {
    let t = Instant::now();
    let mut x = 1.0f64;
    while t.elapsed() < d {
        for _ in 0..100 {
            x = (x * 1.000_001).sqrt() + 1e-9;
        }
    }
    x
}

/// The centre crop into the planar input alone, the mean of 200 calls.
fn time_centre_crop(net: &ClfEstimator, image: &clf::render::RgbImage) {
    if let Some(f) = net.center_crop() {
        let crop = clf::net::CenterCrop::new(net.input_size, f);
        let norm = clf::net::Normaliser::default();
        let mut x = vec![0f32; image.data.len()];
        let t0 = Instant::now();
        for _ in 0..200 {
            crop.apply_planar(std::hint::black_box(&image.data), &norm, &mut x);
        }
        let ms = t0.elapsed().as_secs_f64() * 1e3 / 200.0;
        println!("the centre crop into the planar input: {ms:.3} ms (crop {f})");
    }
}

fn main() {
    clf::alloc::keep_frame_buffers();
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "models/cpu/local-siamese.safetensors".into());
    let net = ClfEstimator::load(std::path::Path::new(&path)).expect("load the network");
    let model = RobotModel::ur5();
    let mut sim = SimConfig::default();
    sim.views.size = net.input_size;
    let view = match net.view {
        Some(clf::render::ViewKind::Global) => View::Global,
        _ => View::Local,
    };
    let renderer = SceneRenderer::new(model, sim).expect("renderer");
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(3);
    let cubes = WorldConfig::default().sample_cubes(&mut rng);
    let theta = JointAngles::from(clf::HOME_THETA);
    let appearance = Appearance::preset(Lighting::Day);
    let state = SceneState {
        theta: &theta,
        cubes: &cubes,
        gripper_opening: 0.035,
        appearance: &appearance,
        distractors: &[],
    };
    let image = renderer.render(&state, view).image;
    println!("backend {}, {} px", net.backend(), net.input_size);
    let first: Vec<String> = (0..8)
        .map(|_| {
            let t0 = Instant::now();
            net.infer(&image, &theta).unwrap();
            format!("{:.2}", t0.elapsed().as_secs_f64() * 1e3)
        })
        .collect();
    println!("the first calls (ms): {}", first.join(", "));
    time_centre_crop(&net, &image);
    let names = [
        "back to back",
        "after a render",
        "after 1.2 ms sleep",
        "after 1.2 ms spin",
    ];
    let mut times: [Vec<f64>; 4] = Default::default();
    let mut sink = 0.0;
    for round in 0..40 {
        for (k, t) in times.iter_mut().enumerate() {
            for _ in 0..10 {
                match k {
                    1 => sink += renderer.render(&state, view).image.data[0] as f64,
                    2 => std::thread::sleep(Duration::from_micros(1200)),
                    3 => sink += spin(Duration::from_micros(1200)),
                    _ => {}
                }
                let t0 = Instant::now();
                sink += net.infer(&image, &theta).unwrap().value;
                if round >= 2 {
                    t.push(t0.elapsed().as_secs_f64() * 1e3);
                }
            }
        }
    }
    for (name, t) in names.iter().zip(times.iter_mut()) {
        t.sort_by(f64::total_cmp);
        let median = t[t.len() / 2];
        let mean = t.iter().sum::<f64>() / t.len() as f64;
        println!(
            "{name:>20}: median {median:.3} ms, mean {mean:.3} ms ({} calls)",
            t.len()
        );
    }
    // The other way round: the view's render alone, and right after an inference (ONNX
    // Runtime's workers spin for a while after a call, on the core the render may want).
    let mut renders: [Vec<f64>; 2] = Default::default();
    for round in 0..40 {
        for (k, t) in renders.iter_mut().enumerate() {
            for _ in 0..10 {
                if k == 1 {
                    sink += net.infer(&image, &theta).unwrap().value;
                }
                let t0 = Instant::now();
                sink += renderer.render(&state, view).image.data[0] as f64;
                if round >= 2 {
                    t.push(t0.elapsed().as_secs_f64() * 1e3);
                }
            }
        }
    }
    for (name, t) in ["render back to back", "render after an inference"]
        .iter()
        .zip(renders.iter_mut())
    {
        t.sort_by(f64::total_cmp);
        println!(
            "{name:>26}: median {:.3} ms ({} calls)",
            t[t.len() / 2],
            t.len()
        );
    }
    std::hint::black_box(sink);
}
