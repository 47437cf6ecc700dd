//! Is the rising evaluation loss over-fitting or a train/eval-mode mismatch? Evaluates a
//! checkpoint in evaluation mode (BatchNorm running statistics, no augmentation) on the
//! training split and on the held-out split of its dataset.
//!
//! `cargo run --release --example split_gap -- runs/cpu/global-siamese/best.safetensors data/cpu/global`

use clf::checkpoint::{load_weights, meta_path, CheckpointMeta};
use clf::dataset::Dataset;
use clf::net::ClfNet;
use clf::robot::RobotModel;
use clf::train::{evaluate, EvalPass, Split};
use tch::{nn, Device};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    anyhow::ensure!(args.len() == 3, "usage: split_gap CHECKPOINT DATASET");
    let weights = std::path::Path::new(&args[1]);
    let meta = CheckpointMeta::from_file(&meta_path(weights))?;
    let ds = Dataset::open(&args[2])?;
    let mut vs = nn::VarStore::new(Device::Cpu);
    let net = ClfNet::new(&vs.root(), &meta.model);
    load_weights(&mut vs, weights)?;
    let chain = RobotModel::ur5().chain;
    for split in [Split::Train, Split::Eval] {
        let m = evaluate(
            &net,
            &ds,
            &chain,
            &meta.train_config,
            &meta.weights,
            Device::Cpu,
            EvalPass {
                split,
                ..EvalPass::held_out()
            },
        )?;
        println!(
            "{split:?}: samples {} loss {:.3} RMSE V {:.3} dV {:.3} MRE V {:.3} dV {:.3}",
            m.samples, m.loss, m.rmse_v, m.rmse_dv, m.mre_v, m.mre_dv
        );
    }
    Ok(())
}
