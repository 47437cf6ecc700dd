//! The room's surfaces as a trial of `--shift` draws them: the demo scene's raw frame at the
//! sweep's strongest level of `shadows`, `texture` and `specular`, beside the matte scene, as
//! one PNG (2 × 2: none, shadows=1, texture=0.5, specular=0.8; day lighting).
//!
//! `cargo run --release --example surfaces -- OUT.png [TRIAL]`

use clf::render::{Appearance, RgbImage, SceneRenderer, SceneState, View};
use clf::scene::{Lighting, SceneSpec};
use clf::servo::{ShiftSpec, TrialShift};

fn main() -> clf::Result<()> {
    let mut args = std::env::args().skip(1);
    let out = args.next().unwrap_or_else(|| "surfaces.png".into());
    let trial: usize = args
        .next()
        .map_or(0, |t| t.parse().expect("TRIAL: a number"));
    let scene = SceneSpec::from_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/configs/scenes/demo.toml"
    ))?;
    let renderer = SceneRenderer::ur5_default()?;
    let cubes = scene.cubes_with_edge(renderer.config.world.cube_edge);
    let theta = scene
        .start_theta()
        .unwrap_or(clf::robot::JointAngles::from(clf::HOME_THETA));
    let base = Appearance::preset_seeded(Lighting::Day, 1);
    let mut tiles = Vec::new();
    for spec in ["none", "shadows=1", "texture=0.5", "specular=0.8"] {
        let shift = TrialShift::draw(&ShiftSpec::parse(spec, "SPEC")?, 2019, trial, 4.0);
        let appearance = shift.appearance(&base);
        let state = SceneState {
            theta: &theta,
            cubes: &cubes,
            gripper_opening: 0.07,
            appearance: &appearance,
            distractors: &[],
        };
        tiles.push(renderer.render(&state, View::Raw).image.downsample_box(2));
    }
    let (w, h) = (tiles[0].width, tiles[0].height);
    let mut sheet = RgbImage::new(2 * w, 2 * h);
    for (k, t) in tiles.iter().enumerate() {
        let (ox, oy) = ((k % 2) * w, (k / 2) * h);
        for y in 0..h {
            let row = 3 * ((oy + y) * 2 * w + ox);
            sheet.data[row..row + 3 * w].copy_from_slice(&t.data[3 * y * w..3 * (y + 1) * w]);
        }
    }
    sheet.save_png(&out)?;
    println!("{out}: none | shadows=1 / texture=0.5 | specular=0.8 (trial {trial} of seed 2019)");
    Ok(())
}
