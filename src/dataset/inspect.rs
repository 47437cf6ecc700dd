//! `clf dataset inspect`: counts, label statistics and a preview grid.

use std::path::Path;

use rand::seq::index::sample as sample_indices;
use serde::Serialize;

use super::config::DatasetConfig;
use super::generate::SampleContext;
use super::reader::Dataset;
use super::sampling::stream_rng;
use crate::render::RgbImage;
use crate::robot::JointAngles;
use crate::Result;

/// Statistics of a dataset.
#[derive(Debug, Clone, Serialize)]
pub struct InspectReport {
    pub samples: usize,
    pub shards: usize,
    pub view: String,
    pub image_size: usize,
    /// Scenes with 1, 2, 3, … cubes.
    pub scenes_by_cube_count: Vec<usize>,
    pub scenes: usize,
    /// V histogram: counts in decades [1e-4, 1e-3), …, [1, 10), with under/overflow at the ends.
    pub v_histogram_edges: Vec<f64>,
    pub v_histogram: Vec<usize>,
    pub v_mean: f64,
    pub v_max: f64,
    /// Per joint: min and max of ∂V.
    pub dv_min: [f32; 6],
    pub dv_max: [f32; 6],
    /// Samples whose nearest goal is (any frame of) the cube they were sampled around.
    pub nearest_is_target_fraction: f64,
    /// Night fraction.
    pub night_fraction: f64,
    pub ik_rejections: u64,
}

/// Reads every shard (streaming), returns statistics, and writes a preview grid of `preview`
/// random samples (tool point: green cross; cube centres: yellow squares) to `preview_png`.
pub fn inspect(dir: &Path, preview_png: Option<&Path>, preview: usize) -> Result<InspectReport> {
    let ds = Dataset::open(dir)?;
    let m = &ds.manifest;
    let cfg: DatasetConfig =
        serde_json::from_value(m.config.clone()).map_err(|e| crate::Error::InvalidFile {
            path: dir.join("manifest.json"),
            field: "config".into(),
            message: e.to_string(),
        })?;
    let ctx = SampleContext::new(cfg, m.view)?;
    let edges: Vec<f64> = (-4..=1).map(|e| 10f64.powi(e)).collect();
    let mut hist = vec![0usize; edges.len() + 1];
    let (mut sum_v, mut max_v) = (0.0f64, 0.0f64);
    let (mut dv_min, mut dv_max) = ([f32::INFINITY; 6], [f32::NEG_INFINITY; 6]);
    let mut scene_cubes = std::collections::BTreeMap::new();
    let (mut target_hits, mut nights) = (0usize, 0usize);
    let mut rng = stream_rng(7, 99, 0);
    let picks: std::collections::BTreeSet<usize> =
        sample_indices(&mut rng, ds.len(), preview.min(ds.len()))
            .into_iter()
            .collect();
    let mut tiles: Vec<RgbImage> = Vec::new();
    let mut offset = 0usize;
    for shard in ds.shards() {
        let d = shard?;
        for k in 0..d.len {
            let v = d.value[k] as f64;
            sum_v += v;
            max_v = max_v.max(v);
            let bin = edges.iter().position(|e| v < *e).unwrap_or(edges.len());
            hist[bin] += 1;
            let g = d.gradient(k);
            for i in 0..6 {
                dv_min[i] = dv_min[i].min(g[i]);
                dv_max[i] = dv_max[i].max(g[i]);
            }
            scene_cubes.insert(d.scene_index[k], d.cubes(k).len());
            target_hits += usize::from(d.cube[k] == d.target_cube[k]);
            nights += usize::from(d.lighting[k] == 1);
            if picks.contains(&(offset + k)) {
                let mut tile = RgbImage {
                    width: d.image_size,
                    height: d.image_size,
                    data: d.image(k).to_vec(),
                };
                let theta = JointAngles::from(d.theta(k).map(f64::from));
                for c in d.cubes(k) {
                    let p = ctx.point_in_view(
                        &theta,
                        [c[0] as f64, c[1] as f64, 0.5 * ctx.cfg.world.cube_edge],
                    );
                    draw_square(&mut tile, p, [250, 220, 30]);
                }
                let p = [d.tool_pixel[2 * k], d.tool_pixel[2 * k + 1]];
                draw_cross(&mut tile, p, [40, 230, 60]);
                tiles.push(tile);
            }
        }
        offset += d.len;
    }
    let mut by_count = vec![0usize; m.max_cubes];
    for &c in scene_cubes.values() {
        if c >= 1 && c <= by_count.len() {
            by_count[c - 1] += 1;
        }
    }
    if let (Some(path), false) = (preview_png, tiles.is_empty()) {
        grid(&tiles).save_png(path)?;
    }
    let n = ds.len().max(1) as f64;
    Ok(InspectReport {
        samples: ds.len(),
        shards: m.shards.len(),
        view: format!("{:?}", m.view).to_lowercase(),
        image_size: m.image_size,
        scenes: scene_cubes.len(),
        scenes_by_cube_count: by_count,
        v_histogram_edges: edges,
        v_histogram: hist,
        v_mean: sum_v / n,
        v_max: max_v,
        dv_min,
        dv_max,
        nearest_is_target_fraction: target_hits as f64 / n,
        night_fraction: nights as f64 / n,
        ik_rejections: m.ik_rejections,
    })
}

/// Draws a 7-pixel cross centred on `p` (view pixels).
pub fn draw_cross(img: &mut RgbImage, p: [f32; 2], rgb: [u8; 3]) {
    if !(p[0].is_finite() && p[1].is_finite()) {
        return;
    }
    let (cx, cy) = (p[0].floor() as i64, p[1].floor() as i64);
    for d in -3i64..=3 {
        for (x, y) in [(cx + d, cy), (cx, cy + d)] {
            if x >= 0 && y >= 0 && (x as usize) < img.width && (y as usize) < img.height {
                let i = 3 * (y as usize * img.width + x as usize);
                img.data[i..i + 3].copy_from_slice(&rgb);
            }
        }
    }
}

/// Draws the outline of a 7 × 7 square centred on `p` (view pixels).
pub fn draw_square(img: &mut RgbImage, p: [f32; 2], rgb: [u8; 3]) {
    if !(p[0].is_finite() && p[1].is_finite()) {
        return;
    }
    let (cx, cy) = (p[0].floor() as i64, p[1].floor() as i64);
    for d in -3i64..=3 {
        for (x, y) in [
            (cx + d, cy - 3),
            (cx + d, cy + 3),
            (cx - 3, cy + d),
            (cx + 3, cy + d),
        ] {
            if x >= 0 && y >= 0 && (x as usize) < img.width && (y as usize) < img.height {
                let i = 3 * (y as usize * img.width + x as usize);
                img.data[i..i + 3].copy_from_slice(&rgb);
            }
        }
    }
}

/// Tiles images (all the same size) into a square-ish grid with 2-pixel gaps.
pub fn grid(tiles: &[RgbImage]) -> RgbImage {
    let cols = (tiles.len() as f64).sqrt().ceil() as usize;
    let rows = tiles.len().div_ceil(cols);
    let (w, h) = (tiles[0].width, tiles[0].height);
    let gap = 2;
    let mut out = RgbImage::new(cols * (w + gap) - gap, rows * (h + gap) - gap);
    out.data.fill(255);
    for (t, tile) in tiles.iter().enumerate() {
        let (gx, gy) = ((t % cols) * (w + gap), (t / cols) * (h + gap));
        for y in 0..h {
            let src = &tile.data[3 * y * w..3 * (y + 1) * w];
            let o = 3 * ((gy + y) * out.width + gx);
            out.data[o..o + 3 * w].copy_from_slice(src);
        }
    }
    out
}
