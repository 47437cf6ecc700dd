//! `clf eval --robustness`: grasp success against the magnitude of each reality-gap family
//! ([`crate::servo::ShiftSpec`]), for the Siamese and vanilla networks and the oracle (which
//! reads the true cubes, so it feels only the timing and kinematic families).
//!
//! Each point of the sweep is one Table II under `key=level`, on the same trials (seed,
//! scenes, starts, and each trial's random directions) as every other point, written to
//! `points/<key>=<level>/table2.json`; the sweep's files (`robustness.{json,md,png}`) are
//! aggregated from those. A point whose table2.json is there with the same protocol is not
//! run again (`--resume` for free), and `--shard k/n` runs every n-th point only, so a full
//! sweep splits into independent jobs that write disjoint folders; `--merge` then aggregates.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::Serialize;
use serde_json::Value;

use super::stats::{sign_test, wilson_interval};
use super::table2::{table2, Table2Options};
use crate::chart::{draw_text, line, put, text_width};
use crate::render::RgbImage;
use crate::servo::ShiftSpec;
use crate::{Error, Result};

/// The sweep: each family's key and its three levels beyond 0, mildest first (decided before
/// any point was run; `docs/reality-gap.md` says why each). `jpeg` is a quality: lower is
/// stronger.
pub const SWEEP: [(&str, [f64; 3]); 20] = [
    ("camera_mm", [10.0, 20.0, 40.0]),
    ("camera_deg", [1.0, 2.0, 4.0]),
    ("focal_pct", [2.0, 5.0, 10.0]),
    ("principal_px", [10.0, 25.0, 50.0]),
    ("distortion_k1", [-0.05, -0.1, -0.2]),
    ("latency_ms", [30.0, 60.0, 120.0]),
    ("lag_ms", [30.0, 60.0, 120.0]),
    ("jitter_ms", [5.0, 10.0, 20.0]),
    ("noise", [5.0, 10.0, 20.0]),
    ("blur", [10.0, 20.0, 40.0]),
    ("jpeg", [80.0, 50.0, 20.0]),
    ("exposure", [0.3, 0.7, 1.0]),
    ("white_balance", [0.05, 0.1, 0.2]),
    ("light", [30.0, 60.0, 90.0]),
    ("distractors", [1.0, 2.0, 4.0]),
    ("encoder_deg", [0.1, 0.3, 1.0]),
    ("cube_mm", [2.0, 5.0, 10.0]),
    ("shadows", [0.5, 0.75, 1.0]),
    ("texture", [0.15, 0.3, 0.5]),
    ("specular", [0.2, 0.4, 0.8]),
];

/// Trials per lighting of the quick sweep (`--quick`): 6 × 2 lightings = 12 per method and
/// point, ≈ ±25 % Wilson intervals — a screen for where each family breaks, not a table.
pub const QUICK_TRIALS: usize = 6;

/// What to run.
#[derive(Debug, Clone)]
pub struct RobustnessOptions {
    /// The protocol of every point (its `shift` and `out` are set per point); `out` is the
    /// sweep's folder.
    pub base: Table2Options,
    /// The families to sweep (keys of [`SWEEP`]); empty: all.
    pub families: Vec<String>,
    /// Run only the points k, k + n, … of the list (1-based k of n).
    pub shard: Option<(usize, usize)>,
    /// Run nothing: aggregate the points already in the folder.
    pub merge_only: bool,
}

/// One point of the sweep: the nominal world, one family at one level, or the preset.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepPoint {
    pub family: String,
    pub level: f64,
    pub spec: ShiftSpec,
}

impl SweepPoint {
    /// `points/<family>=<level>` (`points/none`, `points/realistic`).
    pub fn dir(&self, out: &Path) -> PathBuf {
        let name = match self.family.as_str() {
            "none" | "realistic" => self.family.clone(),
            f => format!("{f}={}", self.level),
        };
        out.join("points").join(name)
    }
}

/// The points of a sweep over `families` (all when empty): the nominal world first, then
/// each family's levels, then the `realistic` preset. Unknown families are refused by name.
pub fn sweep_points(families: &[String]) -> Result<Vec<SweepPoint>> {
    for f in families {
        if !SWEEP.iter().any(|(k, _)| k == f) && f != "realistic" {
            let keys: Vec<&str> = SWEEP.iter().map(|(k, _)| *k).collect();
            return Err(Error::InvalidArgument {
                flag: "--families".into(),
                field: f.clone(),
                message: format!("not a family; allowed: {}, realistic", keys.join(", ")),
            });
        }
    }
    let wanted = |k: &str| families.is_empty() || families.iter().any(|f| f == k);
    let mut points = vec![SweepPoint {
        family: "none".into(),
        level: 0.0,
        spec: ShiftSpec::none(),
    }];
    for (key, levels) in SWEEP.iter().filter(|(k, _)| wanted(k)) {
        for level in levels {
            points.push(SweepPoint {
                family: key.to_string(),
                level: *level,
                spec: ShiftSpec::parse(&format!("{key}={level}"), "sweep")?,
            });
        }
    }
    if wanted("realistic") {
        points.push(SweepPoint {
            family: "realistic".into(),
            level: 1.0,
            spec: ShiftSpec::realistic(),
        });
    }
    Ok(points)
}

/// One method at one point.
#[derive(Debug, Clone, Serialize)]
pub struct PointResult {
    pub family: String,
    pub level: f64,
    pub shift: String,
    pub method: String,
    pub trials: usize,
    pub grasped: usize,
    pub success_rate: f64,
    /// Wilson 95 % interval of the success rate.
    pub ci95: [f64; 2],
    pub diverged: usize,
    pub timeouts: usize,
    pub at_distractor: usize,
    /// Success in the nominal world minus here (the same trials).
    pub drop: f64,
    /// Exact McNemar test of nominal against here, paired by trial: trials grasped only
    /// nominally, only here, and the two-sided p.
    pub lost: usize,
    pub gained: usize,
    pub mcnemar_p: f64,
}

/// Does the Siamese pair degrade less than the vanilla one at a point? Paired by trial: the
/// drop d = grasped nominally − grasped here (−1, 0, 1) of each method; trials where the
/// Siamese drop is larger, where the vanilla drop is, and the exact sign test.
#[derive(Debug, Clone, Serialize)]
pub struct DegradationTest {
    pub family: String,
    pub level: f64,
    pub siamese_drop: f64,
    pub vanilla_drop: f64,
    pub siamese_worse: usize,
    pub vanilla_worse: usize,
    pub p_value: f64,
}

/// robustness.json.
#[derive(Debug, Clone, Serialize)]
pub struct Robustness {
    pub seed: u64,
    pub trials_per_lighting: usize,
    pub lighting: Vec<String>,
    pub points: Vec<PointResult>,
    pub degradation: Vec<DegradationTest>,
}

/// Runs this shard's points that are not done yet, then (unless sharded) aggregates the
/// whole sweep into `robustness.{json,md,png}`. Returns `None` for a shard.
pub fn robustness(opts: &RobustnessOptions) -> Result<Option<Robustness>> {
    let points = sweep_points(&opts.families)?;
    let out = &opts.base.out;
    if !opts.merge_only {
        let mine: Vec<&SweepPoint> = points
            .iter()
            .enumerate()
            .filter(|(i, _)| opts.shard.is_none_or(|(k, n)| i % n == k - 1))
            .map(|(_, p)| p)
            .collect();
        for (i, p) in mine.iter().enumerate() {
            let dir = p.dir(out);
            if done(&dir, &opts.base, &p.spec)? {
                eprintln!("robustness: {} is done", dir.display());
                continue;
            }
            eprintln!("robustness: point {}/{} ({})", i + 1, mine.len(), p.spec);
            let mut o = opts.base.clone();
            o.shift = p.spec;
            o.out = dir;
            // A point cut short earlier resumes from its trials.jsonl (same protocol only).
            o.resume = true;
            table2(&o)?;
        }
        if opts.shard.is_some() {
            return Ok(None);
        }
    }
    let r = aggregate(&points, opts)?;
    let json = serde_json::to_string_pretty(&r).expect("robustness serialises");
    crate::io::write_atomic(&out.join("robustness.json"), json.as_bytes())?;
    crate::io::write_atomic(&out.join("robustness.md"), markdown(&r).as_bytes())?;
    figure(&r).save_png(out.join("robustness.png"))?;
    Ok(Some(r))
}

fn read_json(path: &Path) -> Result<Value> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| Error::InvalidFile {
        path: path.to_path_buf(),
        field: "json".into(),
        message: e.to_string(),
    })
}

/// Whether `dir` holds a finished Table II of this protocol under `spec`.
fn done(dir: &Path, base: &Table2Options, spec: &ShiftSpec) -> Result<bool> {
    let path = dir.join("table2.json");
    if !path.is_file() {
        return Ok(false);
    }
    let v = read_json(&path)?;
    Ok(v["shift"] == spec.to_string()
        && v["seed"] == base.seed
        && v["trials"] == base.trials
        && v["lighting"].as_array().map(Vec::len) == Some(base.lighting.len()))
}

/// Per method: (lighting, trial) → grasped, and the method's summary row over all lightings.
type MethodTrials = HashMap<String, (HashMap<(String, usize), bool>, Value)>;

fn method_trials(table: &Value, lightings: usize) -> MethodTrials {
    let mut out: MethodTrials = HashMap::new();
    for m in table["methods"].as_array().into_iter().flatten() {
        let name = m["method"].as_str().unwrap_or("?").to_string();
        let lighting = m["lighting"].as_str().unwrap_or("?").to_string();
        let entry = out
            .entry(name)
            .or_insert_with(|| (HashMap::new(), Value::Null));
        if lighting == "all" || lightings == 1 {
            entry.1 = m.clone();
        }
        if lighting != "all" {
            for r in m["results"].as_array().into_iter().flatten() {
                let trial = r["trial"].as_u64().unwrap_or(0) as usize;
                let grasped = r["outcome"] == "grasped";
                entry.0.insert((lighting.clone(), trial), grasped);
            }
        }
    }
    out
}

/// Reads every point's table2.json (refusing, by name, the points not run yet) and compares
/// each with the nominal point trial by trial.
fn aggregate(points: &[SweepPoint], opts: &RobustnessOptions) -> Result<Robustness> {
    let out = &opts.base.out;
    let missing: Vec<String> = points
        .iter()
        .filter(|p| !p.dir(out).join("table2.json").is_file())
        .map(|p| p.dir(out).display().to_string())
        .collect();
    if !missing.is_empty() {
        return Err(Error::InvalidFile {
            path: out.clone(),
            field: "points".into(),
            message: format!(
                "{} of {} points have no table2.json yet (run their shards): {}",
                missing.len(),
                points.len(),
                missing.join(", ")
            ),
        });
    }
    let n_light = opts.base.lighting.len();
    let tables: Vec<MethodTrials> = points
        .iter()
        .map(|p| {
            Ok(method_trials(
                &read_json(&p.dir(out).join("table2.json"))?,
                n_light,
            ))
        })
        .collect::<Result<_>>()?;
    let nominal = &tables[0];
    let mut results = Vec::new();
    let mut degradation = Vec::new();
    for (p, t) in points.iter().zip(&tables) {
        let mut drops = HashMap::new();
        for method in ["Siam.", "Vanilla", "Oracle"] {
            let (Some((here, row)), Some((nom, nom_row))) = (t.get(method), nominal.get(method))
            else {
                continue;
            };
            let (mut lost, mut gained) = (0, 0);
            for (k, g) in here {
                match (nom.get(k), g) {
                    (Some(true), false) => lost += 1,
                    (Some(false), true) => gained += 1,
                    _ => {}
                }
            }
            let count = |v: &Value, key: &str| v[key].as_u64().unwrap_or(0) as usize;
            let (n, g) = (count(row, "trials"), count(row, "grasped"));
            let rate = |v: &Value| v["success_rate"].as_f64().unwrap_or(f64::NAN);
            let (lo, hi) = wilson_interval(g, n);
            drops.insert(method, (here, nom, rate(nom_row) - rate(row)));
            results.push(PointResult {
                family: p.family.clone(),
                level: p.level,
                shift: p.spec.to_string(),
                method: method.into(),
                trials: n,
                grasped: g,
                success_rate: rate(row),
                ci95: [lo, hi],
                diverged: count(row, "diverged"),
                timeouts: count(row, "timeouts"),
                at_distractor: count(row, "at_distractor"),
                drop: rate(nom_row) - rate(row),
                lost,
                gained,
                mcnemar_p: sign_test(lost, gained),
            });
        }
        if let (Some(s), Some(v)) = (drops.get("Siam."), drops.get("Vanilla")) {
            degradation.push(degradation_test(p, s, v));
        }
    }
    Ok(Robustness {
        seed: opts.base.seed,
        trials_per_lighting: opts.base.trials,
        lighting: opts
            .base
            .lighting
            .iter()
            .map(|l| format!("{l:?}").to_lowercase())
            .collect(),
        points: results,
        degradation,
    })
}

type Drops<'a> = (
    &'a HashMap<(String, usize), bool>,
    &'a HashMap<(String, usize), bool>,
    f64,
);

fn degradation_test(p: &SweepPoint, s: &Drops, v: &Drops) -> DegradationTest {
    let drop = |(here, nom, _): &Drops, k: &(String, usize)| -> i32 {
        i32::from(nom.get(k).copied().unwrap_or(false)) - i32::from(here[k])
    };
    let (mut s_worse, mut v_worse) = (0, 0);
    for k in s.0.keys().filter(|k| v.0.contains_key(*k)) {
        match drop(s, k).cmp(&drop(v, k)) {
            std::cmp::Ordering::Greater => s_worse += 1,
            std::cmp::Ordering::Less => v_worse += 1,
            std::cmp::Ordering::Equal => {}
        }
    }
    DegradationTest {
        family: p.family.clone(),
        level: p.level,
        siamese_drop: s.2,
        vanilla_drop: v.2,
        siamese_worse: s_worse,
        vanilla_worse: v_worse,
        p_value: sign_test(s_worse, v_worse),
    }
}

/// robustness.md: success per family and level for each method, with the paired tests.
pub fn markdown(r: &Robustness) -> String {
    let mut s = format!(
        "Grasp success under each reality-gap family (docs/reality-gap.md), seed {}, {} trials per lighting ({}), Wilson 95 % intervals; every point runs the same trials. McNemar: trials lost / gained against the nominal world, exact two-sided p.\n\n| Shift | Method | Grasped | Success | 95 % CI | Diverged | Over a distractor | Lost / gained | McNemar p |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
        r.seed,
        r.trials_per_lighting,
        r.lighting.join(", ")
    );
    for p in &r.points {
        // The preset by its name (its spec is in docs/reality-gap.md and the point's table2.json).
        let name = if p.family == "realistic" {
            "realistic"
        } else {
            p.shift.as_str()
        };
        s += &format!(
            "| {} | {} | {}/{} | {:.1} % | {:.0}–{:.0} % | {} | {} | {} / {} | {:.3} |\n",
            name,
            p.method,
            p.grasped,
            p.trials,
            100.0 * p.success_rate,
            100.0 * p.ci95[0],
            100.0 * p.ci95[1],
            p.diverged,
            p.at_distractor,
            p.lost,
            p.gained,
            p.mcnemar_p
        );
    }
    s += "\nDoes the Siamese pair degrade less than the vanilla one (the paper's claim)? Per trial, each method's drop (grasped nominally − grasped here); trials where the Siamese drop is larger / the vanilla drop is larger; exact sign test:\n\n| Shift | Siamese drop | Vanilla drop | Siamese worse | Vanilla worse | p |\n| --- | --- | --- | --- | --- | --- |\n";
    for d in r.degradation.iter().filter(|d| d.family != "none") {
        s += &format!(
            "| {}{} | {:.1} pts | {:.1} pts | {} | {} | {:.3} |\n",
            d.family,
            if d.family == "realistic" {
                String::new()
            } else {
                format!("={}", d.level)
            },
            100.0 * d.siamese_drop,
            100.0 * d.vanilla_drop,
            d.siamese_worse,
            d.vanilla_worse,
            d.p_value
        );
    }
    s
}

/// robustness.png: one panel per family, success (%) against the level (0 and the sweep's
/// three), a line per method with its Wilson interval.
pub fn figure(r: &Robustness) -> RgbImage {
    let mut families: Vec<&str> = Vec::new();
    for p in r.points.iter().filter(|p| p.family != "none") {
        if !families.contains(&p.family.as_str()) {
            families.push(&p.family);
        }
    }
    let rows = families.len().div_ceil(COLS).max(1);
    let mut img = RgbImage::new(COLS * PW, rows * PH + 30);
    img.data.fill(255);
    let mut x = 10;
    for (m, c) in METHODS {
        line(&mut img, (x as f64, 15.0), ((x + 20) as f64, 15.0), c);
        draw_text(&mut img, x + 26, 11, m, 1, GREY);
        x += 40 + text_width(m, 1);
    }
    let title = "grasp success (%) vs level, Wilson 95 % CI";
    draw_text(&mut img, x + 20, 11, title, 1, GREY);
    for (i, fam) in families.iter().enumerate() {
        family_panel(&mut img, r, fam, ((i % COLS) * PW, 30 + (i / COLS) * PH));
    }
    img
}

const COLS: usize = 6;
const PW: usize = 230;
const PH: usize = 170;
const GREY: [u8; 3] = [60, 60, 60];
const METHODS: [(&str, [u8; 3]); 3] = [
    ("Siam.", [31, 119, 180]),
    ("Vanilla", [255, 127, 14]),
    ("Oracle", [44, 160, 44]),
];

/// One family's panel with its top-left corner at `(ox, oy)`.
fn family_panel(img: &mut RgbImage, r: &Robustness, fam: &str, (ox, oy): (usize, usize)) {
    let (x0, x1, y0, y1) = (
        (ox + 34) as f64,
        (ox + PW - 12) as f64,
        (oy + 22) as f64,
        (oy + PH - 30) as f64,
    );
    draw_text(img, ox as i64 + 34, oy as i64 + 6, fam, 1, GREY);
    for k in 0..=2 {
        let y = y1 - (y1 - y0) * k as f64 / 2.0;
        line(img, (x0, y), (x1, y), [228, 228, 228]);
        let label = format!("{}", 50 * k);
        let lx = x0 as i64 - 6 - text_width(&label, 1);
        draw_text(img, lx, y as i64 - 3, &label, 1, GREY);
    }
    line(img, (x0, y0), (x0, y1), [0, 0, 0]);
    line(img, (x0, y1), (x1, y1), [0, 0, 0]);
    let mut levels = vec!["0".to_string()];
    for p in r.points.iter().filter(|p| p.family == fam) {
        let l = if p.family == "realistic" {
            "on".to_string()
        } else {
            format!("{}", p.level)
        };
        if !levels.contains(&l) {
            levels.push(l);
        }
    }
    for (j, l) in levels.iter().enumerate() {
        let cx = x0 + (x1 - x0) * j as f64 / (levels.len().max(2) - 1) as f64;
        let w = text_width(l, 1);
        draw_text(img, cx as i64 - w / 2, y1 as i64 + 6, l, 1, GREY);
    }
    for (m, c) in METHODS {
        let mut pts: Vec<&PointResult> = r
            .points
            .iter()
            .filter(|p| p.method == m && (p.family == fam || p.family == "none"))
            .collect();
        pts.sort_by_key(|p| p.family != "none");
        let n = pts.len().max(2) - 1;
        let xy = |j: usize, v: f64| (x0 + (x1 - x0) * j as f64 / n as f64, y1 - (y1 - y0) * v);
        for (j, p) in pts.iter().enumerate() {
            let (a, b) = (xy(j, p.ci95[0]), xy(j, p.ci95[1]));
            line(img, a, b, c.map(|v| v / 2 + 127));
            let (cx, cy) = xy(j, p.success_rate);
            for d in -2..=2 {
                put(img, cx as i64 + d, cy as i64, c);
                put(img, cx as i64, cy as i64 + d, c);
            }
            if j > 0 {
                line(img, xy(j - 1, pts[j - 1].success_rate), (cx, cy), c);
            }
        }
    }
}
