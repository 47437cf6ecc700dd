//! The loss-curve PNG: log-scale losses per epoch (train blue, evaluation orange, the
//! evaluation ℓ_C grey), drawn with [`crate::chart::Chart`].

use crate::chart::{Chart, Series};
use crate::render::RgbImage;

use crate::checkpoint::EpochMetrics;

/// Draws the curves of a training history.
pub fn loss_plot(history: &[EpochMetrics]) -> RgbImage {
    let curve = |name: &str, rgb: [u8; 3], f: &dyn Fn(&EpochMetrics) -> f64| Series {
        name: name.into(),
        points: history.iter().map(|e| (e.epoch as f64, f(e))).collect(),
        rgb,
    };
    let mut chart = Chart::new(640, 360, "epoch", "loss (log)");
    chart.series = vec![
        curve("train", [31, 119, 180], &|e| e.train_loss),
        curve("eval", [255, 127, 14], &|e| e.eval.loss),
        curve("eval lC", [150, 150, 150], &|e| e.eval.consistency_loss),
    ];
    if let (Some(a), Some(b)) = (history.first(), history.last()) {
        let mid = (a.epoch + b.epoch) / 2;
        let mut ticks = vec![a.epoch as f64, mid as f64, b.epoch as f64];
        ticks.dedup();
        chart.x_ticks = Some(ticks);
    }
    chart.draw()
}
