//! `stereopilot motor`: one motor command by hand, for wiring checks.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use motor::{Command, Keepalive, NibbleOrder, SerialConfig, open_sink};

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
    #[arg(long = "for", value_name = "SECONDS")]
    pub hold: Option<f64>,
}

pub fn run(a: Args) -> Result<()> {
    // Refuse bad speeds before the port is even opened: nothing reaches the wire.
    let cmd = Command::new(a.left, a.right)?;
    let hold = match a.hold {
        Some(s) if !(s.is_finite() && s >= 0.0) => {
            anyhow::bail!("--for {s}: must be a number of seconds, 0 or more")
        }
        Some(s) => Some(Duration::from_secs_f64(s)),
        None => None,
    };
    let mut sink = open_sink(&a.port, &SerialConfig::with_baud(a.baud), a.order)?;
    let Some(hold) = hold else {
        sink.send(cmd.encode(a.order))?;
        return Ok(());
    };
    let keepalive = Keepalive::start(sink)?;
    let stop = keepalive.stop_handle();
    let interrupted = Arc::new(AtomicBool::new(false));
    let flag = interrupted.clone();
    ctrlc::set_handler(move || {
        let _ = stop.stop();
        flag.store(true, Ordering::SeqCst);
    })
    .context("installing the Ctrl-C handler")?;
    keepalive.set_command(cmd, a.order)?;
    let start = Instant::now();
    while start.elapsed() < hold && !interrupted.load(Ordering::SeqCst) {
        std::thread::sleep(Duration::from_millis(10).min(hold.saturating_sub(start.elapsed())));
    }
    keepalive.shutdown()?;
    Ok(())
}
