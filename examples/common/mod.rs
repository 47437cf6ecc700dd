//! What the failure probes (`neighbour_probe`, `stall_probe`) share: a network pair loaded for
//! the shipped UR5 and the default sim config, and a Table II run's seed and kept Siamese
//! failures.
// Each probe uses part of what is here.
#![allow(dead_code)]

use clf::render::SimConfig;
use clf::robot::RobotModel;
use clf::servo::NetworkPolicy;

/// The probe's inputs from `GLOBAL LOCAL TABLE2_DIR` (`usage` names the probe).
pub struct FailureProbe {
    pub model: RobotModel,
    pub sim: SimConfig,
    pub policy: NetworkPolicy,
    /// The Table II run's seed (`table2.json`).
    pub seed: u64,
    /// Its `failures/siam-*` folders, sorted.
    pub failures: Vec<std::path::PathBuf>,
}

pub fn failure_probe(usage: &str) -> anyhow::Result<FailureProbe> {
    let args: Vec<String> = std::env::args().collect();
    anyhow::ensure!(args.len() == 4, "usage: {usage} GLOBAL LOCAL TABLE2_DIR");
    let model = RobotModel::ur5();
    let sim = SimConfig::default();
    let policy = NetworkPolicy::load(args[1].as_ref(), args[2].as_ref(), &model, &sim, false)?;
    let dir = std::path::Path::new(&args[3]);
    let table: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("table2.json"))?)?;
    let seed = table["seed"].as_u64().unwrap_or(0);
    let mut failures: Vec<_> = std::fs::read_dir(dir.join("failures"))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("siam-"))
        })
        .collect();
    failures.sort();
    Ok(FailureProbe {
        model,
        sim,
        policy,
        seed,
        failures,
    })
}

/// One kept failure as the probes read it: its folder's name, its scene's cubes (of the sim's
/// edge), its last θ, its summary, and the appearance Table II drew for it.
pub struct Failure {
    pub name: String,
    pub cubes: Vec<clf::clf::Cube>,
    pub theta: clf::robot::JointAngles,
    pub summary: serde_json::Value,
    pub look: clf::render::Appearance,
}

impl FailureProbe {
    /// The failure kept in `path` (one of [`Self::failures`]).
    pub fn failure(&self, path: &std::path::Path) -> anyhow::Result<Failure> {
        let scene = clf::scene::SceneSpec::from_file(path.join("scene.toml"))?;
        let trace = std::fs::read_to_string(path.join("trace.jsonl"))?;
        let last: serde_json::Value = serde_json::from_str(trace.lines().last().unwrap_or("{}"))?;
        let theta: [f64; 6] = serde_json::from_value(last["theta"].clone())?;
        let summary = serde_json::from_str(&std::fs::read_to_string(path.join("summary.json"))?)?;
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        let index: u64 = name.rsplit('-').next().unwrap_or("0").parse().unwrap_or(0);
        let lighting = scene.lighting.unwrap_or(clf::scene::Lighting::Day);
        Ok(Failure {
            cubes: scene.cubes_with_edge(self.sim.world.cube_edge),
            look: clf::render::Appearance::preset_seeded(lighting, self.seed ^ (index << 8)),
            theta: clf::robot::JointAngles::from(theta),
            name,
            summary,
        })
    }
}
