//! Probe 29af (open loop): how often does a local network read a distractor under the tool as
//! a goal? `cargo run --release --example decoy_probe -- DATA ZETA CONVERGE MODEL...`
//!
//! DATA is a local set drawn with `dataset.distractor_pose_fraction = 1` (every pose of a
//! scene with distractors drawn around one of them, as around a cube), which none of the
//! MODELs trained on. Each sample is sorted by recomputing its draw from the set's own config
//! (`distractor_centre`): a *decoy* (the tool about a distractor) or a pose about a cube.
//! Each MODEL (the servo's `ClfEstimator`, its centre crop) is run on every sample. Printed
//! per model: among the decoys whose true V_η is at least ZETA (no goal near the tool), the
//! share with V̂ < ZETA (the hand-over would accept it) and with V̂ < CONVERGE (the loop
//! would close the gripper); and the RMSE of V̂ on the decoys and on the poses about cubes.
use clf::dataset::{distractor_centre, scenario, Dataset, DatasetConfig};
use clf::estimator::ClfEstimator;
use clf::render::{RgbImage, ViewKind};

fn main() -> clf::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 5 {
        eprintln!("usage: decoy_probe DATA ZETA CONVERGE MODEL...");
        std::process::exit(2);
    }
    let ds = Dataset::open(&args[1])?;
    let zeta: f64 = args[2].parse().expect("ZETA");
    let converge: f64 = args[3].parse().expect("CONVERGE");
    let cfg: DatasetConfig =
        serde_json::from_value(ds.manifest.config.clone()).expect("the set's config");
    assert!(
        cfg.dataset.distractor_pose_fraction > 0.0,
        "a set with decoy poses"
    );
    let n = ds.manifest.image_size;
    for model in &args[4..] {
        let est = ClfEstimator::load_on(std::path::Path::new(model), true)?;
        assert_eq!(est.input_size, n, "the dataset's view size");
        // [decoys, about cubes] x [sum sq V, count]; decoys far from a goal: [count, < ζ, < converge]
        let mut acc = [[0.0f64; 2]; 2];
        let mut far = [0usize; 3];
        for k in 0..ds.manifest.shards.len() {
            let d = ds.shard(k)?;
            for i in 0..d.len {
                let sc = scenario(&cfg, ViewKind::Local, d.scene_index[i] as u64);
                let decoy = distractor_centre(&cfg, ViewKind::Local, &sc, d.sample_index[i] as u64)
                    .is_some();
                let img = RgbImage {
                    width: n,
                    height: n,
                    data: d.image(i).to_vec(),
                };
                let e = est.infer(&img, &d.theta(i).map(f64::from).into())?;
                let v = d.value_weighted[i] as f64; // V_η
                let a = &mut acc[usize::from(!decoy)];
                a[0] += (e.value - v).powi(2);
                a[1] += 1.0;
                if decoy && v >= zeta {
                    far[0] += 1;
                    far[1] += usize::from(e.value < zeta);
                    far[2] += usize::from(e.value < converge);
                }
            }
        }
        let pct = |x: usize| 100.0 * x as f64 / far[0].max(1) as f64;
        println!(
            "{model}: decoys with V_eta >= {zeta}: {}, V-hat < zeta {} ({:.2} %), V-hat < converge {} ({:.2} %); RMSE V-hat decoys {:.4} (n {}), about cubes {:.4} (n {})",
            far[0],
            far[1],
            pct(far[1]),
            far[2],
            pct(far[2]),
            (acc[0][0] / acc[0][1].max(1.0)).sqrt(),
            acc[0][1],
            (acc[1][0] / acc[1][1].max(1.0)).sqrt(),
            acc[1][1],
        );
    }
    Ok(())
}
