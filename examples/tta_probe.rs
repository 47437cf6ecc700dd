//! Probe 29aa (Table I-style, no closed loop): does averaging the local network over several
//! crops of its view (test-time augmentation over the training crops' own distribution) lower
//! its error near the goal? `cargo run --release --example tta_probe -- DATA MODEL SHARDS DELTA`
//!
//! The network (the servo's `ClfEstimator`, ONNX Runtime) is run on every sample of the first
//! SHARDS shards of DATA (a set the model never trained on), on the centre crop the servo
//! takes and on K = 5 crops (the centre and four offset by ±DELTA px in x and y, each the
//! training crop's side, drawn through the training warp without rotation or colour change);
//! V̂ and ∂V̂ of the five are averaged. Prints RMSE of V̂ and ∂V̂ (per joint, V_η scale) over
//! all samples and over those with true V_η < 0.1 (near the goal), for both.
use clf::estimator::ClfEstimator;
use clf::net::preprocess::{warp, Colour};
use clf::render::RgbImage;

fn main() -> clf::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let data = &args[1];
    let model = std::path::Path::new(&args[2]);
    let shards: usize = args[3].parse().expect("SHARDS");
    let delta: f64 = args[4].parse().expect("DELTA");
    let ds = clf::dataset::Dataset::open(data)?;
    let mut est = ClfEstimator::load_on(model, true)?;
    let fraction = est.center_crop().expect("a network trained on crops");
    let n = est.input_size;
    assert_eq!(n, ds.manifest.image_size, "the dataset's view size");
    let nf = n as f64;
    let side = (nf * fraction).clamp(1.0, nf);
    let o = 0.5 * (nf - side);
    let offsets = [
        (0.0, 0.0),
        (-delta, -delta),
        (delta, -delta),
        (-delta, delta),
        (delta, delta),
    ];
    // [all, near] x [centre, tta] x [sum sq V, sum sq dV, count]
    let mut acc = [[[0.0f64; 3]; 2]; 2];
    let mut crop = vec![0u8; n * n * 3];
    for k in 0..shards.min(ds.manifest.shards.len()) {
        let d = ds.shard(k)?;
        for i in 0..d.len {
            let theta = d.theta(i).map(f64::from).into();
            let img = RgbImage {
                width: n,
                height: n,
                data: d.image(i).to_vec(),
            };
            est.set_center_crop(Some(fraction));
            let centre = est.infer(&img, &theta)?;
            est.set_center_crop(None);
            let mut mean = clf::estimator::Estimate {
                value: 0.0,
                gradient: [0.0; 6],
            };
            for &(dx, dy) in &offsets {
                warp(
                    d.image(i),
                    n,
                    [o + dx, o + dy, side],
                    0.0,
                    &Colour::NEUTRAL,
                    &mut crop,
                );
                let c = RgbImage {
                    width: n,
                    height: n,
                    data: crop.clone(),
                };
                let e = est.infer(&c, &theta)?;
                mean.value += e.value / offsets.len() as f64;
                for j in 0..6 {
                    mean.gradient[j] += e.gradient[j] / offsets.len() as f64;
                }
            }
            let v = d.value_weighted[i] as f64; // V_eta
            let g = d.gradient(i);
            for (m, e) in [centre, mean].iter().enumerate() {
                let ev = (e.value - v).powi(2);
                let eg: f64 = (0..6)
                    .map(|j| (e.gradient[j] - g[j] as f64).powi(2))
                    .sum::<f64>()
                    / 6.0;
                for s in [0, 1] {
                    if s == 1 && v >= 0.1 {
                        continue;
                    }
                    acc[s][m][0] += ev;
                    acc[s][m][1] += eg;
                    acc[s][m][2] += 1.0;
                }
            }
        }
        eprintln!("shard {k} done");
    }
    for (s, name) in ["all", "near goal (V_eta < 0.1)"].iter().enumerate() {
        for (m, method) in ["centre crop", "mean of 5 crops"].iter().enumerate() {
            let [sv, sg, c] = acc[s][m];
            println!(
                "{name}, {method}: n {c}, RMSE V {:.4}, RMSE dV {:.4}",
                (sv / c).sqrt(),
                (sg / c).sqrt()
            );
        }
    }
    Ok(())
}
