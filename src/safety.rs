//! Every way out stops the wheels.
//!
//! * **Signals.** SIGINT (Ctrl-C), SIGTERM and SIGHUP (a service manager, a closing shell) and
//!   SIGQUIT all do the same: the handler thread sends stop at once through the armed
//!   [`Stopper`]s and sets the loop's flag, the loop ends, the summary line is printed and the
//!   program exits 0. A second signal while that happens stops again and exits at once
//!   (`128 + signal`).
//! * **Panics.** The hook sends stop through every armed [`Stopper`] before anything else
//!   (so the keepalive cannot resend the last byte while the program dies), prints one line
//!   and exits 1.
//! * **A closed stdout** (`| head`): [`outln!`](crate::outln) fails with [`StdoutClosed`], which
//!   `main` turns into a quiet exit 0 after the motors are stopped.

use std::io::Write;
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use anyhow::{Context, Result};
use signal_hook::consts::{SIGHUP, SIGINT, SIGQUIT, SIGTERM};

use pilot::Stopper;

/// The motors a panic must stop.
static ARMED: Mutex<Vec<Stopper>> = Mutex::new(Vec::new());

/// How long the panic hook tries to get at a keepalive before giving up (the firmware's
/// failsafe then stops the motors within 0.5 s of the last byte).
const PANIC_STOP_WITHIN: Duration = Duration::from_millis(100);

/// Makes `stopper` one the panic hook stops.
pub fn arm(stopper: &Stopper) {
    ARMED
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .push(stopper.clone());
}

/// Installs the panic hook: stop every armed motor, one line on stderr, exit 1.
pub fn install_panic_hook() {
    std::panic::set_hook(Box::new(|info| {
        let stopped = match ARMED.try_lock() {
            Ok(armed) => armed.iter().all(|s| s.try_stop(PANIC_STOP_WITHIN)),
            Err(_) => false,
        };
        let msg = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown cause".into());
        let at = info
            .location()
            .map_or(String::new(), |l| format!(" at {}:{}", l.file(), l.line()));
        let motors = if stopped {
            ""
        } else {
            "; stop could not be sent, the firmware failsafe stops the motors within 0.5 s"
        };
        let mut err = std::io::stderr().lock();
        let _ = writeln!(
            err,
            "error: internal error: panicked{at}: {} (a bug, please report it){motors}",
            msg.replace('\n', " ")
        );
        if std::env::var_os("RUST_BACKTRACE").is_some_and(|v| v != "0") {
            let _ = writeln!(err, "{}", std::backtrace::Backtrace::force_capture());
        }
        std::process::exit(1);
    }));
}

/// Which signal ended the run, once one has.
#[derive(Clone)]
pub struct Caught(Arc<AtomicI32>);

impl Caught {
    /// The signal's name, e.g. `SIGTERM`.
    pub fn name(&self) -> Option<&'static str> {
        match self.0.load(Ordering::SeqCst) {
            0 => None,
            SIGINT => Some("SIGINT"),
            SIGTERM => Some("SIGTERM"),
            SIGHUP => Some("SIGHUP"),
            SIGQUIT => Some("SIGQUIT"),
            _ => Some("a signal"),
        }
    }
}

/// Handles SIGINT, SIGTERM, SIGHUP and SIGQUIT on a thread of their own: the first stops the
/// motors through `stopper` and sets `flag`; a second stops again and exits at once.
pub fn on_signals(stopper: Stopper, flag: Arc<AtomicBool>) -> Result<Caught> {
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP, SIGQUIT])
        .context("installing the signal handlers")?;
    let caught = Caught(Arc::new(AtomicI32::new(0)));
    let seen = caught.0.clone();
    std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            for sig in signals.forever() {
                stopper.stop();
                if seen.swap(sig, Ordering::SeqCst) != 0 {
                    let _ = writeln!(
                        std::io::stderr(),
                        "second signal: motors stopped, exiting at once"
                    );
                    std::process::exit(128 + sig);
                }
                flag.store(true, Ordering::SeqCst);
            }
        })
        .context("starting the signal thread")?;
    Ok(caught)
}

pub use pilot::StdoutClosed;

/// Writes to stdout; a closed pipe becomes [`StdoutClosed`]. Use [`outln!`](crate::outln).
pub fn write_out(args: std::fmt::Arguments<'_>) -> Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_fmt(args).and_then(|()| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Err(StdoutClosed.into()),
        r => Ok(r.context("writing to standard output")?),
    }
}

/// `println!` for results: `outln!("{x}")?` ends the program quietly on a closed stdout.
#[macro_export]
macro_rules! outln {
    () => { $crate::safety::write_out(format_args!("\n")) };
    ($($t:tt)*) => { $crate::safety::write_out(format_args!("{}\n", format_args!($($t)*))) };
}

/// `print!` for results, as [`outln!`](crate::outln).
#[macro_export]
macro_rules! out {
    ($($t:tt)*) => { $crate::safety::write_out(format_args!($($t)*)) };
}
