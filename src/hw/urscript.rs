//! The one URScript program clf uploads: a loop on `speedj` that reads its joint-velocity
//! target from RTDE input registers, under an RTDE input watchdog; and the parser the fake
//! controller uses to recognise and emulate it.
//!
//! Register layout (from `base`, default 24, the upper range ur_rtde also uses so the lower
//! registers stay free for fieldbus/PLC use):
//! - `input_int_register_{base}`: watchdog counter, written with every command;
//! - `input_int_register_{base+1}`: mode, 0 = hold (`stopj`), 1 = `speedj`, 2 = exit;
//! - `input_double_register_{base}..{base+5}`: θ̇ target (rad/s), joints 1–6.

use crate::{Error, Result};

/// The program's name (its `def`).
pub const PROGRAM_NAME: &str = "clf_speedj";

/// Modes written to the mode register.
pub mod mode {
    pub const HOLD: i32 = 0;
    pub const SPEEDJ: i32 = 1;
    pub const EXIT: i32 = 2;
}

/// The program's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedjProgram {
    /// First register of the layout.
    pub register_base: usize,
    /// `speedj` joint acceleration (rad/s²) and its time argument (s): one controller cycle.
    pub acceleration: f64,
    pub cycle_s: f64,
    /// `stopj` deceleration (rad/s²) on hold, exit and after the loop.
    pub stop_deceleration: f64,
    /// The controller stops the program if the watchdog register is not written at least
    /// this often (Hz).
    pub watchdog_hz: f64,
}

impl SpeedjProgram {
    /// Defaults for a controller cycle: 1.4 rad/s² (URScript's own default for speedj),
    /// stopj at 4 rad/s², watchdog 10 Hz (a missing client stops the arm within 0.1 s);
    /// `clf servo` sets the acceleration and the watchdog from the servo config's `[safety]`.
    pub fn new(cycle_s: f64) -> Self {
        SpeedjProgram {
            register_base: 24,
            acceleration: 1.4,
            cycle_s,
            stop_deceleration: 4.0,
            watchdog_hz: 10.0,
        }
    }

    pub fn watchdog_register(&self) -> String {
        format!("input_int_register_{}", self.register_base)
    }

    pub fn mode_register(&self) -> String {
        format!("input_int_register_{}", self.register_base + 1)
    }

    pub fn velocity_registers(&self) -> Vec<String> {
        (0..6)
            .map(|k| format!("input_double_register_{}", self.register_base + k))
            .collect()
    }

    /// The URScript text.
    pub fn script(&self) -> String {
        let b = self.register_base;
        let qd: Vec<String> = (0..6)
            .map(|k| format!("read_input_float_register({})", b + k))
            .collect();
        format!(
            "def {name}():\n\
             \x20 # clf: joint velocities from RTDE input registers {b}..{b5}, watchdog on int register {b}\n\
             \x20 textmsg(\"clf: speedj loop started\")\n\
             \x20 rtde_set_watchdog(\"input_int_register_{b}\", {wd:?}, \"stop\")\n\
             \x20 while True:\n\
             \x20   mode = read_input_integer_register({m})\n\
             \x20   if mode == 1:\n\
             \x20     qd = [{qd}]\n\
             \x20     speedj(qd, {a:?}, {t:?})\n\
             \x20   elif mode == 2:\n\
             \x20     break\n\
             \x20   else:\n\
             \x20     stopj({s:?})\n\
             \x20     sync()\n\
             \x20   end\n\
             \x20 end\n\
             \x20 stopj({s:?})\n\
             \x20 textmsg(\"clf: speedj loop ended\")\n\
             end\n",
            name = PROGRAM_NAME,
            b5 = b + 5,
            wd = self.watchdog_hz,
            m = b + 1,
            qd = qd.join(", "),
            a = self.acceleration,
            t = self.cycle_s,
            s = self.stop_deceleration,
        )
    }

    /// Recognises a program written by [`SpeedjProgram::script`] (any register base and
    /// parameters) and reads its parameters back. Any other URScript is refused with the
    /// reason: the fake controller does not interpret URScript in general.
    pub fn parse(script: &str) -> Result<Self> {
        let bad = |m: &str| Error::protocol("URScript", m.to_string());
        if !script
            .trim_start()
            .starts_with(&format!("def {PROGRAM_NAME}():"))
        {
            return Err(bad("not clf's speedj program"));
        }
        let call = |name: &str| -> Result<Vec<String>> {
            // A statement: the call starts an indented line.
            let at = script
                .find(&format!(" {name}("))
                .ok_or_else(|| bad(&format!("no {name}(...) call")))?;
            let rest = &script[at + name.len() + 2..];
            let end = rest
                .find(')')
                .ok_or_else(|| bad(&format!("unclosed {name}(")))?;
            Ok(rest[..end]
                .split(',')
                .map(|s| s.trim().trim_matches('"').to_string())
                .collect())
        };
        let num = |s: &str, what: &str| -> Result<f64> {
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(&format!("{what}: '{s}' is not a number")))
        };
        let wd = call("rtde_set_watchdog")?;
        if wd.len() != 3 || wd[2] != "stop" {
            return Err(bad(
                "rtde_set_watchdog must name a register, a rate and \"stop\"",
            ));
        }
        let base: usize = wd[0]
            .strip_prefix("input_int_register_")
            .and_then(|n| n.parse().ok())
            .ok_or_else(|| bad("the watchdog must watch an input int register"))?;
        let speedj = call("speedj")?;
        if speedj.len() != 3 {
            return Err(bad("speedj needs (qd, a, t)"));
        }
        let stopj = call("stopj")?;
        let program = SpeedjProgram {
            register_base: base,
            acceleration: num(&speedj[1], "speedj acceleration")?,
            cycle_s: num(&speedj[2], "speedj time")?,
            stop_deceleration: num(&stopj[0], "stopj deceleration")?,
            watchdog_hz: num(&wd[1], "watchdog rate")?,
        };
        if program.script() != script {
            return Err(bad(
                "differs from clf's speedj program beyond its parameters",
            ));
        }
        Ok(program)
    }
}
