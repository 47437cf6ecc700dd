//! Which joint-space gradient points downhill near the goal: the network's ∂V̂ output, or
//! the finite difference of its own V̂ over θ at the same image (what ℓ_C, eq. 9, ties ∂V̂
//! to)? Compares both to the true ∂V_η on a held-out split: RMSE, the mean cosine with the
//! true gradient, and the share of samples where the step −∂ would climb (cosine < 0).
//!
//! `cargo run --release --example gradient_probe -- CHECKPOINT DATASET [DELTA]`

use clf::checkpoint::{load_weights, meta_path, CheckpointMeta};
use clf::dataset::Dataset;
use clf::net::{siamese_descriptors, ClfNet};
use clf::robot::RobotModel;
use clf::train::{spawn_loader, LoaderSpec, Split};
use tch::{nn, Device, Kind};

#[derive(Default)]
struct Acc {
    n: f64,
    se: [f64; 3],
    cos: [f64; 3],
    climb: [f64; 3],
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    anyhow::ensure!(
        args.len() >= 3,
        "usage: gradient_probe CHECKPOINT DATASET [DELTA]"
    );
    let weights = std::path::Path::new(&args[1]);
    let delta: f64 = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(0.05);
    let meta = CheckpointMeta::from_file(&meta_path(weights))?;
    let ds = Dataset::open(&args[2])?;
    let mut vs = nn::VarStore::new(Device::Cpu);
    let net = ClfNet::new(&vs.root(), &meta.model);
    load_weights(&mut vs, weights)?;
    let chain = RobotModel::ur5().chain;
    let cfg = &meta.train_config;
    let spec = LoaderSpec {
        dataset: ds,
        chain: chain.clone(),
        split: Split::Eval,
        batch_size: 64,
        eval_fraction: cfg.train.eval_fraction,
        seed: cfg.train.seed,
        epoch: 0,
        augment: None,
        center_crop: cfg.augment.enabled.then_some(cfg.augment.crop_fraction),
        delta_theta: delta,
        value_target: clf::checkpoint::ValueTarget::VEta,
        value_cap: 0.0,
        verify_checksums: false,
        permute_images: None,
    };
    let (rx, handle) = spawn_loader(spec, 4);
    let bands = [f64::INFINITY, 0.5, 0.1];
    let mut acc: Vec<Acc> = bands.iter().map(|_| Acc::default()).collect();
    tch::no_grad(|| -> anyhow::Result<()> {
        for batch in rx {
            let b = batch?;
            let n = b.thetas.len() as i64;
            let images = ClfNet::prepare_images(&b.images, Device::Cpu);
            let feats = net.features(&images, false);
            // Central differences: θ ± δ e_i.
            let plus = siamese_descriptors(&chain, &b.thetas, delta);
            let minus = siamese_descriptors(&chain, &b.thetas, -delta);
            let op = net.head_shared(&feats, &plus, 7).view([7, n, 7]);
            let om = net.head_shared(&feats, &minus, 7).view([7, n, 7]);
            let out = op.get(0);
            let dv = out.narrow(1, 1, 6);
            let fd_fwd = (op.narrow(0, 1, 6).select(2, 0).transpose(0, 1)
                - out.select(1, 0).unsqueeze(1))
                / delta;
            let fd_c = (op.narrow(0, 1, 6).select(2, 0) - om.narrow(0, 1, 6).select(2, 0))
                .transpose(0, 1)
                / (2.0 * delta);
            let truth = &b.gradient;
            let v: Vec<f32> = Vec::try_from(&b.value)?;
            for (k, est) in [dv, fd_fwd, fd_c].iter().enumerate() {
                let se: Vec<f32> = Vec::try_from((est - truth).square().sum_dim_intlist(
                    [1i64].as_slice(),
                    false,
                    Kind::Float,
                ))?;
                let cos: Vec<f32> = Vec::try_from(
                    (est * truth).sum_dim_intlist([1i64].as_slice(), false, Kind::Float)
                        / (est.norm_scalaropt_dim(2, [1], false)
                            * truth.norm_scalaropt_dim(2, [1], false))
                        .clamp_min(1e-12),
                )?;
                for i in 0..n as usize {
                    for (a, &bound) in acc.iter_mut().zip(&bands) {
                        if (v[i] as f64) < bound {
                            if k == 0 {
                                a.n += 1.0;
                            }
                            a.se[k] += se[i] as f64 / 6.0;
                            a.cos[k] += cos[i] as f64;
                            a.climb[k] += f64::from(u8::from(cos[i] < 0.0));
                        }
                    }
                }
            }
        }
        Ok(())
    })?;
    let _ = handle.join();
    println!("delta {delta}");
    for (a, bound) in acc.iter().zip(bands) {
        println!("V_eta < {bound}: {} samples", a.n);
        for (k, name) in ["dV output", "FD forward", "FD central"].iter().enumerate() {
            println!(
                "  {name:11} RMSE {:.3}  mean cos {:.3}  climbs {:.1} %",
                (a.se[k] / a.n).sqrt(),
                a.cos[k] / a.n,
                100.0 * a.climb[k] / a.n
            );
        }
    }
    Ok(())
}
