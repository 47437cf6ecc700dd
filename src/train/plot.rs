//! The loss-curve PNG: log-scale losses per epoch (train blue, evaluation orange, the
//! evaluation ℓ_C grey) on a light grid with labelled decades and epochs, drawn with the
//! project's image type and bitmap font.

use crate::render::{draw_text, text_width, RgbImage};

use super::trainer::EpochMetrics;

const W: usize = 640;
const H: usize = 360;
const PAD: usize = 48;
const GREY: [u8; 3] = [60, 60, 60];

fn put(img: &mut RgbImage, x: i64, y: i64, rgb: [u8; 3]) {
    if x >= 0 && y >= 0 && (x as usize) < img.width && (y as usize) < img.height {
        let i = 3 * (y as usize * img.width + x as usize);
        img.data[i..i + 3].copy_from_slice(&rgb);
    }
}

fn line(img: &mut RgbImage, a: (f64, f64), b: (f64, f64), rgb: [u8; 3]) {
    let steps = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as usize).max(1);
    for s in 0..=steps {
        let t = s as f64 / steps as f64;
        let (x, y) = (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
        for (dx, dy) in [(0, 0), (1, 0), (0, 1)] {
            put(img, x.round() as i64 + dx, y.round() as i64 + dy, rgb);
        }
    }
}

/// Draws the curves of a training history.
pub fn loss_plot(history: &[EpochMetrics]) -> RgbImage {
    let mut img = RgbImage::new(W, H);
    img.data.fill(255);
    let series: Vec<(Vec<f64>, [u8; 3])> = vec![
        (
            history.iter().map(|e| e.train_loss).collect(),
            [31, 119, 180],
        ),
        (
            history.iter().map(|e| e.eval.loss).collect(),
            [255, 127, 14],
        ),
        (
            history.iter().map(|e| e.eval.consistency_loss).collect(),
            [150, 150, 150],
        ),
    ];
    let vals: Vec<f64> = series
        .iter()
        .flat_map(|s| s.0.iter().copied())
        .filter(|v| v.is_finite() && *v > 0.0)
        .collect();
    if vals.is_empty() {
        return img;
    }
    let (lo, hi) = vals
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v.log10()), b.max(v.log10()))
        });
    let (lo, hi) = (lo.floor(), hi.ceil().max(lo.floor() + 1.0));
    let n = history.len().max(2) - 1;
    let x_of = |i: usize| PAD as f64 + (W - 2 * PAD) as f64 * i as f64 / n as f64;
    let y_of = |v: f64| (H - PAD) as f64 - (H - 2 * PAD) as f64 * (v.log10() - lo) / (hi - lo);
    // Decade grid lines and the frame.
    for d in (lo as i64)..=(hi as i64) {
        let y = y_of(10f64.powi(d as i32));
        line(
            &mut img,
            (PAD as f64, y),
            ((W - PAD) as f64, y),
            [225, 225, 225],
        );
        let label = format!("1e{d}");
        let lw = text_width(&label, 1);
        draw_text(&mut img, PAD as i64 - 6 - lw, y as i64 - 3, &label, 1, GREY);
    }
    for i in [0, n / 2, n] {
        let label = format!("{}", i + 1);
        let x = x_of(i) as i64 - text_width(&label, 1) / 2;
        draw_text(&mut img, x, (H - PAD) as i64 + 6, &label, 1, GREY);
    }
    draw_text(
        &mut img,
        (W / 2) as i64 - 15,
        (H - PAD) as i64 + 20,
        "epoch",
        1,
        GREY,
    );
    draw_text(&mut img, 8, 8, "loss (log)", 1, GREY);
    let mut lx = (W - PAD) as i64 - 200;
    let legend = [
        ("train", [31, 119, 180]),
        ("eval", [255, 127, 14]),
        ("eval lC", [150, 150, 150]),
    ];
    for (name, rgb) in legend {
        line(&mut img, (lx as f64, 12.0), (lx as f64 + 14.0, 12.0), rgb);
        draw_text(&mut img, lx + 18, 9, name, 1, GREY);
        lx += 24 + text_width(name, 1);
    }
    for (a, b) in [
        ((PAD, PAD), (PAD, H - PAD)),
        ((PAD, H - PAD), (W - PAD, H - PAD)),
    ] {
        line(
            &mut img,
            (a.0 as f64, a.1 as f64),
            (b.0 as f64, b.1 as f64),
            [0, 0, 0],
        );
    }
    for (s, rgb) in &series {
        for i in 1..s.len() {
            if s[i - 1] > 0.0 && s[i] > 0.0 {
                line(
                    &mut img,
                    (x_of(i - 1), y_of(s[i - 1])),
                    (x_of(i), y_of(s[i])),
                    *rgb,
                );
            }
        }
    }
    img
}
