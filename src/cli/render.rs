//! `clf render`: a scene from the paper's camera as raw.png, global.png, local.png.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use serde_json::json;

use clf_core::robot::RobotModel;

use super::{load_sim, print_json, LightingArg};

#[derive(Args)]
pub struct RenderArgs {
    /// Scene file (TOML).
    #[arg(long)]
    pub scene: PathBuf,
    /// Joint angles (default: the scene's start_theta, else home).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub theta: Option<Vec<f64>>,
    /// Output folder (created).
    #[arg(long)]
    pub out: PathBuf,
    /// Simulation config (world, camera, views); default: built in.
    #[arg(long)]
    pub sim: Option<PathBuf>,
    /// Lighting preset (default: the scene's, else day).
    #[arg(long, value_enum)]
    pub lighting: Option<LightingArg>,
    /// Randomise the appearance (training mode) with this seed; otherwise the preset.
    #[arg(long)]
    pub randomize: bool,
    /// Seed of the noise and randomisation.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// Renders the scene's three views into `--out` and prints where the tool and cubes project.
pub fn run(model: RobotModel, args: RenderArgs) -> Result<()> {
    let RenderArgs {
        scene,
        theta,
        out,
        sim,
        lighting,
        randomize,
        seed,
    } = args;
    let out = out.as_path();
    use clf_core::render::{Appearance, SceneRenderer, SceneState, View};
    let cfg = load_sim(&sim)?;
    let spec = cfg.world.load_scene(&scene)?;
    let theta = match theta {
        Some(t) => super::joint_angles(&model.chain, &t, "--theta")?,
        None => spec
            .start_theta()
            .unwrap_or_else(|| clf_core::robot::JointAngles::from(clf_core::HOME_THETA)),
    };
    let lighting: clf_core::scene::Lighting = lighting
        .map(Into::into)
        .or(spec.lighting)
        .unwrap_or_default();
    let mut appearance = if randomize {
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(seed);
        Appearance::randomized(lighting, &mut rng)
    } else {
        Appearance::preset_seeded(lighting, seed)
    };
    if let Some(c) = spec.cube_color {
        appearance.cube = c.map(|v| v as f32);
    }
    let renderer = SceneRenderer::new(model, cfg)?;
    let cubes = spec.cubes_with_edge(renderer.config.world.cube_edge);
    let state = SceneState {
        theta: &theta,
        cubes: &cubes,
        gripper_opening: spec.gripper_opening.unwrap_or(0.07),
        appearance: &appearance,
        distractors: &[],
    };
    std::fs::create_dir_all(out).with_context(|| format!("{}", out.display()))?;
    let mut files = Vec::new();
    for (view, name) in [
        (View::Raw, "raw.png"),
        (View::Global, "global.png"),
        (View::Local, "local.png"),
    ] {
        let path = out.join(name);
        renderer.render(&state, view).image.save_png(&path)?;
        files.push(path.display().to_string());
    }
    let cam = &renderer.camera;
    let project = |p: [f64; 3]| {
        cam.project(&nalgebra::Point3::from(p))
            .map(|uv| uv.to_vec())
    };
    let tool = chain_tool(&renderer.model, &theta);
    print_json(&json!({
        "tool_pixel": project(tool),
        "cubes": cubes.iter().map(|c| project(c.centre())).collect::<Vec<_>>(),
        "local_crop": renderer.local_crop_origin(&theta).map(|o| [o[0], o[1], renderer.config.views.local_crop as i64]),
        "global_bands": renderer.global_bands(),
        "lighting": format!("{lighting:?}").to_lowercase(),
        "files": files,
    }));
    Ok(())
}

fn chain_tool(model: &RobotModel, theta: &clf_core::robot::JointAngles) -> [f64; 3] {
    let t = model.chain.tool_in_base(theta).translation.vector;
    [t.x, t.y, t.z]
}
