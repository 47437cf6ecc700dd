//! Evaluation: the paper's Table I (learning results on the held-out 10 %) and Table II (the
//! grasping experiments: Siamese against vanilla regression, with the oracle as upper bound).

mod placement;
mod robustness;
mod stats;
mod table1;
mod table2;
mod thresholds;

pub use placement::{by_distance, Placement, Stop};
pub use robustness::{
    markdown as robustness_markdown, robustness, sweep_points, Robustness, RobustnessOptions,
    SweepPoint, QUICK_TRIALS, SWEEP,
};
pub use stats::{binomial_sd, mean_sd, sign_test, welch_t_test, wilson_interval, TTest};
pub use table1::{table1, table1_markdown, Table1Options, Table1Row};
pub use table2::{
    over_distractor, table2, table2_figure, table2_markdown, trial_noise_seed, trial_setup,
    trial_setup_with, Comparison, MethodResult, PoseErrorStats, StopCounts, Table2, Table2Options,
    TrialResult, TrialSpec, JOURNAL, TABLE2_PERIOD_S,
};
pub use thresholds::{
    calibrate_thresholds, cube_in_local_crop, local_stall_before_goal, window_excursions,
    CalibrateOptions, REST_WINDOW_S, TABLE2_SEED,
};
