//! A fake UR controller for tests and demos: the RTDE server (30004), the dashboard server
//! (29999) and the script ports (30001 primary, 30002 secondary, 30003 real-time), on one
//! host address, with joints that integrate the commanded velocities in real time at the
//! controller rate (125 Hz CB3, 500 Hz e-Series).
//!
//! What it emulates and what it does not:
//! - RTDE v2 as a controller answers it: version negotiation, controller version, output
//!   recipes at any rate up to the controller's (unknown names → `NOT_FOUND`), input
//!   recipes (an input another client writes → `IN_USE`), start/pause, data both ways.
//! - Scripts sent to the script ports are captured (see [`FakeController::scripts`]). clf's
//!   own program ([`SpeedjProgram`]) is recognised and its behaviour emulated: `speedj`
//!   towards the register target at its acceleration, `stopj` on hold and exit, and its
//!   `rtde_set_watchdog(..., "stop")`. Any other program is captured, logged and not run:
//!   this is not a URScript interpreter. A bare `stopj(a)` line is honoured.
//! - A joint past ±2π raises a protective stop, as the real controller's joint limits do.

use std::collections::HashMap;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{IpAddr, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::rtde::client::RTDE_PORT;
use super::rtde::protocol::{
    decode, decode_values, encode, encode_values, package_len, DecodeError, Direction, Message,
    Value,
};
use super::rtde::variables::{
    input_type, output_type, robot_mode, runtime_state, safety_mode, VarType, IN_USE, NOT_FOUND,
    REGISTERS,
};
use super::urscript::{mode, SpeedjProgram};
use crate::{Error, Result};

/// The dashboard server's port.
pub const DASHBOARD_PORT: u16 = 29999;
/// Primary, secondary and real-time script ports.
pub const SCRIPT_PORTS: [u16; 3] = [30001, 30002, 30003];

/// Controller generation: sets the rate and the version it reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Series {
    /// CB3 (software 3.15): 125 Hz.
    Cb3,
    /// e-Series (software 5.11): 500 Hz.
    ESeries,
}

impl Series {
    pub fn rate_hz(self) -> f64 {
        match self {
            Series::Cb3 => 125.0,
            Series::ESeries => 500.0,
        }
    }

    fn version(self) -> [u32; 4] {
        match self {
            Series::Cb3 => [3, 15, 7, 106331],
            Series::ESeries => [5, 11, 1, 108318],
        }
    }

    fn polyscope(self) -> String {
        let [a, b, c, d] = self.version();
        format!("URSoftware {a}.{b}.{c}.{d} (Nov 01 2021)")
    }
}

impl std::str::FromStr for Series {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "cb3" => Ok(Series::Cb3),
            "e" | "e-series" => Ok(Series::ESeries),
            _ => Err(format!("unknown controller series '{s}' (cb3 or e-series)")),
        }
    }
}

/// What the fake starts as.
#[derive(Debug, Clone)]
pub struct FakeConfig {
    /// The address all servers bind (a loopback address of its own, e.g. 127.0.0.7).
    pub host: IpAddr,
    pub series: Series,
    /// θ at power-up (rad).
    pub start_theta: [f64; 6],
}

/// A snapshot of the fake arm.
#[derive(Debug, Clone, PartialEq)]
pub struct FakeState {
    /// Controller time since start (s).
    pub time_s: f64,
    pub q: [f64; 6],
    pub qd: [f64; 6],
    /// The velocity the running program asks for.
    pub target_qd: [f64; 6],
    pub robot_mode: i32,
    pub safety_mode: i32,
    pub runtime_state: u32,
    pub ticks: u64,
}

/// A script received on a script port.
#[derive(Debug, Clone, PartialEq)]
pub struct CapturedScript {
    pub port: u16,
    pub text: String,
    /// Whether the fake runs it (only clf's speedj program).
    pub emulated: bool,
}

struct Program {
    params: SpeedjProgram,
    started: Instant,
}

struct Controller {
    state: FakeState,
    int_in: [i32; REGISTERS],
    double_in: [f64; REGISTERS],
    bits_in: u64,
    /// The speed slider (0–1): scales every commanded velocity, as the pendant's slider does.
    speed_fraction: f64,
    speed_slider_mask: u32,
    /// Last time each input variable was written, for the watchdog.
    written: HashMap<String, Instant>,
    /// Which RTDE client writes each input variable.
    input_owner: HashMap<String, u64>,
    program: Option<Program>,
    /// The last emulated program, for the dashboard's `play`.
    loaded: Option<SpeedjProgram>,
    stop_deceleration: f64,
    scripts: Vec<CapturedScript>,
    log: Vec<String>,
}

struct Shared {
    series: Series,
    controller: Mutex<Controller>,
    tick: (Mutex<u64>, Condvar),
    running: AtomicBool,
    next_client: AtomicU64,
}

impl Shared {
    fn lock(&self) -> std::sync::MutexGuard<'_, Controller> {
        self.controller.lock().unwrap_or_else(|p| p.into_inner())
    }
    fn log(&self, line: String) {
        self.lock().log.push(line);
    }
}

/// A running fake controller. Dropping it stops every server and thread.
pub struct FakeController {
    shared: Arc<Shared>,
    host: IpAddr,
    threads: Vec<JoinHandle<()>>,
}

impl FakeController {
    /// Binds all five ports on `config.host` and starts the controller clock.
    pub fn start(config: &FakeConfig) -> Result<Self> {
        let shared = Arc::new(Shared {
            series: config.series,
            controller: Mutex::new(Controller {
                state: FakeState {
                    time_s: 0.0,
                    q: config.start_theta,
                    qd: [0.0; 6],
                    target_qd: [0.0; 6],
                    robot_mode: robot_mode::RUNNING,
                    safety_mode: safety_mode::NORMAL,
                    runtime_state: runtime_state::STOPPED,
                    ticks: 0,
                },
                int_in: [0; REGISTERS],
                double_in: [0.0; REGISTERS],
                bits_in: 0,
                speed_fraction: 1.0,
                speed_slider_mask: 0,
                written: HashMap::new(),
                input_owner: HashMap::new(),
                program: None,
                loaded: None,
                stop_deceleration: 4.0,
                scripts: Vec::new(),
                log: Vec::new(),
            }),
            tick: (Mutex::new(0), Condvar::new()),
            running: AtomicBool::new(true),
            next_client: AtomicU64::new(1),
        });
        let bind = |port: u16| -> Result<TcpListener> {
            let addr = SocketAddr::new(config.host, port);
            let l = TcpListener::bind(addr).map_err(|e| {
                Error::protocol(
                    format!("fake controller {addr}"),
                    format!("cannot bind: {e}"),
                )
            })?;
            l.set_nonblocking(true).ok();
            Ok(l)
        };
        let rtde = bind(RTDE_PORT)?;
        let dashboard = bind(DASHBOARD_PORT)?;
        let scripts = SCRIPT_PORTS
            .iter()
            .map(|&p| bind(p).map(|l| (p, l)))
            .collect::<Result<Vec<_>>>()?;
        let mut threads = Vec::new();
        let s = shared.clone();
        threads.push(std::thread::spawn(move || clock(&s)));
        let s = shared.clone();
        threads.push(std::thread::spawn(move || {
            accept_loop(&s, rtde, serve_rtde)
        }));
        let s = shared.clone();
        threads.push(std::thread::spawn(move || {
            accept_loop(&s, dashboard, serve_dashboard)
        }));
        for (port, listener) in scripts {
            let s = shared.clone();
            threads.push(std::thread::spawn(move || {
                accept_loop(&s, listener, move |s, stream| serve_script(s, stream, port))
            }));
        }
        Ok(FakeController {
            shared,
            host: config.host,
            threads,
        })
    }

    /// Starts on the first loopback address 127.0.0.K (K = 2, 3, ...) whose ports are free,
    /// so several fakes (parallel tests) never share one.
    pub fn start_on_free_loopback(series: Series, start_theta: [f64; 6]) -> Result<Self> {
        let mut last = None;
        for k in 2..=254u8 {
            let cfg = FakeConfig {
                host: IpAddr::from([127, 0, 0, k]),
                series,
                start_theta,
            };
            match FakeController::start(&cfg) {
                Ok(f) => return Ok(f),
                Err(e) => last = Some(e),
            }
        }
        Err(last.expect("tried at least one address"))
    }

    pub fn host(&self) -> IpAddr {
        self.host
    }

    /// The arm now.
    pub fn state(&self) -> FakeState {
        self.shared.lock().state.clone()
    }

    /// Every script received, in order.
    pub fn scripts(&self) -> Vec<CapturedScript> {
        self.shared.lock().scripts.clone()
    }

    /// The controller's log (program starts and stops, watchdog trips, protective stops).
    pub fn log(&self) -> Vec<String> {
        self.shared.lock().log.clone()
    }

    /// Whether clf's program is running.
    pub fn program_running(&self) -> bool {
        self.shared.lock().program.is_some()
    }

    /// Stops the servers and joins their threads.
    pub fn shutdown(mut self) {
        self.stop_threads();
    }

    fn stop_threads(&mut self) {
        self.shared.running.store(false, Ordering::SeqCst);
        self.shared.tick.1.notify_all();
        for t in self.threads.drain(..) {
            t.join().ok();
        }
    }
}

impl Drop for FakeController {
    fn drop(&mut self) {
        self.stop_threads();
    }
}

/// The controller clock: one tick per cycle, in real time.
fn clock(s: &Shared) {
    let dt = 1.0 / s.series.rate_hz();
    let start = Instant::now();
    let mut ticks: u64 = 0;
    while s.running.load(Ordering::SeqCst) {
        ticks += 1;
        let due = start + Duration::from_secs_f64(ticks as f64 * dt);
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        step(&mut s.lock(), dt);
        let (m, cv) = &s.tick;
        *m.lock().unwrap_or_else(|p| p.into_inner()) = ticks;
        cv.notify_all();
    }
}

/// One controller cycle: the program (speedj / stopj / watchdog), then the joints.
fn step(c: &mut Controller, dt: f64) {
    let now = Instant::now();
    let mut accel = c.stop_deceleration;
    let mut target = [0.0; 6];
    if let Some(p) = &c.program {
        let prm = p.params;
        let wd = prm.watchdog_register();
        let last = c
            .written
            .get(&wd)
            .copied()
            .unwrap_or(p.started)
            .max(p.started);
        let b = prm.register_base;
        if now.duration_since(last).as_secs_f64() > 1.0 / prm.watchdog_hz {
            c.log.push(format!(
                "t = {:.3} s: RTDE input watchdog: {wd} not written for {:.0} ms (min {} Hz): program stopped",
                c.state.time_s,
                now.duration_since(last).as_secs_f64() * 1e3,
                prm.watchdog_hz
            ));
            c.program = None;
            c.state.runtime_state = runtime_state::STOPPED;
            accel = prm.stop_deceleration;
        } else {
            match c.int_in[b + 1] {
                mode::SPEEDJ => {
                    target = std::array::from_fn(|k| c.double_in[b + k]);
                    accel = prm.acceleration;
                }
                mode::EXIT => {
                    c.log
                        .push(format!("t = {:.3} s: program exited", c.state.time_s));
                    c.program = None;
                    c.state.runtime_state = runtime_state::STOPPED;
                    accel = prm.stop_deceleration;
                }
                _ => accel = prm.stop_deceleration,
            }
        }
    }
    if c.state.safety_mode != safety_mode::NORMAL || !target.iter().all(|v| v.is_finite()) {
        target = [0.0; 6];
    }
    let fraction = c.speed_fraction;
    target = target.map(|v| v * fraction);
    let st = &mut c.state;
    // speedj: the velocity approaches the target with the leading joint at `accel`.
    let delta: [f64; 6] = std::array::from_fn(|k| target[k] - st.qd[k]);
    let lead = delta.iter().fold(0.0f64, |m, d| m.max(d.abs()));
    let scale = if lead > accel * dt {
        accel * dt / lead
    } else {
        1.0
    };
    for ((qd, q), d) in st.qd.iter_mut().zip(st.q.iter_mut()).zip(delta) {
        *qd += d * scale;
        *q += *qd * dt;
    }
    st.target_qd = target;
    st.time_s += dt;
    st.ticks += 1;
    if let Some(k) =
        st.q.iter()
            .position(|q| q.abs() > 2.0 * std::f64::consts::PI)
    {
        if st.safety_mode == safety_mode::NORMAL {
            st.safety_mode = safety_mode::PROTECTIVE_STOP;
            st.qd = [0.0; 6];
            st.runtime_state = runtime_state::STOPPED;
            let line = format!(
                "t = {:.3} s: protective stop: joint {} at {:.3} rad beyond ±2π",
                st.time_s,
                k + 1,
                st.q[k]
            );
            c.program = None;
            c.log.push(line);
        }
    }
}

fn accept_loop(
    s: &Arc<Shared>,
    listener: TcpListener,
    serve: impl Fn(&Arc<Shared>, TcpStream) + Send + Sync + Copy + 'static,
) {
    let mut workers: Vec<JoinHandle<()>> = Vec::new();
    while s.running.load(Ordering::SeqCst) {
        match listener.accept() {
            Ok((stream, _)) => {
                stream.set_nonblocking(false).ok();
                stream.set_nodelay(true).ok();
                stream
                    .set_read_timeout(Some(Duration::from_millis(50)))
                    .ok();
                let s = s.clone();
                workers.push(std::thread::spawn(move || serve(&s, stream)));
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(5))
            }
            Err(_) => std::thread::sleep(Duration::from_millis(5)),
        }
        workers.retain(|w| !w.is_finished());
    }
    for w in workers {
        w.join().ok();
    }
}

fn timed_out(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
    )
}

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
fn serve_rtde(s: &Arc<Shared>, stream: TcpStream) {
    let client = s.next_client.fetch_add(1, Ordering::SeqCst);
    let writer = Arc::new(Mutex::new(match stream.try_clone() {
        Ok(w) => w,
        Err(_) => return,
    }));
    let send = |m: &Message| -> bool {
        let mut w = writer.lock().unwrap_or_else(|p| p.into_inner());
        w.write_all(&encode(m)).is_ok()
    };
    let mut reader = Packages {
        stream,
        buf: Vec::new(),
    };
    let mut outputs: Vec<Arc<OutputRecipe>> = Vec::new();
    let mut inputs: InputRecipes = HashMap::new();
    let streaming = Arc::new(AtomicBool::new(false));
    let mut sender: Option<JoinHandle<()>> = None;
    while s.running.load(Ordering::SeqCst) {
        let m = match reader.next() {
            Ok(Some(Ok(m))) => m,
            Ok(Some(Err(e))) => {
                s.log(format!(
                    "RTDE client {client}: undecodable package ({e}): closing"
                ));
                break;
            }
            Ok(None) => continue,
            Err(_) => break,
        };
        let ok = match m {
            Message::RequestProtocolVersion { version } => send(&Message::ProtocolVersionReply {
                accepted: version == 1 || version == 2,
            }),
            Message::GetUrControlVersion => {
                let [major, minor, bugfix, build] = s.series.version();
                send(&Message::UrControlVersion {
                    major,
                    minor,
                    bugfix,
                    build,
                })
            }
            Message::SetupOutputs {
                frequency_hz,
                variables,
            } => send(&setup_outputs(
                s,
                client,
                &mut outputs,
                frequency_hz,
                &variables,
            )),
            Message::SetupInputs { variables } => {
                send(&setup_inputs(s, client, &mut inputs, &variables))
            }
            Message::Start => {
                let accepted = !outputs.is_empty() || !inputs.is_empty();
                if accepted && sender.is_none() {
                    streaming.store(true, Ordering::SeqCst);
                    let (s2, w2, o2, st2) = (
                        s.clone(),
                        writer.clone(),
                        outputs.clone(),
                        streaming.clone(),
                    );
                    sender = Some(std::thread::spawn(move || {
                        stream_outputs(&s2, &w2, &o2, &st2)
                    }));
                }
                send(&Message::StartReply { accepted })
            }
            Message::Pause => {
                streaming.store(false, Ordering::SeqCst);
                if let Some(h) = sender.take() {
                    h.join().ok();
                }
                send(&Message::PauseReply { accepted: true })
            }
            Message::Data { recipe_id, payload } => {
                if let Some((names, types)) = inputs.get(&recipe_id) {
                    match decode_values(types, &payload) {
                        Ok(values) => write_inputs(&mut s.lock(), names, &values),
                        Err(e) => s.log(format!("RTDE client {client}: bad input data: {e}")),
                    }
                } else {
                    s.log(format!(
                        "RTDE client {client}: data for unknown recipe {recipe_id}"
                    ));
                }
                true
            }
            Message::Text { message, .. } => {
                s.log(format!("RTDE client {client}: {message}"));
                true
            }
            other => {
                s.log(format!("RTDE client {client}: unexpected {other:?}"));
                true
            }
        };
        if !ok {
            break;
        }
    }
    streaming.store(false, Ordering::SeqCst);
    if let Some(h) = sender {
        h.join().ok();
    }
    s.lock().input_owner.retain(|_, o| *o != client);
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

/// The dashboard: one command per line, one reply line each.
fn serve_dashboard(s: &Arc<Shared>, stream: TcpStream) {
    let mut writer = match stream.try_clone() {
        Ok(w) => w,
        Err(_) => return,
    };
    if writer
        .write_all(b"Connected: Universal Robots Dashboard Server\n")
        .is_err()
    {
        return;
    }
    let mut reader = BufReader::new(stream);
    let mut line = String::new();
    while s.running.load(Ordering::SeqCst) {
        match reader.read_line(&mut line) {
            Ok(0) => return,
            Ok(_) if !line.ends_with('\n') => continue,
            Ok(_) => {}
            Err(e) if timed_out(&e) => continue,
            Err(_) => return,
        }
        let command = line.trim().to_string();
        line.clear();
        let (reply, quit) = dashboard_reply(s, &command);
        if writer.write_all(format!("{reply}\n").as_bytes()).is_err() || quit {
            return;
        }
    }
}

fn dashboard_reply(s: &Shared, command: &str) -> (String, bool) {
    let lower = command.to_ascii_lowercase();
    let mut c = s.lock();
    let program_name = super::urscript::PROGRAM_NAME;
    let reply = match lower.as_str() {
        "robotmode" => format!("Robotmode: {}", robot_mode::name(c.state.robot_mode)),
        "safetymode" => format!("Safetymode: {}", safety_mode::name(c.state.safety_mode)),
        "safetystatus" => format!("Safetystatus: {}", safety_mode::name(c.state.safety_mode)),
        "programstate" => match c.program {
            Some(_) => format!("PLAYING {program_name}"),
            None => "STOPPED <unnamed>".into(),
        },
        "running" => format!("Program running: {}", c.program.is_some()),
        "polyscopeversion" | "version" => s.series.polyscope(),
        "is in remote control" => "true".into(),
        "get robot model" => "UR5".into(),
        "get serial number" => "20185500001".into(),
        "isprogramsaved" => "true <unnamed>".into(),
        "get loaded program" => match c.loaded {
            Some(_) => format!("Loaded program: {program_name}"),
            None => "No program loaded".into(),
        },
        "stop" => {
            if c.program.take().is_some() {
                c.state.runtime_state = runtime_state::STOPPED;
                let line = format!("t = {:.3} s: dashboard stop", c.state.time_s);
                c.log.push(line);
                "Stopped".into()
            } else {
                "Failed to execute: stop".into()
            }
        }
        "pause" => "Failed to execute: pause".into(),
        "play" => match c.loaded {
            Some(params) if c.program.is_none() && c.state.safety_mode == safety_mode::NORMAL => {
                c.program = Some(Program {
                    params,
                    started: Instant::now(),
                });
                c.state.runtime_state = runtime_state::PLAYING;
                "Starting program".into()
            }
            _ => "Failed to execute: play".into(),
        },
        "power on" => {
            c.state.robot_mode = robot_mode::IDLE;
            "Powering on".into()
        }
        "power off" => {
            c.program = None;
            c.state.robot_mode = robot_mode::POWER_OFF;
            c.state.qd = [0.0; 6];
            "Powering off".into()
        }
        "brake release" => {
            c.state.robot_mode = robot_mode::RUNNING;
            "Brake releasing".into()
        }
        "unlock protective stop" => {
            if c.state.safety_mode == safety_mode::PROTECTIVE_STOP {
                c.state.safety_mode = safety_mode::NORMAL;
                "Protective stop releasing".into()
            } else {
                "Cannot unlock protective stop until 5s after occurrence. Always inspect cause of protective stop before unlocking".into()
            }
        }
        "close safety popup" => "closing safety popup".into(),
        "close popup" => "closing popup".into(),
        "quit" => return ("Disconnected".into(), true),
        _ if lower.starts_with("popup ") => "showing popup".into(),
        _ if lower.starts_with("addtolog ") => "Added log message".into(),
        _ => format!("could not understand: '{command}'"),
    };
    (reply, false)
}

/// A script port: captures programs (`def`/`sec` ... `end`) and bare statements.
fn serve_script(s: &Arc<Shared>, mut stream: TcpStream, port: u16) {
    let mut buf = Vec::new();
    let mut chunk = [0u8; 4096];
    while s.running.load(Ordering::SeqCst) {
        match stream.read(&mut chunk) {
            Ok(0) => break,
            Ok(n) => {
                buf.extend_from_slice(&chunk[..n]);
                take_scripts(s, &mut buf, port);
            }
            Err(e) if timed_out(&e) => continue,
            Err(_) => break,
        }
    }
    if !buf.is_empty() {
        buf.push(b'\n');
        take_scripts(s, &mut buf, port);
    }
}

/// Removes each complete program or statement at the front of `buf` and acts on it.
fn take_scripts(s: &Shared, buf: &mut Vec<u8>, port: u16) {
    loop {
        let text = String::from_utf8_lossy(buf).to_string();
        let Some(first_end) = text.find('\n') else {
            return;
        };
        let first = text[..first_end].trim();
        let consumed = if first.is_empty() {
            first_end + 1
        } else if first.starts_with("def ") || first.starts_with("sec ") {
            // A program ends at the first unindented `end` line.
            let mut at = first_end + 1;
            let mut end = None;
            for line in text[at..].split_inclusive('\n') {
                at += line.len();
                if line.ends_with('\n') && line.trim_end() == "end" {
                    end = Some(at);
                    break;
                }
            }
            let Some(end) = end else { return };
            run_program(s, &text[..end], port);
            end
        } else {
            statement(s, first, port);
            first_end + 1
        };
        buf.drain(..consumed);
    }
}

fn run_program(s: &Shared, text: &str, port: u16) {
    let parsed = SpeedjProgram::parse(text);
    let emulated = parsed.is_ok();
    let mut c = s.lock();
    let t = c.state.time_s;
    match parsed {
        Ok(params) => {
            c.program = Some(Program {
                params,
                started: Instant::now(),
            });
            c.loaded = Some(params);
            c.stop_deceleration = params.stop_deceleration;
            c.state.runtime_state = runtime_state::PLAYING;
            c.log.push(format!(
                "t = {t:.3} s: port {port}: clf speedj program started (registers from {}, a = {} rad/s², watchdog {} Hz)",
                params.register_base, params.acceleration, params.watchdog_hz
            ));
        }
        Err(e) => c.log.push(format!(
            "t = {t:.3} s: port {port}: script captured, not run ({e})"
        )),
    }
    c.scripts.push(CapturedScript {
        port,
        text: text.to_string(),
        emulated,
    });
}

fn statement(s: &Shared, line: &str, port: u16) {
    let mut c = s.lock();
    let t = c.state.time_s;
    let emulated = line.starts_with("stopj(");
    if emulated {
        c.program = None;
        c.state.runtime_state = runtime_state::STOPPED;
        if let Some(a) = line
            .trim_start_matches("stopj(")
            .trim_end_matches(')')
            .parse::<f64>()
            .ok()
            .filter(|a| *a > 0.0)
        {
            c.stop_deceleration = a;
        }
        c.log.push(format!("t = {t:.3} s: port {port}: {line}"));
    } else {
        c.log.push(format!(
            "t = {t:.3} s: port {port}: statement captured, not run: {line}"
        ));
    }
    c.scripts.push(CapturedScript {
        port,
        text: line.to_string(),
        emulated,
    });
}
