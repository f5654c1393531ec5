//! YUYV / UYVY / GREY / MJPEG buffers -> grey frames, on buffers built here: synthetic
//! packed buffers with known Y values, and JPEGs encoded from a known pattern with the
//! `image` crate's encoder (which uses the standard Annex K Huffman tables, like webcams).

use camera::convert::{ConvertError, PixelFormat, mjpeg_to_gray, to_gray, yuyv_to_gray};
use image::codecs::jpeg::JpegEncoder;
use image::{ExtendedColorType, ImageEncoder};
use proptest::prelude::*;

fn pattern(x: usize, y: usize) -> u8 {
    // Smooth enough for JPEG at high quality to keep it within a few levels.
    (128.0 + 60.0 * ((x as f64) / 9.0).sin() + 50.0 * ((y as f64) / 7.0).cos()) as u8
}

/// A YUYV buffer with Y = pattern, U/V = junk that must be ignored, rows padded.
fn yuyv(width: usize, height: usize, stride: usize, uyvy: bool) -> Vec<u8> {
    let mut buf = vec![0xEEu8; stride * height];
    for y in 0..height {
        for x in 0..width {
            let (yi, ci) = if uyvy {
                (2 * x + 1, 2 * x)
            } else {
                (2 * x, 2 * x + 1)
            };
            buf[y * stride + yi] = pattern(x, y);
            buf[y * stride + ci] = (x * 7 + y * 3) as u8; // chroma
        }
    }
    buf
}

#[test]
fn yuyv_gives_the_y_plane_exactly() {
    for (w, h, stride) in [(320, 240, 640), (6, 3, 16), (7, 5, 14)] {
        let f = yuyv_to_gray(&yuyv(w, h, stride, false), w, h, stride).unwrap();
        assert_eq!((f.width(), f.height()), (w, h));
        for y in 0..h {
            for x in 0..w {
                assert_eq!(f.get(x, y), Some(pattern(x, y)), "({x}, {y}) in {w}x{h}");
            }
        }
    }
    // Stride 0 means packed.
    let packed = yuyv(8, 4, 16, false);
    assert_eq!(
        yuyv_to_gray(&packed, 8, 4, 0).unwrap(),
        yuyv_to_gray(&packed, 8, 4, 16).unwrap()
    );
}

#[test]
fn uyvy_and_grey_take_their_own_offsets() {
    let f = to_gray(PixelFormat::Uyvy, &yuyv(10, 4, 24, true), 10, 4, 24).unwrap();
    assert_eq!(f.get(9, 3), Some(pattern(9, 3)));
    let grey: Vec<u8> = (0..4 * 12)
        .map(|i| {
            if i % 12 < 10 {
                pattern(i % 12, i / 12)
            } else {
                1
            }
        })
        .collect();
    let f = to_gray(PixelFormat::Grey, &grey, 10, 4, 12).unwrap();
    assert_eq!(
        f.row(2).unwrap(),
        &(0..10).map(|x| pattern(x, 2)).collect::<Vec<_>>()[..]
    );
}

#[test]
fn short_buffers_and_bad_strides_are_errors() {
    let buf = yuyv(320, 240, 640, false);
    let err = yuyv_to_gray(&buf[..buf.len() - 1], 320, 240, 640).unwrap_err();
    assert_eq!(
        err,
        ConvertError::ShortBuffer {
            format: PixelFormat::Yuyv,
            width: 320,
            height: 240,
            needed: 153_600,
            actual: 153_599
        }
    );
    assert!(matches!(
        yuyv_to_gray(&buf, 320, 240, 100),
        Err(ConvertError::StrideTooSmall { .. })
    ));
    assert!(matches!(
        yuyv_to_gray(&buf, 0, 240, 640),
        Err(ConvertError::InvalidSize { .. })
    ));
    assert!(matches!(
        yuyv_to_gray(&[], 2, 2, 0),
        Err(ConvertError::ShortBuffer { .. })
    ));
    // The padding after the last row may be missing: only its pixels are needed.
    let padded = yuyv(320, 240, 700, false);
    let exact = 700 * 239 + 640;
    assert!(yuyv_to_gray(&padded[..exact], 320, 240, 700).is_ok());
    assert!(yuyv_to_gray(&padded[..exact - 1], 320, 240, 700).is_err());
}

fn encode_jpeg(w: usize, h: usize, rgb: bool, quality: u8) -> Vec<u8> {
    let mut out = Vec::new();
    let enc = JpegEncoder::new_with_quality(&mut out, quality);
    if rgb {
        // Grey pixels in RGB: the JPEG has YCbCr with neutral chroma, like a webcam's.
        let data: Vec<u8> = (0..w * h)
            .flat_map(|i| [pattern(i % w, i / w); 3])
            .collect();
        enc.write_image(&data, w as u32, h as u32, ExtendedColorType::Rgb8)
            .unwrap();
    } else {
        let data: Vec<u8> = (0..w * h).map(|i| pattern(i % w, i / w)).collect();
        enc.write_image(&data, w as u32, h as u32, ExtendedColorType::L8)
            .unwrap();
    }
    out
}

fn assert_close_to_pattern(f: &camera::GrayFrame, max_err: u8) {
    let mut worst = 0;
    for y in 0..f.height() {
        for x in 0..f.width() {
            worst = worst.max(f.get(x, y).unwrap().abs_diff(pattern(x, y)));
        }
    }
    assert!(worst <= max_err, "worst error {worst} > {max_err}");
}

#[test]
fn mjpeg_decodes_to_luminance() {
    for (w, h, rgb) in [(320, 240, true), (320, 240, false), (33, 17, true)] {
        let jpeg = encode_jpeg(w, h, rgb, 95);
        let f = mjpeg_to_gray(&jpeg, w, h).unwrap();
        assert_eq!((f.width(), f.height()), (w, h));
        assert_close_to_pattern(&f, 6);
    }
}

/// Removes every DHT segment, as MJPEG webcams send their frames.
fn strip_huffman_tables(jpeg: &[u8]) -> Vec<u8> {
    let mut out = jpeg[..2].to_vec();
    let mut pos = 2;
    loop {
        assert_eq!(jpeg[pos], 0xFF);
        let marker = jpeg[pos + 1];
        if marker == 0xDA {
            out.extend_from_slice(&jpeg[pos..]);
            return out;
        }
        let len = u16::from_be_bytes([jpeg[pos + 2], jpeg[pos + 3]]) as usize;
        if marker != 0xC4 {
            out.extend_from_slice(&jpeg[pos..pos + 2 + len]);
        }
        pos += 2 + len;
    }
}

#[test]
fn frames_without_huffman_tables_get_the_standard_ones() {
    let jpeg = encode_jpeg(320, 240, true, 90);
    let stripped = strip_huffman_tables(&jpeg);
    assert!(
        stripped.len() < jpeg.len(),
        "the fixture had Huffman tables to strip"
    );
    assert!(!stripped.windows(2).any(|w| w == [0xFF, 0xC4]));
    let full = mjpeg_to_gray(&jpeg, 320, 240).unwrap();
    let restored = mjpeg_to_gray(&stripped, 320, 240).unwrap();
    // The encoder used the Annex K tables, so inserting them must give the same pixels.
    assert_eq!(full, restored);
}

#[test]
fn truncated_and_wrong_size_mjpeg_are_errors() {
    let jpeg = encode_jpeg(64, 48, true, 90);
    for cut in [
        0,
        1,
        2,
        3,
        10,
        100,
        jpeg.len() / 2,
        jpeg.len() - 2,
        jpeg.len() - 1,
    ] {
        let err = mjpeg_to_gray(&jpeg[..cut], 64, 48).unwrap_err();
        assert!(matches!(err, ConvertError::Jpeg(_)), "cut at {cut}: {err}");
    }
    // Padding after the end-of-image marker, as some drivers leave, is fine.
    let mut padded = jpeg.clone();
    padded.extend_from_slice(&[0; 1000]);
    assert!(mjpeg_to_gray(&padded, 64, 48).is_ok());
    assert_eq!(
        mjpeg_to_gray(&jpeg, 320, 240).unwrap_err(),
        ConvertError::WrongJpegSize {
            width: 320,
            height: 240,
            actual_width: 64,
            actual_height: 48
        }
    );
    // A valid-looking header around junk entropy data.
    let mut corrupt = jpeg.clone();
    let sos = corrupt.windows(2).position(|w| w == [0xFF, 0xDA]).unwrap();
    for b in &mut corrupt[sos + 20..sos + 60] {
        *b = 0xFF;
    }
    let _ = mjpeg_to_gray(&corrupt, 64, 48); // must not panic; may decode to garbage
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    /// Garbage never panics, whatever the format.
    #[test]
    fn garbage_is_an_error_or_a_frame_never_a_panic(
        bytes in proptest::collection::vec(any::<u8>(), 0..2000),
        w in 1usize..64,
        h in 1usize..64,
        stride in 0usize..200,
    ) {
        for f in PixelFormat::ALL {
            if let Ok(frame) = to_gray(f, &bytes, w, h, stride) {
                prop_assert_eq!((frame.width(), frame.height()), (w, h));
            }
        }
    }

    /// Real JPEG bytes with random damage never panic either.
    #[test]
    fn damaged_jpegs_never_panic(seed in any::<u64>(), hits in 1usize..20) {
        let mut jpeg = encode_jpeg(48, 32, true, 80);
        let mut s = seed;
        for _ in 0..hits {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let i = (s >> 33) as usize % jpeg.len();
            jpeg[i] = (s >> 13) as u8;
        }
        let _ = mjpeg_to_gray(&jpeg, 48, 32);
    }

    /// Any cut before the end-of-image marker is reported, not decoded half-grey.
    #[test]
    fn every_truncation_is_an_error(cut_seed in any::<usize>()) {
        let jpeg = encode_jpeg(48, 32, true, 80);
        let cut = cut_seed % (jpeg.len() - 1);
        prop_assert!(mjpeg_to_gray(&jpeg[..cut], 48, 32).is_err());
    }
}
