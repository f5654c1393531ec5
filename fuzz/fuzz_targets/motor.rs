//! The motor protocol: every input byte decoded and re-encoded in both nibble orders, and
//! the input read as lines of `docs/protocol-vectors.csv` (`byte,order,left,right`) whose
//! fields go through the public parsers and constructors.
//!
//! Seeds: `docs/protocol-vectors.csv`.
#![no_main]

use libfuzzer_sys::fuzz_target;
use motor::{Command, NibbleOrder, Speed};

const ORDERS: [NibbleOrder; 2] = [NibbleOrder::LeftRight, NibbleOrder::RightLeft];

fuzz_target!(|data: &[u8]| {
    for &byte in data {
        for order in ORDERS {
            let c = Command::decode(byte, order);
            assert_eq!(c.encode(order), byte);
            assert_eq!(motor::decode(byte, order), c);
        }
        let s = Speed::from_nibble(byte);
        assert_eq!(s.nibble(), byte & 0x0F);
        assert_eq!(Speed::new(s.get()), Ok(s));
    }
    let text = String::from_utf8_lossy(data);
    for line in text.lines() {
        let fields: Vec<&str> = line.split(',').collect();
        let [byte, order, left, right] = fields[..] else {
            continue;
        };
        let order = order.parse::<NibbleOrder>();
        if let Ok(o) = order {
            assert_eq!(o.as_str().parse::<NibbleOrder>(), Ok(o));
        }
        let (Ok(left), Ok(right)) = (left.trim().parse::<i32>(), right.trim().parse::<i32>())
        else {
            continue;
        };
        match Command::new(left, right) {
            Ok(c) => {
                assert!((-8..=7).contains(&left) && (-8..=7).contains(&right));
                for o in ORDERS {
                    assert_eq!(Command::decode(c.encode(o), o), c);
                }
                let byte = byte.strip_prefix("0x").map(|h| u8::from_str_radix(h, 16));
                if let (Some(Ok(b)), Ok(o)) = (byte, order) {
                    // A vector row holds exactly when its byte decodes to its speeds.
                    assert_eq!(Command::decode(b, o) == c, c.encode(o) == b);
                }
            }
            Err(e) => {
                assert!(!(-8..=7).contains(&left) || !(-8..=7).contains(&right));
                assert!(e.value == left || e.value == right);
            }
        }
    }
});
