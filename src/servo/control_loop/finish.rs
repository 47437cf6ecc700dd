//! The summary of a finished run (summary.json), from the loop's record.

use super::{Ending, Run};
use crate::clf::{evaluate, grasp_goals, ClfParams, Cube, PoseError};
use crate::robot::JointAngles;
use crate::servo::policy::ServoPolicy;
use crate::servo::record::{timing_report, BarrierSummary, Episode, Summary};

impl Run<'_, '_> {
    /// The summary of the run that ended with `ending` at θ, `t`.
    pub(super) fn finish(
        self,
        Ending {
            outcome,
            reason,
            error,
        }: Ending,
        theta: &JointAngles,
        t: f64,
        (cubes, ids): &(Vec<Cube>, Vec<usize>),
        policy: &dyn ServoPolicy,
    ) -> Episode {
        let chain = &self.spec.model.chain;
        let no_progress_s = self.monitor.no_progress_s;
        let rows = self.monitor.rows;
        let steps = rows.len();
        let wall = self.wall0.elapsed().as_secs_f64();
        let goals = grasp_goals(cubes, true);
        let truth = evaluate(chain, theta, &goals, &ClfParams::default());
        let barrier = BarrierSummary {
            enabled: self.filter.enabled(),
            steps: rows.iter().filter(|r| r.barrier.is_some()).count(),
            max_change: rows
                .iter()
                .filter_map(|r| r.barrier.map(|b| b.change))
                .fold(0.0, f64::max),
            min_table_clearance_m: rows
                .iter()
                .map(|r| r.table_clearance_m)
                .fold(f64::INFINITY, f64::min),
        };
        let summary = Summary {
            outcome,
            reason,
            policy: policy.name().into(),
            goal: truth.as_ref().map(|e| e.goal),
            cube: truth.as_ref().map(|e| ids[goals[e.goal].cube]),
            pose_error: truth
                .as_ref()
                .map(|e| PoseError::from_tool_in_goal(&e.goal_in_tool.inverse())),
            grasp: None,
            steps,
            sim_time_s: t,
            wall_time_s: wall,
            rate_hz: if wall > 0.0 { steps as f64 / wall } else { 0.0 },
            switches: self.switches,
            events: self.events,
            no_progress_s,
            final_value_hat: rows.last().map(|r| r.value_hat),
            final_value_true: truth.map(|e| e.value),
            timing: policy.timing().map(timing_report),
            error,
            barrier,
            late_steps: self.late_steps,
            at_rest: self.at_rest,
            converge_checks: self.checks,
        };
        Episode {
            trace: rows,
            summary,
        }
    }
}
