//! Image files: PNG and PGM/PPM (P5/P6, 8 and 16 bit) in, PNG out.
//!
//! Decoding uses the `image` crate; colour is converted to grey with the ITU-R BT.601 luma
//! of the stereo crate, and 16-bit samples are reduced to 8 bits after the decoder has scaled
//! them to full range (so a PGM with maxval 1023 is read correctly).

use std::io::Cursor;
use std::path::Path;

use image::{DynamicImage, ImageFormat};
use stereo::GrayImage;

use crate::{IoError, write_atomic};

/// Decodes PNG or PNM bytes into a grey image; `name` is only used in error messages.
pub fn decode_gray(bytes: &[u8], name: &Path) -> Result<GrayImage, IoError> {
    let bad = |msg: String| IoError::Image {
        path: name.to_path_buf(),
        msg,
    };
    let format = image::guess_format(bytes)
        .map_err(|_| bad("not an image (expected PNG, PGM or PPM)".into()))?;
    if !matches!(format, ImageFormat::Png | ImageFormat::Pnm) {
        return Err(bad(format!(
            "unsupported image format {format:?} (expected PNG, PGM or PPM)"
        )));
    }
    let img = image::load_from_memory_with_format(bytes, format)
        .map_err(|e| bad(format!("cannot decode {format:?}: {e}")))?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    let gray = if img.color().has_color() {
        let rgb = img.to_rgb8();
        GrayImage::from_rgb(w, h, rgb.as_raw())
    } else {
        let luma = match img {
            DynamicImage::ImageLuma8(l) => l,
            other => other.to_luma8(),
        };
        GrayImage::from_vec(w, h, luma.into_raw())
    };
    gray.map_err(|e| bad(e.to_string()))
}

/// Reads a PNG, PGM or PPM file as grey.
pub fn read_gray(path: &Path) -> Result<GrayImage, IoError> {
    let bytes = std::fs::read(path).map_err(|e| IoError::io(path, e))?;
    decode_gray(&bytes, path)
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
