//! `cargo bench`: the suites of `clf::bench` (the project's one benchmark harness, also
//! `clf bench`), from the source tree. `cargo bench -- render,servo` runs only those suites;
//! `CLF_BENCH_ROUND_MS` sets the round time (default 40 ms).

use std::time::Duration;

use clap::ValueEnum;
use clf::bench::Suite;
use clf::robot::RobotModel;

fn main() {
    clf::alloc::keep_frame_buffers();
    let wanted: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .flat_map(|a| a.split(',').map(str::to_string).collect::<Vec<_>>())
        .collect();
    let round_ms = std::env::var("CLF_BENCH_ROUND_MS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(40);
    tch::set_num_threads(2);
    let model = RobotModel::ur5();
    println!("{:<40} {:>14}", "benchmark", "ns per call");
    for &suite in Suite::value_variants() {
        if !wanted.is_empty() && !wanted.contains(&suite.name()) {
            continue;
        }
        let results = suite
            .run(&model, Duration::from_millis(round_ms))
            .unwrap_or_else(|e| panic!("suite {}: {e}", suite.name()));
        for r in results {
            println!("{:<40} {:>14.1}", r.name, r.ns_per_call);
        }
    }
}
