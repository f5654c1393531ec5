//! Grey image views and owned grey images.
//!
//! Matching reads 8-bit grey pixels through [`ImageView`], a borrowed window onto any buffer
//! with a row stride, so camera buffers with padded rows are matched without copying. The view
//! is validated once, when built; after that row access cannot go out of bounds.

use thiserror::Error;

/// Why an image buffer was refused.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum ImageError {
    /// Width or height is zero.
    #[error("empty image: {width}x{height}")]
    Empty {
        /// Width given.
        width: usize,
        /// Height given.
        height: usize,
    },
    /// The stride is shorter than a row.
    #[error("stride {stride} is smaller than width {width}")]
    StrideTooSmall {
        /// Stride given.
        stride: usize,
        /// Width given.
        width: usize,
    },
    /// The buffer is too short for the geometry.
    #[error(
        "buffer of {len} bytes does not fit a {width}x{height} image with stride {stride} (needs {needed})"
    )]
    BufferTooShort {
        /// Buffer length.
        len: usize,
        /// Bytes the geometry needs.
        needed: usize,
        /// Width given.
        width: usize,
        /// Height given.
        height: usize,
        /// Stride given.
        stride: usize,
    },
}

/// A borrowed 8-bit grey image: `height` rows of `width` pixels, rows `stride` bytes apart.
#[derive(Debug, Clone, Copy)]
pub struct ImageView<'a> {
    data: &'a [u8],
    width: usize,
    height: usize,
    stride: usize,
}

impl<'a> ImageView<'a> {
    /// Builds a view, refusing empty geometry, a stride below the width, or a buffer shorter than
    /// `(height - 1) * stride + width` bytes.
    pub fn new(
        data: &'a [u8],
        width: usize,
        height: usize,
        stride: usize,
    ) -> Result<Self, ImageError> {
        if width == 0 || height == 0 {
            return Err(ImageError::Empty { width, height });
        }
        if stride < width {
            return Err(ImageError::StrideTooSmall { stride, width });
        }
        let needed = (height - 1)
            .checked_mul(stride)
            .and_then(|n| n.checked_add(width))
            .unwrap_or(usize::MAX);
        if data.len() < needed {
            return Err(ImageError::BufferTooShort {
                len: data.len(),
                needed,
                width,
                height,
                stride,
            });
        }
        Ok(Self {
            data,
            width,
            height,
            stride,
        })
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Distance between row starts, in bytes.
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// Row `y` (exactly `width` pixels). Panics if `y >= height`.
    #[inline]
    pub fn row(&self, y: usize) -> &'a [u8] {
        assert!(y < self.height, "row {y} out of {}", self.height);
        let start = y * self.stride;
        &self.data[start..start + self.width]
    }

    /// The same pixels as a plane for the cost kernels.
    pub(crate) fn plane(&self) -> Plane<'a, u8> {
        Plane::new(self.data, self.width, self.stride)
    }

    /// Pixel at `(x, y)`. Panics if out of bounds.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> u8 {
        self.row(y)[x]
    }
}

/// ITU-R BT.601 luma of an sRGB pixel, rounded: `0.299 R + 0.587 G + 0.114 B`.
#[inline]
pub fn luma601(r: u8, g: u8, b: u8) -> u8 {
    // 16-bit fixed point; the weights sum to exactly 65536 so white stays 255.
    ((19595 * r as u32 + 38470 * g as u32 + 7471 * b as u32 + 32768) >> 16) as u8
}

/// An owned, tightly packed 8-bit grey image.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GrayImage {
    width: usize,
    height: usize,
    data: Vec<u8>,
}

impl GrayImage {
    /// Wraps a packed buffer of exactly `width * height` bytes.
    pub fn from_vec(width: usize, height: usize, data: Vec<u8>) -> Result<Self, ImageError> {
        if width == 0 || height == 0 {
            return Err(ImageError::Empty { width, height });
        }
        let needed = width.saturating_mul(height);
        if data.len() != needed {
            return Err(ImageError::BufferTooShort {
                len: data.len(),
                needed,
                width,
                height,
                stride: width,
            });
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// Converts packed RGB (3 bytes a pixel) to grey with [`luma601`].
    pub fn from_rgb(width: usize, height: usize, rgb: &[u8]) -> Result<Self, ImageError> {
        let pixels = width.saturating_mul(height);
        if width == 0 || height == 0 {
            return Err(ImageError::Empty { width, height });
        }
        if rgb.len() != pixels.saturating_mul(3) {
            return Err(ImageError::BufferTooShort {
                len: rgb.len(),
                needed: pixels.saturating_mul(3),
                width,
                height,
                stride: width * 3,
            });
        }
        let data = rgb
            .chunks_exact(3)
            .map(|p| luma601(p[0], p[1], p[2]))
            .collect();
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// A view of the whole image.
    pub fn view(&self) -> ImageView<'_> {
        ImageView {
            data: &self.data,
            width: self.width,
            height: self.height,
            stride: self.width,
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The packed pixels, row-major.
    pub fn as_bytes(&self) -> &[u8] {
        &self.data
    }

    /// Mutable packed pixels, row-major.
    pub fn as_bytes_mut(&mut self) -> &mut [u8] {
        &mut self.data
    }

    /// Consumes the image, returning its packed pixels.
    pub fn into_vec(self) -> Vec<u8> {
        self.data
    }
}

/// A borrowed plane of any pixel type: the input of the window-cost kernels.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Plane<'a, T> {
    data: &'a [T],
    width: usize,
    stride: usize,
}

impl<'a, T> Plane<'a, T> {
    /// A plane over a buffer whose rows are `stride` apart (validated by the caller).
    pub(crate) fn new(data: &'a [T], width: usize, stride: usize) -> Self {
        Self {
            data,
            width,
            stride,
        }
    }

    #[inline]
    pub(crate) fn row(&self, y: usize) -> &'a [T] {
        &self.data[y * self.stride..y * self.stride + self.width]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn view_refuses_short_buffer_with_numbers() {
        let data = vec![0u8; 10];
        let err = ImageView::new(&data, 4, 3, 4).unwrap_err();
        assert_eq!(
            err,
            ImageError::BufferTooShort {
                len: 10,
                needed: 12,
                width: 4,
                height: 3,
                stride: 4
            }
        );
        assert!(err.to_string().contains("10 bytes"));
    }

    #[test]
    fn view_accepts_padded_stride_without_last_padding() {
        // The last row needs no padding: (h-1)*stride + w bytes are enough.
        let data = vec![7u8; 2 * 6 + 4];
        let v = ImageView::new(&data, 4, 3, 6).unwrap();
        assert_eq!(v.row(2).len(), 4);
    }

    #[test]
    fn view_refuses_empty_and_small_stride() {
        assert!(matches!(
            ImageView::new(&[], 0, 0, 0),
            Err(ImageError::Empty { .. })
        ));
        assert!(matches!(
            ImageView::new(&[0; 16], 4, 4, 3),
            Err(ImageError::StrideTooSmall { .. })
        ));
    }

    #[test]
    fn luma_matches_bt601_weights() {
        assert_eq!(luma601(255, 255, 255), 255);
        assert_eq!(luma601(0, 0, 0), 0);
        assert_eq!(luma601(255, 0, 0), 76); // 0.299 * 255 = 76.2
        assert_eq!(luma601(0, 255, 0), 150); // 0.587 * 255 = 149.7
        assert_eq!(luma601(0, 0, 255), 29); // 0.114 * 255 = 29.1
    }

    #[test]
    fn from_rgb_checks_length() {
        assert!(GrayImage::from_rgb(2, 2, &[0; 11]).is_err());
        let g = GrayImage::from_rgb(2, 1, &[255, 0, 0, 0, 0, 255]).unwrap();
        assert_eq!(g.as_bytes(), &[76, 29]);
    }
}
