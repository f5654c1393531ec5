//! PNG, PGM and PPM bytes into a `GrayImage`, within a byte budget.
//!
//! Seeds: the Tsukuba images and masks, and small PGM/PPM files.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;

/// Small enough that a header declaring a huge image is refused, not decoded.
const BUDGET: u64 = 16 << 20;

fuzz_target!(|data: &[u8]| {
    match stereopilot_io::decode_gray_limited(data, Path::new("fuzz.png"), BUDGET) {
        Ok(img) => {
            assert!(img.width() as u64 * img.height() as u64 <= BUDGET);
            assert_eq!(img.as_bytes().len(), img.width() * img.height());
        }
        Err(e) => assert!(!e.to_string().contains('\n'), "{e}"),
    }
});
