//! The fake controller's RTDE server (port 30004): version negotiation, output and input
//! recipes, start/pause, and data both ways.

use std::collections::HashMap;
use std::io::{Read, Write};
use std::net::TcpStream;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use super::*;
use crate::hw::rtde::protocol::{
    decode, decode_values, encode, encode_values, package_len, DecodeError, Direction, Message,
    Value,
};
use crate::hw::rtde::variables::{
    input_type, output_type, safety_mode, VarType, IN_USE, NOT_FOUND,
};

/// Whole packages from a client stream read with a timeout: bytes accumulate across reads,
/// so a package split over TCP segments (or over a timeout) is never lost.
struct Packages {
    stream: TcpStream,
    buf: Vec<u8>,
}

impl Packages {
    /// The next package if one is complete (`Ok(None)` when the read timed out first),
    /// or the connection's end.
    fn next(&mut self) -> std::io::Result<Option<Result<Message, DecodeError>>> {
        loop {
            match package_len(&self.buf) {
                Err(e) => return Ok(Some(Err(e))),
                Ok(Some(n)) if self.buf.len() >= n => {
                    let m = decode(&self.buf[..n], Direction::ToController);
                    self.buf.drain(..n);
                    return Ok(Some(m));
                }
                _ => {}
            }
            let mut chunk = [0u8; 4096];
            match self.stream.read(&mut chunk) {
                Ok(0) => return Err(std::io::ErrorKind::UnexpectedEof.into()),
                Ok(k) => self.buf.extend_from_slice(&chunk[..k]),
                Err(e) if timed_out(&e) => return Ok(None),
                Err(e) => return Err(e),
            }
        }
    }
}

struct OutputRecipe {
    id: u8,
    names: Vec<String>,
    types: Vec<VarType>,
    /// Send every `divisor` controller ticks.
    divisor: u64,
}

/// One RTDE client: requests on this thread, output data from a sender thread once started.
pub(super) fn serve_rtde(s: &Arc<Shared>, stream: TcpStream) {
    let Ok(writer) = stream.try_clone() else {
        return;
    };
    let mut session = RtdeSession {
        s: s.clone(),
        client: s.next_client.fetch_add(1, Ordering::SeqCst),
        writer: Arc::new(Mutex::new(writer)),
        outputs: Vec::new(),
        inputs: HashMap::new(),
        streaming: Arc::new(AtomicBool::new(false)),
        sender: None,
    };
    let mut reader = Packages {
        stream,
        buf: Vec::new(),
    };
    while s.running.load(Ordering::SeqCst) {
        let m = match reader.next() {
            Ok(Some(Ok(m))) => m,
            Ok(Some(Err(e))) => {
                session.log(format!("undecodable package ({e}): closing"));
                break;
            }
            Ok(None) => continue,
            Err(_) => break,
        };
        if !session.handle(m) {
            break;
        }
    }
    session.pause();
    let client = session.client;
    s.lock().input_owner.retain(|_, o| *o != client);
}

/// What one RTDE client has set up.
struct RtdeSession {
    s: Arc<Shared>,
    client: u64,
    writer: Arc<Mutex<TcpStream>>,
    outputs: Vec<Arc<OutputRecipe>>,
    inputs: InputRecipes,
    streaming: Arc<AtomicBool>,
    sender: Option<JoinHandle<()>>,
}

impl RtdeSession {
    fn send(&self, m: &Message) -> bool {
        let mut w = self.writer.lock().unwrap_or_else(|p| p.into_inner());
        w.write_all(&encode(m)).is_ok()
    }

    fn log(&self, line: String) {
        self.s.log(format!("RTDE client {}: {line}", self.client));
    }

    /// Answers one request; false when the connection is to be closed.
    fn handle(&mut self, m: Message) -> bool {
        let (s, client) = (&*self.s, self.client);
        match m {
            Message::RequestProtocolVersion { version } => {
                self.send(&Message::ProtocolVersionReply {
                    accepted: version == 1 || version == 2,
                })
            }
            Message::GetUrControlVersion => {
                let [major, minor, bugfix, build] = s.series.version();
                self.send(&Message::UrControlVersion {
                    major,
                    minor,
                    bugfix,
                    build,
                })
            }
            Message::SetupOutputs {
                frequency_hz,
                variables,
            } => {
                let reply = setup_outputs(s, client, &mut self.outputs, frequency_hz, &variables);
                self.send(&reply)
            }
            Message::SetupInputs { variables } => {
                let reply = setup_inputs(s, client, &mut self.inputs, &variables);
                self.send(&reply)
            }
            Message::Start => {
                let accepted = self.start();
                self.send(&Message::StartReply { accepted })
            }
            Message::Pause => {
                self.pause();
                self.send(&Message::PauseReply { accepted: true })
            }
            Message::Data { recipe_id, payload } => {
                self.data(recipe_id, &payload);
                true
            }
            Message::Text { message, .. } => {
                self.log(message);
                true
            }
            other => {
                self.log(format!("unexpected {other:?}"));
                true
            }
        }
    }

    /// `RTDE_CONTROL_PACKAGE_START`: streams the output recipes from a sender thread.
    fn start(&mut self) -> bool {
        let accepted = !self.outputs.is_empty() || !self.inputs.is_empty();
        if accepted && self.sender.is_none() {
            self.streaming.store(true, Ordering::SeqCst);
            let (s2, w2, o2, st2) = (
                self.s.clone(),
                self.writer.clone(),
                self.outputs.clone(),
                self.streaming.clone(),
            );
            self.sender = Some(std::thread::spawn(move || {
                stream_outputs(&s2, &w2, &o2, &st2)
            }));
        }
        accepted
    }

    /// `RTDE_CONTROL_PACKAGE_PAUSE`, and the end of the connection.
    fn pause(&mut self) {
        self.streaming.store(false, Ordering::SeqCst);
        if let Some(h) = self.sender.take() {
            h.join().ok();
        }
    }

    /// `RTDE_DATA_PACKAGE` for an input recipe: the controller's inputs are written.
    fn data(&self, recipe_id: u8, payload: &[u8]) {
        let Some((names, types)) = self.inputs.get(&recipe_id) else {
            self.log(format!("data for unknown recipe {recipe_id}"));
            return;
        };
        match decode_values(types, payload) {
            Ok(values) => write_inputs(&mut self.s.lock(), names, &values),
            Err(e) => self.log(format!("bad input data: {e}")),
        }
    }
}

/// One RTDE client's input recipes: recipe id → (variable names, types).
type InputRecipes = HashMap<u8, (Vec<String>, Vec<VarType>)>;

/// `RTDE_CONTROL_PACKAGE_SETUP_OUTPUTS`: a recipe of known output variables at a rate the
/// controller supports gets the next id; otherwise id 0 and `NOT_FOUND` for unknown names.
fn setup_outputs(
    s: &Shared,
    client: u64,
    outputs: &mut Vec<Arc<OutputRecipe>>,
    frequency_hz: f64,
    variables: &[String],
) -> Message {
    let rate = s.series.rate_hz();

    let types: Vec<Option<VarType>> = variables.iter().map(|n| output_type(n)).collect();
    let valid = frequency_hz > 0.0 && frequency_hz <= rate && types.iter().all(Option::is_some);
    s.log(format!(
        "RTDE client {client}: output recipe of {} variables at {frequency_hz} Hz{}",
        variables.len(),
        if valid {
            String::new()
        } else {
            " refused".into()
        }
    ));
    let id = if valid { outputs.len() as u8 + 1 } else { 0 };
    if valid {
        outputs.push(Arc::new(OutputRecipe {
            id,
            names: variables.to_vec(),
            types: types.iter().map(|t| t.expect("valid")).collect(),
            divisor: (rate / frequency_hz).round().max(1.0) as u64,
        }));
    }
    Message::SetupOutputsReply {
        recipe_id: id,
        types: types
            .iter()
            .map(|t| t.map_or(NOT_FOUND.to_string(), |t| t.name().to_string()))
            .collect(),
    }
}

/// `RTDE_CONTROL_PACKAGE_SETUP_INPUTS`: a recipe of known input variables that no other
/// client owns gets the next id and claims them; otherwise id 0, with `NOT_FOUND` or
/// `IN_USE` per variable.
fn setup_inputs(
    s: &Shared,
    client: u64,
    inputs: &mut InputRecipes,
    variables: &[String],
) -> Message {
    let mut c = s.lock();
    let types: Vec<std::result::Result<VarType, &str>> = variables
        .iter()
        .map(|n| match (input_type(n), c.input_owner.get(n)) {
            (None, _) => Err(NOT_FOUND),
            (Some(_), Some(&o)) if o != client => Err(IN_USE),
            (Some(t), _) => Ok(t),
        })
        .collect();
    let valid = types.iter().all(|t| t.is_ok()) && !variables.is_empty();
    let line = format!(
        "RTDE client {client}: input recipe {}{}",
        variables.join(","),
        if valid { "" } else { " refused" }
    );
    c.log.push(line);
    // Input recipes are numbered from 1, apart from the output recipes, as the
    // controller does (ur_rtde relies on it: it sends data for the ids in the
    // order it asked for the recipes).
    let id = if valid { inputs.len() as u8 + 1 } else { 0 };
    if valid {
        for n in variables {
            c.input_owner.insert(n.clone(), client);
        }
        inputs.insert(
            id,
            (
                variables.to_vec(),
                types.iter().map(|t| *t.as_ref().unwrap()).collect(),
            ),
        );
    }
    drop(c);
    Message::SetupInputsReply {
        recipe_id: id,
        types: types
            .iter()
            .map(|t| match t {
                Ok(t) => t.name().to_string(),
                Err(e) => e.to_string(),
            })
            .collect(),
    }
}

fn write_inputs(c: &mut Controller, names: &[String], values: &[Value]) {
    let now = Instant::now();
    for (n, v) in names.iter().zip(values) {
        c.written.insert(n.clone(), now);
        let reg = |prefix: &str| n.strip_prefix(prefix).and_then(|k| k.parse::<usize>().ok());
        if let (Some(k), Value::Int32(x)) = (reg("input_int_register_"), v) {
            c.int_in[k] = *x;
        } else if let (Some(k), Value::Double(x)) = (reg("input_double_register_"), v) {
            c.double_in[k] = *x;
        } else if let (Some(k), Value::Bool(b)) = (reg("input_bit_register_"), v) {
            c.bits_in = (c.bits_in & !(1 << (k - 64))) | (u64::from(*b) << (k - 64));
        } else if let ("speed_slider_mask", Value::Uint32(m)) = (n.as_str(), v) {
            c.speed_slider_mask = *m;
        } else if let ("speed_slider_fraction", Value::Double(f)) = (n.as_str(), v) {
            if c.speed_slider_mask == 1 && f.is_finite() {
                c.speed_fraction = f.clamp(0.0, 1.0);
            }
        }
    }
}

/// Sends each recipe's data every `divisor` ticks while streaming.
fn stream_outputs(
    s: &Shared,
    writer: &Mutex<TcpStream>,
    recipes: &[Arc<OutputRecipe>],
    streaming: &AtomicBool,
) {
    let (m, cv) = &s.tick;
    let mut seen = *m.lock().unwrap_or_else(|p| p.into_inner());
    while streaming.load(Ordering::SeqCst) && s.running.load(Ordering::SeqCst) {
        let mut tick = m.lock().unwrap_or_else(|p| p.into_inner());
        while *tick == seen && s.running.load(Ordering::SeqCst) {
            tick = cv
                .wait_timeout(tick, Duration::from_millis(50))
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
        let now = *tick;
        drop(tick);
        let c = s.lock();
        if c.in_stall {
            seen = now;
            continue;
        }
        let packages: Vec<Vec<u8>> = recipes
            .iter()
            .filter(|r| (seen + 1..=now).any(|t| t % r.divisor == 0))
            .map(|r| {
                let values: Vec<Value> = r
                    .names
                    .iter()
                    .zip(&r.types)
                    .map(|(n, t)| output_value(&c, n, *t))
                    .collect();
                encode(&Message::Data {
                    recipe_id: r.id,
                    payload: encode_values(&values),
                })
            })
            .collect();
        drop(c);
        seen = now;
        let mut w = writer.lock().unwrap_or_else(|p| p.into_inner());
        if packages.iter().any(|p| w.write_all(p).is_err()) {
            return;
        }
    }
}

fn output_value(c: &Controller, name: &str, t: VarType) -> Value {
    let st = &c.state;
    let reg = |prefix: &str| {
        name.strip_prefix(prefix)
            .and_then(|k| k.parse::<usize>().ok())
    };
    match name {
        "timestamp" => Value::Double(st.time_s),
        "actual_q" | "target_q" => Value::Vector6d(st.q),
        "actual_qd" => Value::Vector6d(st.qd),
        "target_qd" => Value::Vector6d(st.target_qd),
        "robot_mode" => Value::Int32(st.robot_mode),
        "safety_mode" | "safety_status" => Value::Int32(st.safety_mode),
        "runtime_state" => Value::Uint32(st.runtime_state),
        "speed_scaling" | "target_speed_fraction" => Value::Double(c.speed_fraction),
        "joint_mode" => Value::Vector6Int32([253; 6]),
        "robot_status_bits" => Value::Uint32(
            // power on, program running, not teach button, power button not pressed
            1 | (u32::from(c.program.is_some()) << 1),
        ),
        "safety_status_bits" => Value::Uint32(if st.safety_mode == safety_mode::NORMAL {
            1
        } else {
            1 | 1 << 2
        }),
        "actual_main_voltage" | "actual_robot_voltage" => Value::Double(48.0),
        _ => {
            if let Some(k) = reg("input_int_register_") {
                Value::Int32(c.int_in[k])
            } else if let Some(k) = reg("input_double_register_") {
                Value::Double(c.double_in[k])
            } else {
                Value::zero(t)
            }
        }
    }
}
