//! PFM (portable float map) files, the MiddEval3 disparity format.
//!
//! Header: `Pf` (grey) or `PF` (colour), then width and height, then a scale whose sign gives
//! the byte order (negative: little-endian), each separated by whitespace, then exactly one
//! whitespace byte and the samples, rows stored bottom to top, and nothing after them. In
//! MiddEval3 files `inf` marks an unknown disparity; [`read_pfm_disparity`] and
//! [`write_pfm`] convert between that and [`stereo::INVALID`].

use std::path::Path;

use stereo::{DisparityMap, INVALID, is_valid};

use crate::{IoError, write_atomic};

/// A decoded PFM, rows top to bottom, samples interleaved for colour.
#[derive(Debug, Clone, PartialEq)]
pub struct Pfm {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// 1 (`Pf`) or 3 (`PF`).
    pub channels: usize,
    /// `width * height * channels` samples, top row first.
    pub data: Vec<f32>,
}

fn bad(msg: impl Into<String>) -> IoError {
    IoError::Pfm {
        path: "<bytes>".into(),
        msg: msg.into(),
    }
}

/// Splits off the next whitespace-delimited header token.
fn token<'a>(bytes: &'a [u8], pos: &mut usize, what: &str) -> Result<&'a str, IoError> {
    while *pos < bytes.len() && bytes[*pos].is_ascii_whitespace() {
        *pos += 1;
    }
    let start = *pos;
    while *pos < bytes.len() && !bytes[*pos].is_ascii_whitespace() {
        *pos += 1;
    }
    if start == *pos {
        return Err(bad(format!("header ends before the {what}")));
    }
    std::str::from_utf8(&bytes[start..*pos]).map_err(|_| bad(format!("{what} is not text")))
}

/// Decodes PFM bytes (grey or colour, either byte order).
pub fn decode_pfm(bytes: &[u8]) -> Result<Pfm, IoError> {
    let mut pos = 0;
    let channels = match token(bytes, &mut pos, "magic")? {
        "Pf" => 1,
        "PF" => 3,
        m => {
            return Err(bad(format!(
                "magic is {:?}, expected \"Pf\" or \"PF\"",
                m.chars().take(8).collect::<String>()
            )));
        }
    };
    let dim = |pos: &mut usize, what: &str| -> Result<usize, IoError> {
        let t = token(bytes, pos, what)?;
        match t.parse::<usize>() {
            Ok(n) if n > 0 && n <= 1 << 16 => Ok(n),
            _ => Err(bad(format!("{what} {t:?} is not a size from 1 to 65536"))),
        }
    };
    let width = dim(&mut pos, "width")?;
    let height = dim(&mut pos, "height")?;
    let t = token(bytes, &mut pos, "scale")?;
    let scale: f32 = t
        .parse()
        .ok()
        .filter(|s: &f32| s.is_finite() && *s != 0.0)
        .ok_or_else(|| bad(format!("scale {t:?} is not a non-zero number")))?;
    // Exactly one whitespace byte separates the header from the samples.
    if pos >= bytes.len() || !bytes[pos].is_ascii_whitespace() {
        return Err(bad("no data after the header"));
    }
    pos += 1;
    let kind = if channels == 1 { "grey" } else { "colour" };
    // 65536 x 65536 x 3 samples overflow a 32-bit usize.
    let samples = width
        .checked_mul(height)
        .and_then(|n| n.checked_mul(channels))
        .filter(|n| n.checked_mul(4).is_some())
        .ok_or_else(|| bad(format!("a {width}x{height} {kind} PFM is too large")))?;
    let body = &bytes[pos..];
    if body.len() < samples * 4 {
        return Err(bad(format!(
            "data is {} bytes, a {width}x{height} {kind} PFM needs {}",
            body.len(),
            samples * 4
        )));
    }
    // Bytes after the samples mean the header does not describe the file (a wrong size, or
    // two files run together): refuse rather than guess.
    if body.len() > samples * 4 {
        return Err(bad(format!(
            "data is {} bytes, a {width}x{height} {kind} PFM has {} (nothing may follow the samples)",
            body.len(),
            samples * 4
        )));
    }
    let little = scale < 0.0;
    let mut data = vec![0f32; samples];
    let row_len = width * channels;
    for (file_row, chunk) in body.chunks_exact(row_len * 4).enumerate() {
        let y = height - 1 - file_row;
        for (i, b) in chunk.chunks_exact(4).enumerate() {
            let b = [b[0], b[1], b[2], b[3]];
            data[y * row_len + i] = if little {
                f32::from_le_bytes(b)
            } else {
                f32::from_be_bytes(b)
            };
        }
    }
    Ok(Pfm {
        width,
        height,
        channels,
        data,
    })
}

/// Reads a PFM file.
pub fn read_pfm(path: &Path) -> Result<Pfm, IoError> {
    let bytes = std::fs::read(path).map_err(|e| IoError::io(path, e))?;
    decode_pfm(&bytes).map_err(|e| e.at(path))
}

/// Reads a grey PFM as a disparity map: non-finite or negative values become [`INVALID`].
pub fn read_pfm_disparity(path: &Path) -> Result<DisparityMap, IoError> {
    let pfm = read_pfm(path)?;
    pfm_to_disparity(pfm).map_err(|e| e.at(path))
}

pub(crate) fn pfm_to_disparity(pfm: Pfm) -> Result<DisparityMap, IoError> {
    if pfm.channels != 1 {
        return Err(bad("colour PFM (PF); a disparity map must be grey (Pf)"));
    }
    let data = pfm
        .data
        .into_iter()
        .map(|d| if is_valid(d) { d } else { INVALID })
        .collect();
    Ok(DisparityMap::from_vec(pfm.width, pfm.height, data).expect("sized by the decoder"))
}

/// Encodes a disparity map as a little-endian grey PFM, [`INVALID`] as `inf`.
pub fn encode_pfm(map: &DisparityMap) -> Vec<u8> {
    let (w, h) = (map.width(), map.height());
    let mut out = format!("Pf\n{w} {h}\n-1\n").into_bytes();
    out.reserve(w * h * 4);
    for y in (0..h).rev() {
        for &d in map.row(y) {
            let v = if is_valid(d) { d } else { f32::INFINITY };
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

/// Writes a disparity map as a MiddEval3 PFM (atomically).
pub fn write_pfm(path: &Path, map: &DisparityMap) -> Result<(), IoError> {
    write_atomic(path, &encode_pfm(map))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn encode_raw(w: usize, h: usize, magic: &str, little: bool, top_down: &[f32]) -> Vec<u8> {
        let c = if magic == "PF" { 3 } else { 1 };
        let mut out = format!(
            "{magic}\n{w} {h}\n{}\n",
            if little { "-1.0" } else { "1.0" }
        )
        .into_bytes();
        for y in (0..h).rev() {
            for v in &top_down[y * w * c..(y + 1) * w * c] {
                out.extend_from_slice(&if little {
                    v.to_le_bytes()
                } else {
                    v.to_be_bytes()
                });
            }
        }
        out
    }

    #[test]
    fn reads_both_byte_orders_and_colour_bottom_to_top() {
        let vals = [1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0];
        for little in [true, false] {
            let p = decode_pfm(&encode_raw(3, 2, "Pf", little, &vals)).unwrap();
            assert_eq!((p.width, p.height, p.channels), (3, 2, 1));
            assert_eq!(p.data, vals);
            let rgb: Vec<f32> = (0..12).map(|i| i as f32).collect();
            let p = decode_pfm(&encode_raw(2, 2, "PF", little, &rgb)).unwrap();
            assert_eq!(p.channels, 3);
            assert_eq!(p.data, rgb);
        }
        // The first row in the file is the bottom row.
        let mut raw = b"Pf\n1 2\n-1\n".to_vec();
        raw.extend_from_slice(&7f32.to_le_bytes());
        raw.extend_from_slice(&9f32.to_le_bytes());
        assert_eq!(decode_pfm(&raw).unwrap().data, [9.0, 7.0]);
    }

    #[test]
    fn refuses_bad_headers_and_short_data() {
        let cases: [(&[u8], &str); 7] = [
            (b"P5\n1 1\n-1\n\0\0\0\0", "magic"),
            (b"Pf\n0 1\n-1\n", "width"),
            (b"Pf\nx 1\n-1\n", "width"),
            (b"Pf\n1 1\n0\n\0\0\0\0", "scale"),
            (b"Pf\n1 1", "header ends before the scale"),
            (b"Pf\n2 2\n-1\n\0\0\0\0", "needs 16"),
            (b"", "magic"),
        ];
        for (bytes, want) in cases {
            let e = decode_pfm(bytes).unwrap_err().to_string();
            assert!(e.contains(want), "{e:?} should mention {want:?}");
        }
        let mut long = encode_raw(2, 1, "Pf", true, &[1.0, 2.0]);
        long.push(b'\n');
        let e = decode_pfm(&long).unwrap_err().to_string();
        assert_eq!(
            e,
            "<bytes>: bad PFM: data is 9 bytes, a 2x1 grey PFM has 8 (nothing may follow the samples)"
        );
        long.truncate(long.len() - 1);
        long.extend_from_slice(&3f32.to_le_bytes());
        let e = decode_pfm(&long).unwrap_err().to_string();
        assert!(e.contains("data is 12 bytes"), "{e}");
        let colour = encode_raw(1, 1, "PF", true, &[1.0, 2.0, 3.0]);
        let e = pfm_to_disparity(decode_pfm(&colour).unwrap()).unwrap_err();
        assert!(e.to_string().contains("colour"));
    }

    #[test]
    fn invalid_is_inf_on_disk() {
        let map = DisparityMap::from_vec(2, 1, vec![INVALID, 3.5]).unwrap();
        let bytes = encode_pfm(&map);
        let p = decode_pfm(&bytes).unwrap();
        assert!(p.data[0].is_infinite());
        assert_eq!(pfm_to_disparity(p).unwrap(), map);
    }

    proptest! {
        #[test]
        fn disparity_round_trip(w in 1usize..20, h in 1usize..20, seed in any::<u64>()) {
            let data: Vec<f32> = (0..w * h)
                .map(|i| {
                    let v = (seed.wrapping_mul(i as u64 + 1) >> 40) as f32 / 1000.0;
                    if i % 7 == 3 { INVALID } else { v }
                })
                .collect();
            let map = DisparityMap::from_vec(w, h, data).unwrap();
            let back = pfm_to_disparity(decode_pfm(&encode_pfm(&map)).unwrap()).unwrap();
            prop_assert_eq!(back, map);
        }
    }
}
