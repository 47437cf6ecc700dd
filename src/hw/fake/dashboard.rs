//! The fake controller's dashboard server (port 29999) and script ports (30001–30003).

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::sync::atomic::Ordering;
use std::sync::Arc;

use super::*;

/// The dashboard: one command per line, one reply line each.
pub(super) fn serve_dashboard(s: &Arc<Shared>, stream: TcpStream) {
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
    let program_name = crate::hw::urscript::PROGRAM_NAME;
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
pub(super) fn serve_script(s: &Arc<Shared>, mut stream: TcpStream, port: u16) {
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
