//! Line charts with a log-scale y axis (loss curves, cLf traces), drawn with the project's
//! image type and bitmap font: light decade grid, labelled axes, a legend, optional vertical
//! markers and shaded x ranges.

mod font;

pub use font::{draw_text, text_width};

use crate::render::RgbImage;

const PAD: usize = 48;
const GREY: [u8; 3] = [60, 60, 60];

/// One curve.
#[derive(Debug, Clone)]
pub struct Series {
    pub name: String,
    /// (x, y) points; y ≤ 0 or non-finite points break the line.
    pub points: Vec<(f64, f64)>,
    pub rgb: [u8; 3],
}

/// A chart to draw.
#[derive(Debug, Clone)]
pub struct Chart {
    pub width: usize,
    pub height: usize,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Vertical lines at these x.
    pub markers: Vec<(f64, [u8; 3])>,
    /// Shaded x ranges (background).
    pub spans: Vec<(f64, f64, [u8; 3])>,
    /// Short ticks at these x along the bottom of the plot area (events too dense for
    /// markers, e.g. the steps a safety filter acted on).
    pub ticks: Vec<(f64, [u8; 3])>,
    /// Where to label the x axis (default: both ends and the middle).
    pub x_ticks: Option<Vec<f64>>,
}

impl Chart {
    /// An empty chart of the given size.
    pub fn new(width: usize, height: usize, x_label: &str, y_label: &str) -> Self {
        Chart {
            width,
            height,
            x_label: x_label.into(),
            y_label: y_label.into(),
            series: Vec::new(),
            markers: Vec::new(),
            ticks: Vec::new(),
            spans: Vec::new(),
            x_ticks: None,
        }
    }

    /// Draws the chart. The y range spans whole decades around the positive data.
    pub fn draw(&self) -> RgbImage {
        let mut img = RgbImage::new(self.width, self.height);
        img.data.fill(255);
        let Some(f) = self.frame() else {
            return img;
        };
        self.draw_spans(&mut img, &f);
        self.draw_labels(&mut img, &f);
        self.draw_legend(&mut img);
        self.draw_marks(&mut img, &f);
        self.draw_series(&mut img, &f);
        img
    }

    /// The data's ranges: whole decades of the positive y values, x from least to most.
    fn frame(&self) -> Option<Frame> {
        let points = || self.series.iter().flat_map(|s| s.points.iter());
        let ys: Vec<f64> = points()
            .map(|p| p.1)
            .filter(|v| v.is_finite() && *v > 0.0)
            .collect();
        let xs: Vec<f64> = points().map(|p| p.0).filter(|v| v.is_finite()).collect();
        if ys.is_empty() || xs.is_empty() {
            return None;
        }
        let (lo, hi) = ys
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v.log10()), b.max(v.log10()))
            });
        let (x0, x1) = xs
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        Some(Frame {
            w: self.width,
            h: self.height,
            lo: lo.floor(),
            hi: hi.ceil().max(lo.floor() + 1.0),
            x0,
            x1: if x1 > x0 { x1 } else { x0 + 1.0 },
        })
    }

    /// The shaded x ranges.
    fn draw_spans(&self, img: &mut RgbImage, f: &Frame) {
        for &(a, b, rgb) in &self.spans {
            let xa = f.x_of(a.max(f.x0)).round() as i64;
            let xb = f.x_of(b.min(f.x1)).round() as i64;
            for x in xa..=xb {
                for y in PAD as i64..(f.h - PAD) as i64 {
                    put(img, x, y, rgb);
                }
            }
        }
    }

    /// The decade grid with its labels, the x ticks' labels and the axis labels.
    fn draw_labels(&self, img: &mut RgbImage, f: &Frame) {
        let (w, h) = (f.w, f.h);
        for d in (f.lo as i64)..=(f.hi as i64) {
            let y = f.y_of(10f64.powi(d as i32));
            line(img, (PAD as f64, y), ((w - PAD) as f64, y), [225, 225, 225]);
            let label = format!("1e{d}");
            let lw = text_width(&label, 1);
            draw_text(img, PAD as i64 - 6 - lw, y as i64 - 3, &label, 1, GREY);
        }
        let ticks = self
            .x_ticks
            .clone()
            .unwrap_or_else(|| vec![f.x0, 0.5 * (f.x0 + f.x1), f.x1]);
        for x in ticks {
            let label = if x.fract() == 0.0 {
                format!("{x:.0}")
            } else {
                format!("{x:.1}")
            };
            let px = f.x_of(x) as i64 - text_width(&label, 1) / 2;
            draw_text(img, px, (h - PAD) as i64 + 6, &label, 1, GREY);
        }
        let xl = text_width(&self.x_label, 1);
        let y = (h - PAD) as i64 + 20;
        draw_text(img, (w as i64 - xl) / 2, y, &self.x_label, 1, GREY);
        draw_text(img, 8, 8, &self.y_label, 1, GREY);
    }

    /// Each series' name and colour, right-aligned above the plot.
    fn draw_legend(&self, img: &mut RgbImage) {
        let legend_width: i64 = self
            .series
            .iter()
            .map(|s| 24 + text_width(&s.name, 1))
            .sum();
        let mut lx = (self.width - PAD) as i64 - legend_width;
        for s in &self.series {
            line(img, (lx as f64, 12.0), (lx as f64 + 14.0, 12.0), s.rgb);
            draw_text(img, lx + 18, 9, &s.name, 1, GREY);
            lx += 24 + text_width(&s.name, 1);
        }
    }

    /// The vertical markers (full height) and ticks (at the bottom).
    fn draw_marks(&self, img: &mut RgbImage, f: &Frame) {
        let bottom = (f.h - PAD) as f64;
        for &(x, rgb) in &self.markers {
            let px = f.x_of(x);
            line(img, (px, PAD as f64), (px, bottom), rgb);
        }
        for &(x, rgb) in &self.ticks {
            let px = f.x_of(x);
            line(img, (px, bottom - 8.0), (px, bottom - 1.0), rgb);
        }
    }

    /// The axes, then the curves (non-positive or non-finite points break a line).
    fn draw_series(&self, img: &mut RgbImage, f: &Frame) {
        let (w, h) = (f.w, f.h);
        for (a, b) in [
            ((PAD, PAD), (PAD, h - PAD)),
            ((PAD, h - PAD), (w - PAD, h - PAD)),
        ] {
            let (a, b) = ((a.0 as f64, a.1 as f64), (b.0 as f64, b.1 as f64));
            line(img, a, b, [0, 0, 0]);
        }
        let ok = |q: (f64, f64)| q.0.is_finite() && q.1.is_finite() && q.1 > 0.0;
        for s in &self.series {
            for p in s.points.windows(2) {
                if ok(p[0]) && ok(p[1]) {
                    let a = (f.x_of(p[0].0), f.y_of(p[0].1));
                    let b = (f.x_of(p[1].0), f.y_of(p[1].1));
                    line(img, a, b, s.rgb);
                }
            }
        }
    }
}

/// A chart's pixel size and data ranges (y in decades).
struct Frame {
    w: usize,
    h: usize,
    lo: f64,
    hi: f64,
    x0: f64,
    x1: f64,
}

impl Frame {
    fn x_of(&self, x: f64) -> f64 {
        PAD as f64 + (self.w - 2 * PAD) as f64 * (x - self.x0) / (self.x1 - self.x0)
    }

    fn y_of(&self, v: f64) -> f64 {
        (self.h - PAD) as f64
            - (self.h - 2 * PAD) as f64 * (v.log10() - self.lo) / (self.hi - self.lo)
    }
}

/// Sets one pixel if it lies in the image.
pub fn put(img: &mut RgbImage, x: i64, y: i64, rgb: [u8; 3]) {
    if x >= 0 && y >= 0 && (x as usize) < img.width && (y as usize) < img.height {
        let i = 3 * (y as usize * img.width + x as usize);
        img.data[i..i + 3].copy_from_slice(&rgb);
    }
}

/// A two-pixel-wide line from `a` to `b` (pixel coordinates).
pub fn line(img: &mut RgbImage, a: (f64, f64), b: (f64, f64), rgb: [u8; 3]) {
    if !(a.0.is_finite() && a.1.is_finite() && b.0.is_finite() && b.1.is_finite()) {
        return;
    }
    let steps = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as usize).clamp(1, 1 << 16);
    for s in 0..=steps {
        let t = s as f64 / steps as f64;
        let (x, y) = (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
        for (dx, dy) in [(0, 0), (1, 0), (0, 1)] {
            put(img, x.round() as i64 + dx, y.round() as i64 + dy, rgb);
        }
    }
}
