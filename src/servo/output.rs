//! What `clf servo` writes: trace.jsonl, summary.json, clf.png (V̂ and the true cLf against
//! time, hot-swap instants and scene events marked), servo.gif (the camera view with the
//! tool point, the goals and the local crop overlaid) and final.png (its last frame). Every
//! file is written atomically.

use std::path::{Path, PathBuf};

use nalgebra::{Point3, Vector3};

use super::config::ServoConfig;
use super::hotswap::Network;
use super::record::{Episode, Phase, TraceRow};
use crate::chart::{draw_text, line, Chart, Series};
use crate::clf::grasp_goals;
use crate::io::write_atomic;
use crate::render::{Appearance, Camera, RgbImage, SceneRenderer, SceneState};
use crate::robot::JointAngles;
use crate::scene::{DynamicScene, SceneSpec};
use crate::{Error, Result};

/// The files written.
#[derive(Debug, Clone)]
pub struct OutputFiles {
    pub trace: PathBuf,
    pub summary: PathBuf,
    pub plot: PathBuf,
    pub animation: Option<PathBuf>,
}

/// Writes trace.jsonl, summary.json, clf.png and, unless `animate` is false, servo.gif.
pub fn write_episode(
    dir: &Path,
    episode: &Episode,
    scene: &SceneSpec,
    renderer: &SceneRenderer,
    appearance: &Appearance,
    cfg: &ServoConfig,
    animate: bool,
) -> Result<OutputFiles> {
    let (trace, summary, plot) = write_core_files(dir, episode)?;
    let animation = if animate {
        let path = dir.join("servo.gif");
        let frames = animation_frames(episode, scene, renderer, appearance, cfg);
        write_atomic(&path, &encode_gif(&frames, cfg.output.animation_fps)?)?;
        if let Some(last) = frames.last() {
            last.save_png(dir.join("final.png"))?;
        }
        Some(path)
    } else {
        None
    };
    Ok(OutputFiles {
        trace,
        summary,
        plot,
        animation,
    })
}

/// Writes trace.jsonl, summary.json and clf.png (atomically) and returns their paths.
pub fn write_core_files(dir: &Path, episode: &Episode) -> Result<(PathBuf, PathBuf, PathBuf)> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let trace = dir.join("trace.jsonl");
    let mut text = String::new();
    for row in &episode.trace {
        text.push_str(&serde_json::to_string(row).expect("a trace row serialises"));
        text.push('\n');
    }
    write_atomic(&trace, text.as_bytes())?;
    let summary = dir.join("summary.json");
    let json = serde_json::to_string_pretty(&episode.summary).expect("a summary serialises");
    write_atomic(&summary, json.as_bytes())?;
    let plot = dir.join("clf.png");
    clf_plot(episode).save_png(&plot)?;
    Ok((trace, summary, plot))
}

/// V̂ (blue, on top), the true V_η (orange) and V (grey) against simulated time, log scale; local-
/// network periods shaded yellow, hot swaps green, scene events red, the grasp phase grey.
pub fn clf_plot(episode: &Episode) -> RgbImage {
    let rows = &episode.trace;
    let series = |name: &str, rgb: [u8; 3], f: &dyn Fn(&TraceRow) -> f64| Series {
        name: name.into(),
        points: rows
            .iter()
            .filter(|r| r.phase == Phase::Reach)
            .map(|r| (r.t, f(r)))
            .collect(),
        rgb,
    };
    let mut chart = Chart::new(800, 400, "simulated time (s)", "cLf (log)");
    // V̂ last, so it is drawn on top.
    chart.series = vec![
        series("true V", [150, 150, 150], &|r| r.value_true),
        series("true V_eta", [255, 127, 14], &|r| r.value_true_eta),
        series("V-hat", [31, 119, 180], &|r| r.value_hat),
    ];
    // Local periods.
    let mut start = None;
    for r in rows.iter().filter(|r| r.phase == Phase::Reach) {
        match (r.network, start) {
            (Network::Local, None) => start = Some(r.t),
            (Network::Global, Some(s)) => {
                chart.spans.push((s, r.t, [255, 246, 200]));
                start = None;
            }
            _ => {}
        }
    }
    let end = rows.last().map_or(0.0, |r| r.t);
    if let Some(s) = start {
        chart.spans.push((s, end, [255, 246, 200]));
    }
    if let Some(g) = rows.iter().find(|r| r.phase == Phase::Grasp) {
        chart.spans.push((g.t, end, [235, 235, 235]));
    }
    // The steps on which the safety filter changed θ̇: a red tick each, at the bottom.
    for r in rows.iter().filter(|r| r.barrier.is_some()) {
        chart.ticks.push((r.t, [214, 39, 40]));
    }
    for s in &episode.summary.switches {
        chart.markers.push((s.t, [44, 160, 44]));
    }
    for e in &episode.summary.events {
        chart.markers.push((e.t, [214, 39, 40]));
    }
    chart.draw()
}

/// The animation frames: the camera view at `animation_fps` of simulated time, scaled to
/// `animation_width`, with overlays.
pub fn animation_frames(
    episode: &Episode,
    scene: &SceneSpec,
    renderer: &SceneRenderer,
    appearance: &Appearance,
    cfg: &ServoConfig,
) -> Vec<RgbImage> {
    let rows = &episode.trace;
    let Some(last) = rows.last() else {
        return Vec::new();
    };
    let raw = renderer.actual_camera(appearance);
    let w = cfg.output.animation_width;
    let h = (w as f64 * raw.height as f64 / raw.width as f64).round() as usize;
    let camera = raw.crop(0.0, 0.0, raw.width as f64, raw.height as f64, w, h);
    let scale = w as f64 / raw.width as f64;
    let mut dynamic = DynamicScene::new(scene, renderer.config.world.cube_edge);
    let step = 1.0 / cfg.output.animation_fps;
    let mut frames = Vec::new();
    let mut next_t = 0.0;
    for (k, r) in rows.iter().enumerate() {
        if r.t + 1e-9 < next_t && k + 1 != rows.len() {
            continue;
        }
        next_t = r.t + step;
        dynamic.advance(r.t);
        let (cubes, _) = dynamic.cubes();
        let theta = JointAngles::from(r.theta);
        let state = SceneState {
            theta: &theta,
            cubes: &cubes,
            gripper_opening: r.gripper_opening,
            appearance,
            distractors: &[],
        };
        let (mut img, _) = renderer.draw(&state, &camera).into_parts();
        overlay(&mut img, r, &camera, renderer, &cubes, scale);
        frames.push(img);
        if std::ptr::eq(r, last) {
            break;
        }
    }
    frames
}

/// Tool point (green cross), goals (white circles with their closing axis; the nearest
/// yellow), the local crop (yellow square while the local network is active) and a status
/// line.
fn overlay(
    img: &mut RgbImage,
    r: &TraceRow,
    camera: &Camera,
    renderer: &SceneRenderer,
    cubes: &[crate::clf::Cube],
    scale: f64,
) {
    let goals = grasp_goals(cubes, true);
    for (j, g) in goals.iter().enumerate() {
        let o = g.goal_in_base.translation.vector;
        let x = g.goal_in_base.rotation * Vector3::x() * 0.04;
        let (Some(a), Some(b)) = (
            camera.project(&Point3::from(o)),
            camera.project(&Point3::from(o + x)),
        ) else {
            continue;
        };
        let rgb = if j == r.goal {
            [255, 220, 0]
        } else {
            [255, 255, 255]
        };
        line(img, (a[0], a[1]), (b[0], b[1]), rgb);
        circle(img, a, 3.0, rgb);
    }
    if let Some(p) = camera.project(&Point3::from(r.tool_xyz)) {
        let g = [40, 220, 40];
        line(img, (p[0] - 6.0, p[1]), (p[0] + 6.0, p[1]), g);
        line(img, (p[0], p[1] - 6.0), (p[0], p[1] + 6.0), g);
    }
    if r.network == Network::Local && r.phase == Phase::Reach {
        let theta = JointAngles::from(r.theta);
        if let Some(o) = renderer.local_crop_origin(&theta) {
            let s = renderer.config.views.local_crop as f64 * scale;
            let (x0, y0) = (o[0] as f64 * scale, o[1] as f64 * scale);
            let y = [255, 220, 0];
            for (a, b) in [
                ((x0, y0), (x0 + s, y0)),
                ((x0 + s, y0), (x0 + s, y0 + s)),
                ((x0 + s, y0 + s), (x0, y0 + s)),
                ((x0, y0 + s), (x0, y0)),
            ] {
                line(img, a, b, y);
            }
        }
    }
    let status = match r.phase {
        Phase::Reach => format!(
            "t {:5.2} s  V-hat {:7.4}  V {:7.4}  {}",
            r.t,
            r.value_hat,
            r.value_true,
            match r.network {
                Network::Global => "global",
                Network::Local => "local",
            }
        ),
        Phase::Retreat => format!("t {:5.2} s  retreat to home", r.t),
        Phase::Grasp => format!("t {:5.2} s  closing gripper", r.t),
    };
    draw_text(img, 6, 6, &status, 1, [255, 255, 255]);
}

fn circle(img: &mut RgbImage, c: [f64; 2], radius: f64, rgb: [u8; 3]) {
    let n = 16;
    for k in 0..n {
        let (a, b) = (
            k as f64 / n as f64 * std::f64::consts::TAU,
            (k + 1) as f64 / n as f64 * std::f64::consts::TAU,
        );
        line(
            img,
            (c[0] + radius * a.cos(), c[1] + radius * a.sin()),
            (c[0] + radius * b.cos(), c[1] + radius * b.sin()),
            rgb,
        );
    }
}

/// Encodes frames as a looping GIF at `fps`.
pub fn encode_gif(frames: &[RgbImage], fps: f64) -> Result<Vec<u8>> {
    use image::codecs::gif::{GifEncoder, Repeat};
    use image::{Delay, Frame, RgbaImage};
    let mut bytes = Vec::new();
    {
        let mut enc = GifEncoder::new_with_speed(&mut bytes, 10);
        let gif_err = |e: image::ImageError| Error::Encode(format!("GIF: {e}"));
        enc.set_repeat(Repeat::Infinite).map_err(gif_err)?;
        let delay = Delay::from_numer_denom_ms((1000.0 / fps).round() as u32, 1);
        for f in frames {
            let rgba: Vec<u8> = f
                .data
                .chunks_exact(3)
                .flat_map(|p| [p[0], p[1], p[2], 255])
                .collect();
            let img = RgbaImage::from_raw(f.width as u32, f.height as u32, rgba)
                .expect("RGBA buffer of the frame's size");
            enc.encode_frame(Frame::from_parts(img, 0, 0, delay))
                .map_err(gif_err)?;
        }
    }
    Ok(bytes)
}
