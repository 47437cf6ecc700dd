//! The crate's one error type. Every variant carries the context a user needs to fix the
//! input: the file, the field or joint at fault, and what was expected.

use std::path::PathBuf;

/// Errors returned by clf. Panics are reserved for broken internal invariants.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file could not be read or written. (The I/O error is in the message, not also a
    /// `source()`, so a printed chain names it once.)
    #[error("{}: {error}", path.display())]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },

    /// The URDF is not well-formed XML or not a URDF document.
    #[error("{source_name}: malformed URDF: {message}")]
    UrdfParse {
        source_name: String,
        message: String,
    },

    /// The URDF parsed, but its structure cannot be used as clf's serial arm.
    #[error("{source_name}: {message}")]
    UrdfStructure {
        source_name: String,
        message: String,
    },

    /// A joint on the path from the root to the tool is not revolute (or continuous).
    #[error(
        "{source_name}: joint '{joint}' is {kind}; clf needs a serial chain of 6 revolute joints \
         from the root link to the tool link"
    )]
    UnsupportedJoint {
        source_name: String,
        joint: String,
        kind: String,
    },

    /// The path from the root to the tool has the wrong number of revolute joints.
    #[error(
        "{source_name}: found {found} revolute joints between '{root}' and '{tool}' ({joints}); \
         clf needs exactly 6"
    )]
    ChainLength {
        source_name: String,
        found: usize,
        root: String,
        tool: String,
        joints: String,
    },

    /// A number in an input is NaN or infinite.
    #[error("{context}: {field} is not finite ({value})")]
    NonFinite {
        context: String,
        field: String,
        value: f64,
    },

    /// An input has the wrong number of elements.
    #[error("{what}: got {input} values, need {required}")]
    SizeMismatch {
        what: String,
        input: usize,
        required: usize,
    },

    /// A number could not be parsed.
    #[error("{what}: cannot parse '{text}' as a number")]
    Parse { what: String, text: String },

    /// A joint angle is outside its limits.
    #[error(
        "joint '{joint}' at {} rad is outside its limits [{min:.4}, {max:.4}]",
        short_number(*position)
    )]
    OutOfLimit {
        joint: String,
        position: f64,
        min: f64,
        max: f64,
    },

    /// The arm's geometry is not UR-like, so the analytic inverse kinematics does not apply.
    #[error("analytic UR inverse kinematics does not apply to this arm: {reason}")]
    NotUrGeometry { reason: String },

    /// A TOML file (scene or config) is not valid TOML or does not fit the schema.
    #[error("{}: {message}", path.display())]
    Toml { path: PathBuf, message: String },

    /// A TOML file (scene or config) has a field with an invalid value.
    #[error("{}: {field}: {message}", path.display())]
    InvalidFile {
        path: PathBuf,
        field: String,
        message: String,
    },

    /// A setting that did not come from a file the user can be pointed at (a library
    /// caller's options, a config after the flags were applied, a derived quantity) is out of
    /// range or cannot be met; `what` names the setting.
    #[error("{what}: {field}: {message}")]
    InvalidSetting {
        what: String,
        field: String,
        message: String,
    },

    /// A command-line argument has an invalid value (`flag` names the option).
    #[error("{flag}: {field}: {message}")]
    InvalidArgument {
        flag: String,
        field: String,
        message: String,
    },

    /// A cLf was asked for with no goal (no cube in the scene).
    #[error("the scene has no cube, so the cLf has no goal")]
    NoGoals,

    /// libtorch reported an error.
    #[error("libtorch: {0}")]
    Torch(String),

    /// ONNX Runtime could not be loaded or reported an error (`clf::infer`).
    #[error("onnxruntime: {0}")]
    OnnxRuntime(String),

    /// A robot-controller protocol (RTDE, dashboard, URScript ports) was violated or refused.
    #[error("{peer}: {message}")]
    Protocol { peer: String, message: String },

    /// The robot refused, stopped, or must be stopped (safety layer).
    #[error("robot: {0}")]
    Robot(String),

    /// A camera or frame source failed.
    #[error("camera {source_name}: {message}")]
    Camera {
        source_name: String,
        message: String,
    },

    /// SIGINT / SIGTERM ended a long job; what it finished is kept at `path`.
    #[error("interrupted: {done} of {total} trials are kept in {}; rerun with --resume to finish", path.display())]
    Interrupted {
        done: usize,
        total: usize,
        path: PathBuf,
    },
    /// An image or animation could not be encoded.
    #[error("image encoding: {0}")]
    Encode(String),
}

/// `Result` with clf's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub fn protocol(peer: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Protocol {
            peer: peer.into(),
            message: message.into(),
        }
    }

    pub fn io(path: impl Into<PathBuf>, error: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            error,
        }
    }
}

/// A number for a message: 4 decimals, or scientific notation when it is huge or tiny.
fn short_number(v: f64) -> String {
    if v != 0.0 && (v.abs() >= 1e4 || v.abs() < 1e-3) {
        format!("{v:.3e}")
    } else {
        format!("{v:.4}")
    }
}
