//! A UR arm as a [`Robot`]: state over RTDE, joint velocities through clf's speedj program
//! (uploaded to the secondary interface, reading RTDE input registers under a watchdog), and
//! the dashboard for robot mode and stop.

use std::io::{BufRead, BufReader, Write};
use std::net::TcpStream;
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use nalgebra::Vector6;

use super::fake::{DASHBOARD_PORT, SCRIPT_PORTS};
use super::rtde::client::resolve;
use super::rtde::variables::{robot_mode, runtime_state, safety_mode};
use super::rtde::{ControllerVersion, RtdeClient, RtdeWriter, Value, RTDE_PORT};
use super::urscript::{mode, SpeedjProgram};
use super::{JointState, Robot};
use crate::robot::JointAngles;
use crate::{Error, Result};

/// A line-based dashboard session (TCP 29999).
pub struct DashboardClient {
    reader: BufReader<TcpStream>,
    writer: TcpStream,
    peer: String,
}

impl DashboardClient {
    /// Connects and reads the greeting.
    pub fn connect(host: &str, timeout: Duration) -> Result<Self> {
        let peer = format!("dashboard {host}:{DASHBOARD_PORT}");
        let addr = resolve(host, DASHBOARD_PORT, &peer)?;
        let stream = TcpStream::connect_timeout(&addr, timeout)
            .map_err(|e| Error::protocol(&peer, format!("cannot connect: {e}")))?;
        stream.set_read_timeout(Some(timeout)).ok();
        let writer = stream
            .try_clone()
            .map_err(|e| Error::protocol(&peer, e.to_string()))?;
        let mut client = DashboardClient {
            reader: BufReader::new(stream),
            writer,
            peer,
        };
        let hello = client.line()?;
        if !hello.starts_with("Connected: Universal Robots Dashboard Server") {
            return Err(Error::protocol(
                &client.peer,
                format!("unexpected greeting '{hello}'"),
            ));
        }
        Ok(client)
    }

    fn line(&mut self) -> Result<String> {
        let mut s = String::new();
        match self.reader.read_line(&mut s) {
            Ok(0) => Err(Error::protocol(&self.peer, "connection closed")),
            Ok(_) => Ok(s.trim_end().to_string()),
            Err(e) => Err(Error::protocol(&self.peer, format!("no reply: {e}"))),
        }
    }

    /// Sends one command and returns the reply line.
    pub fn command(&mut self, command: &str) -> Result<String> {
        self.writer
            .write_all(format!("{command}\n").as_bytes())
            .map_err(|e| Error::protocol(&self.peer, format!("send failed: {e}")))?;
        self.line()
    }

    /// `robotmode` → the mode word (`RUNNING`, `POWER_OFF`, ...).
    pub fn robot_mode(&mut self) -> Result<String> {
        let r = self.command("robotmode")?;
        r.strip_prefix("Robotmode: ")
            .map(String::from)
            .ok_or_else(|| Error::protocol(&self.peer, format!("robotmode reply '{r}'")))
    }

    /// `safetymode` → the mode word (`NORMAL`, `PROTECTIVE_STOP`, ...).
    pub fn safety_mode(&mut self) -> Result<String> {
        let r = self.command("safetymode")?;
        r.strip_prefix("Safetymode: ")
            .map(String::from)
            .ok_or_else(|| Error::protocol(&self.peer, format!("safetymode reply '{r}'")))
    }
}

/// Sends a URScript program to a script port (30002, the secondary interface, by default).
pub fn upload_script(host: &str, port: u16, script: &str, timeout: Duration) -> Result<()> {
    let peer = format!("URScript {host}:{port}");
    let addr = resolve(host, port, &peer)?;
    let mut s = TcpStream::connect_timeout(&addr, timeout)
        .map_err(|e| Error::protocol(&peer, format!("cannot connect: {e}")))?;
    s.write_all(script.as_bytes())
        .and_then(|_| s.flush())
        .map_err(|e| Error::protocol(&peer, format!("send failed: {e}")))?;
    s.shutdown(std::net::Shutdown::Write).ok();
    Ok(())
}

/// How to connect.
#[derive(Debug, Clone)]
pub struct UrOptions {
    pub host: String,
    /// Connect and stream state only: no program, no input registers, no motion.
    pub dry_run: bool,
    pub timeout: Duration,
    /// The speedj acceleration of the uploaded program (rad/s²); match clf's clamp.
    pub acceleration: f64,
    /// The program's RTDE watchdog rate (Hz).
    pub watchdog_hz: f64,
}

impl UrOptions {
    pub fn new(host: &str) -> Self {
        UrOptions {
            host: host.to_string(),
            dry_run: false,
            timeout: Duration::from_secs(2),
            acceleration: super::SafetyConfig::default().max_acceleration,
            watchdog_hz: super::SafetyConfig::default().watchdog_hz,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Latest {
    seq: u64,
    state: JointState,
    robot_mode: i32,
    safety_mode: i32,
    runtime_state: u32,
}

type Mailbox = Arc<(Mutex<Result<Latest, String>>, Condvar)>;

/// A UR arm over RTDE.
pub struct UrRobot {
    host: String,
    pub version: ControllerVersion,
    pub program: SpeedjProgram,
    writer: RtdeWriter,
    mailbox: Mailbox,
    reader: Option<JoinHandle<()>>,
    last_seq: u64,
    counter: i32,
    dry_run: bool,
    timeout: Duration,
    /// Kept open for the second line of stopping: `stop` when holding does not bring the
    /// arm to rest.
    dashboard: DashboardClient,
}

/// The output recipe clf reads.
const OUTPUTS: [&str; 6] = [
    "timestamp",
    "actual_q",
    "actual_qd",
    "robot_mode",
    "safety_mode",
    "runtime_state",
];

impl UrRobot {
    /// Checks the robot mode on the dashboard, sets up RTDE at the controller rate and
    /// (unless `dry_run`) starts clf's speedj program, holding still.
    pub fn connect(opts: &UrOptions) -> Result<Self> {
        let host = opts.host.as_str();
        let mut dash = DashboardClient::connect(host, opts.timeout)?;
        let mode = dash.robot_mode()?;
        if mode != "RUNNING" {
            return Err(Error::Robot(format!(
                "{host}: robot mode is {mode}: power it on and release the brakes first"
            )));
        }
        let safety = dash.safety_mode()?;
        if safety != "NORMAL" {
            return Err(Error::Robot(format!(
                "{host}: safety mode is {safety}: clear it on the teach pendant first"
            )));
        }
        let mut rtde = RtdeClient::connect(host, RTDE_PORT, opts.timeout)?;
        let rate = rtde.version.control_rate_hz();
        let mut program = SpeedjProgram::new(1.0 / rate);
        program.acceleration = opts.acceleration;
        // The watchdog's and clf's stops brake no slower than the commands accelerate: the
        // safety filter's braking room assumes it (servo::barrier).
        program.stop_deceleration = program.stop_deceleration.max(opts.acceleration);
        program.watchdog_hz = opts.watchdog_hz;
        rtde.setup_outputs(&OUTPUTS, rate)?;
        if !opts.dry_run {
            let mut inputs = vec![program.watchdog_register(), program.mode_register()];
            inputs.extend(program.velocity_registers());
            let names: Vec<&str> = inputs.iter().map(String::as_str).collect();
            rtde.setup_inputs(&names)?;
        }
        rtde.start()?;
        let version = rtde.version;
        let (mut reader, writer) = rtde.split()?;
        reader.set_timeout(Some(opts.timeout));
        let mailbox: Mailbox = Arc::new((
            Mutex::new(Err("no state received yet".into())),
            Condvar::new(),
        ));
        let mb = mailbox.clone();
        let handle = std::thread::spawn(move || {
            let mut seq = 0;
            loop {
                let result = reader.next_outputs().and_then(|v| parse_state(&v, seq + 1));
                let (m, cv) = &*mb;
                let failed = result.is_err();
                *m.lock().unwrap_or_else(|p| p.into_inner()) = result.map_err(|e| e.to_string());
                cv.notify_all();
                if failed {
                    return;
                }
                seq += 1;
            }
        });
        let mut robot = UrRobot {
            host: host.to_string(),
            version,
            program,
            writer,
            mailbox,
            reader: Some(handle),
            last_seq: 0,
            counter: 0,
            dry_run: opts.dry_run,
            timeout: opts.timeout,
            dashboard: dash,
        };
        if !opts.dry_run {
            robot.send(mode::HOLD, &Vector6::zeros())?;
            upload_script(host, SCRIPT_PORTS[1], &program.script(), opts.timeout)?;
            let deadline = Instant::now() + opts.timeout;
            loop {
                let l = robot.wait_latest()?;
                if l.runtime_state == runtime_state::PLAYING {
                    break;
                }
                if Instant::now() > deadline {
                    return Err(Error::Robot(format!(
                        "{host}: the controller did not start clf's program within {:?} (is it in remote control?)",
                        opts.timeout
                    )));
                }
                robot.send(mode::HOLD, &Vector6::zeros())?;
            }
        }
        Ok(robot)
    }

    /// Waits for a state newer than the last one read.
    fn wait_latest(&mut self) -> Result<Latest> {
        let (m, cv) = &*self.mailbox;
        let deadline = Instant::now() + self.timeout;
        let mut g = m.lock().unwrap_or_else(|p| p.into_inner());
        loop {
            match &*g {
                Ok(l) if l.seq > self.last_seq => {
                    self.last_seq = l.seq;
                    return Ok(*l);
                }
                Err(e) if self.reader.as_ref().is_some_and(|h| h.is_finished()) => {
                    return Err(Error::Robot(format!(
                        "{}: RTDE stream ended: {e}",
                        self.host
                    )))
                }
                _ => {}
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(Error::Robot(format!(
                    "{}: no RTDE state for {:?}",
                    self.host, self.timeout
                )));
            }
            g = cv
                .wait_timeout(g, left)
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
    }

    fn send(&mut self, mode: i32, theta_dot: &Vector6<f64>) -> Result<()> {
        self.counter = self.counter.wrapping_add(1);
        let mut values = vec![Value::Int32(self.counter), Value::Int32(mode)];
        values.extend(theta_dot.iter().map(|&v| Value::Double(v)));
        self.writer.send_inputs(&values)
    }
}

fn parse_state(values: &[Value], seq: u64) -> Result<Latest> {
    let bad = || Error::protocol("RTDE", "output recipe values have unexpected types");
    let (
        [Value::Double(t), Value::Vector6d(q), Value::Vector6d(qd), Value::Int32(rm), Value::Int32(sm), Value::Uint32(rs)],
    ) = (<[Value; 6]>::try_from(values.to_vec()).map_err(|_| bad())?,)
    else {
        return Err(bad());
    };
    Ok(Latest {
        seq,
        state: JointState {
            t,
            theta: JointAngles::from(q),
            theta_dot: Vector6::from(qd),
        },
        robot_mode: rm,
        safety_mode: sm,
        runtime_state: rs,
    })
}

impl Robot for UrRobot {
    fn describe(&self) -> String {
        let series = if self.version.major >= 5 {
            "e-Series"
        } else {
            "CB3"
        };
        format!(
            "ur://{} ({series} {}, {} Hz{})",
            self.host,
            self.version,
            self.version.control_rate_hz(),
            if self.dry_run { ", dry run" } else { "" }
        )
    }

    fn read_state(&mut self) -> Result<JointState> {
        let l = self.wait_latest()?;
        if l.safety_mode != safety_mode::NORMAL {
            return Err(Error::Robot(format!(
                "{}: safety mode {} at t = {:.3} s",
                self.host,
                safety_mode::name(l.safety_mode),
                l.state.t
            )));
        }
        if l.robot_mode != robot_mode::RUNNING {
            return Err(Error::Robot(format!(
                "{}: robot mode {}",
                self.host,
                robot_mode::name(l.robot_mode)
            )));
        }
        if !self.dry_run && l.runtime_state != runtime_state::PLAYING {
            return Err(Error::Robot(format!(
                "{}: the controller stopped clf's program at t = {:.3} s (watchdog, stop button or dashboard)",
                self.host, l.state.t
            )));
        }
        Ok(l.state)
    }

    fn command_velocity(&mut self, theta_dot: &Vector6<f64>) -> Result<()> {
        if self.dry_run {
            return Err(Error::Robot("dry run: motion commands are refused".into()));
        }
        if !theta_dot.iter().all(|v| v.is_finite()) {
            self.send(mode::HOLD, &Vector6::zeros())?;
            return Err(Error::Robot(format!("non-finite θ̇ {theta_dot:?}: holding")));
        }
        self.send(mode::SPEEDJ, theta_dot)
    }

    /// Holds (the program's `stopj`) and waits for rest; if the arm is still moving after the
    /// timeout, or the controller no longer answers over RTDE, stops the program from the
    /// dashboard (the controller then brings the arm to rest itself) and reports it.
    fn stop(&mut self) -> Result<()> {
        if self.dry_run {
            return Ok(());
        }
        let deadline = Instant::now() + self.timeout;
        let held = loop {
            if self.send(mode::HOLD, &Vector6::zeros()).is_err() {
                break Err("cannot write RTDE inputs".to_string());
            }
            match self.wait_latest() {
                // At rest (also after the controller stopped the program: it decelerates
                // the arm itself, and we keep waiting for that).
                Ok(l) if l.state.theta_dot.amax() < 1e-3 => break Ok(()),
                Ok(_) => {}
                Err(e) => break Err(e.to_string()),
            }
            if Instant::now() > deadline {
                break Err(format!("still moving {:?} after hold", self.timeout));
            }
        };
        match held {
            Ok(()) => Ok(()),
            Err(why) => {
                let reply = self.dashboard.command("stop");
                Err(Error::Robot(format!(
                    "{}: {why}; dashboard stop: {}",
                    self.host,
                    reply.unwrap_or_else(|e| e.to_string())
                )))
            }
        }
    }

    fn period_s(&self) -> f64 {
        1.0 / self.version.control_rate_hz()
    }
}

impl Drop for UrRobot {
    /// Ends clf's program (the arm decelerates with stopj) and closes the connections.
    fn drop(&mut self) {
        if !self.dry_run {
            self.send(mode::EXIT, &Vector6::zeros()).ok();
        }
        self.writer.shutdown();
        if let Some(h) = self.reader.take() {
            h.join().ok();
        }
    }
}
