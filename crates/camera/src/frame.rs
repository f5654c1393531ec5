//! Owned grey frames and timestamped stereo pairs: the values every source hands out.
//!
//! The types are deliberately plain (row-major bytes, stride = width) so that the camera
//! crate stays independent of the matcher's image view: a consumer borrows
//! `(data, width, height, stride = width)` and builds whatever view it needs.

use std::fmt;
use std::time::Duration;

/// Errors from building frames and pairs out of raw parts.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum FrameError {
    /// The buffer length is not `width * height`.
    #[error("a {width}x{height} grey frame needs {expected} bytes, got {actual}")]
    WrongLength {
        /// Frame width in pixels.
        width: usize,
        /// Frame height in pixels.
        height: usize,
        /// `width * height`.
        expected: usize,
        /// The length that was passed.
        actual: usize,
    },
    /// A zero width or height, or a size whose byte count overflows.
    #[error("invalid frame size {width}x{height}")]
    InvalidSize {
        /// Frame width in pixels.
        width: usize,
        /// Frame height in pixels.
        height: usize,
    },
    /// The two halves of a pair differ in size.
    #[error(
        "left frame is {left_width}x{left_height} but right frame is {right_width}x{right_height}"
    )]
    SizeMismatch {
        /// Left width.
        left_width: usize,
        /// Left height.
        left_height: usize,
        /// Right width.
        right_width: usize,
        /// Right height.
        right_height: usize,
    },
}

/// Which camera of the pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Side {
    /// The left camera (the reference view of the matcher).
    Left,
    /// The right camera.
    Right,
}

impl Side {
    /// `"left"` or `"right"`.
    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }

    /// The other camera.
    pub fn other(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }
}

impl fmt::Display for Side {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An owned 8-bit grey image, row-major with stride equal to its width.
///
/// The constructor refuses a buffer whose length is not `width * height`, so every
/// `GrayFrame` can be indexed without further checks.
#[derive(Clone, PartialEq, Eq)]
pub struct GrayFrame {
    width: usize,
    height: usize,
    data: Vec<u8>,
}

impl fmt::Debug for GrayFrame {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // Printing 76,800 bytes helps nobody.
        f.debug_struct("GrayFrame")
            .field("width", &self.width)
            .field("height", &self.height)
            .finish_non_exhaustive()
    }
}

impl GrayFrame {
    /// Wraps `data` (row-major, stride = `width`) as a frame.
    pub fn new(width: usize, height: usize, data: Vec<u8>) -> Result<Self, FrameError> {
        let expected = checked_len(width, height)?;
        if data.len() != expected {
            return Err(FrameError::WrongLength {
                width,
                height,
                expected,
                actual: data.len(),
            });
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// A frame of the given size with every pixel set to `value`.
    pub fn filled(width: usize, height: usize, value: u8) -> Result<Self, FrameError> {
        let len = checked_len(width, height)?;
        Ok(Self {
            width,
            height,
            data: vec![value; len],
        })
    }

    /// A frame whose pixel `(x, y)` is `f(x, y)`; handy for tests and synthetic scenes.
    pub fn from_fn(
        width: usize,
        height: usize,
        mut f: impl FnMut(usize, usize) -> u8,
    ) -> Result<Self, FrameError> {
        let len = checked_len(width, height)?;
        let mut data = Vec::with_capacity(len);
        for y in 0..height {
            for x in 0..width {
                data.push(f(x, y));
            }
        }
        Ok(Self {
            width,
            height,
            data,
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

    /// Bytes from one row to the next; always equal to the width.
    pub fn stride(&self) -> usize {
        self.width
    }

    /// The pixels, row-major.
    pub fn data(&self) -> &[u8] {
        &self.data
    }

    /// The pixels, row-major, writable (the size cannot change).
    pub fn data_mut(&mut self) -> &mut [u8] {
        &mut self.data
    }

    /// The pixel at `(x, y)`, or `None` outside the frame.
    pub fn get(&self, x: usize, y: usize) -> Option<u8> {
        if x < self.width && y < self.height {
            Some(self.data[y * self.width + x])
        } else {
            None
        }
    }

    /// One row of pixels, or `None` past the last row.
    pub fn row(&self, y: usize) -> Option<&[u8]> {
        if y < self.height {
            Some(&self.data[y * self.width..(y + 1) * self.width])
        } else {
            None
        }
    }

    /// Gives the buffer back.
    pub fn into_data(self) -> Vec<u8> {
        self.data
    }
}

fn checked_len(width: usize, height: usize) -> Result<usize, FrameError> {
    match width.checked_mul(height) {
        Some(len) if width > 0 && height > 0 && len <= isize::MAX as usize => Ok(len),
        _ => Err(FrameError::InvalidSize { width, height }),
    }
}

/// A left/right pair of frames of equal size, as one source delivered them.
///
/// * `timestamp` is the capture time of the *later* of the two frames, measured from the
///   source's own start (or, for replays, as recorded). It never goes backwards within
///   one source, across reopens included.
/// * `skew` is how far apart the two frames were captured (zero for replays of files
///   that carry no per-camera times).
/// * `sequence` counts pairs delivered by this source from 0 (recorded sequence numbers
///   for replays), so gaps show dropped pairs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StereoPair {
    left: GrayFrame,
    right: GrayFrame,
    timestamp: Duration,
    skew: Duration,
    sequence: u64,
}

impl StereoPair {
    /// Builds a pair; the two frames must have the same size.
    pub fn new(
        left: GrayFrame,
        right: GrayFrame,
        timestamp: Duration,
        skew: Duration,
        sequence: u64,
    ) -> Result<Self, FrameError> {
        if left.width != right.width || left.height != right.height {
            return Err(FrameError::SizeMismatch {
                left_width: left.width,
                left_height: left.height,
                right_width: right.width,
                right_height: right.height,
            });
        }
        Ok(Self {
            left,
            right,
            timestamp,
            skew,
            sequence,
        })
    }

    /// The left frame.
    pub fn left(&self) -> &GrayFrame {
        &self.left
    }

    /// The right frame.
    pub fn right(&self) -> &GrayFrame {
        &self.right
    }

    /// One side's frame.
    pub fn frame(&self, side: Side) -> &GrayFrame {
        match side {
            Side::Left => &self.left,
            Side::Right => &self.right,
        }
    }

    /// Width shared by both frames.
    pub fn width(&self) -> usize {
        self.left.width
    }

    /// Height shared by both frames.
    pub fn height(&self) -> usize {
        self.left.height
    }

    /// Capture time of the later frame, from the source's start.
    pub fn timestamp(&self) -> Duration {
        self.timestamp
    }

    /// Time between the two frames' captures.
    pub fn skew(&self) -> Duration {
        self.skew
    }

    /// Pair number within the source.
    pub fn sequence(&self) -> u64 {
        self.sequence
    }

    /// Takes the pair apart: `(left, right, timestamp, skew, sequence)`.
    pub fn into_parts(self) -> (GrayFrame, GrayFrame, Duration, Duration, u64) {
        (
            self.left,
            self.right,
            self.timestamp,
            self.skew,
            self.sequence,
        )
    }

    /// Writable access to both frames at once (sizes cannot change), for in-place filters.
    pub fn frames_mut(&mut self) -> (&mut GrayFrame, &mut GrayFrame) {
        (&mut self.left, &mut self.right)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constructor_checks_length_and_size() {
        assert!(GrayFrame::new(3, 2, vec![0; 6]).is_ok());
        assert_eq!(
            GrayFrame::new(3, 2, vec![0; 5]),
            Err(FrameError::WrongLength {
                width: 3,
                height: 2,
                expected: 6,
                actual: 5
            })
        );
        assert!(matches!(
            GrayFrame::new(0, 2, vec![]),
            Err(FrameError::InvalidSize { .. })
        ));
        assert!(matches!(
            GrayFrame::filled(usize::MAX, 2, 0),
            Err(FrameError::InvalidSize { .. })
        ));
    }

    #[test]
    fn pair_refuses_mismatched_sizes() {
        let a = GrayFrame::filled(4, 3, 1).unwrap();
        let b = GrayFrame::filled(3, 4, 1).unwrap();
        let err = StereoPair::new(a.clone(), b, Duration::ZERO, Duration::ZERO, 0).unwrap_err();
        assert!(err.to_string().contains("4x3"), "{err}");
        assert!(StereoPair::new(a.clone(), a, Duration::ZERO, Duration::ZERO, 0).is_ok());
    }

    #[test]
    fn accessors_index_row_major() {
        let f = GrayFrame::from_fn(3, 2, |x, y| (10 * y + x) as u8).unwrap();
        assert_eq!(f.get(2, 1), Some(12));
        assert_eq!(f.get(3, 0), None);
        assert_eq!(f.row(1), Some(&[10u8, 11, 12][..]));
        assert_eq!(f.row(2), None);
    }
}
