//! Dynamic scenes: `[[events]]` that move, remove or add cubes while the servo runs (the
//! paper's robustness claim of section I: the cLf's minimum follows the remaining goals).
//!
//! ```toml
//! [[events]]
//! t = 1.5                  # simulated seconds
//! action = "move"          # "move" | "remove" | "add"
//! cube = 0                 # scene id, for move and remove
//! position = [0.50, 0.20]  # m, base frame; for move (required) and add (required)
//! yaw_deg = 10.0           # for move (default: unchanged) and add (default 0)
//! ```
//!
//! **Scene ids.** The cubes of `[[cubes]]` have ids 0, 1, … in file order; each `add` event
//! gives the next id, in the order the events happen (by `t`, file order on ties). Removed
//! ids are never reused.

use serde::{Deserialize, Serialize};

use super::SceneSpec;
use crate::clf::Cube;

/// What an event does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EventAction {
    Move,
    Remove,
    Add,
}

/// One scheduled change of the scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneEvent {
    /// When it happens (simulated s from the start of the episode).
    pub t: f64,
    pub action: EventAction,
    /// Scene id of the cube (move, remove).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cube: Option<usize>,
    /// New (x, y) of the cube's centre, base frame (m) (move, add).
    #[serde(
        with = "crate::io::exact_opt",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub position: Option<[f64; 2]>,
    /// New yaw (degrees) (move, add).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yaw_deg: Option<f64>,
}

/// The events in the order they happen: by `t`, file order on ties.
pub fn event_order(events: &[SceneEvent]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..events.len()).collect();
    order.sort_by(|&a, &b| events[a].t.total_cmp(&events[b].t));
    order
}

/// Checks the events' fields and that every id they name exists when they happen. Returns
/// `(event index, field, message)` for the first problem.
pub(super) fn check_events(
    initial_cubes: usize,
    events: &[SceneEvent],
) -> Option<(usize, &'static str, String)> {
    let mut alive: Vec<bool> = vec![true; initial_cubes];
    for k in event_order(events) {
        let e = &events[k];
        if !(e.t.is_finite() && e.t >= 0.0) {
            return Some((k, "t", format!("{} s is not a finite time >= 0", e.t)));
        }
        if let Some(p) = e.position {
            if let Some(i) = p.iter().position(|v| !v.is_finite()) {
                return Some((k, "position", format!("{} is not finite", p[i])));
            }
        }
        if let Some(y) = e.yaw_deg {
            if !y.is_finite() {
                return Some((k, "yaw_deg", format!("{y} is not finite")));
            }
        }
        match e.action {
            EventAction::Move | EventAction::Remove => {
                let Some(id) = e.cube else {
                    return Some((k, "cube", "move and remove need the cube's scene id".into()));
                };
                if !alive.get(id).copied().unwrap_or(false) {
                    let why = if id < alive.len() {
                        "was removed before this event"
                    } else {
                        "does not exist at this time"
                    };
                    return Some((k, "cube", format!("cube {id} {why}")));
                }
                if e.action == EventAction::Move && e.position.is_none() {
                    return Some((k, "position", "move needs the new position".into()));
                }
                if e.action == EventAction::Remove && (e.position.is_some() || e.yaw_deg.is_some())
                {
                    return Some((k, "position", "remove takes no position or yaw_deg".into()));
                }
                if e.action == EventAction::Remove {
                    alive[id] = false;
                }
            }
            EventAction::Add => {
                if e.cube.is_some() {
                    return Some((
                        k,
                        "cube",
                        format!(
                            "add takes no cube id (the new cube gets id {})",
                            alive.len()
                        ),
                    ));
                }
                if e.position.is_none() {
                    return Some((k, "position", "add needs a position".into()));
                }
                alive.push(true);
            }
        }
    }
    None
}

/// An event as it was applied during an episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AppliedEvent {
    /// The simulated time it was applied at (s).
    pub t: f64,
    pub action: EventAction,
    /// The cube's scene id.
    pub cube: usize,
}

/// The cubes of a scene as its events change them.
#[derive(Debug, Clone)]
pub struct DynamicScene {
    /// Cube by scene id; `None` once removed.
    slots: Vec<Option<Cube>>,
    events: Vec<SceneEvent>,
    /// Event indices in time order, and how many have been applied.
    order: Vec<usize>,
    applied: usize,
    edge: f64,
}

impl DynamicScene {
    /// The scene at t = 0. `default_edge` applies where the file gives no `cube_edge`. The
    /// spec must have been validated ([`SceneSpec::from_file`] does).
    pub fn new(spec: &SceneSpec, default_edge: f64) -> Self {
        let edge = spec.cube_edge.unwrap_or(default_edge);
        DynamicScene {
            slots: spec
                .cubes_with_edge(default_edge)
                .into_iter()
                .map(Some)
                .collect(),
            order: event_order(&spec.events),
            events: spec.events.clone(),
            applied: 0,
            edge,
        }
    }

    /// Applies every event due at or before `t` (s); returns those applied now.
    pub fn advance(&mut self, t: f64) -> Vec<AppliedEvent> {
        let mut out = Vec::new();
        while let Some(&k) = self.order.get(self.applied) {
            let e = &self.events[k];
            if e.t > t {
                break;
            }
            self.applied += 1;
            let id = match e.action {
                EventAction::Add => {
                    self.slots.push(Some(Cube {
                        position_xy: e.position.expect("validated: add has a position"),
                        yaw: e.yaw_deg.unwrap_or(0.0).to_radians(),
                        edge: self.edge,
                    }));
                    self.slots.len() - 1
                }
                EventAction::Move => {
                    let id = e.cube.expect("validated: move has a cube id");
                    if let Some(Some(c)) = self.slots.get_mut(id) {
                        c.position_xy = e.position.expect("validated: move has a position");
                        if let Some(y) = e.yaw_deg {
                            c.yaw = y.to_radians();
                        }
                    }
                    id
                }
                EventAction::Remove => {
                    let id = e.cube.expect("validated: remove has a cube id");
                    if let Some(slot) = self.slots.get_mut(id) {
                        *slot = None;
                    }
                    id
                }
            };
            out.push(AppliedEvent {
                t,
                action: e.action,
                cube: id,
            });
        }
        out
    }

    /// The cubes present now, and their scene ids (same order).
    pub fn cubes(&self) -> (Vec<Cube>, Vec<usize>) {
        self.slots
            .iter()
            .enumerate()
            .filter_map(|(id, c)| c.map(|c| (c, id)))
            .unzip()
    }

    /// `true` when events remain.
    pub fn has_pending_events(&self) -> bool {
        self.applied < self.order.len()
    }
}
