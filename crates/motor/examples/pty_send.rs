//! Drives the firmware end-to-end test (`firmware/test/e2e.sh`): opens a serial port through
//! [`SerialSink`], wraps it in a [`Keepalive`] and sets each `LEFT,RIGHT` command in turn,
//! holding each long enough for at least one resend; dropping the keepalive sends stop.
//!
//! ```text
//! cargo run -p motor --example pty_send -- PORT BAUD ORDER HOLD_MS LEFT,RIGHT...
//! ```

use std::process::ExitCode;
use std::time::Duration;

use motor::{Command, Keepalive, NibbleOrder, SerialConfig, SerialSink};

fn run(args: &[String]) -> Result<(), String> {
    let [port, baud, order, hold, pairs @ ..] = args else {
        return Err("usage: pty_send PORT BAUD ORDER HOLD_MS LEFT,RIGHT...".into());
    };
    let baud: u32 = baud.parse().map_err(|e| format!("baud {baud:?}: {e}"))?;
    let order: NibbleOrder = order.parse().map_err(|e| format!("{e}"))?;
    let hold = Duration::from_millis(hold.parse().map_err(|e| format!("hold {hold:?}: {e}"))?);
    // Refuse every bad pair before anything is written.
    let commands = pairs
        .iter()
        .map(|p| {
            let (l, r) = p
                .split_once(',')
                .ok_or_else(|| format!("{p:?} is not LEFT,RIGHT"))?;
            let l: i32 = l.parse().map_err(|e| format!("{p:?}: {e}"))?;
            let r: i32 = r.parse().map_err(|e| format!("{p:?}: {e}"))?;
            Command::new(l, r).map_err(|e| e.to_string())
        })
        .collect::<Result<Vec<_>, _>>()?;

    let sink = SerialSink::open(port, &SerialConfig::with_baud(baud)).map_err(|e| e.to_string())?;
    let keepalive = Keepalive::start(sink).map_err(|e| e.to_string())?;
    for c in commands {
        keepalive.set_command(c, order).map_err(|e| e.to_string())?;
        std::thread::sleep(hold);
    }
    keepalive.shutdown().map_err(|e| e.to_string())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("pty_send: {e}");
            ExitCode::FAILURE
        }
    }
}
