//! Table II's figure (table2.png).

use super::*;

/// The figure: grasp success per method and condition with binomial error bars (left), and
/// the converged trials' position error (cm) and |yaw error| (°) per method and condition
/// (right, one dot per trial, the mean as a bar).
pub fn table2_figure(t: &Table2) -> RgbImage {
    let mut img = RgbImage::new(W, H);
    img.data.fill(255);
    let rows: Vec<&MethodResult> = t.methods.iter().collect();
    success_panel(&mut img, &rows);
    let position: &dyn Fn(&PoseError) -> f64 = &|e| e.distance_cm();
    let yaw: &dyn Fn(&PoseError) -> f64 = &|e| e.yaw_deg.abs();
    for (p, (title, max, f)) in [
        ("position error (cm), converged trials", 5.0, position),
        ("absolute yaw error (deg), converged trials", 20.0, yaw),
    ]
    .into_iter()
    .enumerate()
    {
        let x0 = 400.0 + p as f64 * 290.0;
        error_panel(&mut img, (x0, x0 + 250.0), title, max, f, &rows);
    }
    legend(&mut img, &rows);
    img
}

const W: usize = 960;
const H: usize = 400;
const GREY: [u8; 3] = [60, 60, 60];

fn colour(method: &str) -> [u8; 3] {
    match method {
        "Siam." => [31, 119, 180],
        "Vanilla" => [255, 127, 14],
        _ => [44, 160, 44],
    }
}

/// A panel's title, grid and axes from `x0` to `x1` for values 0..`max`; returns its
/// vertical extent (y0 at the top, y1 on the axis).
fn axes(img: &mut RgbImage, (x0, x1): (f64, f64), title: &str, max: f64) -> (f64, f64) {
    let (y0, y1) = (40.0, (H - 60) as f64);
    draw_text(img, x0 as i64, 12, title, 1, GREY);
    for k in 0..=4 {
        let v = max * k as f64 / 4.0;
        let y = y1 - (y1 - y0) * k as f64 / 4.0;
        line(img, (x0, y), (x1, y), [228, 228, 228]);
        let label = if v.fract() == 0.0 {
            format!("{v:.0}")
        } else {
            format!("{v:.1}")
        };
        let x = x0 as i64 - 6 - text_width(&label, 1);
        draw_text(img, x, y as i64 - 3, &label, 1, GREY);
    }
    line(img, (x0, y0), (x0, y1), [0, 0, 0]);
    line(img, (x0, y1), (x1, y1), [0, 0, 0]);
    (y0, y1)
}

/// Left: each row's success rate as a bar with its binomial sd.
fn success_panel(img: &mut RgbImage, rows: &[&MethodResult]) {
    let (lx0, lx1) = (60.0, 330.0);
    let title = "grasp success (%), +- binomial sd";
    let (y0, y1) = axes(img, (lx0, lx1), title, 100.0);
    let slot = (lx1 - lx0) / rows.len().max(1) as f64;
    for (i, r) in rows.iter().enumerate() {
        let cx = lx0 + slot * (i as f64 + 0.5);
        let y_of = |v: f64| y1 - (y1 - y0) * v.clamp(0.0, 1.0);
        let top = y_of(r.success_rate);
        for x in (cx - slot * 0.3) as i64..=(cx + slot * 0.3) as i64 {
            for y in top as i64..y1 as i64 {
                put(img, x, y, colour(&r.method));
            }
        }
        let (a, b) = (
            y_of(r.success_rate - r.success_sd),
            y_of(r.success_rate + r.success_sd),
        );
        line(img, (cx, a), (cx, b), [0, 0, 0]);
        line(img, (cx - 4.0, a), (cx + 4.0, a), [0, 0, 0]);
        line(img, (cx - 4.0, b), (cx + 4.0, b), [0, 0, 0]);
        slot_label(img, cx, y1, &r.lighting);
    }
}

/// Right: one dot per converged trial of `f(pose error)`, the mean as a bar.
fn error_panel(
    img: &mut RgbImage,
    (px0, px1): (f64, f64),
    title: &str,
    max: f64,
    f: &dyn Fn(&PoseError) -> f64,
    rows: &[&MethodResult],
) {
    let (y0, y1) = axes(img, (px0, px1), title, max);
    let slot = (px1 - px0) / rows.len().max(1) as f64;
    for (i, r) in rows.iter().enumerate() {
        let cx = px0 + slot * (i as f64 + 0.5);
        let vals: Vec<f64> = r
            .results
            .iter()
            .filter(|t| matches!(t.outcome, Outcome::Grasped | Outcome::FailedGrasp))
            .filter_map(|t| t.pose_error.as_ref().map(f))
            .collect();
        let y_of = |v: f64| y1 - (y1 - y0) * (v / max).clamp(0.0, 1.0);
        for (k, v) in vals.iter().enumerate() {
            let jitter = ((k * 7919) % 11) as f64 - 5.0;
            let (x, y) = (cx + jitter, y_of(*v));
            for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                put(img, x as i64 + dx, y as i64 + dy, colour(&r.method));
            }
        }
        let (m, _) = mean_sd(&vals);
        if m.is_finite() {
            line(img, (cx - 8.0, y_of(m)), (cx + 8.0, y_of(m)), [0, 0, 0]);
        }
        slot_label(img, cx, y1, &r.lighting);
    }
}

/// The methods present, each with its colour.
fn legend(img: &mut RgbImage, rows: &[&MethodResult]) {
    let mut lx = 60i64;
    for name in ["Siam.", "Vanilla", "Oracle"] {
        if rows.iter().any(|r| r.method == name) {
            for x in lx..lx + 12 {
                for y in (H - 22) as i64..(H - 12) as i64 {
                    put(img, x, y, colour(name));
                }
            }
            draw_text(img, lx + 16, (H - 21) as i64, name, 1, GREY);
            lx += 30 + text_width(name, 1);
        }
    }
}

/// The condition's name centred under a slot of a panel whose axis is at `y_axis`.
fn slot_label(img: &mut RgbImage, cx: f64, y_axis: f64, lighting: &str) {
    let label = &lighting[..lighting.len().min(5)];
    let x = cx as i64 - text_width(label, 1) / 2;
    draw_text(img, x, y_axis as i64 + 6, label, 1, GREY);
}
