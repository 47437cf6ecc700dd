//! `clf bench`: the benchmark suites of [`clf::bench`], from the binary.

use std::time::Duration;

use anyhow::Result;
use clap::Args;
use serde_json::json;

use clf::bench::Suite;
use clf::robot::RobotModel;

use super::print_json;

#[derive(Args)]
pub struct BenchArgs {
    /// Print JSON: name -> nanoseconds per call, plus the thread count.
    #[arg(long)]
    pub json: bool,
    /// Milliseconds per timing round.
    #[arg(long, default_value_t = 40)]
    pub round_ms: u64,
    /// libtorch CPU threads for the network benchmarks (0 = libtorch's default).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Which groups to run.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "kinematics,render,network,servo,barrier"
    )]
    pub suite: Vec<Suite>,
}

pub fn run(model: &RobotModel, args: BenchArgs) -> Result<()> {
    let round = Duration::from_millis(args.round_ms);
    if args.threads > 0 {
        tch::set_num_threads(args.threads as i32);
    }
    let mut results = Vec::new();
    for &s in <Suite as clap::ValueEnum>::value_variants() {
        if args.suite.contains(&s) {
            results.extend(s.run(model, round)?);
        }
    }
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    if args.json {
        let mut m = serde_json::Map::new();
        for r in &results {
            m.insert(r.name.clone(), json!(r.ns_per_call));
            if let Some(g) = r.gflop {
                m.insert(format!("{}_gflop", r.name), json!(g));
            }
        }
        m.insert("threads".into(), json!(threads));
        print_json(&serde_json::Value::Object(m));
    } else {
        println!(
            "{:<40} {:>14} {:>14} {:>10} {:>9}",
            "benchmark", "ns per call", "calls per s", "GFLOP/s", "of GEMM"
        );
        // The rate of `gemm_f32_512` (the inference suite) is this machine's yardstick.
        let gemm = results
            .iter()
            .find(|r| r.name == "gemm_f32_512")
            .and_then(|r| Some(r.gflop? / r.ns_per_call * 1e9));
        for r in &results {
            let rate = r.gflop.map(|g| g / r.ns_per_call * 1e9);
            let of_gemm = rate
                .zip(gemm)
                .map(|(r, g)| format!("{:.0} %", 100.0 * r / g));
            println!(
                "{:<40} {:>14.1} {:>14.1} {:>10} {:>9}",
                r.name,
                r.ns_per_call,
                1e9 / r.ns_per_call,
                rate.map_or(String::new(), |r| format!("{r:.1}")),
                of_gemm.unwrap_or_default()
            );
        }
        println!("({threads} threads available)");
    }
    Ok(())
}
