//! The motor byte and the wire it travels on.
//!
//! This crate is the last stage on the host side of the pipeline
//! (decision -> speeds -> **byte -> serial** -> firmware). It decides nothing: it turns two
//! speeds into one byte and gets that byte to the ATmega168 motor controller, reliably.
//!
//! # The protocol ([`protocol`], always available, `no_std`)
//!
//! One byte holds two signed 4-bit speeds in two's complement, `-8..=7`, one per motor
//! (`docs/protocol.md`, with `docs/protocol-vectors.csv` read by both this crate's tests and
//! the firmware's). The original text contradicts itself on which nibble is which motor, so
//! that is a [`NibbleOrder`] setting on both sides, default upper = left. A [`Speed`] can only
//! be built through a range check, so a [`Command`] always encodes and bad input is refused
//! before anything is written. Build with `default-features = false` for the protocol alone,
//! without `std`.
//!
//! # Sinks (feature `std`, on by default)
//!
//! * [`MotorSink`] is the one trait the run loop talks to: `send(byte)`.
//! * [`SerialSink`] writes to a serial port (the `serialport` crate without libudev), 9600
//!   8N1 by default; [`DryRunSink`] prints each byte instead; [`RecordingSink`] keeps them for
//!   tests. [`open_sink`] picks by the `--port` value (`dry-run` or a device path).
//! * [`Keepalive`] wraps a sink: the controller holds the last speed forever (ours stops after
//!   500 ms without a byte), so the host resends the current byte at least every 100 ms from
//!   a background thread, and sends stop (`0x00`) when dropped, when a send fails, and from a
//!   [`StopHandle`] (for a Ctrl-C handler).
//!
//! Errors are one [`Error`] enum carrying the port name and the OS error, so "cannot open
//! /dev/ttyUSB0 at 9600 baud: No such file or directory" reaches the user as such.

#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]
#![forbid(unsafe_code)]

pub mod protocol;

#[cfg(feature = "std")]
mod keepalive;
#[cfg(feature = "std")]
mod serial;
#[cfg(feature = "std")]
mod sink;

pub use protocol::{
    Command, DEFAULT_BAUD, FAILSAFE, KEEPALIVE_PERIOD, NibbleOrder, ParseOrderError, STOP_BYTE,
    Speed, SpeedError, Wheel, decode, encode,
};

#[cfg(feature = "std")]
pub use keepalive::{Keepalive, StopHandle};
#[cfg(feature = "std")]
pub use serial::{DataBits, Parity, SerialConfig, SerialSink, StopBits};
#[cfg(feature = "std")]
pub use sink::{DRY_RUN_PORT, DryRunSink, Error, MotorSink, RecordingSink, open_sink, send_speeds};
