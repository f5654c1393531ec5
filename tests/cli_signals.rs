//! Every way out stops the wheels, end to end over a socat pty: SIGINT, SIGTERM, SIGHUP and
//! SIGQUIT to `run` and to `motor --for`, and a panic in the loop. The last byte on the wire
//! is stop (`0x00`), and after a signal it comes within 100 ms.
//!
//! One test per command, each trying the signals in turn, so that few processes compete for
//! the CPU while a deadline is measured.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{Pty, pty, sequence, text};

const SIGNALS: [&str; 4] = ["INT", "TERM", "HUP", "QUIT"];

/// Waits for a byte other than stop: the motors are driving.
fn wait_for_motion(pty: &Pty) -> Vec<(Instant, u8)> {
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut seen = Vec::new();
    while Instant::now() < deadline {
        if let Ok(b) = pty.bytes.recv_timeout(Duration::from_millis(100)) {
            seen.push(b);
            if b.1 != 0 {
                return seen;
            }
        }
    }
    panic!("no motion byte within 30 s: {seen:02x?}");
}

/// Starts `args` (with `{port}` replaced by the pty), waits for motion, sends `sig` and checks
/// the exit, the summary line and the bytes.
fn signal_stops(args: &[&str], sig: &str, summary: &str) {
    let Some(pty) = pty() else { return };
    let dir = tempfile::tempdir().unwrap();
    sequence(&dir.path().join("seq"), 40);
    let args: Vec<&str> = args
        .iter()
        .map(|a| {
            if *a == "{port}" {
                pty.write.as_str()
            } else {
                a
            }
        })
        .collect();
    let child = Command::new(env!("CARGO_BIN_EXE_stereopilot"))
        .args(&args)
        .current_dir(dir.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut bytes = wait_for_motion(&pty);
    std::thread::sleep(Duration::from_millis(300));
    let sent = Instant::now();
    let kill = Command::new("kill")
        .args(["-s", sig, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let o = child.wait_with_output().unwrap();
    // Whatever is still in the pty's queue.
    std::thread::sleep(Duration::from_millis(200));
    bytes.extend(pty.bytes.try_iter());
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "SIG{sig} {args:?}: {err}");
    assert!(
        err.contains(&format!("interrupted by SIG{sig}")) && err.contains(summary),
        "SIG{sig}: {err}"
    );
    let after: Vec<&(Instant, u8)> = bytes.iter().filter(|(t, _)| *t >= sent).collect();
    let first_stop = after
        .iter()
        .find(|(_, b)| *b == 0)
        .unwrap_or_else(|| panic!("SIG{sig}: no stop after the signal: {bytes:02x?}"));
    let delay = first_stop.0 - sent;
    assert!(
        delay <= Duration::from_millis(100),
        "SIG{sig}: stop came {delay:?} after the signal"
    );
    // From that stop on, nothing but stop.
    assert!(
        after
            .iter()
            .skip_while(|(_, b)| *b != 0)
            .all(|(_, b)| *b == 0),
        "SIG{sig}: motion after the stop: {after:02x?}"
    );
    assert_eq!(bytes.last().unwrap().1, 0, "SIG{sig}: the last byte");
}

#[test]
fn every_signal_stops_run_and_it_exits_0_with_its_summary() {
    for sig in SIGNALS {
        signal_stops(
            &[
                "run",
                "--replay",
                "seq",
                "--motor",
                "{port}",
                "--pace",
                "10",
                "--quiet",
                "--max-disp",
                "16",
                "--window",
                "5",
            ],
            sig,
            "pairs in",
        );
    }
}

#[test]
fn every_signal_stops_motor_for_and_it_exits_0() {
    for sig in SIGNALS {
        signal_stops(
            &[
                "motor", "--port", "{port}", "--left", "4", "--right", "4", "--for", "10",
            ],
            sig,
            "motors stopped",
        );
    }
}

#[test]
fn a_panic_in_the_loop_puts_stop_on_the_wire_and_exits_1_in_one_line() {
    let Some(pty) = pty() else { return };
    let dir = tempfile::tempdir().unwrap();
    sequence(&dir.path().join("seq"), 40);
    let o = Command::new(env!("CARGO_BIN_EXE_stereopilot"))
        .args([
            "run",
            "--replay",
            "seq",
            "--motor",
            &pty.write,
            "--pace",
            "10",
            "--quiet",
            "--max-disp",
            "16",
            "--window",
            "5",
        ])
        .env("STEREOPILOT_TEST_FAULT", "panic-after=8")
        .env_remove("RUST_BACKTRACE")
        .current_dir(dir.path())
        .output()
        .unwrap();
    std::thread::sleep(Duration::from_millis(200));
    let bytes: Vec<u8> = pty.bytes.try_iter().map(|(_, b)| b).collect();
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("error:")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].contains("internal error: panicked") && lines[0].contains("test fault"),
        "{err}"
    );
    assert!(
        bytes.iter().any(|&b| b != 0),
        "it drove before the panic: {bytes:02x?}"
    );
    assert_eq!(*bytes.last().unwrap(), 0, "{bytes:02x?}");
}
