//! What the simulated camera shows, as opposed to what the controller measures: the true
//! arm (no encoder offsets) and cubes `latency` ago, the arm's motion over the exposure, and
//! the objects on the table that are not goals (`--shift latency_ms, blur, distractors`).

use std::collections::VecDeque;

use crate::clf::Cube;
use crate::hw::sim::ThetaSource;
use crate::robot::JointAngles;
use crate::scene::Distractor;

/// The scene a frame shows.
#[derive(Debug, Clone)]
pub struct Seen {
    /// The true θ when the frame was taken (its exposure's end).
    pub theta: JointAngles,
    /// The true θ at its exposure's start, when the exposure is long enough to blur.
    pub blur_from: Option<JointAngles>,
    pub cubes: Vec<Cube>,
    pub distractors: Vec<Distractor>,
}

/// The history of the true world, sampled at each control step.
pub(super) struct WorldView {
    truth: ThetaSource,
    latency_s: f64,
    exposure_s: f64,
    distractors: Vec<Distractor>,
    /// (t, true θ, cubes), oldest first.
    history: VecDeque<(f64, JointAngles, Vec<Cube>)>,
}

impl WorldView {
    /// `truth`: the true θ of the simulated arm now; `latency_s`, `exposure_s` (s).
    pub fn new(
        truth: ThetaSource,
        latency_s: f64,
        exposure_s: f64,
        distractors: Vec<Distractor>,
    ) -> Self {
        WorldView {
            truth,
            latency_s,
            exposure_s,
            distractors,
            history: VecDeque::new(),
        }
    }

    /// Records the world at `t` (s; non-decreasing) and returns what a frame delivered now
    /// shows. Before the first step the world was as at the first step (the arm at rest).
    pub fn seen(&mut self, t: f64, cubes: &[Cube]) -> Seen {
        self.history.push_back((t, (self.truth)(), cubes.to_vec()));
        let keep = t - self.latency_s - self.exposure_s;
        // Drop what no later frame can show (keep one sample at or before `keep`).
        while self.history.len() > 2 && self.history[1].0 <= keep {
            self.history.pop_front();
        }
        let (theta, cubes) = self.at(t - self.latency_s);
        let blur_from =
            (self.exposure_s > 0.0).then(|| self.at(t - self.latency_s - self.exposure_s).0);
        Seen {
            theta,
            blur_from,
            cubes,
            distractors: self.distractors.clone(),
        }
    }

    /// θ at `t` interpolated linearly between the samples around it, and the cubes of the
    /// sample at or before it.
    fn at(&self, t: f64) -> (JointAngles, Vec<Cube>) {
        let first = &self.history[0];
        if t <= first.0 {
            return (first.1, first.2.clone());
        }
        for w in self.history.iter().zip(self.history.iter().skip(1)) {
            let ((t0, a, c), (t1, b, _)) = w;
            if t <= *t1 {
                let f = if t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
                return (a + (b - a) * f, c.clone());
            }
        }
        let last = self.history.back().expect("one sample");
        (last.1, last.2.clone())
    }
}
