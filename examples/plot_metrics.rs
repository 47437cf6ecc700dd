//! Redraws `loss.png` from a training run's `metrics.jsonl`.
//!
//! `cargo run --release --example plot_metrics -- RUN_DIR`

fn main() {
    let dir = std::path::PathBuf::from(
        std::env::args()
            .nth(1)
            .expect("usage: plot_metrics RUN_DIR"),
    );
    let text = std::fs::read_to_string(dir.join("metrics.jsonl")).expect("metrics.jsonl");
    let history: Vec<clf::checkpoint::EpochMetrics> = text
        .lines()
        .map(|l| serde_json::from_str(l).expect("metrics line"))
        .collect();
    clf::train::loss_plot(&history)
        .save_png(dir.join("loss.png"))
        .expect("write loss.png");
}
