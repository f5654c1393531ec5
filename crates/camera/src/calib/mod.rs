//! Stereo calibration files and rectification.
//!
//! Cheap webcams are neither distortion-free nor mounted exactly parallel, and a block
//! matcher only searches along rows. Rectification warps both images so that a point
//! appears on the same row in each and distortion is gone; after it, disparity is a
//! horizontal shift and depth is `focal * baseline / disparity`.
//!
//! # Files
//!
//! * **OpenCV FileStorage YAML** (what `tools/calibrate.py`, `cv2.FileStorage` and
//!   OpenCV's `stereo_calib` sample write): matrices `K1` (or `M1`), `D1`, `K2` (`M2`),
//!   `D2`, and either `R1`, `R2`, `P1`, `P2` (the rectification) or `R`, `T` (the right
//!   camera's pose relative to the left, from which the rectification is computed), or
//!   both, in which case the stored rectification is used. `image_width` and
//!   `image_height` (or `image_size: [w, h]`) give the calibrated size. Intrinsics and
//!   extrinsics may be split over two files, as `stereo_calib` does.
//! * **ROS camera_info YAML pairs** (one file per camera, as `camera_calibration`
//!   writes): `image_width`, `image_height`, `camera_matrix`, `distortion_model`,
//!   `distortion_coefficients`, `rectification_matrix`, `projection_matrix`.
//!
//! Every missing or malformed entry is an error naming the file and the key.
//!
//! # Lens model
//!
//! OpenCV's: plumb bob (`k1, k2, p1, p2[, k3]`, ROS `plumb_bob`) and the rational model
//! (`k1..k6`, ROS `rational_polynomial`). Thin-prism and tilt terms must be zero;
//! fisheye (`equidistant`) calibrations are refused.
//!
//! # Computing the rectification
//!
//! Without `R1..P2`, [`stereo_rectify`] computes them as OpenCV's `stereoRectify` does
//! 4.x does with its defaults (`flags = CALIB_ZERO_DISPARITY`, `alpha = -1`):
//! Bouguet's method (each camera turned by half the relative rotation, then both turned
//! so the baseline is the x axis), one focal length for both views (the mean of the two
//! vertical focal lengths), and one principal point for both (centring the undistorted
//! image corners), so that an object at infinity has disparity zero. It is checked
//! against numbers from OpenCV 4.14 in the tests. Only horizontal stereo (a baseline mostly along x) is accepted: the matcher
//! searches along rows.
//!
//! # Maps
//!
//! [`Rectifier`] builds, once, for every output pixel of each camera the source position
//! (through the rectifying rotation, the new camera matrix and the lens model, as
//! OpenCV's `initUndistortRectifyMap`), stored as fixed point with
//! [`REMAP_FRAC_BITS`] fraction bits, and applies it per frame with integer bilinear
//! interpolation; see [`remap`].

mod math;
pub mod remap;
pub mod yaml;

use std::path::{Path, PathBuf};

pub use math::{Mat3, Mat34, Vec3};
pub use remap::{REMAP_FRAC_BITS, Rectifier, RemapTable, remap_reference};

/// Errors in reading calibrations and building rectification maps.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CalibError {
    /// A file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        #[source]
        source: std::io::Error,
    },
    /// A file is not the YAML this reads.
    #[error("{what}: line {line}: {reason}")]
    Yaml {
        /// The file.
        what: String,
        /// The line.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// A required key is absent.
    #[error("{what}: missing `{key}`")]
    MissingKey {
        /// The file.
        what: String,
        /// The key (or keys, `K1` / `M1`).
        key: String,
    },
    /// A key holds the wrong thing.
    #[error("{what}: `{key}` {reason}")]
    BadKey {
        /// The file.
        what: String,
        /// The key.
        key: String,
        /// What is wrong.
        reason: String,
    },
    /// The parts do not fit together.
    #[error("{0}")]
    Inconsistent(String),
    /// Frames of a size the calibration cannot serve.
    #[error(
        "calibration is for {calib_width}x{calib_height} but frames are {width}x{height} (only the same size or the same aspect ratio, scaled, can be used)"
    )]
    SizeMismatch {
        /// Calibrated width.
        calib_width: usize,
        /// Calibrated height.
        calib_height: usize,
        /// Frame width.
        width: usize,
        /// Frame height.
        height: usize,
    },
    /// A frame handed to a map has the wrong size.
    #[error(
        "rectification map is for {expected_width}x{expected_height} frames, got {width}x{height}"
    )]
    FrameSize {
        /// Width the map wants.
        expected_width: usize,
        /// Height the map wants.
        expected_height: usize,
        /// Width given.
        width: usize,
        /// Height given.
        height: usize,
    },
}

/// Lens distortion in OpenCV's model (coefficients absent from the file are zero).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Distortion {
    /// Radial r^2.
    pub k1: f64,
    /// Radial r^4.
    pub k2: f64,
    /// Tangential.
    pub p1: f64,
    /// Tangential.
    pub p2: f64,
    /// Radial r^6.
    pub k3: f64,
    /// Rational denominator r^2.
    pub k4: f64,
    /// Rational denominator r^4.
    pub k5: f64,
    /// Rational denominator r^6.
    pub k6: f64,
}

impl Distortion {
    /// From OpenCV's coefficient order `k1 k2 p1 p2 [k3 [k4 k5 k6 [s1..s4 [tx ty]]]]`:
    /// 0, 4, 5 or 8 values, or 12 or 14 whose prism and tilt terms are zero.
    pub fn from_coefficients(c: &[f64]) -> Result<Self, String> {
        match c.len() {
            0 | 4 | 5 | 8 => {}
            12 | 14 if c[8..].iter().all(|v| *v == 0.0) => {}
            12 | 14 => return Err("has thin-prism or tilt terms, which are not supported".into()),
            n => return Err(format!("has {n} coefficients; expected 4, 5 or 8")),
        }
        if c.iter().any(|v| !v.is_finite()) {
            return Err("has a non-finite coefficient".into());
        }
        let g = |i: usize| c.get(i).copied().unwrap_or(0.0);
        Ok(Self {
            k1: g(0),
            k2: g(1),
            p1: g(2),
            p2: g(3),
            k3: g(4),
            k4: g(5),
            k5: g(6),
            k6: g(7),
        })
    }

    /// Whether every coefficient is zero.
    pub fn is_zero(&self) -> bool {
        *self == Self::default()
    }

    /// Maps an ideal normalised image point to where the lens puts it.
    pub fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let r2 = x * x + y * y;
        let r4 = r2 * r2;
        let r6 = r4 * r2;
        let kr = (1.0 + self.k1 * r2 + self.k2 * r4 + self.k3 * r6)
            / (1.0 + self.k4 * r2 + self.k5 * r4 + self.k6 * r6);
        let xy2 = 2.0 * x * y;
        (
            x * kr + self.p1 * xy2 + self.p2 * (r2 + 2.0 * x * x),
            y * kr + self.p1 * (r2 + 2.0 * y * y) + self.p2 * xy2,
        )
    }

    /// Inverts [`distort`](Distortion::distort) by OpenCV's fixed-point iteration
    /// (`undistortPoints` uses 5 iterations; more converge further).
    pub fn undistort(&self, xd: f64, yd: f64, iterations: usize) -> (f64, f64) {
        let (mut x, mut y) = (xd, yd);
        for _ in 0..iterations {
            let r2 = x * x + y * y;
            let icdist = (1.0 + ((self.k6 * r2 + self.k5) * r2 + self.k4) * r2)
                / (1.0 + ((self.k3 * r2 + self.k2) * r2 + self.k1) * r2);
            if icdist < 0.0 {
                return (xd, yd);
            }
            let dx = 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x);
            let dy = self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y;
            x = (xd - dx) * icdist;
            y = (yd - dy) * icdist;
        }
        (x, y)
    }
}

/// One camera's intrinsics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraModel {
    /// The camera matrix `[[fx, s, cx], [0, fy, cy], [0, 0, 1]]`.
    pub k: Mat3,
    /// Lens distortion.
    pub distortion: Distortion,
}

impl CameraModel {
    /// A distortion-free camera with focal length `f` and principal point `(cx, cy)`.
    pub fn ideal(f: f64, cx: f64, cy: f64) -> Self {
        Self {
            k: [[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]],
            distortion: Distortion::default(),
        }
    }

    /// Focal length in x, pixels.
    pub fn fx(&self) -> f64 {
        self.k[0][0]
    }
    /// Focal length in y, pixels.
    pub fn fy(&self) -> f64 {
        self.k[1][1]
    }
    /// Principal point x.
    pub fn cx(&self) -> f64 {
        self.k[0][2]
    }
    /// Principal point y.
    pub fn cy(&self) -> f64 {
        self.k[1][2]
    }

    /// Pixel -> ideal normalised point (undistorted), OpenCV's `undistortPoints`
    /// with `iterations` iterations and no rectification.
    pub fn undistort_pixel(&self, u: f64, v: f64, iterations: usize) -> (f64, f64) {
        let yd = (v - self.cy()) / self.fy();
        let xd = (u - self.cx() - self.k[0][1] * yd) / self.fx();
        self.distortion.undistort(xd, yd, iterations)
    }

    /// Ideal normalised point -> pixel, through the lens.
    pub fn project_normalized(&self, x: f64, y: f64) -> (f64, f64) {
        let (xd, yd) = self.distortion.distort(x, y);
        (
            self.fx() * xd + self.k[0][1] * yd + self.cx(),
            self.fy() * yd + self.cy(),
        )
    }
}

/// Pose of the right camera in the left camera's frame: `X_right = r * X_left + t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extrinsics {
    /// Rotation.
    pub r: Mat3,
    /// Translation, in the calibration's length unit (the chessboard square's).
    pub t: Vec3,
}

/// The rectifying rotations and new projection matrices, as `stereoRectify` returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rectification {
    /// Left rectifying rotation.
    pub r1: Mat3,
    /// Right rectifying rotation.
    pub r2: Mat3,
    /// Left projection in the rectified frame.
    pub p1: Mat34,
    /// Right projection; `p2[0][3] = -focal * baseline`.
    pub p2: Mat34,
}

impl Rectification {
    /// Focal length of the rectified views, pixels.
    pub fn focal_length(&self) -> f64 {
        self.p1[0][0]
    }

    /// Distance between the cameras, in the calibration's unit (positive when the right
    /// camera is to the right).
    pub fn baseline(&self) -> f64 {
        -self.p2[0][3] / self.p2[0][0]
    }

    /// Horizontal principal-point offset `cx2 - cx1`: zero with zero-disparity
    /// rectification; otherwise disparities are offset by it.
    pub fn disparity_offset(&self) -> f64 {
        self.p2[0][2] - self.p1[0][2]
    }
}

/// Everything a stereo calibration file can hold.
#[derive(Debug, Clone, PartialEq)]
pub struct StereoCalibration {
    /// The size the calibration was made at, if the file says.
    pub image_size: Option<(usize, usize)>,
    /// Left intrinsics.
    pub left: CameraModel,
    /// Right intrinsics.
    pub right: CameraModel,
    /// Relative pose, if the file has `R` and `T`.
    pub extrinsics: Option<Extrinsics>,
    /// Rectification, if the file has `R1, R2, P1, P2` (or both ROS files).
    pub rectification: Option<Rectification>,
    /// RMS reprojection error, if recorded.
    pub rms: Option<f64>,
}

fn read_file(path: &Path) -> Result<String, CalibError> {
    std::fs::read_to_string(path).map_err(|source| CalibError::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn parse_doc(text: &str, what: &str) -> Result<yaml::Node, CalibError> {
    yaml::parse(text).map_err(|e| CalibError::Yaml {
        what: what.to_string(),
        line: e.line,
        reason: e.reason,
    })
}

/// Reads matrices and numbers out of one parsed document, naming the file in errors.
struct Doc<'a> {
    what: &'a str,
    root: &'a yaml::Node,
}

impl<'a> Doc<'a> {
    fn bad(&self, key: &str, reason: impl Into<String>) -> CalibError {
        CalibError::BadKey {
            what: self.what.to_string(),
            key: key.to_string(),
            reason: reason.into(),
        }
    }

    fn missing(&self, key: &str) -> CalibError {
        CalibError::MissingKey {
            what: self.what.to_string(),
            key: key.to_string(),
        }
    }

    /// The first of `keys` present.
    fn find<'k>(&self, keys: &[&'k str]) -> Option<(&'k str, &'a yaml::Node)> {
        keys.iter().find_map(|k| self.root.get(k).map(|n| (*k, n)))
    }

    fn number(&self, key: &str, node: &yaml::Node) -> Result<f64, CalibError> {
        let s = node
            .as_scalar()
            .ok_or_else(|| self.bad(key, "must be a number"))?;
        parse_number(s).ok_or_else(|| self.bad(key, format!("`{s}` is not a number")))
    }

    fn opt_number(&self, keys: &[&str]) -> Result<Option<f64>, CalibError> {
        match self.find(keys) {
            Some((k, n)) => Ok(Some(self.number(k, n)?)),
            None => Ok(None),
        }
    }

    /// A matrix as `(rows, cols, data)`: an OpenCV/ROS mapping with rows, cols, data,
    /// or a plain sequence (one row).
    fn matrix(&self, key: &str, node: &yaml::Node) -> Result<(usize, usize, Vec<f64>), CalibError> {
        let (rows, cols, data) = match node {
            yaml::Node::Seq(items) => (1, items.len(), items),
            yaml::Node::Map(_) => {
                let dim = |k: &str| -> Result<usize, CalibError> {
                    let n = node
                        .get(k)
                        .ok_or_else(|| self.bad(key, format!("has no `{k}`")))?;
                    let v = self.number(&format!("{key}.{k}"), n)?;
                    if v < 0.0 || v.fract() != 0.0 || v > 64.0 {
                        return Err(self.bad(key, format!("has {k} = {v}")));
                    }
                    Ok(v as usize)
                };
                let data = match node.get("data") {
                    Some(yaml::Node::Seq(items)) => items,
                    Some(_) => return Err(self.bad(key, "`data` must be a [ ... ] list")),
                    None => return Err(self.bad(key, "has no `data`")),
                };
                (dim("rows")?, dim("cols")?, data)
            }
            yaml::Node::Scalar(_) => return Err(self.bad(key, "must be a matrix")),
        };
        if rows * cols != data.len() {
            return Err(self.bad(
                key,
                format!("says {rows}x{cols} but has {} values", data.len()),
            ));
        }
        let values = data
            .iter()
            .map(|n| self.number(key, n))
            .collect::<Result<Vec<_>, _>>()?;
        Ok((rows, cols, values))
    }

    fn fixed<const R: usize, const C: usize>(
        &self,
        keys: &[&str],
    ) -> Result<Option<[[f64; C]; R]>, CalibError> {
        let Some((key, node)) = self.find(keys) else {
            return Ok(None);
        };
        let (rows, cols, v) = self.matrix(key, node)?;
        // Vectors may be written as a row or a column.
        let shape_ok = (rows == R && cols == C)
            || (R == 1 && rows * cols == C)
            || (C == 1 && rows * cols == R);
        if !shape_ok {
            return Err(self.bad(key, format!("must be {R}x{C}, is {rows}x{cols}")));
        }
        let mut m = [[0.0; C]; R];
        for r in 0..R {
            for c in 0..C {
                m[r][c] = v[r * C + c];
            }
        }
        Ok(Some(m))
    }

    fn required<const R: usize, const C: usize>(
        &self,
        keys: &[&str],
    ) -> Result<[[f64; C]; R], CalibError> {
        self.fixed::<R, C>(keys)?
            .ok_or_else(|| self.missing(&keys.join("` or `")))
    }

    fn vector(&self, keys: &[&str]) -> Result<Option<(String, Vec<f64>)>, CalibError> {
        let Some((key, node)) = self.find(keys) else {
            return Ok(None);
        };
        let (rows, cols, v) = self.matrix(key, node)?;
        if rows > 1 && cols > 1 {
            return Err(self.bad(key, format!("must be a vector, is {rows}x{cols}")));
        }
        Ok(Some((key.to_string(), v)))
    }

    fn camera(&self, k_keys: &[&str], d_keys: &[&str]) -> Result<CameraModel, CalibError> {
        let k = self.required::<3, 3>(k_keys)?;
        let k_key = self.find(k_keys).map(|(k, _)| k).unwrap_or(k_keys[0]);
        check_camera_matrix(&k).map_err(|r| self.bad(k_key, r))?;
        let distortion = match self.vector(d_keys)? {
            Some((key, d)) => Distortion::from_coefficients(&d).map_err(|r| self.bad(&key, r))?,
            None => return Err(self.missing(&d_keys.join("` or `"))),
        };
        Ok(CameraModel { k, distortion })
    }

    fn rotation(&self, keys: &[&str]) -> Result<Option<Mat3>, CalibError> {
        let Some(r) = self.fixed::<3, 3>(keys)? else {
            return Ok(None);
        };
        let key = self.find(keys).map(|(k, _)| k).unwrap_or(keys[0]);
        check_rotation(&r).map_err(|reason| self.bad(key, reason))?;
        Ok(Some(r))
    }

    fn projection(&self, keys: &[&str]) -> Result<Option<Mat34>, CalibError> {
        let Some(p) = self.fixed::<3, 4>(keys)? else {
            return Ok(None);
        };
        let key = self.find(keys).map(|(k, _)| k).unwrap_or(keys[0]);
        let finite = p.iter().flatten().all(|v| v.is_finite());
        if !finite || p[0][0] <= 0.0 || p[1][1] <= 0.0 || (p[2][2] - 1.0).abs() > 1e-9 {
            return Err(self.bad(
                key,
                "is not a projection matrix [[f, 0, cx, tx], [0, f, cy, ty], [0, 0, 1, 0]]",
            ));
        }
        Ok(Some(p))
    }

    fn image_size(&self) -> Result<Option<(usize, usize)>, CalibError> {
        let w = self.opt_number(&["image_width"])?;
        let h = self.opt_number(&["image_height"])?;
        let size = match (w, h) {
            (Some(w), Some(h)) => Some((w, h, "image_width")),
            (None, None) => match self.vector(&["image_size", "imageSize"])? {
                Some((key, v)) if v.len() == 2 => Some((
                    v[0],
                    v[1],
                    if key == "image_size" {
                        "image_size"
                    } else {
                        "imageSize"
                    },
                )),
                Some((key, v)) => {
                    return Err(self.bad(
                        &key,
                        format!("must be [width, height], has {} values", v.len()),
                    ));
                }
                None => None,
            },
            (Some(_), None) => return Err(self.missing("image_height")),
            (None, Some(_)) => return Err(self.missing("image_width")),
        };
        match size {
            None => Ok(None),
            Some((w, h, key)) => {
                if w < 1.0
                    || h < 1.0
                    || w.fract() != 0.0
                    || h.fract() != 0.0
                    || w > 16384.0
                    || h > 16384.0
                {
                    return Err(self.bad(key, format!("gives an invalid size {w}x{h}")));
                }
                Ok(Some((w as usize, h as usize)))
            }
        }
    }
}

fn parse_number(s: &str) -> Option<f64> {
    let v = s.trim().parse::<f64>().ok()?;
    v.is_finite().then_some(v)
}

fn check_camera_matrix(k: &Mat3) -> Result<(), String> {
    let finite = k.iter().flatten().all(|v| v.is_finite());
    if !finite || k[0][0] <= 0.0 || k[1][1] <= 0.0 {
        return Err("is not a camera matrix (focal lengths must be positive)".into());
    }
    if k[1][0] != 0.0 || k[2][0] != 0.0 || k[2][1] != 0.0 || (k[2][2] - 1.0).abs() > 1e-9 {
        return Err("is not a camera matrix [[fx, s, cx], [0, fy, cy], [0, 0, 1]]".into());
    }
    Ok(())
}

fn check_rotation(r: &Mat3) -> Result<(), String> {
    if !r.iter().flatten().all(|v| v.is_finite()) {
        return Err("has a non-finite value".into());
    }
    let rtr = math::mul3(&math::transpose(r), r);
    let err = (0..3)
        .flat_map(|i| (0..3).map(move |j| (i, j)))
        .map(|(i, j)| (rtr[i][j] - if i == j { 1.0 } else { 0.0 }).abs())
        .fold(0.0, f64::max);
    if err > 1e-4 || math::det3(r) < 0.0 {
        return Err(format!(
            "is not a rotation matrix (|R'R - I| = {err:.2e}, det = {:.4})",
            math::det3(r)
        ));
    }
    Ok(())
}

/// One ROS camera_info file: intrinsics, rectification, projection, size.
type RosCamera = (CameraModel, Mat3, Mat34, Option<(usize, usize)>);

impl StereoCalibration {
    /// Reads a calibration from files: one or two OpenCV FileStorage files (two are
    /// merged, as `stereo_calib`'s `intrinsics.yml` + `extrinsics.yml`), or two ROS
    /// camera_info files (left, then right).
    pub fn load<P: AsRef<Path>>(paths: &[P]) -> Result<Self, CalibError> {
        match paths {
            [one] => {
                let p = one.as_ref();
                Self::from_opencv_yaml(&read_file(p)?, &p.display().to_string())
            }
            [a, b] => {
                let (a, b) = (a.as_ref(), b.as_ref());
                let (ta, tb) = (read_file(a)?, read_file(b)?);
                let (wa, wb) = (a.display().to_string(), b.display().to_string());
                let da = parse_doc(&ta, &wa)?;
                if da.get("camera_matrix").is_some() {
                    Self::from_ros_pair(&ta, &wa, &tb, &wb)
                } else {
                    let db = parse_doc(&tb, &wb)?;
                    let (yaml::Node::Map(mut ea), yaml::Node::Map(eb)) = (da, db) else {
                        return Err(CalibError::Inconsistent(
                            "calibration files must be mappings".into(),
                        ));
                    };
                    for (k, v) in eb {
                        if ea.iter().any(|(ka, _)| *ka == k) {
                            return Err(CalibError::Inconsistent(format!(
                                "`{k}` is in both {wa} and {wb}"
                            )));
                        }
                        ea.push((k, v));
                    }
                    Self::from_opencv_node(&yaml::Node::Map(ea), &format!("{wa} + {wb}"))
                }
            }
            _ => Err(CalibError::Inconsistent(format!(
                "give one OpenCV calibration file, two OpenCV files, or two ROS camera_info files (got {})",
                paths.len()
            ))),
        }
    }

    /// Parses OpenCV FileStorage YAML text; `what` names it in errors.
    pub fn from_opencv_yaml(text: &str, what: &str) -> Result<Self, CalibError> {
        Self::from_opencv_node(&parse_doc(text, what)?, what)
    }

    fn from_opencv_node(root: &yaml::Node, what: &str) -> Result<Self, CalibError> {
        let doc = Doc { what, root };
        let left = doc.camera(&["K1", "M1", "cameraMatrix1"], &["D1", "distCoeffs1"])?;
        let right = doc.camera(&["K2", "M2", "cameraMatrix2"], &["D2", "distCoeffs2"])?;
        let r = doc.rotation(&["R"])?;
        let t = doc.fixed::<3, 1>(&["T"])?;
        let extrinsics = match (r, t) {
            (Some(r), Some(t)) => Some(Extrinsics {
                r,
                t: [t[0][0], t[1][0], t[2][0]],
            }),
            (None, None) => None,
            (Some(_), None) => return Err(doc.missing("T")),
            (None, Some(_)) => return Err(doc.missing("R")),
        };
        let parts = (
            doc.rotation(&["R1"])?,
            doc.rotation(&["R2"])?,
            doc.projection(&["P1"])?,
            doc.projection(&["P2"])?,
        );
        let rectification = match parts {
            (Some(r1), Some(r2), Some(p1), Some(p2)) => Some(Rectification { r1, r2, p1, p2 }),
            (None, None, None, None) => None,
            (a, b, c, _) => {
                let key = if a.is_none() {
                    "R1"
                } else if b.is_none() {
                    "R2"
                } else if c.is_none() {
                    "P1"
                } else {
                    "P2"
                };
                return Err(doc.missing(key));
            }
        };
        if extrinsics.is_none() && rectification.is_none() {
            return Err(doc.missing("R1, R2, P1, P2` or `R, T"));
        }
        let cal = Self {
            image_size: doc.image_size()?,
            left,
            right,
            extrinsics,
            rectification,
            rms: doc.opt_number(&["rms", "RMS"])?,
        };
        cal.check_horizontal()?;
        Ok(cal)
    }

    /// Parses a pair of ROS camera_info YAML texts.
    pub fn from_ros_pair(
        left: &str,
        left_what: &str,
        right: &str,
        right_what: &str,
    ) -> Result<Self, CalibError> {
        let read = |text: &str, what: &str| -> Result<RosCamera, CalibError> {
            let root = parse_doc(text, what)?;
            let doc = Doc { what, root: &root };
            if let Some((_, n)) = doc.find(&["distortion_model"]) {
                let model = n.as_scalar().unwrap_or("");
                if !matches!(model, "plumb_bob" | "rational_polynomial" | "") {
                    return Err(doc.bad(
                        "distortion_model",
                        format!(
                            "`{model}` is not supported (use plumb_bob or rational_polynomial)"
                        ),
                    ));
                }
            }
            let cam = doc.camera(&["camera_matrix"], &["distortion_coefficients"])?;
            let r = doc
                .rotation(&["rectification_matrix"])?
                .ok_or_else(|| doc.missing("rectification_matrix"))?;
            let p = doc
                .projection(&["projection_matrix"])?
                .ok_or_else(|| doc.missing("projection_matrix"))?;
            let size = doc.image_size()?;
            Ok((cam, r, p, size))
        };
        let (lc, r1, p1, ls) = read(left, left_what)?;
        let (rc, r2, p2, rs) = read(right, right_what)?;
        if ls != rs {
            return Err(CalibError::Inconsistent(format!(
                "{left_what} is for {ls:?} but {right_what} is for {rs:?}"
            )));
        }
        let cal = Self {
            image_size: ls,
            left: lc,
            right: rc,
            extrinsics: None,
            rectification: Some(Rectification { r1, r2, p1, p2 }),
            rms: None,
        };
        cal.check_horizontal()?;
        Ok(cal)
    }

    fn check_horizontal(&self) -> Result<(), CalibError> {
        if let Some(rect) = &self.rectification {
            if rect.p2[1][3].abs() > rect.p2[0][3].abs() {
                return Err(CalibError::Inconsistent(
                    "P2 describes vertical stereo (a baseline along y); stereopilot matches along rows only".into(),
                ));
            }
            if rect.p2[0][3] == 0.0 {
                return Err(CalibError::Inconsistent(
                    "P2 has no baseline (P2[0][3] = 0)".into(),
                ));
            }
        }
        if let Some(e) = &self.extrinsics
            && e.t[0].abs() <= e.t[1].abs()
        {
            return Err(CalibError::Inconsistent(format!(
                "T = {:?} is mostly vertical; stereopilot matches along rows only",
                e.t
            )));
        }
        Ok(())
    }

    /// The stored rectification, or one computed by [`stereo_rectify`] for this size.
    pub fn rectification_for(
        &self,
        width: usize,
        height: usize,
    ) -> Result<Rectification, CalibError> {
        if let Some(r) = self.rectification {
            return Ok(r);
        }
        let e = self.extrinsics.ok_or_else(|| {
            CalibError::Inconsistent("calibration has neither R1..P2 nor R, T".into())
        })?;
        Ok(stereo_rectify(&self.left, &self.right, (width, height), &e))
    }

    /// This calibration for frames of another size with the same aspect ratio (a
    /// 640x480 calibration used at 320x240): focal lengths, principal points and
    /// projection matrices scaled, with the pixel-centre convention kept.
    pub fn scaled_to(&self, width: usize, height: usize) -> Result<Self, CalibError> {
        let Some((cw, ch)) = self.image_size else {
            return Ok(self.clone());
        };
        if (cw, ch) == (width, height) {
            return Ok(self.clone());
        }
        let (sx, sy) = (width as f64 / cw as f64, height as f64 / ch as f64);
        if (sx - sy).abs() > 1e-9 * sx.max(sy) || width * ch != height * cw {
            return Err(CalibError::SizeMismatch {
                calib_width: cw,
                calib_height: ch,
                width,
                height,
            });
        }
        let s = sx;
        // Pixel centres: a point at pixel coordinate u maps to (u + 0.5) * s - 0.5.
        let scale_k = |k: &Mat3| -> Mat3 {
            [
                [k[0][0] * s, k[0][1] * s, (k[0][2] + 0.5) * s - 0.5],
                [0.0, k[1][1] * s, (k[1][2] + 0.5) * s - 0.5],
                [0.0, 0.0, 1.0],
            ]
        };
        let scale_p = |p: &Mat34| -> Mat34 {
            [
                [
                    p[0][0] * s,
                    p[0][1] * s,
                    (p[0][2] + 0.5) * s - 0.5,
                    p[0][3] * s,
                ],
                [
                    p[1][0] * s,
                    p[1][1] * s,
                    (p[1][2] + 0.5) * s - 0.5,
                    p[1][3] * s,
                ],
                p[2],
            ]
        };
        let mut out = self.clone();
        out.image_size = Some((width, height));
        out.left.k = scale_k(&self.left.k);
        out.right.k = scale_k(&self.right.k);
        out.rectification = self.rectification.map(|r| Rectification {
            p1: scale_p(&r.p1),
            p2: scale_p(&r.p2),
            ..r
        });
        Ok(out)
    }
}

/// Bouguet rectification as OpenCV's `stereoRectify(K1, D1, K2, D2, size, R, T,
/// flags = CALIB_ZERO_DISPARITY, alpha = -1)`. See the module docs.
pub fn stereo_rectify(
    left: &CameraModel,
    right: &CameraModel,
    size: (usize, usize),
    extrinsics: &Extrinsics,
) -> Rectification {
    use math::*;
    let (nx, ny) = (size.0 as f64, size.1 as f64);
    // Turn each camera by half the relative rotation so both look the same way.
    let om = rodrigues_from_matrix(&extrinsics.r);
    let r_r = rodrigues_to_matrix(&scale3(&om, -0.5));
    let t = mul3v(&r_r, &extrinsics.t);
    // Then turn both so that the baseline lies along x.
    let idx = if t[0].abs() > t[1].abs() { 0 } else { 1 };
    let c = t[idx];
    let nt = norm3(&t);
    let mut uu = [0.0; 3];
    uu[idx] = if c > 0.0 { 1.0 } else { -1.0 };
    let mut ww = cross3(&t, &uu);
    let nw = norm3(&ww);
    if nw > 0.0 {
        ww = scale3(&ww, (c.abs() / nt).acos() / nw);
    }
    let w_r = rodrigues_to_matrix(&ww);
    let r1 = mul3(&w_r, &transpose(&r_r));
    let r2 = mul3(&w_r, &r_r);
    let t_new = mul3v(&r2, &extrinsics.t);

    // One focal length for both: the mean of the focal lengths across the baseline
    // (OpenCV 4's choice; 3.x took the smaller one, shrunk for barrel distortion).
    let fc_new = (left.k[idx ^ 1][idx ^ 1] + right.k[idx ^ 1][idx ^ 1]) / 2.0;

    // Principal points: centre the undistorted, rotated image corners.
    let mut cc = [[0.0f64; 2]; 2];
    for (k, (cam, rk)) in [(left, &r1), (right, &r2)].into_iter().enumerate() {
        let mut sum = [0.0; 2];
        for i in 0..4 {
            let u = (i % 2) as f64 * (nx - 1.0);
            let v = (i / 2) as f64 * (ny - 1.0);
            let (x, y) = cam.undistort_pixel(u, v, 5);
            let p = mul3v(rk, &[x, y, 1.0]);
            sum[0] += fc_new * p[0] / p[2];
            sum[1] += fc_new * p[1] / p[2];
        }
        cc[k] = [
            (nx - 1.0) / 2.0 - sum[0] / 4.0,
            (ny - 1.0) / 2.0 - sum[1] / 4.0,
        ];
    }
    // CALIB_ZERO_DISPARITY: one principal point for both views.
    let mean = [(cc[0][0] + cc[1][0]) * 0.5, (cc[0][1] + cc[1][1]) * 0.5];
    let p = |tx: f64, ty: f64| -> Mat34 {
        [
            [fc_new, 0.0, mean[0], tx],
            [0.0, fc_new, mean[1], ty],
            [0.0, 0.0, 1.0, 0.0],
        ]
    };
    let mut p2 = p(0.0, 0.0);
    p2[idx][3] = t_new[idx] * fc_new;
    Rectification {
        r1,
        r2,
        p1: p(0.0, 0.0),
        p2,
    }
}
