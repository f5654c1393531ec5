//! Camera buffers to grey frames: YUYV, UYVY, GREY and MJPEG.
//!
//! Everything here is a pure function over a byte slice, so the V4L2 code is tested on
//! buffers built in the tests rather than on a camera. A buffer that is too short, a
//! JPEG that is cut off or does not decode, or a decoded size other than the negotiated
//! one is a [`ConvertError`], never a panic: a webcam on a flaky USB hub hands out all
//! of those.
//!
//! * **YUYV / UYVY** (4:2:2 packed): the grey image is the Y plane, taken directly; no
//!   colour maths.
//! * **GREY**: copied row by row (drivers may pad rows).
//! * **MJPEG**: decoded straight to luminance with `zune-jpeg` (chroma is never
//!   upsampled). Many UVC cameras omit the Huffman tables (the AVI1 convention); when a
//!   frame has no DHT segment before its scan, the standard tables of JPEG Annex K.3 are
//!   inserted first. A frame without an end-of-image marker after its scan is reported
//!   as truncated instead of being decoded into a half-grey picture.

use std::fmt;

use crate::frame::GrayFrame;

/// Largest frame side accepted from a JPEG header, to bound allocations on garbage.
pub const MAX_JPEG_SIDE: usize = 8192;

/// The pixel formats this crate can turn into grey frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PixelFormat {
    /// `YUYV` 4:2:2 packed: Y0 U Y1 V.
    Yuyv,
    /// `UYVY` 4:2:2 packed: U Y0 V Y1.
    Uyvy,
    /// `GREY` 8-bit luminance.
    Grey,
    /// `MJPG` motion JPEG (also accepted under the `JPEG` fourcc).
    Mjpeg,
}

impl PixelFormat {
    /// Every supported format, in the order negotiation prefers them by default.
    pub const ALL: [PixelFormat; 4] = [
        PixelFormat::Yuyv,
        PixelFormat::Grey,
        PixelFormat::Uyvy,
        PixelFormat::Mjpeg,
    ];

    /// The V4L2 four-character code.
    pub fn fourcc(self) -> FourCc {
        FourCc(*match self {
            PixelFormat::Yuyv => b"YUYV",
            PixelFormat::Uyvy => b"UYVY",
            PixelFormat::Grey => b"GREY",
            PixelFormat::Mjpeg => b"MJPG",
        })
    }

    /// The format for a four-character code, if this crate can decode it.
    pub fn from_fourcc(code: FourCc) -> Option<Self> {
        match &code.0 {
            b"YUYV" | b"YUY2" => Some(PixelFormat::Yuyv),
            b"UYVY" => Some(PixelFormat::Uyvy),
            b"GREY" | b"Y800" => Some(PixelFormat::Grey),
            b"MJPG" | b"JPEG" => Some(PixelFormat::Mjpeg),
            _ => None,
        }
    }

    /// Bytes per pixel for packed formats; `None` for compressed ones.
    pub fn bytes_per_pixel(self) -> Option<usize> {
        match self {
            PixelFormat::Yuyv | PixelFormat::Uyvy => Some(2),
            PixelFormat::Grey => Some(1),
            PixelFormat::Mjpeg => None,
        }
    }

    /// Parses `yuyv`, `uyvy`, `grey`/`gray`, `mjpeg`/`mjpg` (any case).
    pub fn parse(name: &str) -> Option<Self> {
        match name.to_ascii_lowercase().as_str() {
            "yuyv" | "yuy2" => Some(PixelFormat::Yuyv),
            "uyvy" => Some(PixelFormat::Uyvy),
            "grey" | "gray" | "y800" => Some(PixelFormat::Grey),
            "mjpeg" | "mjpg" | "jpeg" => Some(PixelFormat::Mjpeg),
            _ => None,
        }
    }
}

impl fmt::Display for PixelFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.fourcc().fmt(f)
    }
}

/// A V4L2 four-character pixel format code, whether or not this crate decodes it.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct FourCc(pub [u8; 4]);

impl FourCc {
    /// From the little-endian `u32` the kernel uses.
    pub fn from_u32(v: u32) -> Self {
        FourCc(v.to_le_bytes())
    }
}

impl fmt::Display for FourCc {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for &b in &self.0 {
            let c = if b.is_ascii_graphic() || b == b' ' {
                b as char
            } else {
                '?'
            };
            write!(f, "{c}")?;
        }
        Ok(())
    }
}

impl fmt::Debug for FourCc {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "FourCc({self})")
    }
}

/// Why a buffer could not be turned into a grey frame.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum ConvertError {
    /// The frame size is zero or absurd.
    #[error("invalid frame size {width}x{height}")]
    InvalidSize {
        /// Width asked for.
        width: usize,
        /// Height asked for.
        height: usize,
    },
    /// The row stride is smaller than one row of pixels.
    #[error("{format} row stride {stride} is less than {needed} bytes for {width} pixels")]
    StrideTooSmall {
        /// The format.
        format: PixelFormat,
        /// Stride given.
        stride: usize,
        /// Bytes one row needs.
        needed: usize,
        /// Width in pixels.
        width: usize,
    },
    /// The buffer ends before the last row.
    #[error("{format} buffer for {width}x{height} needs {needed} bytes, got {actual}")]
    ShortBuffer {
        /// The format.
        format: PixelFormat,
        /// Width.
        width: usize,
        /// Height.
        height: usize,
        /// Bytes needed.
        needed: usize,
        /// Bytes present.
        actual: usize,
    },
    /// The JPEG stream is malformed, cut off or undecodable.
    #[error("bad MJPEG frame: {0}")]
    Jpeg(String),
    /// The JPEG decoded fine but to another size than the negotiated one.
    #[error("MJPEG frame is {actual_width}x{actual_height}, expected {width}x{height}")]
    WrongJpegSize {
        /// Expected width.
        width: usize,
        /// Expected height.
        height: usize,
        /// Decoded width.
        actual_width: usize,
        /// Decoded height.
        actual_height: usize,
    },
}

/// Turns one captured buffer into a grey frame.
///
/// `stride` is the driver's `bytesperline`; `0` means tightly packed. It is ignored for
/// MJPEG, where the size comes from the JPEG header and must equal `width` x `height`.
pub fn to_gray(
    format: PixelFormat,
    buf: &[u8],
    width: usize,
    height: usize,
    stride: usize,
) -> Result<GrayFrame, ConvertError> {
    if width == 0 || height == 0 || width > MAX_JPEG_SIDE * 4 || height > MAX_JPEG_SIDE * 4 {
        return Err(ConvertError::InvalidSize { width, height });
    }
    match format {
        PixelFormat::Yuyv => packed_to_gray(format, buf, width, height, stride, 2, 0),
        PixelFormat::Uyvy => packed_to_gray(format, buf, width, height, stride, 2, 1),
        PixelFormat::Grey => packed_to_gray(format, buf, width, height, stride, 1, 0),
        PixelFormat::Mjpeg => mjpeg_to_gray(buf, width, height),
    }
}

/// YUYV to grey: the Y samples, one per pixel.
pub fn yuyv_to_gray(
    buf: &[u8],
    width: usize,
    height: usize,
    stride: usize,
) -> Result<GrayFrame, ConvertError> {
    to_gray(PixelFormat::Yuyv, buf, width, height, stride)
}

/// Picks every `step`th byte starting at `offset` of each row: the Y plane of packed 4:2:2
/// (step 2) or a padded grey image (step 1).
fn packed_to_gray(
    format: PixelFormat,
    buf: &[u8],
    width: usize,
    height: usize,
    stride: usize,
    step: usize,
    offset: usize,
) -> Result<GrayFrame, ConvertError> {
    let row_bytes = width * step;
    let stride = if stride == 0 { row_bytes } else { stride };
    if stride < row_bytes {
        return Err(ConvertError::StrideTooSmall {
            format,
            stride,
            needed: row_bytes,
            width,
        });
    }
    let needed = (height - 1) * stride + row_bytes;
    if buf.len() < needed {
        return Err(ConvertError::ShortBuffer {
            format,
            width,
            height,
            needed,
            actual: buf.len(),
        });
    }
    let mut data = Vec::with_capacity(width * height);
    for y in 0..height {
        let row = &buf[y * stride..y * stride + row_bytes];
        if step == 1 {
            data.extend_from_slice(row);
        } else {
            data.extend(row.chunks_exact(step).map(|px| px[offset]));
        }
    }
    GrayFrame::new(width, height, data).map_err(|_| ConvertError::InvalidSize { width, height })
}

/// Decodes one MJPEG frame to grey, inserting the standard Huffman tables if the frame
/// has none.
pub fn mjpeg_to_gray(buf: &[u8], width: usize, height: usize) -> Result<GrayFrame, ConvertError> {
    use zune_core::bytestream::ZCursor;
    use zune_core::colorspace::ColorSpace;
    use zune_core::options::DecoderOptions;

    let prepared = prepare_mjpeg(buf)?;
    let options = DecoderOptions::default()
        .jpeg_set_out_colorspace(ColorSpace::Luma)
        .set_max_width(MAX_JPEG_SIDE)
        .set_max_height(MAX_JPEG_SIDE);
    let mut decoder =
        zune_jpeg::JpegDecoder::new_with_options(ZCursor::new(&prepared[..]), options);
    decoder
        .decode_headers()
        .map_err(|e| ConvertError::Jpeg(e.to_string()))?;
    let (w, h) = decoder
        .dimensions()
        .ok_or_else(|| ConvertError::Jpeg("no frame header".into()))?;
    if (w, h) != (width, height) {
        return Err(ConvertError::WrongJpegSize {
            width,
            height,
            actual_width: w,
            actual_height: h,
        });
    }
    let pixels = decoder
        .decode()
        .map_err(|e| ConvertError::Jpeg(e.to_string()))?;
    if pixels.len() != w * h {
        return Err(ConvertError::Jpeg(format!(
            "decoder returned {} bytes for {w}x{h} grey",
            pixels.len()
        )));
    }
    GrayFrame::new(w, h, pixels).map_err(|e| ConvertError::Jpeg(e.to_string()))
}

const SOI: u8 = 0xD8;
const EOI: u8 = 0xD9;
const SOS: u8 = 0xDA;
const DHT: u8 = 0xC4;

/// Checks the marker structure up to the scan, inserts the default Huffman tables when
/// there are none, and refuses a frame without an end-of-image marker after the scan.
fn prepare_mjpeg(buf: &[u8]) -> Result<std::borrow::Cow<'_, [u8]>, ConvertError> {
    let bad = |m: &str| Err(ConvertError::Jpeg(m.to_string()));
    if buf.len() < 4 || buf[0] != 0xFF || buf[1] != SOI {
        return bad("does not start with a JPEG start-of-image marker");
    }
    let mut pos = 2;
    let mut seen_dht = false;
    let sos_at = loop {
        // Markers may be preceded by fill bytes 0xFF.
        while pos < buf.len() && buf[pos] == 0xFF && pos + 1 < buf.len() && buf[pos + 1] == 0xFF {
            pos += 1;
        }
        if pos + 4 > buf.len() {
            return bad("truncated before the start of scan");
        }
        if buf[pos] != 0xFF {
            return bad("garbage between JPEG header segments");
        }
        let marker = buf[pos + 1];
        match marker {
            SOS => break pos,
            EOI => return bad("end of image before any scan"),
            0xD0..=0xD7 | 0x01 => {
                pos += 2;
                continue;
            }
            DHT => seen_dht = true,
            _ => {}
        }
        let len = usize::from(u16::from_be_bytes([buf[pos + 2], buf[pos + 3]]));
        if len < 2 {
            return bad("header segment with a length below 2");
        }
        pos += 2 + len;
    };
    // The entropy-coded data stuffs every 0xFF with 0x00, so the first FF D9 after the
    // scan header is the end-of-image marker; drivers may pad after it.
    let has_eoi = buf[sos_at + 2..].windows(2).any(|w| w == [0xFF, EOI]);
    if !has_eoi {
        return bad("truncated: no end-of-image marker after the scan");
    }
    if seen_dht {
        return Ok(std::borrow::Cow::Borrowed(buf));
    }
    let mut out = Vec::with_capacity(buf.len() + DEFAULT_DHT.len());
    out.extend_from_slice(&buf[..sos_at]);
    out.extend_from_slice(&DEFAULT_DHT);
    out.extend_from_slice(&buf[sos_at..]);
    Ok(std::borrow::Cow::Owned(out))
}

/// One DHT segment holding the four tables of JPEG Annex K.3 (tables K.3 to K.6), the
/// ones MJPEG cameras assume when they leave them out.
const DEFAULT_DHT: [u8; 420] = default_dht();

const DC_LUMA_BITS: [u8; 16] = [0, 1, 5, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0];
const DC_CHROMA_BITS: [u8; 16] = [0, 3, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0];
const DC_VALUES: [u8; 12] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11];
const AC_LUMA_BITS: [u8; 16] = [0, 2, 1, 3, 3, 2, 4, 3, 5, 5, 4, 4, 0, 0, 1, 0x7d];
const AC_LUMA_VALUES: [u8; 162] = [
    0x01, 0x02, 0x03, 0x00, 0x04, 0x11, 0x05, 0x12, 0x21, 0x31, 0x41, 0x06, 0x13, 0x51, 0x61, 0x07,
    0x22, 0x71, 0x14, 0x32, 0x81, 0x91, 0xa1, 0x08, 0x23, 0x42, 0xb1, 0xc1, 0x15, 0x52, 0xd1, 0xf0,
    0x24, 0x33, 0x62, 0x72, 0x82, 0x09, 0x0a, 0x16, 0x17, 0x18, 0x19, 0x1a, 0x25, 0x26, 0x27, 0x28,
    0x29, 0x2a, 0x34, 0x35, 0x36, 0x37, 0x38, 0x39, 0x3a, 0x43, 0x44, 0x45, 0x46, 0x47, 0x48, 0x49,
    0x4a, 0x53, 0x54, 0x55, 0x56, 0x57, 0x58, 0x59, 0x5a, 0x63, 0x64, 0x65, 0x66, 0x67, 0x68, 0x69,
    0x6a, 0x73, 0x74, 0x75, 0x76, 0x77, 0x78, 0x79, 0x7a, 0x83, 0x84, 0x85, 0x86, 0x87, 0x88, 0x89,
    0x8a, 0x92, 0x93, 0x94, 0x95, 0x96, 0x97, 0x98, 0x99, 0x9a, 0xa2, 0xa3, 0xa4, 0xa5, 0xa6, 0xa7,
    0xa8, 0xa9, 0xaa, 0xb2, 0xb3, 0xb4, 0xb5, 0xb6, 0xb7, 0xb8, 0xb9, 0xba, 0xc2, 0xc3, 0xc4, 0xc5,
    0xc6, 0xc7, 0xc8, 0xc9, 0xca, 0xd2, 0xd3, 0xd4, 0xd5, 0xd6, 0xd7, 0xd8, 0xd9, 0xda, 0xe1, 0xe2,
    0xe3, 0xe4, 0xe5, 0xe6, 0xe7, 0xe8, 0xe9, 0xea, 0xf1, 0xf2, 0xf3, 0xf4, 0xf5, 0xf6, 0xf7, 0xf8,
    0xf9, 0xfa,
];
const AC_CHROMA_BITS: [u8; 16] = [0, 2, 1, 2, 4, 4, 3, 4, 7, 5, 4, 4, 0, 1, 2, 0x77];
const AC_CHROMA_VALUES: [u8; 162] = [
    0x00, 0x01, 0x02, 0x03, 0x11, 0x04, 0x05, 0x21, 0x31, 0x06, 0x12, 0x41, 0x51, 0x07, 0x61, 0x71,
    0x13, 0x22, 0x32, 0x81, 0x08, 0x14, 0x42, 0x91, 0xa1, 0xb1, 0xc1, 0x09, 0x23, 0x33, 0x52, 0xf0,
    0x15, 0x62, 0x72, 0xd1, 0x0a, 0x16, 0x24, 0x34, 0xe1, 0x25, 0xf1, 0x17, 0x18, 0x19, 0x1a, 0x26,
    0x27, 0x28, 0x29, 0x2a, 0x35, 0x36, 0x37, 0x38, 0x39, 0x3a, 0x43, 0x44, 0x45, 0x46, 0x47, 0x48,
    0x49, 0x4a, 0x53, 0x54, 0x55, 0x56, 0x57, 0x58, 0x59, 0x5a, 0x63, 0x64, 0x65, 0x66, 0x67, 0x68,
    0x69, 0x6a, 0x73, 0x74, 0x75, 0x76, 0x77, 0x78, 0x79, 0x7a, 0x82, 0x83, 0x84, 0x85, 0x86, 0x87,
    0x88, 0x89, 0x8a, 0x92, 0x93, 0x94, 0x95, 0x96, 0x97, 0x98, 0x99, 0x9a, 0xa2, 0xa3, 0xa4, 0xa5,
    0xa6, 0xa7, 0xa8, 0xa9, 0xaa, 0xb2, 0xb3, 0xb4, 0xb5, 0xb6, 0xb7, 0xb8, 0xb9, 0xba, 0xc2, 0xc3,
    0xc4, 0xc5, 0xc6, 0xc7, 0xc8, 0xc9, 0xca, 0xd2, 0xd3, 0xd4, 0xd5, 0xd6, 0xd7, 0xd8, 0xd9, 0xda,
    0xe2, 0xe3, 0xe4, 0xe5, 0xe6, 0xe7, 0xe8, 0xe9, 0xea, 0xf2, 0xf3, 0xf4, 0xf5, 0xf6, 0xf7, 0xf8,
    0xf9, 0xfa,
];

const fn default_dht() -> [u8; 420] {
    // FF C4, length (2 + 4 * (1 + 16) + 12 + 12 + 162 + 162 = 418), then for each table:
    // class/id byte, 16 code-length counts, the values.
    let mut out = [0u8; 420];
    out[0] = 0xFF;
    out[1] = DHT;
    out[2] = (418u16 >> 8) as u8;
    out[3] = (418u16 & 0xFF) as u8;
    let mut pos = 4;
    pos = put_table(&mut out, pos, 0x00, &DC_LUMA_BITS, &DC_VALUES);
    pos = put_table(&mut out, pos, 0x10, &AC_LUMA_BITS, &AC_LUMA_VALUES);
    pos = put_table(&mut out, pos, 0x01, &DC_CHROMA_BITS, &DC_VALUES);
    pos = put_table(&mut out, pos, 0x11, &AC_CHROMA_BITS, &AC_CHROMA_VALUES);
    assert!(pos == 420);
    out
}

const fn put_table(
    out: &mut [u8; 420],
    mut pos: usize,
    class_id: u8,
    bits: &[u8; 16],
    values: &[u8],
) -> usize {
    out[pos] = class_id;
    pos += 1;
    let mut i = 0;
    while i < 16 {
        out[pos] = bits[i];
        pos += 1;
        i += 1;
    }
    let mut i = 0;
    while i < values.len() {
        out[pos] = values[i];
        pos += 1;
        i += 1;
    }
    pos
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn huffman_table_counts_match_their_values() {
        let sum = |b: &[u8; 16]| b.iter().map(|&c| c as usize).sum::<usize>();
        assert_eq!(sum(&DC_LUMA_BITS), DC_VALUES.len());
        assert_eq!(sum(&DC_CHROMA_BITS), DC_VALUES.len());
        assert_eq!(sum(&AC_LUMA_BITS), AC_LUMA_VALUES.len());
        assert_eq!(sum(&AC_CHROMA_BITS), AC_CHROMA_VALUES.len());
    }

    #[test]
    fn fourcc_round_trips() {
        for f in PixelFormat::ALL {
            assert_eq!(PixelFormat::from_fourcc(f.fourcc()), Some(f));
            assert_eq!(PixelFormat::parse(&f.fourcc().to_string()), Some(f));
        }
        assert_eq!(PixelFormat::from_fourcc(FourCc(*b"H264")), None);
        assert_eq!(
            FourCc::from_u32(u32::from_le_bytes(*b"YUYV")).to_string(),
            "YUYV"
        );
        assert_eq!(FourCc([b'A', 0, 0xFF, b' ']).to_string(), "A?? ");
    }
}
