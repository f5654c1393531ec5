//! The floor as a sensor: what the floor looks like, learned from where the robot drove, and
//! where in each column of the image it ends.
//!
//! A plain white wall gives the matcher no disparity at all, but it does not look like the
//! floor in front of it. After Ulrich & Nourbakhsh (2000, "Appearance-based obstacle
//! detection with monocular color vision"), the detector learns the floor's appearance from a
//! *reference area*, the patch of floor just in front of the robot, and classifies every
//! column of the image from the bottom up: the first pixels that do not look like that floor
//! are where something stands, and with a level camera at a known height the row gives the
//! distance (a floor point on row `y` is `focal_px * height_m / (y - cy)` ahead), whether or
//! not the obstacle has any texture.
//!
//! # Appearance without colour
//!
//! The pipeline's images are grey, so the paper's hue and intensity histograms become a
//! two-dimensional histogram of *smoothed intensity* and *local texture*: the mean of a 5x5
//! box, and the mean absolute difference of that mean 2 px to each side, horizontally and
//! vertically, over the same box. Smoothing first takes the sensor noise out of both (a
//! camera's noise is per pixel; a floor's grain spans several), so in dim, noisy light a
//! faintly grained floor still differs from a plain wall of the same brightness.
//!
//! # Learning only what was driven over
//!
//! The reference area's histogram is taken on every frame but only *learned* once the robot
//! has driven across that patch of floor without turning away from it (the dead-reckoned
//! forward travel since then exceeds the patch's far edge, with less than
//! [`FloorParams::max_turn_rad`] of rotation): floor it drove over was floor. The first
//! frame's area is learned at once ([`FloorParams::assume_start_floor`]): the robot was put
//! on the floor facing a clear patch, the one assumption the method needs to start. A frame
//! whose stereo map sees an obstacle in the reference area (a valid disparity nearer than
//! the floor there) gives no reference.
//!
//! # What the classification is trusted with
//!
//! * A **bright floor meeting a white wall** separates where the two differ in brightness or
//!   grain; a wall that looks exactly like the floor is missed by this sensor alone (its
//!   columns say nothing: [`FloorEnd::Unknown`]), and the stereo sensors (the floor's
//!   disparities ending at its foot, the obstacle memory) have to see it. A wall that looks
//!   like the floor in patches (lit as brightly, in noise) still ends it: the rows above its
//!   foot need only be about as unlike the floor as the wall is above the horizon.
//! * A **shadow** on the floor is darker floor: until the robot has driven through one, it
//!   looks like an obstacle, so the detector's obstacles slow the robot (the decider's
//!   confirmation) and the obstacle memory needs them on several columns; stereo floor pixels
//!   (disparity on the floor plane) in a cell overrule the appearance there.
//! * A **rug** looks unlike the floor but matches the floor plane in disparity (it has
//!   texture): the same overruling makes it free once stereo sees it; driven over, it is
//!   learned.
//! * A **patterned floor** (tiles of two shades) shows edges where one shade gives way to
//!   the other that the model may not have learned yet. Where the stereo map of the same
//!   frame sees floor disparities *beyond* such an edge in its column, nothing stands
//!   there (something standing would hide that floor): the edge ends nothing.
//! * A **faint floor grain in dim light** matches in stereo only near the robot; beyond, the
//!   floor's disparities give way to invalid pixels as they would at the foot of a plain
//!   wall. Where this detector sees the floor go on past such an end, the obstacle memory
//!   takes no obstacle from it ([`ObstacleMemory::observe_with_floor`]); where it cannot tell
//!   (a wall that looks like the floor) the stereo end stands.
//!
//! [`ObstacleMemory::observe_with_floor`]: crate::memory::ObstacleMemory::observe_with_floor

use crate::map::{DisparityView, is_valid};
use crate::memory::CameraGeometry;

/// A borrowed grey image, row-major with a stride (the left camera's rectified frame).
#[derive(Debug, Clone, Copy)]
pub struct GrayView<'a> {
    data: &'a [u8],
    width: usize,
    height: usize,
    stride: usize,
}

impl<'a> GrayView<'a> {
    /// Wraps `data`; `None` unless `width, height > 0`, `stride >= width` and `data` holds
    /// `(height - 1) * stride + width` bytes.
    pub fn new(data: &'a [u8], width: usize, height: usize, stride: usize) -> Option<Self> {
        let need = height
            .checked_sub(1)?
            .checked_mul(stride)?
            .checked_add(width)?;
        (width > 0 && stride >= width && data.len() >= need).then_some(Self {
            data,
            width,
            height,
            stride,
        })
    }

    /// Columns.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Rows.
    pub fn height(&self) -> usize {
        self.height
    }

    fn at(&self, x: usize, y: usize) -> u8 {
        self.data[y * self.stride + x]
    }
}

/// Every setting of a [`FloorDetector`], with its default.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorParams {
    /// The reference area's near and far edges on the floor, metres ahead of the camera;
    /// `0 < near < far`. Rows nearer than the image's bottom are simply not in it.
    /// Default: 0.2 to 0.45 (the next half second at full speed).
    pub reference_m: (f32, f32),
    /// Half the reference area's width, metres; positive. Default: 0.1 (the body's radius).
    pub reference_half_width_m: f32,
    /// Columns and rows sampled: every `step`-th; at least 1. Default: 4.
    pub step: usize,
    /// Intensity bins of the histogram, `2..=64`. Default: 64 (4 grey levels each).
    pub intensity_bins: usize,
    /// Texture bins, `1..=32`; the last holds everything at or above
    /// [`FloorParams::texture_full`]. Default: 8.
    pub texture_bins: usize,
    /// The texture value (grey levels of mean absolute difference) of the last bin;
    /// positive. Default: 16.
    pub texture_full: f32,
    /// How much of the model one learned reference replaces, in `(0, 1]`. Default: 0.25.
    pub learning_rate: f32,
    /// A pixel looks like the floor when its bin (smoothed with its neighbours) holds at
    /// least this share of the model; in `(0, 1)`. Default: 0.004.
    pub min_share: f32,
    /// Sampled rows in a row, from the bottom, that must not look like floor to end the
    /// floor in a column; at least 1. Default: 2.
    pub run: usize,
    /// Floor boundaries farther than this are not reported (the far floor is too thin on the
    /// image to tell), metres; positive. Default: 2.5.
    pub max_range_m: f32,
    /// A driven-over reference is learned only if the robot turned less than this since it
    /// was taken, radians; positive. Default: 0.35 (20 degrees).
    pub max_turn_rad: f32,
    /// Learn the first frame's reference area at once: see the [module docs](self).
    /// Default: true.
    pub assume_start_floor: bool,
}

impl Default for FloorParams {
    fn default() -> Self {
        Self {
            reference_m: (0.2, 0.45),
            reference_half_width_m: 0.1,
            step: 4,
            intensity_bins: 64,
            texture_bins: 8,
            texture_full: 16.0,
            learning_rate: 0.25,
            min_share: 0.004,
            run: 2,
            max_range_m: 2.5,
            max_turn_rad: 0.35,
            assume_start_floor: true,
        }
    }
}

/// A [`FloorParams`] that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("floor detector: {name} must be {expected}, got {value}")]
pub struct FloorConfigError {
    /// Which setting.
    pub name: &'static str,
    /// The value given.
    pub value: f32,
    /// What it must be.
    pub expected: &'static str,
}

impl FloorParams {
    /// Checks every setting.
    pub fn validate(&self) -> Result<(), FloorConfigError> {
        let bad = |name, value: f32, expected| {
            Err(FloorConfigError {
                name,
                value,
                expected,
            })
        };
        let (near, far) = self.reference_m;
        if !(near.is_finite() && far.is_finite() && near > 0.0 && near < far) {
            return bad("reference_m", far - near, "near > 0 and near < far");
        }
        let positive = |v: f32| v.is_finite() && v > 0.0;
        if !positive(self.reference_half_width_m) {
            return bad(
                "reference_half_width_m",
                self.reference_half_width_m,
                "positive",
            );
        }
        if self.step == 0 {
            return bad("step", 0.0, "at least 1");
        }
        if !(2..=64).contains(&self.intensity_bins) {
            return bad("intensity_bins", self.intensity_bins as f32, "2..=64");
        }
        if !(1..=32).contains(&self.texture_bins) {
            return bad("texture_bins", self.texture_bins as f32, "1..=32");
        }
        if !positive(self.texture_full) {
            return bad("texture_full", self.texture_full, "positive");
        }
        if !(self.learning_rate > 0.0 && self.learning_rate <= 1.0) {
            return bad("learning_rate", self.learning_rate, "in (0, 1]");
        }
        if !(self.min_share > 0.0 && self.min_share < 1.0) {
            return bad("min_share", self.min_share, "in (0, 1)");
        }
        if self.run == 0 {
            return bad("run", 0.0, "at least 1");
        }
        if !positive(self.max_range_m) {
            return bad("max_range_m", self.max_range_m, "positive");
        }
        if !positive(self.max_turn_rad) {
            return bad("max_turn_rad", self.max_turn_rad, "positive");
        }
        Ok(())
    }
}

/// Where the floor ends in one sampled column.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FloorEnd {
    /// No model yet, or a column that looks like floor above the horizon too (nothing to
    /// say).
    Unknown,
    /// The floor runs up to the far limit ([`FloorParams::max_range_m`]) or the horizon.
    Open,
    /// Something stands this many metres ahead (depth along the camera axis).
    At(f32),
}

/// A reference histogram waiting for the robot to drive over its patch (a slot of a fixed
/// pool, so a frame allocates nothing).
#[derive(Debug, Clone)]
struct Pending {
    active: bool,
    hist: Vec<f32>,
    /// Forward travel (dead-reckoned) when it was taken.
    travelled_m: f32,
    /// Rotation since it was taken.
    turned_rad: f32,
}

/// Learns the floor's appearance and finds where it ends, per sampled column; see the
/// [module docs](self). Built for one image size; a frame allocates nothing.
#[derive(Debug, Clone)]
pub struct FloorDetector {
    params: FloorParams,
    geometry: CameraGeometry,
    width: usize,
    height: usize,
    /// The learned model, normalised; empty mass until the first reference is learned.
    model: Vec<f32>,
    learned: bool,
    /// `model` smoothed over neighbouring bins and thresholded: bin -> looks like floor.
    floor_like: Vec<bool>,
    /// Smoothed intensity and texture at the sampled pixels, `[row][column]`.
    mean: Vec<f32>,
    texture: Vec<f32>,
    /// Integral image of the grey values, `(w + 1) x (h + 1)`.
    integral: Vec<u32>,
    /// The smoothed image at every pixel (for the texture's differences).
    smooth: Vec<f32>,
    pending: Vec<Pending>,
    /// Forward travel so far, metres.
    travelled_m: f32,
    ends: Vec<FloorEnd>,
    /// Per sampled column, the highest (farthest) row whose stereo disparity is the
    /// floor's: an end below it has floor seen beyond it ([`usize::MAX`]: none).
    stereo_floor: Vec<usize>,
    scratch_hist: Vec<f32>,
}

/// The smoothing box's radius (a 5x5 box) and the texture's difference offset.
const BOX: usize = 2;
const OFFSET: usize = 2;
/// Sampled pixels of the reference area that must stand above the floor to block it.
const BLOCKED_PIXELS: usize = 4;
/// The share of the rows from a floor end up to the horizon that must not look like floor
/// (where the surface above the horizon looks nothing like it; less where it looks partly
/// like it, down to [`MIN_STANDING_SHARE`]).
const STANDING_SHARE: f32 = 0.6;
const MIN_STANDING_SHARE: f32 = 0.15;
/// Sampled rows above the horizon checked for floor-like pixels, in the column and the
/// sampled column each side of it.
const HORIZON_ROWS: usize = 3;
/// The share of those samples that must look like floor for the column to say nothing. The
/// floor looks like floor nearly everywhere; a wall lit as brightly as the floor does only
/// in patches, and still ends the floor below it.
const HORIZON_SHARE: f32 = 0.8;
/// Floor-disparity pixels beyond a floor end that show there is floor behind it.
const STEREO_FLOOR_PIXELS: usize = 2;
/// References waiting at most (older ones are dropped: about 3 s at 15 fps).
const MAX_PENDING: usize = 48;

impl FloorDetector {
    /// A detector for `width x height` frames of a camera with `geometry`.
    pub fn new(
        geometry: CameraGeometry,
        params: FloorParams,
        width: usize,
        height: usize,
    ) -> Result<Self, FloorConfigError> {
        params.validate()?;
        geometry.validate().map_err(|_| FloorConfigError {
            name: "geometry",
            value: f32::NAN,
            expected: "a valid camera geometry",
        })?;
        let bins = params.intensity_bins * params.texture_bins;
        let (ws, hs) = (width.div_ceil(params.step), height.div_ceil(params.step));
        Ok(Self {
            params,
            geometry,
            width,
            height,
            model: vec![0.0; bins],
            learned: false,
            floor_like: vec![false; bins],
            mean: vec![0.0; ws * hs],
            texture: vec![0.0; ws * hs],
            integral: vec![0; (width + 1) * (height + 1)],
            smooth: vec![0.0; width * height],
            pending: (0..MAX_PENDING)
                .map(|_| Pending {
                    active: false,
                    hist: vec![0.0; bins],
                    travelled_m: 0.0,
                    turned_rad: 0.0,
                })
                .collect(),
            travelled_m: 0.0,
            ends: vec![FloorEnd::Unknown; ws],
            stereo_floor: vec![usize::MAX; ws],
            scratch_hist: vec![0.0; bins],
        })
    }

    /// The settings it was built with.
    pub fn params(&self) -> &FloorParams {
        &self.params
    }

    /// Whether a model has been learned (before that every column is
    /// [`FloorEnd::Unknown`]).
    pub fn learned(&self) -> bool {
        self.learned
    }

    /// The last frame's floor end per sampled column (column `i` is image column
    /// `i * step`).
    pub fn ends(&self) -> &[FloorEnd] {
        &self.ends
    }

    /// Whether the last frame shows floor straight ahead: every sampled column that a path
    /// `half_width_m` each side of the camera axis covers 1 m ahead sees the floor open or
    /// ending at least `min_m` ahead (none [`FloorEnd::Unknown`]). False before a model is
    /// learned.
    pub fn sees_floor_ahead(&self, half_width_m: f32, min_m: f32) -> bool {
        if !self.learned {
            return false;
        }
        let g = &self.geometry;
        let half = g.focal_px * half_width_m.max(0.0);
        let (x0, x1) = (g.cx - half, g.cx + half);
        let step = self.params.step;
        let mut any = false;
        for (ci, e) in self.ends.iter().enumerate() {
            let x = (ci * step) as f32;
            if x < x0 || x > x1 {
                continue;
            }
            any = true;
            match *e {
                FloorEnd::Unknown => return false,
                FloorEnd::At(z) if z < min_m => return false,
                _ => {}
            }
        }
        any
    }

    /// Whether the last frame's pixel `(x, y)` looks like the floor, for pictures and tests:
    /// `None` before a model is learned, outside the frame and off the sampling grid (`x`
    /// and `y` multiples of [`FloorParams::step`]).
    pub fn looks_like_floor(&self, x: usize, y: usize) -> Option<bool> {
        let step = self.params.step;
        if !self.learned || x >= self.width || y >= self.height || x % step + y % step != 0 {
            return None;
        }
        let k = (y / step) * self.width.div_ceil(step) + x / step;
        Some(self.floor_like[self.bin(k)])
    }

    /// Dead reckoning: the robot moved `forward_m` along its heading and turned `turn_rad`
    /// since the last frame. References it has now driven across are learned.
    pub fn advance(&mut self, forward_m: f32, turn_rad: f32) {
        let (forward_m, turn_rad) = (finite_or_zero(forward_m), finite_or_zero(turn_rad));
        self.travelled_m += forward_m.max(0.0);
        let far = self.params.reference_m.1;
        for i in 0..self.pending.len() {
            let p = &mut self.pending[i];
            if !p.active {
                continue;
            }
            p.turned_rad += turn_rad.abs();
            if p.turned_rad >= self.params.max_turn_rad {
                p.active = false;
            } else if self.travelled_m - p.travelled_m >= far {
                p.active = false;
                let hist = core::mem::take(&mut self.pending[i].hist);
                self.learn(&hist);
                self.pending[i].hist = hist;
            }
        }
    }

    /// Classifies one frame: computes the features, takes the reference area's histogram
    /// (unless the stereo `map` of the same frame sees something standing in it) and finds
    /// where the floor ends in every sampled column. Frames of another size are ignored
    /// (every column [`FloorEnd::Unknown`]).
    pub fn observe(
        &mut self,
        image: &GrayView<'_>,
        map: Option<&DisparityView<'_>>,
    ) -> &[FloorEnd] {
        if (image.width(), image.height()) != (self.width, self.height) {
            self.ends.fill(FloorEnd::Unknown);
            return &self.ends;
        }
        self.features(image);
        let blocked = map.is_some_and(|m| self.reference_blocked(m));
        if !blocked && self.reference_histogram() {
            if !self.learned && self.params.assume_start_floor {
                let hist = core::mem::take(&mut self.scratch_hist);
                self.learn(&hist);
                self.scratch_hist = hist;
            } else if let Some(slot) = self.pending.iter_mut().find(|p| !p.active) {
                // A full pool drops the new reference: the older ones are nearer learning.
                slot.active = true;
                slot.hist.copy_from_slice(&self.scratch_hist);
                slot.travelled_m = self.travelled_m;
                slot.turned_rad = 0.0;
            }
        }
        self.stereo_floor.fill(usize::MAX);
        if let Some(m) = map {
            self.stereo_floor_rows(m);
        }
        self.scan();
        &self.ends
    }

    /// Fills `stereo_floor`: per sampled column (and the pixel each side of it), the
    /// farthest row below the horizon where [`STEREO_FLOOR_PIXELS`] pixels at or beyond it
    /// have the floor's disparity.
    fn stereo_floor_rows(&mut self, map: &DisparityView<'_>) {
        if (map.width(), map.height()) != (self.width, self.height) {
            return;
        }
        let g = self.geometry;
        let (w, step) = (self.width, self.params.step);
        let data = map.data();
        let first = (g.cy.floor() + 1.0).max(0.0) as usize;
        for (ci, out) in self.stereo_floor.iter_mut().enumerate() {
            let x = ci * step;
            let (x0, x1) = (x.saturating_sub(1), (x + 1).min(w - 1));
            let mut seen = 0;
            for y in first..self.height {
                let fd = g.baseline_m * (y as f32 - g.cy) / g.height_m;
                for d in &data[y * w + x0..=y * w + x1] {
                    if is_valid(*d) && (d - fd).abs() <= (0.15 * fd).max(1.0) {
                        seen += 1;
                    }
                }
                if seen >= STEREO_FLOOR_PIXELS {
                    *out = y;
                    break;
                }
            }
        }
    }

    /// The floor's row range `(first, last)` for ground distances `near..far`: rows below
    /// the horizon whose floor point lies in that band, clipped to the image.
    fn rows_for(&self, near_m: f32, far_m: f32) -> Option<(usize, usize)> {
        let g = &self.geometry;
        let row = |z: f32| g.cy + g.focal_px * g.height_m / z;
        let first = row(far_m).ceil().max(0.0) as usize;
        let last = (row(near_m).floor() as isize).min(self.height as isize - 1);
        (last >= 0 && first as isize <= last).then_some((first, last as usize))
    }

    /// Whether the stereo map sees something standing in the reference area: among its
    /// sampled pixels, at least [`BLOCKED_PIXELS`] and a tenth of the valid ones have a
    /// disparity well above the floor's on their row (nearer than the floor there), so that
    /// the odd wrong match of a noisy frame blocks nothing.
    fn reference_blocked(&self, map: &DisparityView<'_>) -> bool {
        if (map.width(), map.height()) != (self.width, self.height) {
            return false;
        }
        let (near, far) = self.params.reference_m;
        let Some((first, last)) = self.rows_for(near, far) else {
            return false;
        };
        let g = self.geometry;
        let data = map.data();
        let (mut valid, mut standing) = (0usize, 0usize);
        for y in (first..=last).step_by(self.params.step) {
            let floor = g.baseline_m * (y as f32 - g.cy) / g.height_m;
            let z = g.focal_px * g.height_m / (y as f32 - g.cy);
            let half = g.focal_px * self.params.reference_half_width_m / z;
            let x0 = (g.cx - half).max(0.0) as usize;
            let x1 = ((g.cx + half).max(0.0) as usize).min(self.width - 1);
            for x in (x0..=x1).step_by(self.params.step) {
                let d = data[y * self.width + x];
                if is_valid(d) {
                    valid += 1;
                    standing += usize::from(d > floor * 1.15 + 1.0);
                }
            }
        }
        standing >= BLOCKED_PIXELS && 10 * standing >= valid
    }

    /// The reference area's histogram into `scratch_hist`; false when the area is not in
    /// the image.
    fn reference_histogram(&mut self) -> bool {
        let (near, far) = self.params.reference_m;
        let Some((first, last)) = self.rows_for(near, far) else {
            return false;
        };
        let g = self.geometry;
        let step = self.params.step;
        let ws = self.width.div_ceil(step);
        self.scratch_hist.fill(0.0);
        let mut n = 0usize;
        for y in (first..=last).filter(|y| y % step == 0) {
            let z = g.focal_px * g.height_m / (y as f32 - g.cy);
            let half = g.focal_px * self.params.reference_half_width_m / z;
            let (x0, x1) = (g.cx - half, g.cx + half);
            for ci in 0..ws {
                let x = (ci * step) as f32;
                if x < x0 || x > x1 {
                    continue;
                }
                let b = self.bin((y / step) * ws + ci);
                self.scratch_hist[b] += 1.0;
                n += 1;
            }
        }
        if n == 0 {
            return false;
        }
        let inv = 1.0 / n as f32;
        self.scratch_hist.iter_mut().for_each(|v| *v *= inv);
        true
    }

    fn learn(&mut self, hist: &[f32]) {
        let a = if self.learned {
            self.params.learning_rate
        } else {
            1.0
        };
        for (m, &h) in self.model.iter_mut().zip(hist) {
            *m = (1.0 - a) * *m + a * h;
        }
        self.learned = true;
        // Smooth over the 3x3 neighbouring bins, then threshold.
        let (ib, tb) = (self.params.intensity_bins, self.params.texture_bins);
        for i in 0..ib {
            for t in 0..tb {
                let mut s = 0.0;
                for di in i.saturating_sub(1)..=(i + 1).min(ib - 1) {
                    for dt in t.saturating_sub(1)..=(t + 1).min(tb - 1) {
                        s = f32::max(s, self.model[di * tb + dt]);
                    }
                }
                self.floor_like[i * tb + t] = s >= self.params.min_share;
            }
        }
    }

    fn bin(&self, k: usize) -> usize {
        let p = &self.params;
        let i =
            ((self.mean[k] / 256.0 * p.intensity_bins as f32) as usize).min(p.intensity_bins - 1);
        let t = ((self.texture[k] / p.texture_full * (p.texture_bins - 1) as f32) as usize)
            .min(p.texture_bins - 1);
        i * p.texture_bins + t
    }

    /// The smoothed image (5x5 box means from an integral image) and, at the sampled pixels,
    /// the smoothed intensity and the texture.
    fn features(&mut self, image: &GrayView<'_>) {
        let (w, h) = (self.width, self.height);
        let s = w + 1;
        for y in 0..h {
            let mut row = 0u32;
            for x in 0..w {
                row += u32::from(image.at(x, y));
                self.integral[(y + 1) * s + x + 1] = self.integral[y * s + x + 1] + row;
            }
        }
        let box_mean = |integral: &[u32], x: usize, y: usize| -> f32 {
            let (x0, x1) = (x.saturating_sub(BOX), (x + BOX + 1).min(w));
            let (y0, y1) = (y.saturating_sub(BOX), (y + BOX + 1).min(h));
            let sum = integral[y1 * s + x1] + integral[y0 * s + x0]
                - integral[y0 * s + x1]
                - integral[y1 * s + x0];
            sum as f32 / ((x1 - x0) * (y1 - y0)) as f32
        };
        for y in 0..h {
            for x in 0..w {
                self.smooth[y * w + x] = box_mean(&self.integral, x, y);
            }
        }
        let step = self.params.step;
        let ws = w.div_ceil(step);
        for (ri, y) in (0..h).step_by(step).enumerate() {
            for (ci, x) in (0..w).step_by(step).enumerate() {
                let k = ri * ws + ci;
                self.mean[k] = self.smooth[y * w + x];
                // Mean |difference| of the smoothed image OFFSET px apart, over the box.
                let (x0, x1) = (x.saturating_sub(BOX), (x + BOX).min(w - 1));
                let (y0, y1) = (y.saturating_sub(BOX), (y + BOX).min(h - 1));
                let (mut sum, mut n) = (0.0f32, 0u32);
                for yy in y0..=y1 {
                    for xx in x0..=x1 {
                        let c = self.smooth[yy * w + xx];
                        if xx + OFFSET < w {
                            sum += (self.smooth[yy * w + xx + OFFSET] - c).abs();
                            n += 1;
                        }
                        if yy + OFFSET < h {
                            sum += (self.smooth[(yy + OFFSET) * w + xx] - c).abs();
                            n += 1;
                        }
                    }
                }
                self.texture[k] = if n == 0 { 0.0 } else { sum / n as f32 };
            }
        }
    }

    /// Per sampled column, from the bottom up to the far limit: the first
    /// [`FloorParams::run`] sampled rows in a row that do not look like floor, stand (see
    /// [`FloorDetector::stands`]) and have no stereo floor beyond them (module docs).
    fn scan(&mut self) {
        if !self.learned {
            self.ends.fill(FloorEnd::Unknown);
            return;
        }
        let g = self.geometry;
        let p = self.params;
        let step = p.step;
        let ws = self.width.div_ceil(step);
        let Some((first, _)) = self.rows_for(0.01, p.max_range_m) else {
            self.ends.fill(FloorEnd::Unknown);
            return;
        };
        let bottom = (self.height - 1) / step * step;
        let depth = |y: usize| g.focal_px * g.height_m / (y as f32 - g.cy);
        let horizon = g.cy.floor().max(0.0) as usize;
        for ci in 0..ws {
            // What stands on the floor in this column looks, from its foot up, about as
            // unlike the floor as the surface above the horizon does (the same wall): a wall
            // that matches the floor's look in patches only ends the floor with fewer odd
            // rows than a plainly different one.
            let above = self.floor_share_above_horizon(ci);
            let standing = match above {
                Some(h) if h < HORIZON_SHARE => {
                    (STANDING_SHARE * (1.0 - h)).max(MIN_STANDING_SHARE)
                }
                _ => STANDING_SHARE,
            };
            let mut end = FloorEnd::Open;
            let (mut run, mut run_start) = (0usize, bottom);
            let mut y = bottom;
            while y >= first {
                let k = (y / step) * ws + ci;
                if self.floor_like[self.bin(k)] {
                    run = 0;
                } else {
                    if run == 0 {
                        run_start = y;
                    }
                    run += 1;
                    // Something standing on the floor hides it from its foot up to its top,
                    // at least up to the horizon for anything as tall as the camera: a patch
                    // of odd floor has floor above it again and ends nothing.
                    // Stereo sees floor beyond it in this column: nothing stands here
                    // (a tile of another shade, a rug), whatever it looks like.
                    let floor_beyond = self.stereo_floor[ci].saturating_add(step) <= run_start;
                    if run == p.run
                        && !floor_beyond
                        && self.stands(ci, run_start, horizon, standing)
                    {
                        end = FloorEnd::At(depth(run_start));
                        break;
                    }
                }
                if y < step {
                    break;
                }
                y -= step;
            }
            // The floor never shows above the horizon: a column that looks like floor there
            // too is a surface that looks like the floor (a wall, something up close), and
            // says nothing about where the floor ends.
            if end == FloorEnd::Open && above.is_some_and(|h| h >= HORIZON_SHARE) {
                end = FloorEnd::Unknown;
            }
            self.ends[ci] = end;
        }
    }

    /// Whether at least the share `standing` of the sampled rows from `foot` up to the
    /// horizon in sampled column `ci` do not look like floor: something stands there.
    fn stands(&self, ci: usize, foot: usize, horizon: usize, standing: f32) -> bool {
        let step = self.params.step;
        let ws = self.width.div_ceil(step);
        let (mut odd, mut n) = (0usize, 0usize);
        let mut y = foot;
        while y > horizon {
            n += 1;
            odd += usize::from(!self.floor_like[self.bin((y / step) * ws + ci)]);
            if y < step {
                break;
            }
            y -= step;
        }
        n == 0 || odd as f32 >= standing * n as f32
    }

    /// How much the few sampled rows just above the horizon look like floor in sampled
    /// column `ci`: the share of them that do in the column and its neighbours, or 1 when
    /// every one of the column's own does and every one of a neighbour's (the edge of a
    /// surface that looks like the floor is that surface); `None` when the horizon is at the
    /// image's top.
    fn floor_share_above_horizon(&self, ci: usize) -> Option<f32> {
        let step = self.params.step;
        let ws = self.width.div_ceil(step);
        let horizon = self.geometry.cy.floor();
        let rows = (1..=HORIZON_ROWS)
            .map(|i| horizon - (i * step) as f32)
            .filter(|&y| y >= 0.0)
            .map(|y| (y as usize) / step);
        let (c0, c1) = (ci.saturating_sub(1), (ci + 1).min(ws - 1));
        // Per column of the three: its samples, those that look like floor.
        let mut cols = [(0usize, 0usize); 3];
        for r in rows {
            for c in c0..=c1 {
                let col = &mut cols[c - c0];
                col.0 += 1;
                col.1 += usize::from(self.floor_like[self.bin(r * ws + c)]);
            }
        }
        let whole = |(n, floor): (usize, usize)| n > 0 && floor == n;
        let (n, floor) = cols.iter().fold((0, 0), |a, c| (a.0 + c.0, a.1 + c.1));
        let own = cols[ci - c0];
        let edge = whole(own)
            && cols
                .iter()
                .enumerate()
                .any(|(i, &c)| i != ci - c0 && whole(c));
        (n > 0).then(|| if edge { 1.0 } else { floor as f32 / n as f32 })
    }
}

fn finite_or_zero(v: f32) -> f32 {
    if v.is_finite() { v } else { 0.0 }
}
