//! Where motor bytes go: the [`MotorSink`] trait, its errors, and the sinks that need no
//! hardware (dry run, recording).

use std::io::{self, Write};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use crate::protocol::{Command, NibbleOrder, SpeedError};
use crate::serial::{SerialConfig, SerialSink};

/// The `--port` value that selects [`DryRunSink`] on standard output in [`open_sink`].
pub const DRY_RUN_PORT: &str = "dry-run";

/// Something that puts motor bytes on a wire (or pretends to).
///
/// One byte is one complete command; a sink never buffers a byte for later, so when `send`
/// returns `Ok` the byte has been handed to the transport.
pub trait MotorSink {
    /// Sends one byte.
    fn send(&mut self, byte: u8) -> Result<(), Error>;
}

impl<S: MotorSink + ?Sized> MotorSink for Box<S> {
    fn send(&mut self, byte: u8) -> Result<(), Error> {
        (**self).send(byte)
    }
}

impl<S: MotorSink + ?Sized> MotorSink for &mut S {
    fn send(&mut self, byte: u8) -> Result<(), Error> {
        (**self).send(byte)
    }
}

/// Everything that can go wrong between a speed and the wire.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A speed outside `-8..=7`; nothing was sent.
    #[error(transparent)]
    Speed(#[from] SpeedError),
    /// A baud rate of 0 (which on Linux means "hang up").
    #[error("baud rate must be positive, got {baud}")]
    Baud {
        /// The value given.
        baud: u32,
    },
    /// The serial port could not be opened or configured.
    #[error("cannot open serial port {port} at {baud} baud: {source}")]
    Open {
        /// The port's path or name.
        port: String,
        /// The baud rate asked for.
        baud: u32,
        /// What the OS said.
        #[source]
        source: serialport::Error,
    },
    /// A write to an open port failed: it was unplugged, or the other end went away.
    #[error("writing to serial port {port} failed (unplugged?): {source}")]
    Write {
        /// The port's path or name.
        port: String,
        /// What the OS said.
        #[source]
        source: io::Error,
    },
    /// Reading a setting back from an open port failed.
    #[error("serial port {port}: {source}")]
    Port {
        /// The port's path or name.
        port: String,
        /// What the OS said.
        #[source]
        source: serialport::Error,
    },
    /// The dry-run sink's writer failed.
    #[error("dry-run output failed: {0}")]
    Output(#[source] io::Error),
    /// A keepalive period of zero.
    #[error("keepalive period must be positive, got {period:?}")]
    Period {
        /// The value given.
        period: Duration,
    },
    /// The keepalive stopped resending after an error it has already reported.
    #[error("motor keepalive has stopped after an earlier error")]
    KeepaliveStopped,
    /// A stop handle halted the keepalive (Ctrl-C); it sends only stop from now on.
    #[error("motors halted (stop requested); refusing to send {byte:#04x}")]
    Halted {
        /// The byte refused.
        byte: u8,
    },
}

/// Checks both speeds, then sends their byte; refuses (and sends nothing) when a speed is
/// outside `-8..=7`. Returns the byte sent.
pub fn send_speeds<S: MotorSink + ?Sized>(
    sink: &mut S,
    left: i32,
    right: i32,
    order: NibbleOrder,
) -> Result<u8, Error> {
    let byte = Command::new(left, right)?.encode(order);
    sink.send(byte)?;
    Ok(byte)
}

/// Opens the sink a `--port` value names: [`DRY_RUN_PORT`] prints to standard output,
/// anything else is a serial port opened with `config`.
pub fn open_sink(
    port: &str,
    config: &SerialConfig,
    order: NibbleOrder,
) -> Result<Box<dyn MotorSink + Send>, Error> {
    config.validate()?;
    if port == DRY_RUN_PORT {
        Ok(Box::new(DryRunSink::new(io::stdout(), order)))
    } else {
        Ok(Box::new(SerialSink::open(port, config)?))
    }
}

/// Prints one line per byte instead of sending it: `0x7f left +7 right -1`.
///
/// The order only affects how the line explains the byte.
#[derive(Debug)]
pub struct DryRunSink<W> {
    out: W,
    order: NibbleOrder,
}

impl<W: Write> DryRunSink<W> {
    /// Prints to `out`, explaining bytes in `order`.
    pub fn new(out: W, order: NibbleOrder) -> Self {
        Self { out, order }
    }

    /// The writer back.
    pub fn into_inner(self) -> W {
        self.out
    }
}

impl<W: Write> MotorSink for DryRunSink<W> {
    fn send(&mut self, byte: u8) -> Result<(), Error> {
        let c = Command::decode(byte, self.order);
        writeln!(self.out, "{byte:#04x} {c}").map_err(Error::Output)?;
        self.out.flush().map_err(Error::Output)
    }
}

/// Keeps every byte in a shared list, for tests: clone it, hand one clone to the code under
/// test and read the bytes from the other.
#[derive(Debug, Clone, Default)]
pub struct RecordingSink {
    bytes: Arc<Mutex<Vec<u8>>>,
}

impl RecordingSink {
    /// An empty recording.
    pub fn new() -> Self {
        Self::default()
    }

    /// Every byte sent so far, oldest first.
    pub fn bytes(&self) -> Vec<u8> {
        self.lock().clone()
    }

    /// Number of bytes sent so far.
    pub fn len(&self) -> usize {
        self.lock().len()
    }

    /// Whether nothing was sent.
    pub fn is_empty(&self) -> bool {
        self.lock().is_empty()
    }

    /// Forgets what was sent.
    pub fn clear(&self) {
        self.lock().clear();
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<u8>> {
        self.bytes.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

impl MotorSink for RecordingSink {
    fn send(&mut self, byte: u8) -> Result<(), Error> {
        self.lock().push(byte);
        Ok(())
    }
}
