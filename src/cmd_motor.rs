//! `stereopilot motor`: one motor command by hand, for wiring checks.

use std::io::Write;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Result;
use motor::{Command, Keepalive, NibbleOrder, SerialConfig, open_sink};

use pilot::Stopper;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Serial port (e.g. /dev/ttyUSB0), or dry-run to print the byte instead.
    #[arg(long)]
    pub port: String,
    /// Left wheel speed, -8 to 7 (negative is reverse).
    #[arg(long, allow_negative_numbers = true)]
    pub left: i32,
    /// Right wheel speed, -8 to 7.
    #[arg(long, allow_negative_numbers = true)]
    pub right: i32,
    /// Baud rate (8N1).
    #[arg(long, default_value_t = 9600)]
    pub baud: u32,
    /// Which nibble drives which motor: left-right (upper = left) or right-left.
    #[arg(long, default_value = "left-right")]
    pub order: NibbleOrder,
    /// Hold the speeds this long (resending 10 times a second), then send stop. Without it
    /// one byte is sent (the firmware's failsafe stops the motors 0.5 s later).
    #[arg(long = "for", value_name = "SECONDS", value_parser = hold_seconds)]
    pub hold: Option<Duration>,
}

/// The longest `--for`: a day.
const MAX_HOLD_S: f64 = 86_400.0;

fn hold_seconds(s: &str) -> Result<Duration, String> {
    match s.parse::<f64>() {
        Ok(v) if (0.0..=MAX_HOLD_S).contains(&v) => Ok(Duration::from_secs_f64(v)),
        _ => Err(format!("expected seconds from 0 to {MAX_HOLD_S}")),
    }
}

pub fn run(a: Args) -> Result<()> {
    // Refuse bad speeds and settings before the port is even opened: nothing reaches the wire.
    let cmd = Command::new(a.left, a.right)?;
    let mut sink = open_sink(&a.port, &SerialConfig::with_baud(a.baud), a.order)?;
    let Some(hold) = a.hold else {
        sink.send(cmd.encode(a.order))?;
        return Ok(());
    };
    let keepalive = Keepalive::start(sink)?;
    let stopper = Stopper::default();
    stopper.set(Some(keepalive.stop_handle()));
    crate::safety::arm(&stopper);
    let interrupted = Arc::new(AtomicBool::new(false));
    let caught = crate::safety::on_signals(stopper.clone(), interrupted.clone())?;
    keepalive.set_command(cmd, a.order)?;
    let start = Instant::now();
    while start.elapsed() < hold && !interrupted.load(Ordering::SeqCst) {
        std::thread::sleep(Duration::from_millis(10).min(hold.saturating_sub(start.elapsed())));
    }
    stopper.set(None);
    keepalive.shutdown()?;
    if let Some(sig) = caught.name() {
        let _ = writeln!(
            std::io::stderr(),
            "interrupted by {sig} after {:.1} s of {:.1} s: motors stopped",
            start.elapsed().as_secs_f64(),
            hold.as_secs_f64()
        );
    }
    Ok(())
}
