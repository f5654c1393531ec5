//! PFM bytes: decoded, and a grey one written back and read again unchanged.
//!
//! Seeds: the Tsukuba ground truth and small grey and colour PFMs of both byte orders.
#![no_main]

use libfuzzer_sys::fuzz_target;
use stereo::{DisparityMap, INVALID, is_valid};

fuzz_target!(|data: &[u8]| {
    let pfm = match stereopilot_io::decode_pfm(data) {
        Ok(p) => p,
        Err(e) => {
            assert!(!e.to_string().contains('\n'), "{e}");
            return;
        }
    };
    assert_eq!(pfm.data.len(), pfm.width * pfm.height * pfm.channels);
    if pfm.channels != 1 {
        return;
    }
    let values = pfm
        .data
        .iter()
        .map(|&d| if is_valid(d) { d } else { INVALID })
        .collect();
    let map = DisparityMap::from_vec(pfm.width, pfm.height, values).expect("sized by the decoder");
    let again = stereopilot_io::decode_pfm(&stereopilot_io::encode_pfm(&map)).expect("own output");
    let back: Vec<f32> = again
        .data
        .iter()
        .map(|&d| if is_valid(d) { d } else { INVALID })
        .collect();
    assert_eq!(back, map.as_slice());
});
