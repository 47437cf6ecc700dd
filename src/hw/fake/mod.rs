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
//! - Faults on demand ([`FakeController::set_stall`]): the state stream stalls while the arm
//!   moves on; and a probe of the arm at every cycle ([`FakeController::watch`]).

use std::collections::HashMap;
use std::net::{IpAddr, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::rtde::client::RTDE_PORT;
use super::rtde::variables::{robot_mode, runtime_state, safety_mode, REGISTERS};
use super::urscript::{mode, SpeedjProgram};
use crate::{Error, Result};

mod dashboard;
mod faults;
mod rtde;

pub use faults::{Lowest, Probe, Stall};

use dashboard::{serve_dashboard, serve_script};
use rtde::serve_rtde;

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
    /// Injected stalls of the state stream, and how many have begun.
    stall: Option<Stall>,
    stalls: u64,
    in_stall: bool,
    watch: Option<faults::Watch>,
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
                stall: None,
                stalls: 0,
                in_stall: false,
                watch: None,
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

    /// From now on, stall the RTDE state stream as `stall` says (`None`: never).
    pub fn set_stall(&self, stall: Option<Stall>) {
        self.shared.lock().stall = stall;
    }

    /// How many stalls of the state stream have begun.
    pub fn stalls(&self) -> u64 {
        self.shared.lock().stalls
    }

    /// Evaluate `probe` at the joint angles after every controller cycle from now on, and
    /// keep its minimum ([`FakeController::lowest`]).
    pub fn watch(&self, probe: Probe) {
        self.shared.lock().watch = Some(faults::Watch {
            probe,
            lowest: None,
        });
    }

    /// The watched probe's minimum so far (`None` before a cycle was probed).
    pub fn lowest(&self) -> Option<Lowest> {
        self.shared.lock().watch.as_ref().and_then(|w| w.lowest)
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
    if let Some(w) = &mut c.watch {
        w.observe(&c.state.q, c.state.time_s);
    }
    injected_stall(c);
    let st = &mut c.state;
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

/// Whether the state stream is in an injected stall this cycle, logging each as it begins.
fn injected_stall(c: &mut Controller) {
    let t = c.state.time_s;
    let inside = c.stall.is_some_and(|s| s.covers(t));
    if inside && !c.in_stall {
        c.stalls += 1;
        let ms = c.stall.map_or(0.0, |s| s.duration_s * 1e3);
        c.log.push(format!(
            "t = {t:.3} s: state stream stalled for {ms:.0} ms (injected fault {})",
            c.stalls
        ));
    }
    c.in_stall = inside;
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
