//! RTDE variable types and the controller's variable names (RTDE guide, CB3 3.x and
//! e-Series 5.x), with the type the controller reports for each.

use std::fmt;

/// An RTDE data type, as named on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VarType {
    Bool,
    Uint8,
    Uint32,
    Uint64,
    Int32,
    Double,
    Vector3d,
    Vector6d,
    Vector6Int32,
    Vector6Uint32,
}

impl VarType {
    pub const ALL: [VarType; 10] = [
        VarType::Bool,
        VarType::Uint8,
        VarType::Uint32,
        VarType::Uint64,
        VarType::Int32,
        VarType::Double,
        VarType::Vector3d,
        VarType::Vector6d,
        VarType::Vector6Int32,
        VarType::Vector6Uint32,
    ];

    /// The wire name (`DOUBLE`, `VECTOR6D`, ...).
    pub fn name(self) -> &'static str {
        match self {
            VarType::Bool => "BOOL",
            VarType::Uint8 => "UINT8",
            VarType::Uint32 => "UINT32",
            VarType::Uint64 => "UINT64",
            VarType::Int32 => "INT32",
            VarType::Double => "DOUBLE",
            VarType::Vector3d => "VECTOR3D",
            VarType::Vector6d => "VECTOR6D",
            VarType::Vector6Int32 => "VECTOR6INT32",
            VarType::Vector6Uint32 => "VECTOR6UINT32",
        }
    }

    /// Parses a wire name; `None` for `NOT_FOUND`, `IN_USE` and anything unknown.
    pub fn from_name(s: &str) -> Option<VarType> {
        VarType::ALL.into_iter().find(|t| t.name() == s)
    }

    /// Packed size in bytes.
    pub fn size(self) -> usize {
        match self {
            VarType::Bool | VarType::Uint8 => 1,
            VarType::Uint32 | VarType::Int32 => 4,
            VarType::Uint64 | VarType::Double => 8,
            VarType::Vector3d => 24,
            VarType::Vector6d => 48,
            VarType::Vector6Int32 | VarType::Vector6Uint32 => 24,
        }
    }
}

impl fmt::Display for VarType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The reply for a variable the controller does not have.
pub const NOT_FOUND: &str = "NOT_FOUND";
/// The reply for an input variable another client's recipe already writes.
pub const IN_USE: &str = "IN_USE";

/// Number of general purpose int and double registers on each side (e-Series: 48).
pub const REGISTERS: usize = 48;

const OUTPUTS: &[(&str, VarType)] = {
    use VarType::*;
    &[
        ("timestamp", Double),
        ("target_q", Vector6d),
        ("target_qd", Vector6d),
        ("target_qdd", Vector6d),
        ("target_current", Vector6d),
        ("target_moment", Vector6d),
        ("actual_q", Vector6d),
        ("actual_qd", Vector6d),
        ("actual_current", Vector6d),
        ("actual_current_window", Vector6d),
        ("joint_control_output", Vector6d),
        ("actual_TCP_pose", Vector6d),
        ("actual_TCP_speed", Vector6d),
        ("actual_TCP_force", Vector6d),
        ("target_TCP_pose", Vector6d),
        ("target_TCP_speed", Vector6d),
        ("actual_digital_input_bits", Uint64),
        ("joint_temperatures", Vector6d),
        ("actual_execution_time", Double),
        ("robot_mode", Int32),
        ("joint_mode", Vector6Int32),
        ("safety_mode", Int32),
        ("safety_status", Int32),
        ("actual_tool_accelerometer", Vector3d),
        ("speed_scaling", Double),
        ("target_speed_fraction", Double),
        ("actual_momentum", Double),
        ("actual_main_voltage", Double),
        ("actual_robot_voltage", Double),
        ("actual_robot_current", Double),
        ("actual_joint_voltage", Vector6d),
        ("actual_digital_output_bits", Uint64),
        ("runtime_state", Uint32),
        ("elbow_position", Vector3d),
        ("elbow_velocity", Vector3d),
        ("robot_status_bits", Uint32),
        ("safety_status_bits", Uint32),
        ("analog_io_types", Uint32),
        ("standard_analog_input0", Double),
        ("standard_analog_input1", Double),
        ("standard_analog_output0", Double),
        ("standard_analog_output1", Double),
        ("io_current", Double),
        ("euromap67_input_bits", Uint32),
        ("euromap67_output_bits", Uint32),
        ("euromap67_24V_voltage", Double),
        ("euromap67_24V_current", Double),
        ("tool_mode", Uint32),
        ("tool_analog_input_types", Uint32),
        ("tool_analog_input0", Double),
        ("tool_analog_input1", Double),
        ("tool_output_voltage", Int32),
        ("tool_output_current", Double),
        ("tool_temperature", Double),
        ("tcp_force_scalar", Double),
        ("output_bit_registers0_to_31", Uint32),
        ("output_bit_registers32_to_63", Uint32),
        ("input_bit_registers0_to_31", Uint32),
        ("input_bit_registers32_to_63", Uint32),
        ("tool_output_mode", Uint8),
        ("tool_digital_output0_mode", Uint8),
        ("tool_digital_output1_mode", Uint8),
        ("payload", Double),
        ("payload_cog", Vector3d),
        ("payload_inertia", Vector6d),
        ("script_control_line", Uint32),
        ("ft_raw_wrench", Vector6d),
        ("joint_position_deviation_ratio", Double),
        ("collision_detection_ratio", Double),
        ("time_scale_source", Int32),
        ("actual_current_as_torque", Vector6d),
        ("speed_slider_fraction", Double),
    ]
};

const INPUTS: &[(&str, VarType)] = {
    use VarType::*;
    &[
        ("speed_slider_mask", Uint32),
        ("speed_slider_fraction", Double),
        ("standard_digital_output_mask", Uint8),
        ("standard_digital_output", Uint8),
        ("configurable_digital_output_mask", Uint8),
        ("configurable_digital_output", Uint8),
        ("tool_digital_output_mask", Uint8),
        ("tool_digital_output", Uint8),
        ("standard_analog_output_mask", Uint8),
        ("standard_analog_output_type", Uint8),
        ("standard_analog_output_0", Double),
        ("standard_analog_output_1", Double),
        ("input_bit_registers0_to_31", Uint32),
        ("input_bit_registers32_to_63", Uint32),
        ("external_force_torque", Vector6d),
    ]
};

/// Register variables: `{input,output}_{bit,int,double}_register_N`.
fn register_type(name: &str) -> Option<VarType> {
    let rest = name
        .strip_prefix("input_")
        .or_else(|| name.strip_prefix("output_"))?;
    let (t, n) = if let Some(n) = rest.strip_prefix("int_register_") {
        (VarType::Int32, n)
    } else if let Some(n) = rest.strip_prefix("double_register_") {
        (VarType::Double, n)
    } else if let Some(n) = rest.strip_prefix("bit_register_") {
        // Single bits 64..127 are addressable by name.
        let k: usize = n.parse().ok()?;
        return (64..128).contains(&k).then_some(VarType::Bool);
    } else {
        return None;
    };
    let k: usize = n.parse().ok()?;
    (k < REGISTERS && n == k.to_string()).then_some(t)
}

/// The type of a variable a client may read (output recipe); `None` = `NOT_FOUND`.
/// Input registers can be read back as outputs too.
pub fn output_type(name: &str) -> Option<VarType> {
    OUTPUTS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| *t)
        .or_else(|| register_type(name))
}

/// The type of a variable a client may write (input recipe); `None` = `NOT_FOUND`.
pub fn input_type(name: &str) -> Option<VarType> {
    if name.starts_with("output_") {
        return None;
    }
    INPUTS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| *t)
        .or_else(|| register_type(name))
}

/// Robot modes (`robot_mode`, dashboard `robotmode`).
pub mod robot_mode {
    pub const DISCONNECTED: i32 = 0;
    pub const CONFIRM_SAFETY: i32 = 1;
    pub const BOOTING: i32 = 2;
    pub const POWER_OFF: i32 = 3;
    pub const POWER_ON: i32 = 4;
    pub const IDLE: i32 = 5;
    pub const BACKDRIVE: i32 = 6;
    pub const RUNNING: i32 = 7;

    /// The dashboard's word for a mode.
    pub fn name(mode: i32) -> &'static str {
        match mode {
            DISCONNECTED => "DISCONNECTED",
            CONFIRM_SAFETY => "CONFIRM_SAFETY",
            BOOTING => "BOOTING",
            POWER_OFF => "POWER_OFF",
            POWER_ON => "POWER_ON",
            IDLE => "IDLE",
            BACKDRIVE => "BACKDRIVE",
            RUNNING => "RUNNING",
            _ => "NO_CONTROLLER",
        }
    }
}

/// Safety modes (`safety_mode`).
pub mod safety_mode {
    pub const NORMAL: i32 = 1;
    pub const REDUCED: i32 = 2;
    pub const PROTECTIVE_STOP: i32 = 3;

    pub fn name(mode: i32) -> &'static str {
        match mode {
            NORMAL => "NORMAL",
            REDUCED => "REDUCED",
            PROTECTIVE_STOP => "PROTECTIVE_STOP",
            _ => "FAULT",
        }
    }
}

/// Program runtime states (`runtime_state`).
pub mod runtime_state {
    pub const STOPPING: u32 = 0;
    pub const STOPPED: u32 = 1;
    pub const PLAYING: u32 = 2;
    pub const PAUSING: u32 = 3;
    pub const PAUSED: u32 = 4;
    pub const RESUMING: u32 = 5;
}
