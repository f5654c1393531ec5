//! Fixed-point bilinear remapping: the per-frame half of rectification.
//!
//! A [`RemapTable`] stores, for every output pixel, where to read in the source: the
//! index of the top-left neighbour and the position between the four neighbours in
//! 1/256 pixel steps ([`REMAP_FRAC_BITS`] = 8). Applying it is four loads, four integer
//! weights summing to 65536, and one rounding shift per pixel; nothing is allocated.
//! OpenCV uses 5 bits because it looks weights up in a table; here they are two
//! multiplications, so finer steps cost nothing, and with 1/256 px the result is within
//! one grey level of exact float interpolation on *any* image (a position error of at
//! most 1/512 px moves a value by less than 255/512 per axis).
//!
//! Output pixels whose four neighbours are not all inside the source take the
//! neighbours outside as black (OpenCV's `BORDER_CONSTANT` with 0), in a separate, slower
//! list, so the main loop has no bounds logic.
//!
//! [`remap_reference`] is the naive float version the tests compare against.

use super::math::{inverse3, mul3};
use super::{CalibError, CameraModel, Mat3, Mat34, Rectification, StereoCalibration};
use crate::frame::{GrayFrame, StereoPair};

/// Fraction bits of the stored source positions.
pub const REMAP_FRAC_BITS: u32 = 8;
const ONE: i64 = 1 << REMAP_FRAC_BITS;
const MASK: i64 = ONE - 1;
/// Weights are products of two fractions: they sum to `1 << (2 * REMAP_FRAC_BITS)`.
const WEIGHT_SHIFT: u32 = 2 * REMAP_FRAC_BITS;
/// Marks an output pixel handled by the border list.
const BORDER: u32 = u32::MAX;

/// A source position for every output pixel, in fixed point; see the module docs.
#[derive(Debug, Clone, PartialEq)]
pub struct RemapTable {
    src_width: usize,
    src_height: usize,
    width: usize,
    height: usize,
    /// Top-left neighbour's index in the source, or `BORDER`.
    offsets: Vec<u32>,
    /// `fx | fy << 8`: position between the neighbours.
    fracs: Vec<u16>,
    /// `(output index, x, y)` in fixed point, for pixels near or outside the edge.
    border: Vec<(u32, i32, i32)>,
}

impl RemapTable {
    /// Builds a table from float source coordinates, one `(x, y)` per output pixel in
    /// row-major order. Non-finite or far-off coordinates read black.
    pub fn from_float_map(
        src_width: usize,
        src_height: usize,
        width: usize,
        height: usize,
        map_x: &[f64],
        map_y: &[f64],
    ) -> Result<Self, CalibError> {
        let n = width * height;
        if src_width == 0 || src_height == 0 || width == 0 || height == 0 {
            return Err(CalibError::Inconsistent(format!(
                "remap sizes must be positive (source {src_width}x{src_height}, output {width}x{height})"
            )));
        }
        if src_width * src_height > u32::MAX as usize / 2 || n > u32::MAX as usize / 2 {
            return Err(CalibError::Inconsistent("remap too large".into()));
        }
        if map_x.len() != n || map_y.len() != n {
            return Err(CalibError::Inconsistent(format!(
                "a {width}x{height} map needs {n} coordinates, got {} x and {} y",
                map_x.len(),
                map_y.len()
            )));
        }
        let mut t = Self {
            src_width,
            src_height,
            width,
            height,
            offsets: vec![BORDER; n],
            fracs: vec![0; n],
            border: Vec::new(),
        };
        // Positions beyond this are black anyway; the clamp keeps i32 arithmetic safe.
        let limit = (src_width.max(src_height) as f64 + 4.0) * ONE as f64;
        for i in 0..n {
            let (x, y) = (map_x[i] * ONE as f64, map_y[i] * ONE as f64);
            let (xq, yq) = if x.is_finite() && y.is_finite() {
                (
                    x.round().clamp(-limit, limit) as i64,
                    y.round().clamp(-limit, limit) as i64,
                )
            } else {
                (-limit as i64, -limit as i64)
            };
            let (x0, y0) = (xq >> REMAP_FRAC_BITS, yq >> REMAP_FRAC_BITS);
            let inside =
                x0 >= 0 && y0 >= 0 && x0 + 1 < src_width as i64 && y0 + 1 < src_height as i64;
            if inside {
                t.offsets[i] = (y0 as usize * src_width + x0 as usize) as u32;
                t.fracs[i] = ((xq & MASK) | ((yq & MASK) << 8)) as u16;
            } else {
                t.border.push((i as u32, xq as i32, yq as i32));
            }
        }
        Ok(t)
    }

    /// The undistort-and-rectify map of one camera, as OpenCV's
    /// `initUndistortRectifyMap(K, D, R, P, size)`: output pixel `(u, v)` is the ray
    /// `(P[:, :3] R)^-1 (u, v, 1)`, taken through the lens model into the source image.
    pub fn rectify(
        camera: &CameraModel,
        r: &Mat3,
        p: &Mat34,
        width: usize,
        height: usize,
    ) -> Result<Self, CalibError> {
        let (map_x, map_y) = rectify_coordinates(camera, r, p, width, height)?;
        Self::from_float_map(width, height, width, height, &map_x, &map_y)
    }

    /// Output width.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Output height.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Output pixels that read (partly) outside the source.
    pub fn border_pixels(&self) -> usize {
        self.border.len()
    }

    /// Remaps `src` into `dst`; both sizes are checked, nothing is allocated.
    pub fn apply(&self, src: &GrayFrame, dst: &mut GrayFrame) -> Result<(), CalibError> {
        for (f, w, h) in [(src, self.src_width, self.src_height)] {
            if (f.width(), f.height()) != (w, h) {
                return Err(CalibError::FrameSize {
                    expected_width: w,
                    expected_height: h,
                    width: f.width(),
                    height: f.height(),
                });
            }
        }
        if (dst.width(), dst.height()) != (self.width, self.height) {
            return Err(CalibError::FrameSize {
                expected_width: self.width,
                expected_height: self.height,
                width: dst.width(),
                height: dst.height(),
            });
        }
        let s = src.data();
        let sw = self.src_width;
        let out = dst.data_mut();
        let round = 1u32 << (WEIGHT_SHIFT - 1);
        for ((o, &off), &frac) in out.iter_mut().zip(&self.offsets).zip(&self.fracs) {
            if off == BORDER {
                continue;
            }
            let i = off as usize;
            let fx = u32::from(frac & 0xFF);
            let fy = u32::from(frac >> 8);
            let (gx, gy) = (ONE as u32 - fx, ONE as u32 - fy);
            let v = (u32::from(s[i]) * gx + u32::from(s[i + 1]) * fx) * gy
                + (u32::from(s[i + sw]) * gx + u32::from(s[i + sw + 1]) * fx) * fy;
            *o = ((v + round) >> WEIGHT_SHIFT) as u8;
        }
        let (sw, sh) = (sw as i64, self.src_height as i64);
        let px = |x: i64, y: i64| -> u32 {
            if x >= 0 && y >= 0 && x < sw && y < sh {
                u32::from(s[(y * sw + x) as usize])
            } else {
                0
            }
        };
        for &(i, xq, yq) in &self.border {
            let (xq, yq) = (i64::from(xq), i64::from(yq));
            let (x0, y0) = (xq >> REMAP_FRAC_BITS, yq >> REMAP_FRAC_BITS);
            let (fx, fy) = ((xq & MASK) as u32, (yq & MASK) as u32);
            let (gx, gy) = (ONE as u32 - fx, ONE as u32 - fy);
            let v = (px(x0, y0) * gx + px(x0 + 1, y0) * fx) * gy
                + (px(x0, y0 + 1) * gx + px(x0 + 1, y0 + 1) * fx) * fy;
            out[i as usize] = ((v + round) >> WEIGHT_SHIFT) as u8;
        }
        Ok(())
    }
}

/// Float source coordinates of the rectify map (the reference for the fixed-point one).
pub fn rectify_coordinates(
    camera: &CameraModel,
    r: &Mat3,
    p: &Mat34,
    width: usize,
    height: usize,
) -> Result<(Vec<f64>, Vec<f64>), CalibError> {
    let p3: Mat3 = [
        [p[0][0], p[0][1], p[0][2]],
        [p[1][0], p[1][1], p[1][2]],
        [p[2][0], p[2][1], p[2][2]],
    ];
    let ir = inverse3(&mul3(&p3, r))
        .ok_or_else(|| CalibError::Inconsistent("P[:, :3] * R is singular".into()))?;
    let (fx, fy, cx, cy) = (camera.fx(), camera.fy(), camera.cx(), camera.cy());
    let d = &camera.distortion;
    let mut map_x = Vec::with_capacity(width * height);
    let mut map_y = Vec::with_capacity(width * height);
    for v in 0..height {
        let v = v as f64;
        for u in 0..width {
            let u = u as f64;
            let xw = ir[0][0] * u + ir[0][1] * v + ir[0][2];
            let yw = ir[1][0] * u + ir[1][1] * v + ir[1][2];
            let w = ir[2][0] * u + ir[2][1] * v + ir[2][2];
            if w <= 0.0 {
                // Behind the camera: nothing to see.
                map_x.push(f64::NAN);
                map_y.push(f64::NAN);
                continue;
            }
            let (xd, yd) = d.distort(xw / w, yw / w);
            // OpenCV's map ignores the skew term here too.
            map_x.push(fx * xd + cx);
            map_y.push(fy * yd + cy);
        }
    }
    Ok((map_x, map_y))
}

/// Naive float bilinear remap with black outside the source, rounded to the nearest
/// grey level: what [`RemapTable::apply`] must match within one level.
pub fn remap_reference(
    src: &GrayFrame,
    width: usize,
    height: usize,
    map_x: &[f64],
    map_y: &[f64],
) -> GrayFrame {
    let px = |x: i64, y: i64| -> f64 {
        if x >= 0 && y >= 0 && (x as usize) < src.width() && (y as usize) < src.height() {
            f64::from(src.data()[y as usize * src.width() + x as usize])
        } else {
            0.0
        }
    };
    GrayFrame::from_fn(width, height, |u, v| {
        let (x, y) = (map_x[v * width + u], map_y[v * width + u]);
        if !x.is_finite() || !y.is_finite() {
            return 0;
        }
        let (x0, y0) = (x.floor(), y.floor());
        let (ax, ay) = (x - x0, y - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let top = px(x0, y0) * (1.0 - ax) + px(x0 + 1, y0) * ax;
        let bottom = px(x0, y0 + 1) * (1.0 - ax) + px(x0 + 1, y0 + 1) * ax;
        (top * (1.0 - ay) + bottom * ay).round().clamp(0.0, 255.0) as u8
    })
    .expect("the size was already a valid frame size")
}

/// Rectifies stereo pairs: both cameras' maps, built once for one frame size.
#[derive(Debug, Clone)]
pub struct Rectifier {
    left: RemapTable,
    right: RemapTable,
    rectification: Rectification,
}

impl Rectifier {
    /// Builds the maps for frames of `width` x `height`. A calibration made at another
    /// size of the same aspect ratio is scaled; the rectification is computed if the file
    /// only has `R` and `T`.
    pub fn new(calib: &StereoCalibration, width: usize, height: usize) -> Result<Self, CalibError> {
        let calib = calib.scaled_to(width, height)?;
        let rect = calib.rectification_for(width, height)?;
        Ok(Self {
            left: RemapTable::rectify(&calib.left, &rect.r1, &rect.p1, width, height)?,
            right: RemapTable::rectify(&calib.right, &rect.r2, &rect.p2, width, height)?,
            rectification: rect,
        })
    }

    /// The rectified geometry (focal length and baseline for depth).
    pub fn rectification(&self) -> &Rectification {
        &self.rectification
    }

    /// The left map.
    pub fn left_map(&self) -> &RemapTable {
        &self.left
    }

    /// The right map.
    pub fn right_map(&self) -> &RemapTable {
        &self.right
    }

    /// Rectifies a pair into caller-owned frames of the same size (no allocation).
    pub fn rectify_into(
        &self,
        pair: &StereoPair,
        left: &mut GrayFrame,
        right: &mut GrayFrame,
    ) -> Result<(), CalibError> {
        self.left.apply(pair.left(), left)?;
        self.right.apply(pair.right(), right)
    }

    /// Rectifies a pair into a new pair with the same timestamp, skew and sequence.
    pub fn rectify(&self, pair: &StereoPair) -> Result<StereoPair, CalibError> {
        let size_err = || CalibError::FrameSize {
            expected_width: self.left.width,
            expected_height: self.left.height,
            width: pair.width(),
            height: pair.height(),
        };
        let mut l =
            GrayFrame::filled(self.left.width, self.left.height, 0).map_err(|_| size_err())?;
        let mut r = l.clone();
        self.rectify_into(pair, &mut l, &mut r)?;
        StereoPair::new(l, r, pair.timestamp(), pair.skew(), pair.sequence())
            .map_err(|e| CalibError::Inconsistent(e.to_string()))
    }
}
