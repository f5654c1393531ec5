//! The real wire: a serial port (USB-serial adapter on the robot, a pty in tests).

use std::io::Write;
use std::time::Duration;

pub use serialport::{DataBits, Parity, StopBits};
use serialport::{FlowControl, SerialPort};

use crate::protocol::DEFAULT_BAUD;
use crate::sink::{Error, MotorSink};

/// How a serial port is opened. The firmware speaks 9600 8N1 unless rebuilt.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SerialConfig {
    /// Baud rate; positive. Default: [`DEFAULT_BAUD`] (9600), the firmware's `BAUD`.
    pub baud: u32,
    /// Data bits. Default: 8.
    pub data_bits: DataBits,
    /// Parity. Default: none.
    pub parity: Parity,
    /// Stop bits. Default: 1.
    pub stop_bits: StopBits,
    /// Longest a write may block before it fails. Default: 100 ms, one keepalive period.
    pub timeout: Duration,
}

impl Default for SerialConfig {
    fn default() -> Self {
        Self {
            baud: DEFAULT_BAUD,
            data_bits: DataBits::Eight,
            parity: Parity::None,
            stop_bits: StopBits::One,
            timeout: Duration::from_millis(100),
        }
    }
}

impl SerialConfig {
    /// The defaults at another baud rate.
    pub fn with_baud(baud: u32) -> Self {
        Self {
            baud,
            ..Self::default()
        }
    }

    /// Refuses settings no port can take (a baud rate of 0), before any port is opened: the
    /// one check for a real port and a dry run alike.
    pub fn validate(&self) -> Result<(), Error> {
        if self.baud == 0 {
            return Err(Error::Baud { baud: self.baud });
        }
        Ok(())
    }
}

/// A serial port that motor bytes are written to.
///
/// Writes go to the kernel's queue and are not drained (`tcdrain`) one by one: a hung adapter
/// must not block the keepalive thread, and with it the stop handle, forever.
pub struct SerialSink {
    name: String,
    port: Box<dyn SerialPort>,
}

impl std::fmt::Debug for SerialSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SerialSink")
            .field("name", &self.name)
            .finish_non_exhaustive()
    }
}

impl SerialSink {
    /// Opens `port` (e.g. `/dev/ttyUSB0`) with `config`, without flow control.
    pub fn open(port: &str, config: &SerialConfig) -> Result<Self, Error> {
        config.validate()?;
        let opened = serialport::new(port, config.baud)
            .data_bits(config.data_bits)
            .parity(config.parity)
            .stop_bits(config.stop_bits)
            .flow_control(FlowControl::None)
            .timeout(config.timeout)
            .open()
            .map_err(|source| Error::Open {
                port: port.to_owned(),
                baud: config.baud,
                source,
            })?;
        Ok(Self {
            name: port.to_owned(),
            port: opened,
        })
    }

    /// The port's path or name as given to [`open`](Self::open).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The baud rate the port is set to, read back from the driver.
    pub fn baud_rate(&self) -> Result<u32, Error> {
        self.port.baud_rate().map_err(|source| Error::Port {
            port: self.name.clone(),
            source,
        })
    }
}

impl MotorSink for SerialSink {
    fn send(&mut self, byte: u8) -> Result<(), Error> {
        self.port.write_all(&[byte]).map_err(|source| Error::Write {
            port: self.name.clone(),
            source,
        })
    }
}
