//! RTDE, Universal Robots' Real-Time Data Exchange (protocol v2, TCP 30004).

pub mod client;
pub mod protocol;
pub mod variables;

pub use client::{ControllerVersion, Recipe, RtdeClient, RtdeReader, RtdeWriter, RTDE_PORT};
pub use protocol::{decode, encode, Direction, Message, Value};
pub use variables::VarType;
