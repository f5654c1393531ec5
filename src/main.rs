//! `stereopilot`: the command line. It parses arguments and wires the library crates
//! together; algorithms live in `crates/`.
//!
//! Exit codes: 0 success, 2 bad input or usage (a one-line error), 1 internal error.

mod budget;
mod cmd_bench;
mod cmd_config;
mod cmd_decide;
mod cmd_demo;
mod cmd_disparity;
mod cmd_doctor;
mod cmd_eval;
mod cmd_motor;
mod cmd_run;
mod cmd_sim;
mod config;
mod device;
mod fox;
mod method;
mod output;
mod perception;
mod phone;
mod preview;
mod ros;
mod safety;

use std::io::Write;
use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

/// Stereo-vision obstacle avoidance for small, cheap robots.
#[derive(Debug, Parser)]
#[command(name = "stereopilot", version, about, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Match a rectified stereo pair and write its disparity map.
    Disparity(cmd_disparity::Args),
    /// Score a method on MiddEval3 scene folders against their ground truth.
    Eval(cmd_eval::Args),
    /// Time matching alone on one pair, repeated: median and minimum per frame.
    Bench(cmd_bench::Args),
    /// Decide where to steer from a stereo pair or a disparity map.
    Decide(cmd_decide::Args),
    /// Send one motor command (for wiring checks); dry-run prints the byte.
    Motor(cmd_motor::Args),
    /// Drive: two cameras (or a video, or a recording) in, motor bytes out.
    Run(Box<cmd_run::Args>),
    /// Drive a simulated robot through a rendered world with the same loop as run.
    Sim(Box<cmd_sim::Args>),
    /// List video devices with their formats and controls.
    Cameras {
        /// The devices to inspect, e.g. /dev/v4l/by-id/* (default: every /dev/video*).
        #[arg(value_name = "DEVICE")]
        devices: Vec<std::path::PathBuf>,
    },
    /// Check that this machine is ready to drive: cameras, serial port, calibration, CPU, disk.
    Doctor(cmd_doctor::Args),
    /// The config file of `run --config`: print a commented example, or check one.
    Config(cmd_config::Args),
    /// Run on the Tsukuba scene bundled in the binary and a short simulation; pictures to demo-out/.
    Demo(cmd_demo::Args),
}

pub use pilot::{Internal, one_line};

fn cameras(devices: &[std::path::PathBuf]) -> anyhow::Result<()> {
    #[cfg(target_os = "linux")]
    if devices.is_empty() {
        out!("{}", camera::v4l2::list_cameras())?;
    } else {
        out!("{}", camera::v4l2::list_devices(devices))?;
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = devices;
        outln!("camera listing needs Video4Linux (Linux); this build has no V4L2 capture")?;
    }
    Ok(())
}

/// The command line, with every value allowed to start with `-`: `--window -1` then reaches
/// the flag's own check, which names the flag, instead of "unexpected argument '-1'".
fn command() -> clap::Command {
    Cli::command().mut_subcommands(|sub| {
        sub.mut_args(|a| {
            let takes = a.get_action().takes_values();
            a.allow_negative_numbers(takes)
        })
    })
}

/// A clap error as one line: the message and its tips, without the usage (`--help` has it).
fn usage_error(e: &clap::Error) -> String {
    let text = e.render().to_string();
    let body = text.split("\nUsage:").next().unwrap_or(&text);
    let body = body.split("\nFor more information").next().unwrap_or(body);
    let parts: Vec<&str> = body
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect();
    let mut line = parts
        .first()
        .copied()
        .unwrap_or("error: bad arguments")
        .to_string();
    for p in &parts[1..] {
        line.push_str(if line.ends_with(':') { " " } else { "; " });
        line.push_str(p);
    }
    format!("{line} (see --help)")
}

fn main() -> ExitCode {
    safety::install_panic_hook();
    // `run --config FILE`: the file's values join the command line before clap parses it.
    let expanded = match config::expand(&command(), std::env::args_os().collect()) {
        Ok(e) => e,
        Err(e) => {
            let _ = writeln!(std::io::stderr(), "error: {e}");
            return ExitCode::from(2);
        }
    };
    let parsed = command()
        .try_get_matches_from(&expanded.argv)
        .and_then(|m| {
            let cli = Cli::from_arg_matches(&m)?;
            Ok((cli, m))
        });
    let (cli, matches) = match parsed {
        Ok(parsed) => parsed,
        Err(e) if !e.use_stderr() => {
            // --help and --version.
            let _ = e.print();
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            let line = usage_error(&e);
            let _ = writeln!(std::io::stderr(), "{line}{}", expanded.locate_usage(&line));
            return ExitCode::from(2);
        }
    };
    let result = match cli.command {
        Command::Disparity(a) => cmd_disparity::run(a),
        Command::Eval(a) => cmd_eval::run(a),
        Command::Bench(a) => cmd_bench::run(a),
        Command::Decide(a) => cmd_decide::run(a),
        Command::Motor(a) => cmd_motor::run(a),
        Command::Run(mut a) => {
            if let Some(("run", m)) = matches.subcommand() {
                a.settings = config::settings(m, &expanded);
            }
            cmd_run::run(*a)
        }
        Command::Config(a) => cmd_config::run(a, &command()),
        Command::Sim(a) => cmd_sim::run(*a),
        Command::Cameras { devices } => cameras(&devices),
        Command::Demo(a) => cmd_demo::run(a),
        Command::Doctor(a) => cmd_doctor::run(a, &command()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.chain().any(|c| c.is::<safety::StdoutClosed>()) => ExitCode::SUCCESS,
        Err(e) => {
            let line = one_line(&e);
            let _ = writeln!(std::io::stderr(), "error: {line}{}", expanded.locate(&line));
            if e.chain().any(|c| c.is::<Internal>()) {
                ExitCode::from(1)
            } else {
                ExitCode::from(2)
            }
        }
    }
}
