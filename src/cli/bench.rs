//! `clf bench`: a quick in-process benchmark of the hot paths.

use std::time::Duration;

use anyhow::Result;
use clap::{Args, ValueEnum};
use serde_json::json;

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
    pub suite: Vec<BenchSuite>,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BenchSuite {
    Kinematics,
    Render,
    Network,
    Servo,
    Barrier,
}

pub fn run(model: &RobotModel, args: BenchArgs) -> Result<()> {
    let BenchArgs {
        json,
        round_ms,
        threads: threads_arg,
        suite,
    } = args;
    let round = Duration::from_millis(round_ms);
    let mut results = Vec::new();
    if suite.contains(&BenchSuite::Kinematics) {
        results.extend(clf::bench::run_kinematics(model, round));
    }
    if suite.contains(&BenchSuite::Render) {
        let sim = clf::render::SimConfig::default();
        let renderer = clf::render::SceneRenderer::new(model.clone(), sim)?;
        results.extend(clf::bench::run_render(&renderer, round));
    }
    if suite.contains(&BenchSuite::Network) {
        if threads_arg > 0 {
            tch::set_num_threads(threads_arg as i32);
        }
        results.extend(clf::bench::run_network(round));
    }
    if suite.contains(&BenchSuite::Servo) {
        if threads_arg > 0 {
            tch::set_num_threads(threads_arg as i32);
        }
        results.extend(clf::bench::run_servo(round)?);
    }
    if suite.contains(&BenchSuite::Barrier) {
        results.extend(clf::bench::run_barrier(round)?);
    }
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    if json {
        let mut m = serde_json::Map::new();
        for r in &results {
            m.insert(r.name.clone(), json!(r.ns_per_call));
        }
        m.insert("threads".into(), json!(threads));
        print_json(&serde_json::Value::Object(m));
    } else {
        println!(
            "{:<24} {:>14} {:>14}",
            "benchmark", "ns per call", "calls per s"
        );
        for r in &results {
            println!(
                "{:<24} {:>14.1} {:>14.1}",
                r.name,
                r.ns_per_call,
                1e9 / r.ns_per_call
            );
        }
        println!("({threads} threads available)");
    }
    Ok(())
}
