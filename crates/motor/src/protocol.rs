//! The one-byte motor protocol (`docs/protocol.md`): two signed 4-bit speeds in one byte.
//!
//! Owns the encoding and nothing else: no I/O, no allocation, `no_std`. The firmware's
//! `protocol.c` is the other implementation; both are tested against
//! `docs/protocol-vectors.csv`.

use core::fmt;
use core::str::FromStr;
use core::time::Duration;

use thiserror::Error;

/// The byte that stops both motors: both speeds 0, in either nibble order.
pub const STOP_BYTE: u8 = 0x00;

/// The serial line's default baud rate (8 data bits, no parity, 1 stop bit).
pub const DEFAULT_BAUD: u32 = 9600;

/// How often the host must resend the current byte: at least ten times a second, because the
/// original controller holds the last speed forever and ours stops after
/// [`FAILSAFE`] without a byte.
pub const KEEPALIVE_PERIOD: Duration = Duration::from_millis(100);

/// The firmware's default failsafe: both motors stop after this long without a byte
/// (`FAILSAFE_MS` in `firmware/board.h`).
pub const FAILSAFE: Duration = Duration::from_millis(500);

/// A motor speed in `-8..=7`, the range of a signed 4-bit nibble. Positive drives forward.
///
/// The only way to get one is through a range check, so a `Speed` always encodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Speed(i8);

impl Speed {
    /// Full reverse.
    pub const MIN: Speed = Speed(-8);
    /// Full forward.
    pub const MAX: Speed = Speed(7);
    /// Stopped.
    pub const STOP: Speed = Speed(0);

    /// Checks `-8 <= value <= 7`.
    pub const fn new(value: i8) -> Result<Speed, SpeedError> {
        if value >= -8 && value <= 7 {
            Ok(Speed(value))
        } else {
            Err(SpeedError {
                value: value as i32,
                wheel: None,
            })
        }
    }

    /// The signed value.
    pub const fn get(self) -> i8 {
        self.0
    }

    /// The value as a two's complement nibble, `0..=15`.
    pub const fn nibble(self) -> u8 {
        (self.0 as u8) & 0x0F
    }

    /// The speed a nibble holds; only the low four bits of `nibble` are read.
    pub const fn from_nibble(nibble: u8) -> Speed {
        let n = (nibble & 0x0F) as i8;
        Speed(if n >= 8 { n - 16 } else { n })
    }
}

impl From<Speed> for i8 {
    fn from(s: Speed) -> i8 {
        s.0
    }
}

impl TryFrom<i8> for Speed {
    type Error = SpeedError;
    fn try_from(v: i8) -> Result<Self, SpeedError> {
        Speed::new(v)
    }
}

impl TryFrom<i32> for Speed {
    type Error = SpeedError;
    fn try_from(v: i32) -> Result<Self, SpeedError> {
        match i8::try_from(v) {
            Ok(small) => Speed::new(small),
            Err(_) => Err(SpeedError {
                value: v,
                wheel: None,
            }),
        }
    }
}

impl fmt::Display for Speed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:+}", self.0)
    }
}

/// Which wheel a value was meant for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Wheel {
    /// The left motor.
    Left,
    /// The right motor.
    Right,
}

/// A speed outside `-8..=7`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SpeedError {
    /// The value refused.
    pub value: i32,
    /// The wheel it was for, when known.
    pub wheel: Option<Wheel>,
}

impl fmt::Display for SpeedError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let wheel = match self.wheel {
            Some(Wheel::Left) => "left ",
            Some(Wheel::Right) => "right ",
            None => "",
        };
        write!(f, "{wheel}speed {} is outside -8..=7", self.value)
    }
}

impl core::error::Error for SpeedError {}

/// Which nibble carries which motor.
///
/// The original text says both: "the upper 4 bits ... the left motor" in one section and
/// "the upper 4 bits control the right motor" in another. It is a setting on both sides (here
/// and `NIBBLE_ORDER` in the firmware); the default is upper = left.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum NibbleOrder {
    /// Upper nibble left motor, lower nibble right motor (the default).
    #[default]
    LeftRight,
    /// Upper nibble right motor, lower nibble left motor.
    RightLeft,
}

impl NibbleOrder {
    /// `"left-right"` or `"right-left"`, as accepted by [`NibbleOrder::from_str`] and used in
    /// `docs/protocol-vectors.csv`.
    pub const fn as_str(self) -> &'static str {
        match self {
            NibbleOrder::LeftRight => "left-right",
            NibbleOrder::RightLeft => "right-left",
        }
    }
}

impl fmt::Display for NibbleOrder {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A nibble order other than `left-right` or `right-left`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
#[error("unknown nibble order: expected \"left-right\" or \"right-left\"")]
pub struct ParseOrderError;

impl FromStr for NibbleOrder {
    type Err = ParseOrderError;
    fn from_str(s: &str) -> Result<Self, ParseOrderError> {
        match s {
            "left-right" => Ok(NibbleOrder::LeftRight),
            "right-left" => Ok(NibbleOrder::RightLeft),
            _ => Err(ParseOrderError),
        }
    }
}

/// One speed per motor: what one byte says.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Command {
    /// Left motor.
    pub left: Speed,
    /// Right motor.
    pub right: Speed,
}

impl Command {
    /// Both motors stopped; encodes to [`STOP_BYTE`].
    pub const STOP: Command = Command {
        left: Speed::STOP,
        right: Speed::STOP,
    };

    /// Checks both speeds; the error names the wheel whose speed is out of range (the left
    /// one when both are).
    pub fn new(left: i32, right: i32) -> Result<Command, SpeedError> {
        let check = |v: i32, wheel| {
            Speed::try_from(v).map_err(|e| SpeedError {
                wheel: Some(wheel),
                ..e
            })
        };
        Ok(Command {
            left: check(left, Wheel::Left)?,
            right: check(right, Wheel::Right)?,
        })
    }

    /// The byte for this command.
    pub const fn encode(self, order: NibbleOrder) -> u8 {
        encode(self.left, self.right, order)
    }

    /// The command a byte holds.
    pub const fn decode(byte: u8, order: NibbleOrder) -> Command {
        decode(byte, order)
    }
}

impl fmt::Display for Command {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "left {} right {}", self.left, self.right)
    }
}

/// The byte that sets `left` and `right`.
pub const fn encode(left: Speed, right: Speed, order: NibbleOrder) -> u8 {
    let (hi, lo) = match order {
        NibbleOrder::LeftRight => (left, right),
        NibbleOrder::RightLeft => (right, left),
    };
    (hi.nibble() << 4) | lo.nibble()
}

/// The speeds `byte` sets. Every byte is a valid command.
pub const fn decode(byte: u8, order: NibbleOrder) -> Command {
    let hi = Speed::from_nibble(byte >> 4);
    let lo = Speed::from_nibble(byte);
    match order {
        NibbleOrder::LeftRight => Command {
            left: hi,
            right: lo,
        },
        NibbleOrder::RightLeft => Command {
            left: lo,
            right: hi,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speed_range_is_exactly_a_signed_nibble() {
        for v in i8::MIN..=i8::MAX {
            assert_eq!(Speed::new(v).is_ok(), (-8..=7).contains(&v), "{v}");
        }
        assert_eq!(
            Speed::try_from(300i32).unwrap_err(),
            SpeedError {
                value: 300,
                wheel: None
            }
        );
        assert_eq!(Speed::try_from(-8i32).unwrap(), Speed::MIN);
    }

    #[test]
    fn nibbles_are_twos_complement() {
        let expect = [0, 1, 2, 3, 4, 5, 6, 7, -8, -7, -6, -5, -4, -3, -2, -1];
        for (n, &v) in expect.iter().enumerate() {
            let s = Speed::from_nibble(n as u8);
            assert_eq!(s.get(), v);
            assert_eq!(s.nibble(), n as u8);
        }
    }

    #[test]
    fn order_decides_which_nibble_is_which_wheel() {
        let c = Command::new(7, -1).unwrap();
        assert_eq!(c.encode(NibbleOrder::LeftRight), 0x7F);
        assert_eq!(c.encode(NibbleOrder::RightLeft), 0xF7);
        assert_eq!(Command::decode(0x7F, NibbleOrder::LeftRight), c);
        assert_eq!(Command::decode(0xF7, NibbleOrder::RightLeft), c);
        assert_eq!(Command::STOP.encode(NibbleOrder::LeftRight), STOP_BYTE);
        assert_eq!(Command::STOP.encode(NibbleOrder::RightLeft), STOP_BYTE);
    }

    #[test]
    fn every_byte_round_trips_in_both_orders() {
        for order in [NibbleOrder::LeftRight, NibbleOrder::RightLeft] {
            for b in 0..=255u8 {
                assert_eq!(decode(b, order).encode(order), b);
            }
        }
    }

    #[test]
    fn command_errors_name_the_wheel() {
        let e = Command::new(9, 0).unwrap_err();
        assert_eq!(e.wheel, Some(Wheel::Left));
        assert_eq!(e.value, 9);
        let e = Command::new(0, -9).unwrap_err();
        assert_eq!(e.wheel, Some(Wheel::Right));
        assert_eq!(e.value, -9);
        assert_eq!(
            Command::new(i32::MAX, 0).unwrap_err().value,
            i32::MAX,
            "no truncation before the check"
        );
        assert_eq!(
            Command::new(12, 0).unwrap_err().to_string(),
            "left speed 12 is outside -8..=7"
        );
        assert_eq!(
            Speed::new(8).unwrap_err().to_string(),
            "speed 8 is outside -8..=7"
        );
    }

    #[test]
    fn order_names_round_trip() {
        for o in [NibbleOrder::LeftRight, NibbleOrder::RightLeft] {
            assert_eq!(o.as_str().parse::<NibbleOrder>(), Ok(o));
        }
        assert_eq!("upper-left".parse::<NibbleOrder>(), Err(ParseOrderError));
        assert_eq!(NibbleOrder::default(), NibbleOrder::LeftRight);
    }
}
