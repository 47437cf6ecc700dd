//! RTDE (Real-Time Data Exchange, protocol version 2, TCP 30004) messages as pure functions:
//! [`encode`] a [`Message`] to bytes, [`decode`] bytes to a [`Message`], and the typed
//! values of data packages ([`encode_values`], [`decode_values`]).
//!
//! Wire format (Universal Robots' RTDE guide): every package is a header
//! `u16 size` (the whole package, header included) + `u8 type`, then the payload; all
//! numbers big-endian. The same type byte names a request and its reply, so decoding needs
//! the [`Direction`].

use super::variables::VarType;

/// Package type bytes (ASCII letters).
pub mod kind {
    pub const REQUEST_PROTOCOL_VERSION: u8 = b'V';
    pub const GET_URCONTROL_VERSION: u8 = b'v';
    pub const TEXT_MESSAGE: u8 = b'M';
    pub const DATA_PACKAGE: u8 = b'U';
    pub const SETUP_OUTPUTS: u8 = b'O';
    pub const SETUP_INPUTS: u8 = b'I';
    pub const START: u8 = b'S';
    pub const PAUSE: u8 = b'P';
}

/// The protocol version this crate speaks.
pub const PROTOCOL_VERSION: u16 = 2;
/// Header length: `u16 size` + `u8 type`.
pub const HEADER_LEN: usize = 3;

/// Who sent a package.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// Client → controller (requests, input data).
    ToController,
    /// Controller → client (replies, output data).
    FromController,
}

/// One RTDE package.
#[derive(Debug, Clone, PartialEq)]
pub enum Message {
    RequestProtocolVersion {
        version: u16,
    },
    ProtocolVersionReply {
        accepted: bool,
    },
    GetUrControlVersion,
    UrControlVersion {
        major: u32,
        minor: u32,
        bugfix: u32,
        build: u32,
    },
    /// A text message (v2 layout: message, source, warning level), either direction.
    Text {
        message: String,
        source: String,
        level: u8,
    },
    /// Output recipe request: the rate (Hz) and the variable names. Clients may leave a
    /// trailing comma (ur_rtde does); decoding drops empty names.
    SetupOutputs {
        frequency_hz: f64,
        variables: Vec<String>,
    },
    /// The recipe id (0 = refused) and one type name per variable (`NOT_FOUND` for an
    /// unknown variable, `IN_USE` for an input held by another client).
    SetupOutputsReply {
        recipe_id: u8,
        types: Vec<String>,
    },
    SetupInputs {
        variables: Vec<String>,
    },
    SetupInputsReply {
        recipe_id: u8,
        types: Vec<String>,
    },
    Start,
    StartReply {
        accepted: bool,
    },
    Pause,
    PauseReply {
        accepted: bool,
    },
    /// Recipe id + the recipe's values, packed (see [`encode_values`]).
    Data {
        recipe_id: u8,
        payload: Vec<u8>,
    },
}

/// Why bytes are not an RTDE package.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    #[error("package size {0} is smaller than the 3-byte header")]
    BadSize(u16),
    #[error("package needs {need} bytes, got {got}")]
    Truncated { need: usize, got: usize },
    #[error("unknown package type {0:#04x}")]
    UnknownType(u8),
    #[error("payload of a '{kind}' package: {message}")]
    BadPayload { kind: char, message: String },
}

impl Message {
    /// The package type byte.
    pub fn kind(&self) -> u8 {
        use Message::*;
        match self {
            RequestProtocolVersion { .. } | ProtocolVersionReply { .. } => {
                kind::REQUEST_PROTOCOL_VERSION
            }
            GetUrControlVersion | UrControlVersion { .. } => kind::GET_URCONTROL_VERSION,
            Text { .. } => kind::TEXT_MESSAGE,
            SetupOutputs { .. } | SetupOutputsReply { .. } => kind::SETUP_OUTPUTS,
            SetupInputs { .. } | SetupInputsReply { .. } => kind::SETUP_INPUTS,
            Start | StartReply { .. } => kind::START,
            Pause | PauseReply { .. } => kind::PAUSE,
            Data { .. } => kind::DATA_PACKAGE,
        }
    }
}

/// The bytes of one package, header included. Panics only if the payload exceeds the
/// protocol's 65 535-byte limit, which no message this crate builds does.
pub fn encode(message: &Message) -> Vec<u8> {
    use Message::*;
    let mut p = Vec::new();
    match message {
        RequestProtocolVersion { version } => p.extend(version.to_be_bytes()),
        ProtocolVersionReply { accepted } | StartReply { accepted } | PauseReply { accepted } => {
            p.push(u8::from(*accepted))
        }
        GetUrControlVersion | Start | Pause => {}
        UrControlVersion {
            major,
            minor,
            bugfix,
            build,
        } => {
            for v in [major, minor, bugfix, build] {
                p.extend(v.to_be_bytes());
            }
        }
        Text {
            message,
            source,
            level,
        } => {
            push_short_string(&mut p, message);
            push_short_string(&mut p, source);
            p.push(*level);
        }
        SetupOutputs {
            frequency_hz,
            variables,
        } => {
            p.extend(frequency_hz.to_be_bytes());
            p.extend(variables.join(",").bytes());
        }
        SetupInputs { variables } => p.extend(variables.join(",").bytes()),
        SetupOutputsReply { recipe_id, types } | SetupInputsReply { recipe_id, types } => {
            p.push(*recipe_id);
            p.extend(types.join(",").bytes());
        }
        Data { recipe_id, payload } => {
            p.push(*recipe_id);
            p.extend(payload);
        }
    }
    let size = u16::try_from(HEADER_LEN + p.len()).expect("RTDE package over 65535 bytes");
    let mut out = Vec::with_capacity(size as usize);
    out.extend(size.to_be_bytes());
    out.push(message.kind());
    out.extend(p);
    out
}

/// Texts inside packages are at most 255 bytes (one length byte); longer ones are cut at a
/// character boundary.
fn push_short_string(p: &mut Vec<u8>, s: &str) {
    let mut end = s.len().min(255);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    p.push(end as u8);
    p.extend(&s.as_bytes()[..end]);
}

/// The package length announced by a header, if `bytes` holds at least a header.
pub fn package_len(bytes: &[u8]) -> Result<Option<usize>, DecodeError> {
    if bytes.len() < HEADER_LEN {
        return Ok(None);
    }
    let size = u16::from_be_bytes([bytes[0], bytes[1]]);
    if (size as usize) < HEADER_LEN {
        return Err(DecodeError::BadSize(size));
    }
    Ok(Some(size as usize))
}

/// Decodes one whole package (`bytes` must be exactly one package).
pub fn decode(bytes: &[u8], direction: Direction) -> Result<Message, DecodeError> {
    let need = package_len(bytes)?.ok_or(DecodeError::Truncated {
        need: HEADER_LEN,
        got: bytes.len(),
    })?;
    if bytes.len() != need {
        return Err(DecodeError::Truncated {
            need,
            got: bytes.len(),
        });
    }
    decode_payload(bytes[2], &bytes[HEADER_LEN..], direction)
}

/// Decodes a payload of the given package type.
pub fn decode_payload(
    kind_byte: u8,
    p: &[u8],
    direction: Direction,
) -> Result<Message, DecodeError> {
    use Direction::*;
    let pl = Payload { kind: kind_byte, p };
    Ok(match (kind_byte, direction) {
        (kind::REQUEST_PROTOCOL_VERSION, ToController) => {
            pl.exact(2)?;
            Message::RequestProtocolVersion {
                version: u16::from_be_bytes([p[0], p[1]]),
            }
        }
        (kind::REQUEST_PROTOCOL_VERSION, FromController) => Message::ProtocolVersionReply {
            accepted: pl.flag()?,
        },
        (kind::GET_URCONTROL_VERSION, ToController) => {
            pl.exact(0)?;
            Message::GetUrControlVersion
        }
        (kind::GET_URCONTROL_VERSION, FromController) => pl.version()?,
        (kind::TEXT_MESSAGE, _) => pl.text_message()?,
        (kind::SETUP_OUTPUTS, ToController) => {
            if p.len() < 8 {
                return Err(pl.bad("missing the output frequency"));
            }
            let frequency_hz = f64::from_be_bytes(p[..8].try_into().unwrap());
            Message::SetupOutputs {
                frequency_hz,
                variables: pl.names(&p[8..])?,
            }
        }
        (kind::SETUP_INPUTS, ToController) => Message::SetupInputs {
            variables: pl.names(p)?,
        },
        (kind::SETUP_OUTPUTS | kind::SETUP_INPUTS, FromController) => {
            let (&recipe_id, rest) = p.split_first().ok_or_else(|| pl.bad("missing recipe id"))?;
            let types = pl.names(rest)?;
            if kind_byte == kind::SETUP_OUTPUTS {
                Message::SetupOutputsReply { recipe_id, types }
            } else {
                Message::SetupInputsReply { recipe_id, types }
            }
        }
        (kind::START, ToController) => {
            pl.exact(0)?;
            Message::Start
        }
        (kind::START, FromController) => Message::StartReply {
            accepted: pl.flag()?,
        },
        (kind::PAUSE, ToController) => {
            pl.exact(0)?;
            Message::Pause
        }
        (kind::PAUSE, FromController) => Message::PauseReply {
            accepted: pl.flag()?,
        },
        (kind::DATA_PACKAGE, _) => {
            let (&recipe_id, rest) = p.split_first().ok_or_else(|| pl.bad("missing recipe id"))?;
            Message::Data {
                recipe_id,
                payload: rest.to_vec(),
            }
        }
        (other, _) => return Err(DecodeError::UnknownType(other)),
    })
}

/// A payload being decoded, with the package type its errors name.
struct Payload<'a> {
    kind: u8,
    p: &'a [u8],
}

impl Payload<'_> {
    fn bad(&self, message: &str) -> DecodeError {
        DecodeError::BadPayload {
            kind: char::from(self.kind),
            message: message.into(),
        }
    }

    fn exact(&self, n: usize) -> Result<(), DecodeError> {
        if self.p.len() == n {
            Ok(())
        } else {
            Err(self.bad(&format!("{} bytes, expected {n}", self.p.len())))
        }
    }

    /// A one-byte accepted / refused flag.
    fn flag(&self) -> Result<bool, DecodeError> {
        self.exact(1)?;
        Ok(self.p[0] != 0)
    }

    fn text(&self, b: &[u8]) -> Result<String, DecodeError> {
        String::from_utf8(b.to_vec()).map_err(|_| self.bad("text is not UTF-8"))
    }

    /// Comma-separated names (variables, types).
    fn names(&self, b: &[u8]) -> Result<Vec<String>, DecodeError> {
        Ok(self
            .text(b)?
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(String::from)
            .collect())
    }

    /// The controller's version: four big-endian u32.
    fn version(&self) -> Result<Message, DecodeError> {
        self.exact(16)?;
        let p = self.p;
        let u = |k: usize| u32::from_be_bytes(p[4 * k..4 * k + 4].try_into().unwrap());
        Ok(Message::UrControlVersion {
            major: u(0),
            minor: u(1),
            bugfix: u(2),
            build: u(3),
        })
    }

    /// A text message: message and source, each with a length byte, then the level.
    fn text_message(&self) -> Result<Message, DecodeError> {
        let p = self.p;
        let mut at = 0;
        let mut short = || -> Result<String, DecodeError> {
            let n = *p.get(at).ok_or_else(|| self.bad("missing text length"))? as usize;
            let s = p
                .get(at + 1..at + 1 + n)
                .ok_or_else(|| self.bad("text shorter than its length"))?;
            at += 1 + n;
            self.text(s)
        };
        let message = short()?;
        let source = short()?;
        let level = *p.get(at).ok_or_else(|| self.bad("missing warning level"))?;
        if at + 1 != p.len() {
            return Err(self.bad("trailing bytes after the warning level"));
        }
        Ok(Message::Text {
            message,
            source,
            level,
        })
    }
}

/// One typed value of a data package.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    Bool(bool),
    Uint8(u8),
    Uint32(u32),
    Uint64(u64),
    Int32(i32),
    Double(f64),
    Vector3d([f64; 3]),
    Vector6d([f64; 6]),
    Vector6Int32([i32; 6]),
    Vector6Uint32([u32; 6]),
}

impl Value {
    pub fn var_type(&self) -> VarType {
        match self {
            Value::Bool(_) => VarType::Bool,
            Value::Uint8(_) => VarType::Uint8,
            Value::Uint32(_) => VarType::Uint32,
            Value::Uint64(_) => VarType::Uint64,
            Value::Int32(_) => VarType::Int32,
            Value::Double(_) => VarType::Double,
            Value::Vector3d(_) => VarType::Vector3d,
            Value::Vector6d(_) => VarType::Vector6d,
            Value::Vector6Int32(_) => VarType::Vector6Int32,
            Value::Vector6Uint32(_) => VarType::Vector6Uint32,
        }
    }

    /// The zero of a type.
    pub fn zero(t: VarType) -> Value {
        match t {
            VarType::Bool => Value::Bool(false),
            VarType::Uint8 => Value::Uint8(0),
            VarType::Uint32 => Value::Uint32(0),
            VarType::Uint64 => Value::Uint64(0),
            VarType::Int32 => Value::Int32(0),
            VarType::Double => Value::Double(0.0),
            VarType::Vector3d => Value::Vector3d([0.0; 3]),
            VarType::Vector6d => Value::Vector6d([0.0; 6]),
            VarType::Vector6Int32 => Value::Vector6Int32([0; 6]),
            VarType::Vector6Uint32 => Value::Vector6Uint32([0; 6]),
        }
    }
}

/// Packs values back to back, big-endian (BOOL and UINT8 one byte each).
pub fn encode_values(values: &[Value]) -> Vec<u8> {
    let mut out = Vec::new();
    for v in values {
        match v {
            Value::Bool(b) => out.push(u8::from(*b)),
            Value::Uint8(x) => out.push(*x),
            Value::Uint32(x) => out.extend(x.to_be_bytes()),
            Value::Uint64(x) => out.extend(x.to_be_bytes()),
            Value::Int32(x) => out.extend(x.to_be_bytes()),
            Value::Double(x) => out.extend(x.to_be_bytes()),
            Value::Vector3d(xs) => xs.iter().for_each(|x| out.extend(x.to_be_bytes())),
            Value::Vector6d(xs) => xs.iter().for_each(|x| out.extend(x.to_be_bytes())),
            Value::Vector6Int32(xs) => xs.iter().for_each(|x| out.extend(x.to_be_bytes())),
            Value::Vector6Uint32(xs) => xs.iter().for_each(|x| out.extend(x.to_be_bytes())),
        }
    }
    out
}

/// Unpacks a recipe's values; the bytes must be exactly the recipe's size.
pub fn decode_values(types: &[VarType], bytes: &[u8]) -> Result<Vec<Value>, DecodeError> {
    let need: usize = types.iter().map(|t| t.size()).sum();
    if bytes.len() != need {
        return Err(DecodeError::BadPayload {
            kind: 'U',
            message: format!("{} data bytes, the recipe needs {need}", bytes.len()),
        });
    }
    let mut at = 0;
    let mut take = |n: usize| {
        let s = &bytes[at..at + n];
        at += n;
        s
    };
    let f64s = |s: &[u8]| -> Vec<f64> {
        s.chunks_exact(8)
            .map(|c| f64::from_be_bytes(c.try_into().unwrap()))
            .collect()
    };
    Ok(types
        .iter()
        .map(|t| {
            let s = take(t.size());
            match t {
                VarType::Bool => Value::Bool(s[0] != 0),
                VarType::Uint8 => Value::Uint8(s[0]),
                VarType::Uint32 => Value::Uint32(u32::from_be_bytes(s.try_into().unwrap())),
                VarType::Uint64 => Value::Uint64(u64::from_be_bytes(s.try_into().unwrap())),
                VarType::Int32 => Value::Int32(i32::from_be_bytes(s.try_into().unwrap())),
                VarType::Double => Value::Double(f64::from_be_bytes(s.try_into().unwrap())),
                VarType::Vector3d => Value::Vector3d(f64s(s).try_into().unwrap()),
                VarType::Vector6d => Value::Vector6d(f64s(s).try_into().unwrap()),
                VarType::Vector6Int32 => Value::Vector6Int32(std::array::from_fn(|k| {
                    i32::from_be_bytes(s[4 * k..4 * k + 4].try_into().unwrap())
                })),
                VarType::Vector6Uint32 => Value::Vector6Uint32(std::array::from_fn(|k| {
                    u32::from_be_bytes(s[4 * k..4 * k + 4].try_into().unwrap())
                })),
            }
        })
        .collect())
}
