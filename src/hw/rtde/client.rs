//! A blocking RTDE client: protocol negotiation, controller version, output and input
//! recipes, start/pause, and data packages, over one TCP connection.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::time::Duration;

use super::protocol::{
    decode_payload, decode_values, encode, encode_values, package_len, Direction, Message, Value,
    HEADER_LEN, PROTOCOL_VERSION,
};
use super::variables::{VarType, IN_USE, NOT_FOUND};
use crate::{Error, Result};

/// The RTDE port of UR controllers.
pub const RTDE_PORT: u16 = 30004;

/// Controller software version (`3.x` = CB3, `5.x` = e-Series).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ControllerVersion {
    pub major: u32,
    pub minor: u32,
    pub bugfix: u32,
    pub build: u32,
}

impl ControllerVersion {
    /// The controller's RTDE and control rate: 125 Hz on CB3, 500 Hz on e-Series.
    pub fn control_rate_hz(&self) -> f64 {
        if self.major >= 5 {
            500.0
        } else {
            125.0
        }
    }
}

impl std::fmt::Display for ControllerVersion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let v = self;
        write!(f, "{}.{}.{}.{}", v.major, v.minor, v.bugfix, v.build)
    }
}

/// An accepted recipe: its id and the variables' names and types in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Recipe {
    pub id: u8,
    pub names: Vec<String>,
    pub types: Vec<VarType>,
}

/// Reads one whole package from a stream and decodes it.
pub fn read_message(stream: &mut impl Read, direction: Direction) -> std::io::Result<Message> {
    let mut header = [0u8; HEADER_LEN];
    stream.read_exact(&mut header)?;
    let invalid = |e: super::protocol::DecodeError| {
        std::io::Error::new(std::io::ErrorKind::InvalidData, e.to_string())
    };
    let size = package_len(&header)
        .map_err(invalid)?
        .expect("a full header");
    let mut payload = vec![0u8; size - HEADER_LEN];
    stream.read_exact(&mut payload)?;
    decode_payload(header[2], &payload, direction).map_err(invalid)
}

/// A connected RTDE session.
pub struct RtdeClient {
    stream: TcpStream,
    peer: String,
    pub version: ControllerVersion,
    outputs: Option<Recipe>,
    inputs: Option<Recipe>,
}

impl RtdeClient {
    /// Connects to `host:port`, negotiates protocol version 2 and reads the controller
    /// version. `timeout` bounds the connection and every reply.
    pub fn connect(host: &str, port: u16, timeout: Duration) -> Result<Self> {
        let peer = format!("RTDE {host}:{port}");
        let addr = resolve(host, port, &peer)?;
        let stream = TcpStream::connect_timeout(&addr, timeout)
            .map_err(|e| Error::protocol(&peer, format!("cannot connect: {e}")))?;
        stream.set_nodelay(true).ok();
        stream.set_read_timeout(Some(timeout)).ok();
        let mut client = RtdeClient {
            stream,
            peer,
            version: ControllerVersion {
                major: 0,
                minor: 0,
                bugfix: 0,
                build: 0,
            },
            outputs: None,
            inputs: None,
        };
        match client.request(Message::RequestProtocolVersion {
            version: PROTOCOL_VERSION,
        })? {
            Message::ProtocolVersionReply { accepted: true } => {}
            Message::ProtocolVersionReply { accepted: false } => {
                return Err(client.error("the controller refused RTDE protocol version 2"))
            }
            other => return Err(client.unexpected("a protocol version reply", &other)),
        }
        match client.request(Message::GetUrControlVersion)? {
            Message::UrControlVersion {
                major,
                minor,
                bugfix,
                build,
            } => {
                client.version = ControllerVersion {
                    major,
                    minor,
                    bugfix,
                    build,
                }
            }
            other => return Err(client.unexpected("the controller version", &other)),
        }
        Ok(client)
    }

    fn error(&self, message: impl Into<String>) -> Error {
        Error::protocol(&self.peer, message)
    }

    fn unexpected(&self, wanted: &str, got: &Message) -> Error {
        self.error(format!("expected {wanted}, got {got:?}"))
    }

    /// Sends a package.
    pub fn send(&mut self, message: &Message) -> Result<()> {
        self.stream
            .write_all(&encode(message))
            .map_err(|e| self.error(format!("send failed: {e}")))
    }

    /// The next package from the controller.
    pub fn receive(&mut self) -> Result<Message> {
        read_message(&mut self.stream, Direction::FromController)
            .map_err(|e| self.error(format!("receive failed: {e}")))
    }

    /// Sends a request and returns the first reply that is not a data package or a text
    /// message (those may arrive in between once started).
    fn request(&mut self, message: Message) -> Result<Message> {
        let kind = message.kind();
        self.send(&message)?;
        loop {
            let reply = self.receive()?;
            if reply.kind() == kind {
                return Ok(reply);
            }
            if !matches!(reply, Message::Data { .. } | Message::Text { .. }) {
                return Err(self.unexpected("the reply to the request", &reply));
            }
        }
    }

    /// Subscribes to `names` at `frequency_hz`. Errors name every unknown variable.
    pub fn setup_outputs(&mut self, names: &[&str], frequency_hz: f64) -> Result<Recipe> {
        let reply = self.request(Message::SetupOutputs {
            frequency_hz,
            variables: names.iter().map(|s| s.to_string()).collect(),
        })?;
        let Message::SetupOutputsReply { recipe_id, types } = reply else {
            return Err(self.unexpected("an output setup reply", &reply));
        };
        let recipe = self.recipe(recipe_id, names, &types, "output")?;
        self.outputs = Some(recipe.clone());
        Ok(recipe)
    }

    /// Declares the input variables this client writes. Errors name unknown variables and
    /// those another client already writes.
    pub fn setup_inputs(&mut self, names: &[&str]) -> Result<Recipe> {
        let reply = self.request(Message::SetupInputs {
            variables: names.iter().map(|s| s.to_string()).collect(),
        })?;
        let Message::SetupInputsReply { recipe_id, types } = reply else {
            return Err(self.unexpected("an input setup reply", &reply));
        };
        let recipe = self.recipe(recipe_id, names, &types, "input")?;
        self.inputs = Some(recipe.clone());
        Ok(recipe)
    }

    fn recipe(&self, id: u8, names: &[&str], types: &[String], side: &str) -> Result<Recipe> {
        let problems: Vec<String> = names
            .iter()
            .zip(
                types
                    .iter()
                    .map(String::as_str)
                    .chain(std::iter::repeat("")),
            )
            .filter_map(|(n, t)| match t {
                NOT_FOUND => Some(format!("{n}: not found")),
                IN_USE => Some(format!("{n}: written by another RTDE client")),
                t if VarType::from_name(t).is_none() => Some(format!("{n}: type '{t}'")),
                _ => None,
            })
            .collect();
        if id == 0 || !problems.is_empty() || types.len() != names.len() {
            return Err(self.error(format!(
                "{side} recipe refused (id {id}, {} types for {} names): {}",
                types.len(),
                names.len(),
                problems.join(", ")
            )));
        }
        Ok(Recipe {
            id,
            names: names.iter().map(|s| s.to_string()).collect(),
            types: types
                .iter()
                .map(|t| VarType::from_name(t).expect("checked"))
                .collect(),
        })
    }

    /// Starts the output stream.
    pub fn start(&mut self) -> Result<()> {
        match self.request(Message::Start)? {
            Message::StartReply { accepted: true } => Ok(()),
            other => Err(self.unexpected("an accepted start", &other)),
        }
    }

    /// Pauses the output stream.
    pub fn pause(&mut self) -> Result<()> {
        match self.request(Message::Pause)? {
            Message::PauseReply { accepted: true } => Ok(()),
            other => Err(self.unexpected("an accepted pause", &other)),
        }
    }

    /// Splits into a reader (output data) and a writer (inputs) that can live on two
    /// threads. Call after the recipes are set up and the stream started.
    pub fn split(self) -> Result<(RtdeReader, RtdeWriter)> {
        let outputs = self
            .outputs
            .clone()
            .ok_or_else(|| self.error("no output recipe"))?;
        let reader_stream = self
            .stream
            .try_clone()
            .map_err(|e| self.error(format!("cannot share the socket: {e}")))?;
        Ok((
            RtdeReader {
                stream: reader_stream,
                peer: self.peer.clone(),
                outputs,
            },
            RtdeWriter {
                stream: self.stream,
                peer: self.peer,
                inputs: self.inputs,
            },
        ))
    }
}

/// The receiving half: output data packages.
pub struct RtdeReader {
    stream: TcpStream,
    peer: String,
    pub outputs: Recipe,
}

impl RtdeReader {
    /// The next output data package's values (text messages are returned as `Err` only when
    /// the connection fails; they are skipped otherwise).
    pub fn next_outputs(&mut self) -> Result<Vec<Value>> {
        loop {
            let m = read_message(&mut self.stream, Direction::FromController)
                .map_err(|e| Error::protocol(&self.peer, format!("receive failed: {e}")))?;
            match m {
                Message::Data { recipe_id, payload } if recipe_id == self.outputs.id => {
                    return decode_values(&self.outputs.types, &payload)
                        .map_err(|e| Error::protocol(&self.peer, e.to_string()));
                }
                _ => continue,
            }
        }
    }

    /// Sets how long `next` waits.
    pub fn set_timeout(&self, timeout: Option<Duration>) {
        self.stream.set_read_timeout(timeout).ok();
    }
}

/// The sending half: input data packages.
pub struct RtdeWriter {
    stream: TcpStream,
    peer: String,
    pub inputs: Option<Recipe>,
}

impl RtdeWriter {
    /// Writes the input recipe's values (in recipe order, matching types).
    pub fn send_inputs(&mut self, values: &[Value]) -> Result<()> {
        let recipe = self
            .inputs
            .as_ref()
            .ok_or_else(|| Error::protocol(&self.peer, "no input recipe"))?;
        let types: Vec<VarType> = values.iter().map(Value::var_type).collect();
        if types != recipe.types {
            return Err(Error::protocol(
                &self.peer,
                format!(
                    "input values {types:?} do not match the recipe {:?}",
                    recipe.types
                ),
            ));
        }
        let m = Message::Data {
            recipe_id: recipe.id,
            payload: encode_values(values),
        };
        self.stream
            .write_all(&encode(&m))
            .map_err(|e| Error::protocol(&self.peer, format!("send failed: {e}")))
    }

    /// Closes both directions (the reader's next read fails).
    pub fn shutdown(&self) {
        self.stream.shutdown(std::net::Shutdown::Both).ok();
    }
}

/// The first address of `host:port`.
pub(crate) fn resolve(host: &str, port: u16, peer: &str) -> Result<SocketAddr> {
    (host, port)
        .to_socket_addrs()
        .map_err(|e| Error::protocol(peer, format!("cannot resolve: {e}")))?
        .next()
        .ok_or_else(|| Error::protocol(peer, "no address"))
}
