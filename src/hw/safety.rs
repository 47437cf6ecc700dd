//! The limits clf enforces on real hardware in every control step (`[safety]` of the servo
//! config), on top of the controller's own.

use serde::{Deserialize, Serialize};

/// `[safety]`: the limits clf enforces on real hardware in every control step, on top of the
/// controller's own. They cannot be disabled: each must be a finite positive number within
/// the stated bound, or the config is refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyConfig {
    /// Largest joint speed (rad/s, ≤ 3.15, the UR5's limit), on top of the URDF limits ×
    /// `control.velocity_scale`: a faster command is scaled down uniformly.
    pub max_joint_speed: f64,
    /// Largest change of the commanded θ̇ per second (rad/s², ≤ 10; also the `speedj`
    /// acceleration of the program on the controller). Near the goal the descent of eq. (3)
    /// slows with a time constant of ≈ 0.1 s (V_η with η = 20 is stiff), so stopping from
    /// `max_joint_speed` needs ≈ speed / 0.1 s: 0.5 rad/s with 4 rad/s² follows the
    /// simulated oracle's path (1.4 rad/s², URScript's default, overshoots into the table
    /// from 1 rad/s).
    pub max_acceleration: f64,
    /// A control step (read state → frame → networks → command) must finish within this
    /// (s, ≤ 1); a late step stops the arm.
    pub deadline_s: f64,
    /// The controller stops clf's program when its watchdog register is not written this
    /// often (Hz, 2–100): the last line of defence if clf itself hangs or dies. Must be
    /// slower than the step deadline.
    pub watchdog_hz: f64,
    /// Stop before a joint comes within this margin of its URDF limit (rad) ...
    pub joint_margin_rad: f64,
    /// ... at the current θ̇ held for this long (s).
    pub lookahead_s: f64,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        SafetyConfig {
            max_joint_speed: 0.5,
            max_acceleration: 4.0,
            deadline_s: 0.1,
            watchdog_hz: 5.0,
            joint_margin_rad: 0.05,
            lookahead_s: 0.2,
        }
    }
}
