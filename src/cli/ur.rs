//! `clf ur`: UR controller tools (a fake controller, a probe of its timing, a jog).

use anyhow::Result;
use clap::{Args, Subcommand};
use serde_json::json;

use clf::robot::check_joint_angles;

use super::print_json;

#[derive(Args)]
pub struct UrArgs {
    #[command(subcommand)]
    pub command: UrCommand,
}

#[derive(Subcommand)]
pub enum UrCommand {
    /// A fake UR controller: RTDE (30004), dashboard (29999) and script ports (30001-30003)
    /// on HOST, joints integrating the commanded velocities. Runs until interrupted.
    Fake {
        /// Address to bind (a loopback address of its own, e.g. 127.0.0.7).
        #[arg(long, default_value = "127.0.0.1")]
        host: std::net::IpAddr,
        /// `cb3` (125 Hz) or `e-series` (500 Hz).
        #[arg(long, default_value = "cb3")]
        series: clf::hw::fake::Series,
        /// Joint angles at power-up, 6 comma-separated radians (default: home).
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        start_theta: Option<Vec<f64>>,
    },
    /// Measure the controller: the timing of its RTDE state stream (period, jitter, missed
    /// cycles) and, with --move, the latency from a velocity command to the first state that
    /// shows it (joint 6 stepped back and forth at --speed). Prints JSON.
    Probe {
        #[arg(long)]
        host: String,
        /// How long to record the state stream (s).
        #[arg(long, default_value_t = 10.0)]
        seconds: f64,
        /// Also time command responses (moves joint 6 by ±speed × 0.3 s per trial).
        #[arg(long = "move")]
        move_wrist: bool,
        /// rad/s (at most 0.25).
        #[arg(long, default_value_t = 0.05)]
        speed: f64,
        #[arg(long, default_value_t = 10)]
        trials: usize,
    },
    /// Move one joint at a constant speed through clf's speedj program, then stop: checks the
    /// connection, the program and the direction of a joint. Speed at most 0.25 rad/s.
    Jog {
        /// The controller's address.
        #[arg(long)]
        host: String,
        /// Joint 1-6.
        #[arg(long)]
        joint: usize,
        /// rad/s (|speed| <= 0.25).
        #[arg(long, allow_hyphen_values = true)]
        speed: f64,
        /// How long (s).
        #[arg(long, default_value_t = 1.0)]
        seconds: f64,
    },
}

pub fn run(args: UrArgs) -> Result<()> {
    match args {
        UrArgs {
            command:
                UrCommand::Fake {
                    host,
                    series,
                    start_theta,
                },
        } => {
            let start = match start_theta {
                Some(t) => check_joint_angles(&t, "--start-theta")?,
                None => clf::robot::JointAngles::from(clf::HOME_THETA),
            };
            let fake = clf::hw::fake::FakeController::start(&clf::hw::fake::FakeConfig {
                host,
                series,
                start_theta: start.into(),
            })?;
            println!(
            "fake UR5 controller ({series:?}, {} Hz) on {host}: RTDE 30004, dashboard 29999, scripts 30001-30003; Ctrl-C to stop",
            series.rate_hz()
        );
            let mut shown = 0;
            loop {
                std::thread::sleep(std::time::Duration::from_millis(100));
                let log = fake.log();
                for line in &log[shown..] {
                    println!("{line}");
                }
                shown = log.len();
            }
        }
        UrArgs {
            command:
                UrCommand::Jog {
                    host,
                    joint,
                    speed,
                    seconds,
                },
        } => {
            use clf::hw::Robot;
            anyhow::ensure!((1..=6).contains(&joint), "--joint {joint}: give 1 to 6");
            anyhow::ensure!(
                speed.is_finite() && speed.abs() <= 0.25,
                "--speed {speed}: |speed| must be at most 0.25 rad/s"
            );
            anyhow::ensure!(
                seconds.is_finite() && seconds > 0.0 && seconds <= 60.0,
                "--seconds {seconds}: give (0, 60]"
            );
            let mut robot = clf::hw::ur::UrRobot::connect(&clf::hw::ur::UrOptions::new(&host))?;
            println!("connected: {}", robot.describe());
            let start = robot.read_state()?;
            let mut qd = nalgebra::Vector6::zeros();
            qd[joint - 1] = speed;
            let mut last = start;
            while last.t - start.t < seconds {
                robot.command_velocity(&qd)?;
                last = robot.read_state()?;
            }
            robot.stop()?;
            let end = robot.read_state()?;
            print_json(&json!({
                "joint": joint,
                "moved_rad": end.theta[joint - 1] - start.theta[joint - 1],
                "seconds": end.t - start.t,
            }));
        }
        UrArgs {
            command:
                UrCommand::Probe {
                    host,
                    seconds,
                    move_wrist,
                    speed,
                    trials,
                },
        } => {
            let report = clf::hw::probe::probe(
                &clf::hw::ur::UrOptions::new(&host),
                seconds,
                move_wrist,
                speed,
                trials,
            )?;
            println!("{}", serde_json::to_string_pretty(&report)?);
        }
    }
    Ok(())
}
