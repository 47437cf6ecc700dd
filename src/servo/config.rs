//! Servo settings (`configs/servo.toml`): control period, hot swap, termination, progress
//! monitoring and the grasp criterion. Every key is optional; the defaults are documented
//! where they are chosen.

use std::path::Path;

use serde::{Deserialize, Serialize};

pub use crate::hw::SafetyConfig;
use crate::{Error, Result};

/// The control period.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Period {
    /// A fixed period (s): deterministic, used by evaluations and tests.
    Fixed(f64),
    /// `"auto"`: each step advances simulated time by the wall time the step took (render +
    /// networks + control), never less than `min_period_s`: the loop runs as fast as this
    /// machine allows and the arm moves as it would in real time.
    Auto(AutoPeriod),
}

/// The string `"auto"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AutoPeriod {
    Auto,
}

/// `[control]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlConfig {
    /// `"auto"` or seconds.
    pub period_s: Period,
    /// Floor of the automatic period (s): 0.008 s is the UR CB3 controller's 125 Hz, faster
    /// commands would not reach the arm.
    pub min_period_s: f64,
    /// Give up after this much simulated time (s): outcome `timeout`.
    pub timeout_s: f64,
    /// Fraction of the URDF joint velocity limits the command may use; a faster command is
    /// scaled down uniformly (keeping its direction, so the cLf still decreases).
    pub velocity_scale: f64,
    /// Limit the command to the speed the arm can stop from within the distance the cLf
    /// estimates is left ([`crate::clf::stopping_speed`]), slowing at `safety.max_acceleration`
    /// after `reaction_s` plus one control period. The arm then cannot overshoot the goal by
    /// the distance it needs to brake, the way a UR following `speedj` through its
    /// acceleration limit and servo delay does under an unlimited eq. (3) (docs/servo.md
    /// "Stopping distance"). Uniform scaling: the direction, and V̇ < 0, are kept.
    pub stopping: bool,
    /// What the loop waits before the arm answers a frame, less the control period (s): the
    /// camera's latency (60 ms for a USB camera) plus the arm's servo delay (30 ms for a UR).
    pub reaction_s: f64,
}

impl Default for ControlConfig {
    fn default() -> Self {
        ControlConfig {
            period_s: Period::Auto(AutoPeriod::Auto),
            min_period_s: 0.008,
            timeout_s: 20.0,
            velocity_scale: 1.0,
            stopping: true,
            reaction_s: 0.09,
        }
    }
}

/// `[hotswap]` (section III-D).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HotSwapConfig {
    /// Switch from the global to the local network when the global V̂ falls below ζ.
    pub zeta: f64,
    /// Stay on the local network while its V̂ ≤ ζ + ρ.
    pub rho: f64,
    /// Blend the two networks' commands linearly over this time after a switch (s).
    pub blend_s: f64,
    /// `false`: never switch (global network only).
    pub enabled: bool,
    /// While the local network drives (after its hand-over blend), also run the global one
    /// every this many steps, for the trace's `value_global` and for `veto`; 0: never. With
    /// the veto off the switching rule reads the local V̂ alone while the local network
    /// drives, and the global network runs again on the step that hands control back, so no
    /// value changes what the arm does; 1 is the paper's both-networks-in-parallel, at twice
    /// the inference per step.
    pub monitor_every: usize,
    /// A global network that has not lowered its V̂ by 5 % of its lowest value for this
    /// long (s) asks the local one, which takes over if its V̂ < ζ (it sees a cube); 0: the
    /// paper's rule alone (docs/servo.md "A stalled global network"). 2 s, four monitor
    /// windows, since probe 29w (validation seeds 8 and 5: 3 trials gained, none lost).
    pub stall_s: f64,
    /// After a switch, no other for this long (s): a dwell time against chattering, where the
    /// global V̂ says the cube is near and the local one that it is not, so each hands control
    /// back at once; 0: the paper's hysteresis alone (docs/servo.md "Dwell time").
    pub dwell_s: f64,
    /// While the local network drives, the global one (run every `monitor_every` steps) takes
    /// control back when its V̂ has averaged above this over the last `veto_s`: the global
    /// network says the goal cube lies outside the local crop, so the local network's low V̂
    /// is of something else (a distractor, a crop cut where a camera off its calibration
    /// puts the tool). 0: off, the paper's rule alone (docs/servo.md "The global veto").
    pub veto: f64,
    /// The window of the veto's mean (s); the local network drives at least this long
    /// before the global one can take control back.
    pub veto_s: f64,
    /// A global network whose V̂ has not fallen below 95 % of its lowest for this long (s),
    /// with the local one not taking over, sends the arm back to the home configuration and
    /// starts the reach again (`super::retreat`, docs/servo.md "Retreat and retry"); 0: off.
    pub retreat_s: f64,
    /// At most this many retreats an episode.
    pub retreats: usize,
    /// The global network's word on the local network's convergence (docs/servo.md "The
    /// convergence check"): off, record its V̂ there, or refuse a convergence where it is
    /// above ζ + ρ (a retreat follows while one is left; else a safe stop, or with `retry`
    /// the convergence stands).
    pub converge_check: ConvergeCheck,
}

/// `hotswap.converge_check`: what the global network's V̂, run once on the frame where the
/// local network converges, does. Section III-D's rule hands back to the global network above
/// ζ + ρ; the check asks the same level of the global V̂ at the one moment the grasp depends on.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ConvergeCheck {
    /// No global pass (the paper's rule).
    #[default]
    Off,
    /// Run it and record its V̂ (summary.json `converge_checks`), never refuse.
    Record,
    /// Refuse the convergence when the global V̂ is above ζ + ρ: a retreat follows while one
    /// is left, else a safe stop.
    Refuse,
    /// As `refuse` while a retreat is left; with none left the convergence stands (one more
    /// reach, never a stop).
    Retry,
}

impl Default for HotSwapConfig {
    /// ζ = 0.05, ρ = 0.02 on the V_η scale (η = 20). V_η ≥ η‖p_A‖², so below ζ + ρ = 0.07 the
    /// tool is within 5.9 cm of the goal; the 130-pixel local crop, centred on the tool,
    /// spans ±9.4 cm at the workspace's nearest point to the camera (±12 cm at the farthest),
    /// so the whole cube top stays in the local view from every workspace corner, and 85 % of
    /// the local dataset's radii lie within 5.9 cm (docs/servo.md "Servo" derives these; a test
    /// checks the crop containment).
    fn default() -> Self {
        HotSwapConfig {
            zeta: 0.05,
            rho: 0.02,
            blend_s: 0.2,
            enabled: true,
            monitor_every: 0,
            stall_s: 2.0,
            dwell_s: 0.0,
            veto: 0.0,
            veto_s: 0.5,
            retreat_s: 4.0,
            retreats: 1,
            converge_check: ConvergeCheck::Off,
        }
    }
}

/// `[termination]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TerminationConfig {
    /// Converged: V̂ below this …
    pub converge_value: f64,
    /// … while the tool has stayed within `settle_mm` and `settle_deg` of where it was over
    /// the last `settle_s` seconds.
    pub settle_s: f64,
    pub settle_mm: f64,
    pub settle_deg: f64,
    /// Converged also when the local network has been in control, without progress (the
    /// monitor's test), for this many seconds since it took over: the loop has come to rest
    /// where the learned cLf takes it no further — V̂ floors above `converge_value` a
    /// centimetre from the cube, or the arm dithers about the goal faster than the settle
    /// test allows. 0 (the default): off; `clf thresholds` measures it for a network pair.
    pub rest_converge_s: f64,
    /// Diverged: V̂ rose over every window of `diverge_window_s` for `diverge_time_s` on end,
    /// each time by more than `diverge_margin` + `diverge_relative` · V̂ at the window start.
    pub diverge_window_s: f64,
    pub diverge_time_s: f64,
    pub diverge_margin: f64,
    pub diverge_relative: f64,
    /// The tool must stay below this height above the table (m) …
    pub max_tool_height: f64,
    /// … and the fingertips no lower than this below the table top (m): deeper is a collision.
    pub max_table_penetration: f64,
}

impl Default for TerminationConfig {
    fn default() -> Self {
        TerminationConfig {
            converge_value: 0.05,
            settle_s: 0.4,
            settle_mm: 2.0,
            settle_deg: 1.0,
            rest_converge_s: 0.0,
            diverge_window_s: 0.5,
            diverge_time_s: 1.0,
            diverge_margin: 0.02,
            diverge_relative: 0.1,
            max_tool_height: 1.0,
            max_table_penetration: 0.01,
        }
    }
}

/// `[monitor]`: the cLf as a live progress measure (the paper's third contribution).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MonitorConfig {
    /// Compare V̂'s change over this window (s) …
    pub window_s: f64,
    /// … with the decrease eq. (3) predicts, Σ ∂V̂·θ̇ dt; "no progress" when V̂ fell by less
    /// than this fraction of the prediction.
    pub min_fraction: f64,
    /// Ignore windows whose predicted decrease is below this (nothing to achieve).
    pub min_predicted: f64,
    /// Also "no progress" when V̂ is above `termination.converge_value` and fell by less than
    /// this fraction of itself over the window: stuck at a spurious minimum of V̂.
    pub stall_fraction: f64,
}

impl Default for MonitorConfig {
    fn default() -> Self {
        MonitorConfig {
            window_s: 0.5,
            min_fraction: 0.25,
            min_predicted: 0.01,
            stall_fraction: 0.01,
        }
    }
}

/// `[grasp]`: when a closed gripper holds the cube (see [`super::grasp`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GraspConfig {
    /// Largest angle between the closing axis and the normal of the nearest cube face (deg):
    /// the fingers square the cube up below this, slip off a corner above it.
    pub max_axis_angle_deg: f64,
    /// Largest tilt of the approach axis from vertical (deg).
    pub max_tilt_deg: f64,
    /// Least overlap of cube and finger pads across the pads (m) and along them (m).
    pub min_width_overlap: f64,
    pub min_depth_overlap: f64,
    /// Clearance each open finger needs beside the cube (m).
    pub clearance: f64,
    /// Finger speed when closing (m/s, the URDF's 0.1 m/s).
    pub close_speed: f64,
}

impl Default for GraspConfig {
    fn default() -> Self {
        GraspConfig {
            max_axis_angle_deg: 15.0,
            max_tilt_deg: 20.0,
            min_width_overlap: 0.015,
            min_depth_overlap: 0.015,
            clearance: 0.002,
            close_speed: 0.1,
        }
    }
}

/// Output settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputConfig {
    /// Frames per second of the animation (simulated time).
    pub animation_fps: f64,
    /// Width of the animation frames (px; the raw frame scaled down).
    pub animation_width: usize,
}

impl Default for OutputConfig {
    fn default() -> Self {
        OutputConfig {
            animation_fps: 10.0,
            animation_width: 480,
        }
    }
}

/// The whole servo config.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ServoConfig {
    pub control: ControlConfig,
    pub hotswap: HotSwapConfig,
    pub termination: TerminationConfig,
    pub monitor: MonitorConfig,
    pub grasp: GraspConfig,
    pub output: OutputConfig,
    pub safety: SafetyConfig,
    pub barrier: BarrierConfig,
}

/// `[barrier]`: the control-barrier safety filter between every policy and the arm
/// ([`crate::servo::BarrierFilter`]). Each step the commanded θ̇ is replaced by the nearest
/// θ̇ (Euclidean in rad/s) with ḣ(θ, θ̇) ≥ −α h(θ) for every barrier h ≥ 0: the fingertips
/// above the table top by `fingertip_margin`, the wrist and the flange by `arm_margin`, the
/// tool inside the table's extent by `workspace_margin` and below
/// `termination.max_tool_height` by it, the joints inside their URDF limits by
/// `safety.joint_margin_rad`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BarrierConfig {
    /// Simulation only: `false` runs the policy unfiltered (to show what the filter
    /// prevents). Hardware refuses a config that turns it off.
    pub enabled: bool,
    /// Lowest fingertip corner above the table top (m, < 0.015: at the grasp the fingertips
    /// are 1.5 cm above the table, and the goal must stay feasible).
    pub fingertip_margin: f64,
    /// The wrist joint frames (wrist 1–3) and the flange above the table top (m).
    pub arm_margin: f64,
    /// The tool origin inside the table's extent and below the height limit by this (m).
    pub workspace_margin: f64,
    /// α of the table barriers (1/s): the fingertips may approach the table no faster than
    /// α × their height above the margin (10/s: 1 cm/s at 1 mm).
    pub alpha_table: f64,
    /// α of the workspace and height barriers (1/s).
    pub alpha_workspace: f64,
    /// α of the joint-limit barriers (1/s). Above 1 / `safety.lookahead_s`, so that on
    /// hardware a policy that drives a joint at its limit meets the look-ahead stop first
    /// (it is driving somewhere it should not); the barrier holds the joint where the
    /// look-ahead does not run (simulation) or has not fired.
    pub alpha_joint: f64,
    /// How long the arm takes to follow a command beyond the step (s): the controller's servo
    /// delay, as a first-order time constant (≈ 30 ms for a UR). With it, `deadline_s` and
    /// `safety.max_acceleration`, the table barriers leave room to brake: their α is at most
    /// 1 / (deadline_s + actuation_lag_s + s / (2 max_acceleration)) at joint speed s
    /// ([`crate::servo::BarrierFilter`]).
    pub actuation_lag_s: f64,
}

impl Default for BarrierConfig {
    fn default() -> Self {
        BarrierConfig {
            enabled: true,
            fingertip_margin: 0.005,
            arm_margin: 0.05,
            workspace_margin: 0.02,
            alpha_table: 10.0,
            alpha_workspace: 5.0,
            alpha_joint: 10.0,
            actuation_lag_s: 0.03,
        }
    }
}

/// The paper's control period (s), 35 Hz: Table II's, the calibration's descents and the
/// loop command the datasets' late frames lag behind.
pub const PAPER_PERIOD_S: f64 = 1.0 / 35.0;

/// The bounds the hardware path holds every safety-relevant setting to, on top of
/// [`ServoConfig::validate`]: (field, lowest, highest). A setting outside them would defeat
/// the safety layer (a barrier that reacts too late or not at all, a margin of nothing, a
/// collision check that tolerates centimetres), so `clf servo --robot` refuses it by name.
pub const HARDWARE_BOUNDS: [(&str, f64, f64); 8] = [
    ("barrier.alpha_table", 0.1, 20.0),
    ("barrier.alpha_workspace", 0.1, 20.0),
    ("barrier.alpha_joint", 0.1, 20.0),
    ("barrier.fingertip_margin", 0.003, 0.015),
    ("barrier.arm_margin", 0.03, 0.3),
    ("barrier.workspace_margin", 0.01, 0.2),
    ("barrier.actuation_lag_s", 0.008, 0.5),
    ("termination.max_table_penetration", 0.0, 0.01),
];

impl ServoConfig {
    /// The hardware path's checks beyond [`Self::validate`]: the safety filter on, and every
    /// setting of [`HARDWARE_BOUNDS`] inside its bounds; errors name `path`, the field, the
    /// value and the bounds.
    pub fn validate_for_hardware(&self, path: &Path) -> Result<()> {
        if !self.barrier.enabled {
            return Err(Error::InvalidFile {
                path: path.to_path_buf(),
                field: "barrier.enabled".into(),
                message: "the safety filter cannot be switched off on hardware".into(),
            });
        }
        let b = &self.barrier;
        let values = [
            b.alpha_table,
            b.alpha_workspace,
            b.alpha_joint,
            b.fingertip_margin,
            b.arm_margin,
            b.workspace_margin,
            b.actuation_lag_s,
            self.termination.max_table_penetration,
        ];
        for ((field, lo, hi), v) in HARDWARE_BOUNDS.iter().zip(values) {
            if !(v >= *lo && v <= *hi) {
                return Err(Error::InvalidFile {
                    path: path.to_path_buf(),
                    field: field.to_string(),
                    message: format!(
                        "{v} is outside [{lo}, {hi}], the bounds the hardware path allows (docs/hardware.md)"
                    ),
                });
            }
        }
        Ok(())
    }

    /// Reads and validates a TOML file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::from_toml_str(&text, path)
    }

    /// Parses and validates; `path` names the source in errors.
    pub fn from_toml_str(text: &str, path: &Path) -> Result<Self> {
        let cfg: ServoConfig = crate::io::parse_toml(text, path)?;
        cfg.validate(path)?;
        Ok(cfg)
    }

    /// Every number finite and in range; errors name `path` and the field.
    pub fn validate(&self, path: &Path) -> Result<()> {
        self.check().map_err(|(field, message)| Error::InvalidFile {
            path: path.to_path_buf(),
            field: field.into(),
            message,
        })
    }

    /// [`ServoConfig::validate`] without a source: the first field out of range and why.
    pub fn check(&self) -> std::result::Result<(), (&'static str, String)> {
        self.check_signs()?;
        self.check_bounds()
    }

    /// Every number finite, and > 0 or ≥ 0 as its meaning requires.
    fn check_signs(&self) -> std::result::Result<(), (&'static str, String)> {
        let c = &self.control;
        let h = &self.hotswap;
        let t = &self.termination;
        let m = &self.monitor;
        let g = &self.grasp;
        let positive: Vec<(&'static str, f64)> = vec![
            ("control.min_period_s", c.min_period_s),
            ("control.timeout_s", c.timeout_s),
            ("control.velocity_scale", c.velocity_scale),
            ("hotswap.zeta", h.zeta),
            ("hotswap.veto_s", h.veto_s),
            ("termination.converge_value", t.converge_value),
            ("termination.settle_s", t.settle_s),
            ("termination.settle_mm", t.settle_mm),
            ("termination.settle_deg", t.settle_deg),
            ("termination.diverge_window_s", t.diverge_window_s),
            ("termination.diverge_time_s", t.diverge_time_s),
            ("termination.max_tool_height", t.max_tool_height),
            ("monitor.window_s", m.window_s),
            ("grasp.max_axis_angle_deg", g.max_axis_angle_deg),
            ("grasp.max_tilt_deg", g.max_tilt_deg),
            ("grasp.close_speed", g.close_speed),
            ("output.animation_fps", self.output.animation_fps),
            ("safety.max_joint_speed", self.safety.max_joint_speed),
            ("safety.max_acceleration", self.safety.max_acceleration),
            ("safety.deadline_s", self.safety.deadline_s),
            ("safety.joint_margin_rad", self.safety.joint_margin_rad),
            ("safety.lookahead_s", self.safety.lookahead_s),
            ("safety.watchdog_hz", self.safety.watchdog_hz),
            ("barrier.alpha_table", self.barrier.alpha_table),
            ("barrier.alpha_workspace", self.barrier.alpha_workspace),
            ("barrier.alpha_joint", self.barrier.alpha_joint),
        ];
        let non_negative: Vec<(&'static str, f64)> = vec![
            ("control.reaction_s", c.reaction_s),
            ("hotswap.rho", h.rho),
            ("hotswap.blend_s", h.blend_s),
            ("hotswap.stall_s", h.stall_s),
            ("hotswap.retreat_s", h.retreat_s),
            ("hotswap.dwell_s", h.dwell_s),
            ("hotswap.veto", h.veto),
            ("termination.rest_converge_s", t.rest_converge_s),
            ("termination.diverge_margin", t.diverge_margin),
            ("termination.diverge_relative", t.diverge_relative),
            ("termination.max_table_penetration", t.max_table_penetration),
            ("monitor.min_fraction", m.min_fraction),
            ("monitor.min_predicted", m.min_predicted),
            ("monitor.stall_fraction", m.stall_fraction),
            ("grasp.min_width_overlap", g.min_width_overlap),
            ("grasp.min_depth_overlap", g.min_depth_overlap),
            ("grasp.clearance", g.clearance),
            ("barrier.fingertip_margin", self.barrier.fingertip_margin),
            ("barrier.arm_margin", self.barrier.arm_margin),
            ("barrier.workspace_margin", self.barrier.workspace_margin),
            ("barrier.actuation_lag_s", self.barrier.actuation_lag_s),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err((field, format!("{v} must be a finite number > 0")));
            }
        }
        for (field, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err((field, format!("{v} must be a finite number >= 0")));
            }
        }
        Ok(())
    }

    /// The bounds and the relations between fields.
    fn check_bounds(&self) -> std::result::Result<(), (&'static str, String)> {
        let c = &self.control;
        if let Period::Fixed(p) = c.period_s {
            if !(p.is_finite() && p > 0.0 && p <= 0.5) {
                return Err((
                    "control.period_s",
                    format!("{p} s must be \"auto\" or in (0, 0.5]"),
                ));
            }
        }
        let h = &self.hotswap;
        if h.veto > 0.0 && h.monitor_every == 0 {
            return Err((
                "hotswap.veto",
                format!(
                    "{} needs the global network's V̂ while the local one drives: set hotswap.monitor_every > 0",
                    h.veto
                ),
            ));
        }
        if h.retreat_s > 0.0 && h.stall_s <= 0.0 {
            return Err((
                "hotswap.retreat_s",
                format!(
                    "{} needs the stalled-stage test it follows: set hotswap.stall_s > 0, or retreat_s = 0 to turn the retreat off",
                    h.retreat_s
                ),
            ));
        }
        if c.velocity_scale > 1.0 {
            return Err((
                "control.velocity_scale",
                format!(
                    "{} exceeds the joint velocity limits (max 1)",
                    c.velocity_scale
                ),
            ));
        }
        for (field, v, max) in [
            ("control.reaction_s", c.reaction_s, 0.5),
            ("safety.max_joint_speed", self.safety.max_joint_speed, 3.15),
            (
                "safety.max_acceleration",
                self.safety.max_acceleration,
                10.0,
            ),
            ("safety.deadline_s", self.safety.deadline_s, 1.0),
            ("safety.joint_margin_rad", self.safety.joint_margin_rad, 0.5),
            ("safety.lookahead_s", self.safety.lookahead_s, 2.0),
            ("safety.watchdog_hz", self.safety.watchdog_hz, 100.0),
            ("barrier.actuation_lag_s", self.barrier.actuation_lag_s, 0.5),
        ] {
            if v > max {
                return Err((field, format!("{v} exceeds the bound {max}")));
            }
        }
        if self.safety.watchdog_hz < 2.0 {
            return Err((
                "safety.watchdog_hz",
                format!("{} Hz is below the minimum 2 Hz", self.safety.watchdog_hz),
            ));
        }
        if self.safety.deadline_s >= 1.0 / self.safety.watchdog_hz {
            return Err((
                "safety.deadline_s",
                format!(
                    "{} s must be shorter than the watchdog's period 1/{} Hz, so clf stops a late step before the controller does",
                    self.safety.deadline_s, self.safety.watchdog_hz
                ),
            ));
        }
        if self.barrier.fingertip_margin >= 0.015 {
            return Err((
                "barrier.fingertip_margin",
                format!(
                    "{} m would make the grasp infeasible: at the grasp the fingertips are 0.015 m above the table",
                    self.barrier.fingertip_margin
                ),
            ));
        }
        if self.output.animation_width < 32 {
            return Err((
                "output.animation_width",
                format!("{} px is too small (min 32)", self.output.animation_width),
            ));
        }
        Ok(())
    }
}
