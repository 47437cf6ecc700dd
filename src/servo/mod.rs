//! Closed-loop reaching and grasping in simulation (sections II-C, III-D, V): the servo loop
//! θ̇ = −μ ∂V̂ (eq. 3) on estimates from the trained networks or the exact cLf, the
//! global → local hot swap with hysteresis, termination and safety checks, the cLf as a live
//! progress measure, the grasp criterion, dynamic scenes, and the episode's outputs.

mod actuation;
mod barrier;
mod checks;
mod config;
mod control_loop;
mod episode;
mod fake_arm;
mod fine;
mod grasp;
mod hardware;
mod hotswap;
mod monitor;
mod output;
mod policy;
mod record;
mod retreat;
mod robot_loop;
mod session;
mod shift;
mod thresholds;
mod world_view;

pub use actuation::{limit_acceleration, limit_speed};
pub use barrier::{BarrierFilter, BarrierKind, FilterMethod, Filtered, Motion};
pub use config::{
    AutoPeriod, BarrierConfig, ControlConfig, ConvergeCheck, GraspConfig, HotSwapConfig,
    MonitorConfig, OutputConfig, Period, SafetyConfig, ServoConfig, TerminationConfig,
    HARDWARE_BOUNDS, PAPER_PERIOD_S,
};
pub use episode::{run_episode, EpisodeSetup};
pub use fake_arm::FakeReport;
pub use fine::{staged_estimate, FineSpec, FineSwitch};
pub use grasp::{check_grasp, fingertip_height, GraspCheck, GripperGeometry};
pub use hardware::{run_hardware, CameraChoice, HardwareOptions, RobotChoice};
pub use hotswap::{HotSwap, Network, Switch};
pub use monitor::tool_excursion;
pub use output::{
    animation_frames, clf_plot, encode_gif, write_core_files, write_episode, OutputFiles,
};
pub use policy::{command, NetworkPolicy, Observation, OraclePolicy, PolicyTiming, ServoPolicy};
pub use record::{
    BarrierStep, BarrierSummary, ConvergeCheckRecord, Episode, Observer, Outcome, Phase, Summary,
    TimingReport, TraceRow,
};
pub use robot_loop::{run_robot, warm_up, RobotRun};
pub use session::{
    random_start, random_start_in, run_servo, PolicyChoice, SceneChoice, ServoOptions,
    StartDistribution,
};
pub use shift::{ShiftSpec, TrialShift};
pub use thresholds::{
    file_sha256, resolve_thresholds, thresholds_path, CheckpointRef, Quantiles, RestMotion,
    ThresholdChoice, ThresholdEvidence, Thresholds, THRESHOLDS_FORMAT,
};
pub use world_view::Seen;
