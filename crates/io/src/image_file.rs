//! Image files: PNG and PGM/PPM (P5/P6, 8 and 16 bit) in, PNG out.
//!
//! Decoding uses the `image` crate; colour is converted to grey with the ITU-R BT.601 luma
//! of the stereo crate, and 16-bit samples are reduced to 8 bits after the decoder has scaled
//! them to full range (so a PGM with maxval 1023 is read correctly).
//!
//! A header is a claim, not a size: a 249 KB PNG of compressed zeros can declare
//! 16000x16000 pixels. Every decode therefore has a byte budget, checked against the
//! declared size before any pixel data is read, and handed to the decoder as its
//! allocation limit.

use std::fs::File;
use std::io::{BufRead, BufReader, Cursor, Seek};
use std::path::Path;

use image::{ColorType, DynamicImage, ImageDecoder, ImageFormat, ImageReader, Limits};
use stereo::GrayImage;

use crate::{IoError, write_atomic};

/// The byte budget of [`decode_gray`] and [`read_gray`]: 1 GiB, thousands of camera
/// frames, yet far below what a header can declare.
pub const DEFAULT_IMAGE_BUDGET: u64 = 1 << 30;

/// The longest side accepted, as for PFM files.
const MAX_SIDE: u32 = 1 << 16;

/// Decodes PNG or PNM bytes into a grey image within [`DEFAULT_IMAGE_BUDGET`]; `name` is
/// only used in error messages.
pub fn decode_gray(bytes: &[u8], name: &Path) -> Result<GrayImage, IoError> {
    decode_gray_limited(bytes, name, DEFAULT_IMAGE_BUDGET)
}

/// As [`decode_gray`], refusing an image whose decoding would hold more than `max_bytes`
/// at once (the decoder's buffer, any 8-bit copy for the conversion, and the grey result)
/// or whose sides exceed 65536. The refusal comes from the header alone, before any pixel
/// data is read, and names the declared size, the bytes it needs and the budget.
pub fn decode_gray_limited(
    bytes: &[u8],
    name: &Path,
    max_bytes: u64,
) -> Result<GrayImage, IoError> {
    decode(ImageReader::new(Cursor::new(bytes)), name, max_bytes)
}

/// Reads a PNG, PGM or PPM file as grey within [`DEFAULT_IMAGE_BUDGET`].
pub fn read_gray(path: &Path) -> Result<GrayImage, IoError> {
    read_gray_limited(path, DEFAULT_IMAGE_BUDGET)
}

/// As [`read_gray`] with a byte budget, as [`decode_gray_limited`]. The file is streamed,
/// not read into memory first.
pub fn read_gray_limited(path: &Path, max_bytes: u64) -> Result<GrayImage, IoError> {
    let file = File::open(path).map_err(|e| IoError::io(path, e))?;
    decode(ImageReader::new(BufReader::new(file)), path, max_bytes)
}

/// The most memory that decoding a `width x height` image with samples of `color` into
/// grey holds at once: the decoder's buffer, plus the 8-bit RGB copy or the luma image
/// when the samples need converting, plus the grey result when it is not the luma image.
fn decode_bytes(color: ColorType, width: u32, height: u32) -> u64 {
    let pixels = u64::from(width) * u64::from(height);
    let decoded = pixels.saturating_mul(color.bytes_per_pixel().into());
    let conversion = match color {
        ColorType::L8 => 0,
        c if !c.has_color() => pixels,
        ColorType::Rgb8 => pixels,
        _ => pixels.saturating_mul(4),
    };
    decoded.saturating_add(conversion)
}

fn decode<R: BufRead + Seek>(
    reader: ImageReader<R>,
    name: &Path,
    max_bytes: u64,
) -> Result<GrayImage, IoError> {
    let bad = |msg: String| IoError::Image {
        path: name.to_path_buf(),
        msg,
    };
    let mut reader = reader
        .with_guessed_format()
        .map_err(|e| IoError::io(name, e))?;
    let format = match reader.format() {
        Some(f @ (ImageFormat::Png | ImageFormat::Pnm)) => f,
        Some(f) => {
            return Err(bad(format!(
                "unsupported image format {f:?} (expected PNG, PGM or PPM)"
            )));
        }
        None => return Err(bad("not an image (expected PNG, PGM or PPM)".into())),
    };
    let cannot = |e: image::ImageError| bad(format!("cannot decode {format:?}: {e}"));
    // Reading the header already buffers chunks (a PNG's text and ICC profile), so the
    // budget binds from the start; the sides are checked here rather than by the decoder so
    // that the error can name them.
    let mut limits = Limits::default();
    limits.max_alloc = Some(max_bytes);
    reader.limits(limits.clone());
    let mut decoder = reader.into_decoder().map_err(cannot)?;
    let (w, h) = decoder.dimensions();
    if w > MAX_SIDE || h > MAX_SIDE {
        return Err(bad(format!(
            "declares {w}x{h} pixels; sides above {MAX_SIDE} are not supported"
        )));
    }
    let needed = decode_bytes(decoder.color_type(), w, h);
    if needed > max_bytes {
        return Err(bad(format!(
            "declares {w}x{h} pixels, which take {needed} bytes to decode, over the budget of {max_bytes} bytes"
        )));
    }
    limits.max_image_width = Some(MAX_SIDE);
    limits.max_image_height = Some(MAX_SIDE);
    limits.reserve(decoder.total_bytes()).map_err(cannot)?;
    decoder.set_limits(limits).map_err(cannot)?;
    let img = DynamicImage::from_decoder(decoder).map_err(cannot)?;
    let (w, h) = (w as usize, h as usize);
    let gray = if img.color().has_color() {
        GrayImage::from_rgb(w, h, img.into_rgb8().as_raw())
    } else {
        let luma = match img {
            DynamicImage::ImageLuma8(l) => l,
            other => other.to_luma8(),
        };
        GrayImage::from_vec(w, h, luma.into_raw())
    };
    gray.map_err(|e| bad(e.to_string()))
}

fn encode_png(
    w: usize,
    h: usize,
    data: &[u8],
    color: image::ExtendedColorType,
) -> Result<Vec<u8>, image::ImageError> {
    let mut out = Cursor::new(Vec::new());
    image::write_buffer_with_format(&mut out, data, w as u32, h as u32, color, ImageFormat::Png)?;
    Ok(out.into_inner())
}

/// Writes an 8-bit grey PNG.
pub fn write_png_gray(path: &Path, img: &GrayImage) -> Result<(), IoError> {
    let png = encode_png(
        img.width(),
        img.height(),
        img.as_bytes(),
        image::ExtendedColorType::L8,
    )
    .map_err(|e| IoError::io(path, std::io::Error::other(e)))?;
    write_atomic(path, &png)
}

/// Writes an 8-bit RGB PNG from packed RGB bytes.
pub fn write_png_rgb(path: &Path, img: &crate::RgbImage) -> Result<(), IoError> {
    let png = encode_png(
        img.width,
        img.height,
        &img.data,
        image::ExtendedColorType::Rgb8,
    )
    .map_err(|e| IoError::io(path, std::io::Error::other(e)))?;
    write_atomic(path, &png)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pnm(header: &str, body: &[u8]) -> Vec<u8> {
        let mut v = header.as_bytes().to_vec();
        v.extend_from_slice(body);
        v
    }

    #[test]
    fn reads_p5_8_and_16_bit() {
        let g = decode_gray(&pnm("P5\n3 1\n255\n", &[0, 128, 255]), Path::new("a")).unwrap();
        assert_eq!(g.as_bytes(), &[0, 128, 255]);
        let g16 = decode_gray(
            &pnm("P5\n2 1\n1023\n", &[0x03, 0xff, 0x00, 0x00]),
            Path::new("b"),
        )
        .unwrap();
        assert_eq!(g16.as_bytes(), &[255, 0]);
    }

    #[test]
    fn reads_p6_as_bt601_luma() {
        let g = decode_gray(
            &pnm("P6\n2 1\n255\n", &[255, 0, 0, 0, 0, 255]),
            Path::new("c"),
        )
        .unwrap();
        assert_eq!(g.as_bytes(), &[76, 29]);
        let g16 = decode_gray(
            &pnm("P6\n1 1\n65535\n", &[0, 0, 0xff, 0xff, 0, 0]),
            Path::new("d"),
        )
        .unwrap();
        assert_eq!(g16.as_bytes(), &[150]);
    }

    #[test]
    fn png_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.png");
        let img = GrayImage::from_vec(5, 3, (0..15).map(|i| i * 17).collect()).unwrap();
        write_png_gray(&p, &img).unwrap();
        assert_eq!(read_gray(&p).unwrap(), img);
    }

    /// A PNG declaring `w x h` grey pixels (`depth` bits, `color` as in IHDR) whose only
    /// IDAT holds one stored zero byte: a few dozen bytes whatever the size.
    fn png_declaring(w: u32, h: u32, depth: u8, color: u8) -> Vec<u8> {
        fn crc32(bytes: &[u8]) -> u32 {
            let mut crc = !0u32;
            for &b in bytes {
                crc ^= u32::from(b);
                for _ in 0..8 {
                    crc = (crc >> 1) ^ (0xEDB8_8320 & (crc & 1).wrapping_neg());
                }
            }
            !crc
        }
        let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
        let mut chunk = |kind: &[u8], data: &[u8]| {
            png.extend_from_slice(&(data.len() as u32).to_be_bytes());
            let body = [kind, data].concat();
            png.extend_from_slice(&body);
            png.extend_from_slice(&crc32(&body).to_be_bytes());
        };
        let ihdr = [
            &w.to_be_bytes()[..],
            &h.to_be_bytes(),
            &[depth, color, 0, 0, 0],
        ]
        .concat();
        chunk(b"IHDR", &ihdr);
        // zlib: header, one final stored block of one zero byte, Adler-32.
        chunk(
            b"IDAT",
            &[0x78, 0x01, 0x01, 0x01, 0x00, 0xfe, 0xff, 0x00, 0, 1, 0, 1],
        );
        chunk(b"IEND", &[]);
        png
    }

    #[test]
    fn refuses_a_declared_size_over_the_budget_from_the_header() {
        let png = png_declaring(16000, 16000, 8, 0);
        assert!(png.len() < 100);
        let e = decode_gray_limited(&png, Path::new("huge.png"), 64 << 20).unwrap_err();
        assert_eq!(
            e.to_string(),
            "huge.png: declares 16000x16000 pixels, which take 256000000 bytes to decode, over the budget of 67108864 bytes"
        );
        // 16-bit RGB: 6 bytes a pixel decoded, then the 8-bit RGB copy and the grey image.
        let png = png_declaring(16000, 16000, 16, 2);
        let e = decode_gray(&png, Path::new("rgb16.png")).unwrap_err();
        assert!(e.to_string().contains("take 2560000000 bytes"), "{e}");
        assert!(e.to_string().contains("budget of 1073741824 bytes"), "{e}");
        let e = decode_gray(&png_declaring(70000, 1, 8, 0), Path::new("w.png")).unwrap_err();
        assert!(e.to_string().contains("sides above 65536"), "{e}");
        // A size within the budget gets as far as the (missing) pixel data.
        let e = decode_gray_limited(&png_declaring(100, 100, 8, 0), Path::new("s.png"), 10_000)
            .unwrap_err();
        assert!(e.to_string().contains("cannot decode"), "{e}");
    }

    #[test]
    fn budget_counts_the_decoded_buffer_and_the_conversion() {
        let grey = pnm("P5\n3 2\n255\n", &[1, 2, 3, 4, 5, 6]);
        assert!(decode_gray_limited(&grey, Path::new("g"), 6).is_ok());
        let e = decode_gray_limited(&grey, Path::new("g"), 5).unwrap_err();
        assert!(e.to_string().contains("take 6 bytes"), "{e}");
        // 8-bit RGB: 3 bytes a pixel decoded plus the grey result.
        let rgb = pnm("P6\n2 1\n255\n", &[255, 0, 0, 0, 0, 255]);
        assert!(decode_gray_limited(&rgb, Path::new("c"), 8).is_ok());
        assert!(decode_gray_limited(&rgb, Path::new("c"), 7).is_err());
        // 16-bit grey: 2 bytes a pixel decoded plus the 8-bit result.
        let g16 = pnm("P5\n2 1\n1023\n", &[0x03, 0xff, 0x00, 0x00]);
        assert!(decode_gray_limited(&g16, Path::new("d"), 6).is_ok());
        assert!(decode_gray_limited(&g16, Path::new("d"), 5).is_err());
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("g.pgm");
        std::fs::write(&p, &grey).unwrap();
        assert_eq!(
            read_gray_limited(&p, 6).unwrap().as_bytes(),
            &[1, 2, 3, 4, 5, 6]
        );
        let e = read_gray_limited(&p, 5).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("{}: declares 3x2", p.display())),
            "{e}"
        );
    }

    #[test]
    fn refuses_garbage_truncated_and_unsupported() {
        let e = decode_gray(b"hello world", Path::new("g.png")).unwrap_err();
        assert!(e.to_string().contains("not an image"), "{e}");
        let e = decode_gray(&pnm("P5\n4 4\n255\n", &[1, 2, 3]), Path::new("t.pgm")).unwrap_err();
        assert!(e.to_string().starts_with("t.pgm: cannot decode"), "{e}");
        let e = decode_gray(b"GIF89a\x01\x00\x01\x00", Path::new("x.gif")).unwrap_err();
        assert!(e.to_string().contains("unsupported image format"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.png");
        let img = GrayImage::from_vec(8, 8, vec![9; 64]).unwrap();
        write_png_gray(&p, &img).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        let e = decode_gray(&bytes[..bytes.len() / 2], &p).unwrap_err();
        assert!(e.to_string().contains("cannot decode"), "{e}");
        let e = read_gray(&dir.path().join("missing.png")).unwrap_err();
        assert!(e.to_string().contains("missing.png"), "{e}");
    }
}
