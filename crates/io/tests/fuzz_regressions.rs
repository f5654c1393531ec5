//! The inputs the fuzzers found (kept under `fuzz/regressions/`), replayed on stable: each
//! must be refused with a one-line error, not a panic, an abort or a huge allocation.

#[path = "../../../fuzz/regressions/kept.rs"]
mod kept;
use kept::{kept, refused};

#[test]
fn image_inputs_are_refused() {
    for (path, bytes) in kept("image") {
        refused(&path, stereopilot_io::decode_gray(&bytes, &path));
    }
}

#[test]
fn pfm_inputs_are_refused() {
    for (path, bytes) in kept("pfm") {
        refused(&path, stereopilot_io::decode_pfm(&bytes));
    }
}

#[test]
fn calib_txt_inputs_are_refused() {
    for (path, bytes) in kept("calib_txt") {
        let text = String::from_utf8(bytes).unwrap();
        refused(&path, stereopilot_io::Calib::parse(&text));
    }
}
