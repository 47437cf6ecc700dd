//! Batch-one inference of the shipped networks on each backend, against the machine's own GEMM
//! rate: the ratio that travels between machines (docs/speed.md "Inference engines").

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Duration;

use super::{time_ns, BenchResult};
use crate::estimator::ClfEstimator;
use crate::net::{stage_channels, ModelConfig};
use crate::robot::JointAngles;
use crate::{Error, Result};

/// The shipped networks' folder: `CLF_BENCH_MODELS`, else `models/cpu` under the working
/// directory.
fn models_dir() -> PathBuf {
    std::env::var_os("CLF_BENCH_MODELS").map_or_else(|| PathBuf::from("models/cpu"), PathBuf::from)
}

/// Floating-point operations (multiply and add counted apart) of one batch-one forward pass
/// of `cfg` at N × N: every convolution 2·C_in·C_out·k²·H_out·W_out, every linear layer
/// 2·in·out; batch norms, ReLUs, pooling and the additions are left out (they are < 1 %).
pub fn forward_flops(cfg: &ModelConfig, n: usize) -> f64 {
    let conv = |c_in: i64, c_out: i64, k: f64, side: f64| {
        2.0 * (c_in * c_out) as f64 * k * k * side * side
    };
    let [c1, c2, c3, c4] = stage_channels(cfg.width);
    let mut side = (n as f64 / 2.0).ceil();
    let mut flops = conv(3, c1, 7.0, side);
    side = (side / 2.0).ceil();
    let mut c_prev = c1;
    for (c, stride) in [(c1, 1.0), (c2, 2.0), (c3, 2.0), (c4, 2.0)] {
        side = (side / stride).ceil();
        flops += conv(c_prev, c, 3.0, side) + conv(c, c, 3.0, side);
        if c != c_prev || stride > 1.0 {
            flops += conv(c_prev, c, 1.0, side);
        }
        flops += 2.0 * conv(c, c, 3.0, side);
        c_prev = c;
    }
    let joints = cfg.joint_features_len() as f64;
    let [h1, h2] = cfg.hidden.map(|h| h as f64);
    flops + 2.0 * ((c4 as f64 + joints) * h1 + h1 * h2 + h2 * 7.0)
}

/// `gemm_f32_512`: one 512 × 512 × 512 f32 matrix product on libtorch (MKL), the machine's
/// dense-arithmetic yardstick; then for the shipped global and local Siamese networks,
/// `forward_<net>_<backend>`: the network alone on a prepared input (what
/// scripts/bench_inference.py times in the other engines), and `infer_<net>_<backend>`:
/// `ClfEstimator::infer` (centre crop, normalisation, g(θ), the network), each on libtorch and
/// on ONNX Runtime, with the forward pass's GFLOP.
pub fn run_inference(round: Duration) -> Result<Vec<BenchResult>> {
    use tch::{Device, Kind, Tensor};
    let a = Tensor::randn([512, 512], (Kind::Float, Device::Cpu));
    let b = Tensor::randn([512, 512], (Kind::Float, Device::Cpu));
    let gemm_ns = time_ns(round, |_| {
        let _ = black_box(a.matmul(&b));
    });
    let mut out = vec![BenchResult::with_work(
        "gemm_f32_512",
        gemm_ns,
        2.0 * 512f64.powi(3) / 1e9,
    )];
    let theta = JointAngles::from(crate::HOME_THETA);
    for which in ["global", "local"] {
        let path = models_dir().join(format!("{which}-siamese.safetensors"));
        if !path.is_file() {
            return Err(Error::InvalidSetting {
                what: "clf bench --suite inference".into(),
                field: "CLF_BENCH_MODELS".into(),
                message: format!("{}: no such file (the shipped networks; run from the repository root or set CLF_BENCH_MODELS)", path.display()),
            });
        }
        for backend in [
            crate::infer::BackendChoice::OnnxRuntime,
            crate::infer::BackendChoice::Torch,
        ] {
            if backend == crate::infer::BackendChoice::OnnxRuntime
                && crate::infer::runtime().is_err()
            {
                continue;
            }
            let est =
                ClfEstimator::load_on(&path, backend == crate::infer::BackendChoice::OnnxRuntime)?;
            let meta = crate::checkpoint::CheckpointMeta::for_weights(&path)?;
            let image = crate::render::RgbImage::new(est.input_size, est.input_size);
            for _ in 0..5 {
                est.infer(&image, &theta)?;
            }
            let ns = time_ns(round, |_| {
                black_box(est.infer(&image, &theta).ok());
            });
            let gflop = forward_flops(&meta.model, est.input_size) / 1e9;
            let forward = forward_ns(&path, &meta, backend, round)?;
            out.push(BenchResult::with_work(
                &format!("forward_{which}_{}", est.backend()),
                forward,
                gflop,
            ));
            out.push(BenchResult::with_work(
                &format!("infer_{which}_{}", est.backend()),
                ns,
                gflop,
            ));
        }
    }
    Ok(out)
}

/// The network alone on a prepared input: `ClfNet::forward` under `no_grad` (the image
/// channels-last, as `prepare_images` lays it out) or `OrtNet::run`.
fn forward_ns(
    path: &std::path::Path,
    meta: &crate::checkpoint::CheckpointMeta,
    backend: crate::infer::BackendChoice,
    round: Duration,
) -> Result<f64> {
    use tch::{nn, Device, Kind, Tensor};
    let n = meta.input_size as i64;
    let mut vs = nn::VarStore::new(Device::Cpu);
    let net = crate::net::ClfNet::new(&vs.root(), &meta.model);
    crate::checkpoint::load_weights(&mut vs, path)?;
    let img = Tensor::zeros([1, n, n, 3], (Kind::Uint8, Device::Cpu));
    let x = crate::net::ClfNet::prepare_images(&img, Device::Cpu);
    let g = Tensor::rand([1, 72], (Kind::Float, Device::Cpu));
    if backend == crate::infer::BackendChoice::Torch {
        let pass = || {
            let _ = tch::no_grad(|| black_box(net.forward(&x, &g, false)));
        };
        for _ in 0..5 {
            pass();
        }
        return Ok(time_ns(round, |_| {
            pass();
        }));
    }
    let ort = crate::infer::OrtNet::of_network(&vs, &meta.model, meta.input_size)?;
    let joints = meta.model.joint_features_len();
    let planar = Vec::<f32>::try_from(x.contiguous().flatten(0, -1))
        .map_err(|e| Error::Torch(e.to_string()))?;
    let jf = vec![0.1f32; joints];
    for _ in 0..5 {
        ort.run(&planar, &jf)?;
    }
    Ok(time_ns(round, |_| {
        black_box(ort.run(&planar, &jf).ok());
    }))
}
