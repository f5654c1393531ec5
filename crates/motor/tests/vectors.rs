//! The Rust side of the shared protocol vectors (`docs/protocol-vectors.csv`); the firmware's
//! `test/test_protocol.c` reads the same file.

use std::collections::HashSet;

use motor::{Command, NibbleOrder, Speed, decode, encode};

struct Row {
    line: usize,
    byte: u8,
    order: NibbleOrder,
    left: i8,
    right: i8,
}

fn rows() -> Vec<Row> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../docs/protocol-vectors.csv"
    );
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let mut out = Vec::new();
    let mut header = false;
    for (i, line) in text.lines().enumerate() {
        let line_no = i + 1;
        if line.starts_with('#') || line.trim().is_empty() {
            continue;
        }
        if !header {
            assert_eq!(line, "byte,order,left,right", "{path}:{line_no}: header");
            header = true;
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(f.len(), 4, "{path}:{line_no}: {line:?}");
        let hex = f[0]
            .strip_prefix("0x")
            .unwrap_or_else(|| panic!("{path}:{line_no}: {line:?}"));
        out.push(Row {
            line: line_no,
            byte: u8::from_str_radix(hex, 16).unwrap(),
            order: f[1]
                .parse()
                .unwrap_or_else(|e| panic!("{path}:{line_no}: {e}")),
            left: f[2].parse().unwrap(),
            right: f[3].parse().unwrap(),
        });
    }
    out
}

#[test]
fn file_covers_every_byte_in_both_orders() {
    let rows = rows();
    assert_eq!(rows.len(), 512);
    let seen: HashSet<(u8, NibbleOrder)> = rows.iter().map(|r| (r.byte, r.order)).collect();
    assert_eq!(seen.len(), 512, "a byte/order pair is repeated");
}

#[test]
fn decode_matches_every_vector() {
    for r in rows() {
        let c = decode(r.byte, r.order);
        assert_eq!(
            (c.left.get(), c.right.get()),
            (r.left, r.right),
            "line {}: {:#04x} {}",
            r.line,
            r.byte,
            r.order
        );
    }
}

#[test]
fn encode_matches_every_vector() {
    for r in rows() {
        let left = Speed::new(r.left).unwrap();
        let right = Speed::new(r.right).unwrap();
        assert_eq!(encode(left, right, r.order), r.byte, "line {}", r.line);
        assert_eq!(Command { left, right }.encode(r.order), r.byte);
    }
}
