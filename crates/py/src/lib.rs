//! `stereopilot._native`: the Rust half of the Python package.
//!
//! The Python modules (`python/stereopilot/`) hold the shapes Python users expect
//! (dataclasses, the OpenCV-style wrappers, the benchmark); this module holds only what must
//! be native: the matcher, the decision, the motor byte, scene files and scoring. It adds no
//! behaviour of its own: every setting goes through `stereo::method`, the very code the
//! command line's flags go through, so a keyword and its flag mean and refuse the same.
//!
//! Errors are Python exceptions, never a panic across the boundary: bad settings and bad
//! arrays raise `ValueError` (with the command line's message where there is one), files
//! that cannot be read `OSError`.
//!
//! Arrays: images are `uint8` HxW (any strides) or HxWx3 (`color="bgr"` or `"rgb"`); rows
//! whose pixels are adjacent are matched in place, anything else (a transposed view, a
//! column step, colour) is first copied into the matcher's own buffer, sized once per image
//! size. Disparities are `float32` HxW with NaN where invalid.

use std::sync::Mutex;

use numpy::ndarray::{ArrayView2, ArrayView3};
use numpy::{
    PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use stereo::method::{Choice, Overrides, Preset, describe};
use stereo::{Cost, DisparityMap, ImageView, MatchParams, Mode, Prefilter, Subpixel, is_valid};
use stereopilot_device::{AnyMatcher, Device, DeviceError};

pyo3::create_exception!(
    _native,
    DeviceUnavailable,
    PyRuntimeError,
    "The device asked for cannot match here: the GPU in a build without the gpu feature, or no GPU adapter at all."
);

/// A device refusal as Python sees it, its message after `what`: [`DeviceUnavailable`]
/// where the device is missing (not compiled in, no adapter), ValueError for settings or
/// sizes it cannot match, RuntimeError for a device lost while matching.
fn device_error(what: &str, e: DeviceError) -> PyErr {
    // (The GPU's refusals name the command line's flag.)
    let msg = format!("{what}{e}").replace("--device cpu", "device=\"cpu\"");
    if matches!(e, DeviceError::NotBuilt) {
        return DeviceUnavailable::new_err(format!(
            "{msg}: device=\"gpu\" needs the package built with `maturin build --features gpu`"
        ));
    }
    if e.is_no_adapter() {
        return DeviceUnavailable::new_err(msg);
    }
    if e.is_bad_input() {
        value_error(msg)
    } else {
        PyRuntimeError::new_err(msg)
    }
}

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A whole number in a flag's type, refused as the flag would be.
fn whole<T: TryFrom<i64>>(flag: &str, v: Option<i64>) -> PyResult<Option<T>> {
    v.map(|v| {
        T::try_from(v).map_err(|_| {
            value_error(format!(
                "--{flag} {v}: out of range for this setting (see stereopilot --help)"
            ))
        })
    })
    .transpose()
}

fn choice<T: Choice>(v: Option<&str>) -> PyResult<Option<T>> {
    v.map(|s| T::parse(s).map_err(value_error)).transpose()
}

/// How an image's pixels are laid out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Color {
    Gray,
    Bgr,
    Rgb,
}

/// The scratch that goes with one image size: the matcher, its map, and the two copies for
/// inputs that cannot be matched in place.
struct Sized_ {
    matcher: AnyMatcher,
    map: DisparityMap,
    left: Vec<u8>,
    right: Vec<u8>,
}

/// A stereo matcher with the command line's settings.
///
/// `Matcher(preset="balanced", max_disp=64, min_disp=0, **overrides)`: every keyword is a
/// `stereopilot` matching flag (`lr_check` is `--lr-check`) with the same values; a keyword
/// left at None keeps the preset's value (`preset=None`: the library defaults). The settings
/// are validated here: a bad one raises ValueError with the command line's message. Buffers
/// are sized on the first `compute` of an image size and reused, so a Matcher reused across
/// frames allocates nothing but its result (nothing with `out=`). `compute` releases the
/// GIL; use one Matcher per thread (a second thread computing on the same Matcher at once
/// gets a RuntimeError).
#[pyclass(module = "stereopilot._native", name = "Matcher")]
struct PyMatcher {
    params: MatchParams,
    threads: usize,
    device: Device,
    preset: Option<Preset>,
    state: Mutex<Option<Sized_>>,
}

/// One input image, checked and borrowed; where its rows are not byte-contiguous, the
/// pixels are copied (or converted from colour) by [`Input::fill`].
enum Input<'a> {
    /// Rows of adjacent bytes, `stride` apart.
    InPlace {
        data: &'a [u8],
        stride: usize,
    },
    Gray(ArrayView2<'a, u8>),
    Color(ArrayView3<'a, u8>, Color),
}

impl Input<'_> {
    fn needs_copy(&self) -> bool {
        !matches!(self, Input::InPlace { .. })
    }

    /// Writes the grey pixels, row-major, into `buf` (`width * height` bytes).
    fn fill(&self, buf: &mut [u8], width: usize) {
        match self {
            Input::InPlace { .. } => {}
            Input::Gray(a) => {
                for (row, out) in a.rows().into_iter().zip(buf.chunks_exact_mut(width)) {
                    for (o, v) in out.iter_mut().zip(row.iter()) {
                        *o = *v;
                    }
                }
            }
            Input::Color(a, order) => {
                let (r, b) = if *order == Color::Bgr { (2, 0) } else { (0, 2) };
                for (plane, out) in a.outer_iter().zip(buf.chunks_exact_mut(width)) {
                    for (o, px) in out.iter_mut().zip(plane.outer_iter()) {
                        *o = stereo::luma601(px[r], px[1], px[b]);
                    }
                }
            }
        }
    }

    fn view<'b>(&'b self, copy: &'b [u8], w: usize, h: usize) -> ImageView<'b> {
        let r = match self {
            Input::InPlace { data, stride } => ImageView::new(data, w, h, *stride),
            _ => ImageView::new(copy, w, h, w),
        };
        r.expect("the geometry was checked")
    }
}

/// Checks one image argument: a numpy `uint8` array, HxW, or HxWx3 with a colour order.
/// Returns its height, width and a borrow that keeps numpy from handing it to a writer.
fn image<'py>(
    what: &str,
    obj: &Bound<'py, PyAny>,
    color: Color,
) -> PyResult<(usize, usize, PyReadonlyArrayDyn<'py, u8>)> {
    let untyped = obj.cast::<PyUntypedArray>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{what}: expected a numpy array, got {}",
            obj.get_type().name().map_or("?".into(), |n| n.to_string())
        ))
    })?;
    let dtype = untyped.dtype();
    let typed = obj.cast::<PyArrayDyn<u8>>().map_err(|_| {
        value_error(format!(
            "{what}: expected a uint8 image, got dtype {}",
            dtype.str().map_or("?".into(), |s| s.to_string())
        ))
    })?;
    let shape = untyped.shape().to_vec();
    match (shape.as_slice(), color) {
        ([h, w], Color::Gray) | ([h, w, 3], Color::Bgr | Color::Rgb) => {
            if *h == 0 || *w == 0 {
                return Err(value_error(format!("{what}: empty image {w}x{h}")));
            }
            let ro = typed
                .try_readonly()
                .map_err(|e| PyRuntimeError::new_err(format!("{what}: {e}")))?;
            Ok((*h, *w, ro))
        }
        ([_, _], _) => Err(value_error(format!(
            "{what}: a grey HxW image takes no color (give color=None)"
        ))),
        ([_, _, 3], Color::Gray) => Err(value_error(format!(
            "{what}: an HxWx3 image needs color='bgr' (as cv2.imread gives) or 'rgb'"
        ))),
        (s, _) => Err(value_error(format!(
            "{what}: expected an HxW grey or HxWx3 colour image, got shape {s:?}"
        ))),
    }
}

/// The borrowed pixels of a checked image, in place where its rows are byte-contiguous.
fn input<'a>(a: &'a PyReadonlyArrayDyn<'_, u8>, color: Color) -> Input<'a> {
    let v = a.as_array();
    if color != Color::Gray {
        let v3 = v.into_dimensionality().expect("checked: three dimensions");
        return Input::Color(v3, color);
    }
    let v2: ArrayView2<u8> = v.into_dimensionality().expect("checked: two dimensions");
    let (h, w) = v2.dim();
    let s = v2.strides();
    let stride = s[0];
    if (s[1] == 1 || w == 1) && (stride >= w as isize || h == 1) {
        let stride = if h == 1 { w } else { stride as usize };
        let len = (h - 1) * stride + w;
        // SAFETY: numpy guarantees every element of the array lies in its buffer; rows
        // `stride` bytes apart with adjacent pixels put the first row's first byte and the
        // last row's last byte in it, and the bytes between belong to the same buffer. The
        // readonly borrow `a` outlives the slice.
        let data = unsafe { std::slice::from_raw_parts(v2.as_ptr(), len) };
        return Input::InPlace { data, stride };
    }
    Input::Gray(v2)
}

fn parse_color(color: Option<&str>) -> PyResult<Color> {
    match color {
        None => Ok(Color::Gray),
        Some("bgr") => Ok(Color::Bgr),
        Some("rgb") => Ok(Color::Rgb),
        Some(c) => Err(value_error(format!(
            "color {c:?}: expected 'bgr', 'rgb' or None (grey)"
        ))),
    }
}

/// What a compute did away from the interpreter.
enum Done {
    Ok,
    Busy,
    /// Building the matcher for this size, or matching, failed.
    Failed(String, DeviceError),
}

/// `compute`'s arguments, checked: the size, the borrowed images and the output array.
struct Checked<'py> {
    h: usize,
    w: usize,
    l: PyReadonlyArrayDyn<'py, u8>,
    r: PyReadonlyArrayDyn<'py, u8>,
    out: Bound<'py, PyArray2<f32>>,
    color: Color,
}

fn checked<'py>(
    py: Python<'py>,
    left: &Bound<'py, PyAny>,
    right: &Bound<'py, PyAny>,
    out: Option<&Bound<'py, PyAny>>,
    color: Option<&str>,
) -> PyResult<Checked<'py>> {
    let color = parse_color(color)?;
    let (h, w, l) = image("left", left, color)?;
    let (hr, wr, r) = image("right", right, color)?;
    if (h, w) != (hr, wr) {
        return Err(value_error(format!(
            "left is {w}x{h} but right is {wr}x{hr}: a pair has one size"
        )));
    }
    let out = match out {
        Some(o) => {
            let a = o.cast::<PyArray2<f32>>().map_err(|_| {
                value_error(
                    "out: expected a float32 HxW array (numpy.empty((h, w), numpy.float32))",
                )
            })?;
            if a.shape() != [h, w] {
                return Err(value_error(format!(
                    "out: shape {:?}, the images are {h}x{w} (HxW)",
                    a.shape()
                )));
            }
            if !a.is_c_contiguous() {
                return Err(value_error("out: must be C-contiguous"));
            }
            a.clone()
        }
        None => PyArray2::<f32>::zeros(py, [h, w], false),
    };
    Ok(Checked {
        h,
        w,
        l,
        r,
        out,
        color,
    })
}

#[pymethods]
impl PyMatcher {
    #[new]
    #[pyo3(signature = (
        preset = Some("balanced"), max_disp = 64, min_disp = 0, *, cost = None, census = None,
        prefilter = None, window = None, mode = None, texture = None, widen = None,
        uniqueness = None, subpixel = None, lr_check = None, speckle_size = None,
        speckle_range = None, fill = None, segments = None, seg_k = None, seg_min_size = None,
        seg_reach = None, seg_max_measured = None, seg_min_inliers = None, seg_share = None,
        seg_tolerance = None, p1 = None, p2 = None, paths = None, threads = 1, device = "cpu"
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        preset: Option<&str>,
        max_disp: i64,
        min_disp: i64,
        cost: Option<&str>,
        census: Option<String>,
        prefilter: Option<&str>,
        window: Option<i64>,
        mode: Option<&str>,
        texture: Option<f64>,
        widen: Option<i64>,
        uniqueness: Option<i64>,
        subpixel: Option<&str>,
        lr_check: Option<i64>,
        speckle_size: Option<i64>,
        speckle_range: Option<f64>,
        fill: Option<bool>,
        segments: Option<bool>,
        seg_k: Option<i64>,
        seg_min_size: Option<i64>,
        seg_reach: Option<i64>,
        seg_max_measured: Option<f64>,
        seg_min_inliers: Option<i64>,
        seg_share: Option<f64>,
        seg_tolerance: Option<f64>,
        p1: Option<i64>,
        p2: Option<i64>,
        paths: Option<i64>,
        threads: i64,
        device: &str,
    ) -> PyResult<Self> {
        let device: Device = device.parse().map_err(value_error)?;
        if !(1..=256).contains(&threads) {
            return Err(value_error(format!(
                "--threads {threads}: expected 1 to 256"
            )));
        }
        let f = |v: Option<f64>| v.map(|v| v as f32);
        let preset = choice::<Preset>(preset)?;
        let o = Overrides {
            preset,
            cost: choice::<Cost>(cost)?,
            census,
            prefilter: choice::<Prefilter>(prefilter)?,
            window: whole("window", window)?,
            min_disp: whole("min-disp", Some(min_disp))?,
            max_disp: whole("max-disp", Some(max_disp))?,
            mode: choice::<Mode>(mode)?,
            texture: f(texture),
            widen: whole("widen", widen)?,
            uniqueness: whole("uniqueness", uniqueness)?,
            subpixel: choice::<Subpixel>(subpixel)?,
            lr_check: whole("lr-check", lr_check)?,
            speckle_size: whole("speckle-size", speckle_size)?,
            speckle_range: f(speckle_range),
            fill,
            segments,
            seg_k: whole("seg-k", seg_k)?,
            seg_min_size: whole("seg-min-size", seg_min_size)?,
            seg_reach: whole("seg-reach", seg_reach)?,
            seg_max_measured: f(seg_max_measured),
            seg_min_inliers: whole("seg-min-inliers", seg_min_inliers)?,
            seg_share: f(seg_share),
            seg_tolerance: f(seg_tolerance),
            p1: whole("p1", p1)?,
            p2: whole("p2", p2)?,
            paths: whole("paths", paths)?,
        };
        let params = o.params(64).map_err(value_error)?;
        // Everything that does not depend on the image size is refused now: at this probe
        // size (as wide as the range plus a window, a window high) every size check passes.
        let n = params.window.size();
        params
            .validate_for(params.range.max() as usize + n, n)
            .map_err(value_error)?;
        // The device: compiled in, able to match these settings, and (the GPU) an adapter.
        stereopilot_device::check_params(device, &params).map_err(|e| device_error("", e))?;
        stereopilot_device::probe(device).map_err(|e| device_error("", e))?;
        Ok(Self {
            params,
            threads: threads as usize,
            device,
            preset,
            state: Mutex::new(None),
        })
    }

    /// Matches a rectified pair: left-image disparities, float32 HxW, NaN where invalid.
    #[pyo3(signature = (left, right, out = None, color = None))]
    fn compute<'py>(
        &self,
        py: Python<'py>,
        left: &Bound<'py, PyAny>,
        right: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
        color: Option<&str>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let Checked {
            h,
            w,
            l,
            r,
            out,
            color,
        } = checked(py, left, right, out, color)?;
        let mut o = out
            .try_readwrite()
            .map_err(|e| value_error(format!("out: {e}")))?;
        let dst = o.as_slice_mut().expect("checked: contiguous");
        let (li, ri) = (input(&l, color), input(&r, color));
        let (params, threads, device) = (self.params, self.threads, self.device);
        let state = &self.state;
        let done = py.detach(|| {
            let Ok(mut guard) = state.try_lock() else {
                return Done::Busy;
            };
            if guard.as_ref().is_none_or(|s| s.matcher.size() != (w, h)) {
                // Dropped first, so two sizes' buffers are never held at once.
                *guard = None;
                match AnyMatcher::new(device, params, w, h, threads) {
                    Ok(m) => {
                        let copy = |on: bool| if on { vec![0; w * h] } else { Vec::new() };
                        *guard = Some(Sized_ {
                            matcher: m,
                            map: DisparityMap::new(w, h),
                            left: copy(true),
                            right: copy(true),
                        });
                    }
                    Err(e) => return Done::Failed(format!("{w}x{h} images: "), e),
                }
            }
            let s = guard.as_mut().expect("built above");
            if li.needs_copy() {
                li.fill(&mut s.left, w);
            }
            if ri.needs_copy() {
                ri.fill(&mut s.right, w);
            }
            let (lv, rv) = (li.view(&s.left, w, h), ri.view(&s.right, w, h));
            if let Err(e) = s.matcher.compute(&lv, &rv, &mut s.map) {
                return Done::Failed(String::new(), e);
            }
            for (o, d) in dst.iter_mut().zip(s.map.as_slice()) {
                *o = if is_valid(*d) { *d } else { f32::NAN };
            }
            Done::Ok
        });
        drop(o);
        match done {
            Done::Ok => Ok(out.into_any()),
            Done::Busy => Err(PyRuntimeError::new_err(
                "this Matcher is computing in another thread: use one Matcher per thread",
            )),
            Done::Failed(what, e) => Err(device_error(&what, e)),
        }
    }

    /// Only what `compute` does besides matching (the argument checks, the borrows, the GIL
    /// released and taken back, the lock): to time the call overhead.
    #[pyo3(signature = (left, right, out = None, color = None))]
    fn _checks<'py>(
        &self,
        py: Python<'py>,
        left: &Bound<'py, PyAny>,
        right: &Bound<'py, PyAny>,
        out: Option<&Bound<'py, PyAny>>,
        color: Option<&str>,
    ) -> PyResult<()> {
        let c = checked(py, left, right, out, color)?;
        let mut o = c
            .out
            .try_readwrite()
            .map_err(|e| value_error(format!("out: {e}")))?;
        let dst = o.as_slice_mut().expect("checked: contiguous");
        let (li, ri) = (input(&c.l, c.color), input(&c.r, c.color));
        let state = &self.state;
        py.detach(|| {
            let guard = state.try_lock();
            std::hint::black_box((guard.is_ok(), li.needs_copy(), ri.needs_copy(), dst.len()));
        });
        Ok(())
    }

    /// The settings, as the command line's `describe` names them, e.g.
    /// `dense census 5x5 9x9 +subpixel +lr +speckle +fill`.
    #[getter]
    fn method(&self) -> String {
        describe(&self.params)
    }

    /// The smallest disparity searched.
    #[getter]
    fn min_disp(&self) -> u32 {
        self.params.range.min()
    }

    /// One past the largest disparity searched.
    #[getter]
    fn max_disp(&self) -> u32 {
        self.params.range.max()
    }

    /// The preset the settings started from (None: the library defaults).
    #[getter]
    fn preset(&self) -> Option<&'static str> {
        self.preset.map(Preset::name)
    }

    /// Matching threads (the matcher's own pool; 1: none; unused on the GPU).
    #[getter]
    fn threads(&self) -> usize {
        self.threads
    }

    /// Where it matches: "cpu" or "gpu".
    #[getter]
    fn device(&self) -> &'static str {
        self.device.name()
    }

    /// Where the last image size's matcher runs: "N thread(s)", or the GPU adapter and its
    /// kind (lavapipe says `llvmpipe ... Cpu`: a software driver, whose times are no GPU's);
    /// None before the first compute.
    #[getter]
    fn runs_on(&self) -> PyResult<Option<String>> {
        let guard = self.state.try_lock().map_err(|_| {
            PyRuntimeError::new_err(
                "this Matcher is computing in another thread: use one Matcher per thread",
            )
        })?;
        Ok(guard.as_ref().map(|s| s.matcher.runs_on()))
    }

    fn __repr__(&self) -> String {
        format!(
            "stereopilot.Matcher({}, disparities {}..{}, {})",
            describe(&self.params),
            self.params.range.min(),
            self.params.range.max(),
            match self.device {
                Device::Cpu => format!("{} thread(s)", self.threads),
                Device::Gpu => "on the GPU".to_string(),
            }
        )
    }
}

/// A disparity array (float32 HxW, NaN or any negative where invalid) as a map.
fn disparity_map(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<DisparityMap> {
    let a = obj.cast::<PyArray2<f32>>().map_err(|_| {
        value_error(format!(
            "{what}: expected a float32 HxW array (numpy.asarray(d, numpy.float32))"
        ))
    })?;
    let (h, w) = (a.shape()[0], a.shape()[1]);
    if h == 0 || w == 0 {
        return Err(value_error(format!("{what}: empty map {w}x{h}")));
    }
    let ro = a.try_readonly().map_err(|e| value_error(e.to_string()))?;
    let data: Vec<f32> = ro
        .as_array()
        .iter()
        .map(|&d| if is_valid(d) { d } else { stereo::INVALID })
        .collect();
    Ok(DisparityMap::from_vec(w, h, data).expect("h * w values"))
}

fn to_numpy<'py>(py: Python<'py>, map: &DisparityMap) -> Bound<'py, PyArray2<f32>> {
    let (w, h) = (map.width(), map.height());
    let flat: Vec<f32> = map
        .as_slice()
        .iter()
        .map(|&d| if is_valid(d) { d } else { f32::NAN })
        .collect();
    PyArray1::from_vec(py, flat)
        .reshape([h, w])
        .expect("h * w values")
}

fn gray_to_numpy<'py>(py: Python<'py>, img: &stereo::GrayImage) -> Bound<'py, PyArray2<u8>> {
    PyArray1::from_slice(py, img.as_bytes())
        .reshape([img.height(), img.width()])
        .expect("h * w values")
}

/// The motor byte for two wheel speeds (-8 to 7 each).
#[pyfunction]
#[pyo3(signature = (left_speed, right_speed, order = "left-right"))]
fn encode(left_speed: i64, right_speed: i64, order: &str) -> PyResult<u8> {
    let order: motor::NibbleOrder = order.parse().map_err(value_error)?;
    let clamp = |v: i64| i32::try_from(v).unwrap_or(if v < 0 { i32::MIN } else { i32::MAX });
    let c = motor::Command::new(clamp(left_speed), clamp(right_speed)).map_err(value_error)?;
    Ok(c.encode(order))
}

/// One decision on one map, as `stereopilot decide --json` gives it (a dict).
#[pyfunction]
#[pyo3(signature = (disparity, max_disp, policy = "default", close = 0.8, rows = (0.0, 1.0),
    when_blind = "turn", order = "left-right"))]
#[allow(clippy::too_many_arguments)]
fn decide<'py>(
    py: Python<'py>,
    disparity: &Bound<'py, PyAny>,
    max_disp: f64,
    policy: &str,
    close: f64,
    rows: (f64, f64),
    when_blind: &str,
    order: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let policy: avoid::Policy = policy.parse().map_err(value_error)?;
    let order: motor::NibbleOrder = order.parse().map_err(value_error)?;
    let (top, bottom) = (rows.0 as f32, rows.1 as f32);
    if !(0.0 <= top && top < bottom && bottom <= 1.0) {
        return Err(value_error(format!(
            "rows {}..{}: need 0 <= TOP < BOTTOM <= 1",
            rows.0, rows.1
        )));
    }
    let turn_when_blind = match when_blind {
        "turn" => true,
        "stop" => false,
        other => {
            return Err(value_error(format!(
                "when_blind {other:?}: expected 'turn' or 'stop'"
            )));
        }
    };
    let params = avoid::DecisionParams {
        policy,
        close_fraction: close as f32,
        rows: avoid::RowBand { top, bottom },
        turn_when_blind,
        ..Default::default()
    };
    let mut decider = params.build().map_err(value_error)?;
    let map = disparity_map(disparity, "disparity")?;
    let view =
        avoid::DisparityView::new(map.as_slice(), map.width(), map.height(), max_disp as f32)
            .map_err(value_error)?;
    let outcome = decider.decide(&view).map_err(value_error)?;
    let s = outcome.speeds;
    let byte = motor::Command::new(s.left.into(), s.right.into())
        .map_err(|e| PyRuntimeError::new_err(format!("policy gave an invalid speed: {e}")))?
        .encode(order);
    let d = PyDict::new(py);
    d.set_item("decision", outcome.decision.as_str())?;
    d.set_item("byte", byte)?;
    d.set_item("left", s.left)?;
    d.set_item("right", s.right)?;
    let regions = outcome
        .regions
        .iter()
        .map(|r| -> PyResult<Bound<'py, PyDict>> {
            let g = PyDict::new(py);
            g.set_item("columns", (r.columns.start, r.columns.end))?;
            g.set_item("pixels", r.pixels)?;
            g.set_item("valid_share", r.valid_share)?;
            g.set_item("close_share", r.close_share)?;
            g.set_item("nearest", r.nearest)?;
            g.set_item("near", r.near)?;
            g.set_item("close", r.close)?;
            Ok(g)
        })
        .collect::<PyResult<Vec<_>>>()?;
    d.set_item("regions", regions)?;
    Ok(d)
}

/// A MiddEval3 scene folder as a dict of arrays: name, left, right, truth (NaN unknown),
/// mask, ndisp.
#[pyfunction]
fn load_scene<'py>(py: Python<'py>, path: std::path::PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let s = py
        .detach(|| stereopilot_io::Scene::load(&path))
        .map_err(|e| PyOSError::new_err(e.to_string()))?;
    let d = PyDict::new(py);
    d.set_item("name", &s.name)?;
    d.set_item("left", gray_to_numpy(py, &s.left))?;
    d.set_item("right", gray_to_numpy(py, &s.right))?;
    d.set_item("truth", to_numpy(py, &s.truth))?;
    d.set_item("mask", gray_to_numpy(py, &s.mask))?;
    d.set_item("ndisp", s.calib.ndisp)?;
    Ok(d)
}

/// The Middlebury scores of `disp` against a truth and a mask (as `stereopilot eval`).
#[pyfunction]
fn score<'py>(
    py: Python<'py>,
    disp: &Bound<'py, PyAny>,
    truth: &Bound<'py, PyAny>,
    mask: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = disparity_map(disp, "disp")?;
    let t = disparity_map(truth, "truth")?;
    let m = mask
        .cast::<PyArray2<u8>>()
        .map_err(|_| value_error("mask: expected a uint8 HxW array"))?;
    let (mh, mw) = (m.shape()[0], m.shape()[1]);
    let sizes = [(d.width(), d.height()), (t.width(), t.height()), (mw, mh)];
    if sizes.iter().any(|s| *s != sizes[0]) {
        return Err(value_error(format!(
            "disp {}x{}, truth {}x{} and mask {}x{} differ in size",
            sizes[0].0, sizes[0].1, sizes[1].0, sizes[1].1, sizes[2].0, sizes[2].1
        )));
    }
    let mask = stereo::GrayImage::from_vec(
        mw,
        mh,
        m.try_readonly()
            .map_err(|e| value_error(e.to_string()))?
            .as_array()
            .iter()
            .copied()
            .collect(),
    )
    .map_err(value_error)?;
    let metrics = stereopilot_io::evaluate(&d, &t, &mask);
    let out = PyDict::new(py);
    out.set_item("bad_nonocc", metrics.bad_nonocc.to_vec())?;
    out.set_item("bad_all", metrics.bad_all.to_vec())?;
    out.set_item("avg_err", metrics.avg_err)?;
    out.set_item("density", metrics.density)?;
    Ok(out)
}

/// A PFM disparity file (MiddEval3: inf invalid) as float32 HxW with NaN invalid.
#[pyfunction]
fn read_pfm<'py>(py: Python<'py>, path: std::path::PathBuf) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let map =
        stereopilot_io::read_pfm_disparity(&path).map_err(|e| PyOSError::new_err(e.to_string()))?;
    Ok(to_numpy(py, &map))
}

/// Writes float32 HxW disparities (NaN invalid) as PFM, as `stereopilot disparity --pfm`.
#[pyfunction]
fn write_pfm(path: std::path::PathBuf, disp: &Bound<'_, PyAny>) -> PyResult<()> {
    let map = disparity_map(disp, "disp")?;
    stereopilot_io::write_pfm(&path, &map).map_err(|e| PyOSError::new_err(e.to_string()))
}

/// Perception by a plain matcher, for `sim_run` (the binary's adds its memory budget).
struct Matched {
    matcher: stereo::Matcher,
    map: DisparityMap,
    max_disp: f32,
}

impl pilot::Perception for Matched {
    fn perceive(&mut self, pair: &camera::StereoPair) -> anyhow::Result<f64> {
        fn view(f: &camera::GrayFrame) -> ImageView<'_> {
            ImageView::new(f.data(), f.width(), f.height(), f.stride())
                .expect("a GrayFrame is always a valid image")
        }
        let t = std::time::Instant::now();
        self.matcher
            .compute(&view(pair.left()), &view(pair.right()), &mut self.map)?;
        Ok(t.elapsed().as_secs_f64() * 1e3)
    }
    fn map(&self) -> &DisparityMap {
        &self.map
    }
    fn max_disp(&self) -> f32 {
        self.max_disp
    }
    fn images<'a>(
        &'a self,
        pair: &'a camera::StereoPair,
    ) -> (&'a camera::GrayFrame, &'a camera::GrayFrame) {
        (pair.left(), pair.right())
    }
}

/// The largest world file read (as the binary's).
const MAX_WORLD_FILE: u64 = 64 << 20;

fn load_world(spec: &str) -> PyResult<sim::World> {
    if let Some(w) = sim::worlds::load(spec) {
        return w.map_err(value_error);
    }
    let path = std::path::Path::new(spec);
    if !path.exists() {
        let names: Vec<&str> = sim::worlds::names().collect();
        return Err(value_error(format!(
            "no bundled world or file `{spec}` (bundled: {})",
            names.join(", ")
        )));
    }
    let len = std::fs::metadata(path)
        .map_err(|e| PyOSError::new_err(format!("reading {spec}: {e}")))?
        .len();
    if len > MAX_WORLD_FILE {
        return Err(value_error(format!(
            "{spec}: a world file of {len} bytes is too large (at most {MAX_WORLD_FILE})"
        )));
    }
    let text = std::fs::read_to_string(path)
        .map_err(|e| PyOSError::new_err(format!("reading {spec}: {e}")))?;
    sim::World::parse(spec, &text).map_err(value_error)
}

/// One simulation through the loop `stereopilot sim` runs: the suite's row as a dict.
#[pyfunction]
#[pyo3(signature = (world, seconds = 60.0, policy = "default", fps = 15.0, seed = 0,
    preset = "steer", max_disp = 64, threads = 1))]
#[allow(clippy::too_many_arguments)]
fn sim_run<'py>(
    py: Python<'py>,
    world: &str,
    seconds: f64,
    policy: &str,
    fps: f64,
    seed: u64,
    preset: &str,
    max_disp: i64,
    threads: i64,
) -> PyResult<Bound<'py, PyDict>> {
    use pilot::simulate::{self, SimPolicy};
    let policy = SimPolicy::parse(policy).ok_or_else(|| {
        value_error(format!(
            "policy {policy:?}: expected one of seed, no-memory, default, oracle"
        ))
    })?;
    simulate::check(seconds, fps).map_err(value_error)?;
    if !(1..=256).contains(&threads) {
        return Err(value_error(format!(
            "--threads {threads}: expected 1 to 256"
        )));
    }
    let params = Overrides {
        preset: Some(choice::<Preset>(Some(preset))?.expect("given")),
        max_disp: whole("max-disp", Some(max_disp))?,
        ..Default::default()
    }
    .params(64)
    .map_err(value_error)?;
    let world = load_world(world)?;
    let config = simulate::config(seconds, fps, seed);
    let done = py.detach(move || -> Result<simulate::Finished, String> {
        let planned = simulate::plan(&world, policy, config, params.range.max() as f32, |w, h| {
            let matcher = stereo::Matcher::new(params, w, h)?.with_threads(threads as usize);
            Ok(Box::new(Matched {
                matcher,
                map: DisparityMap::new(w, h),
                max_disp: params.range.max() as f32,
            }))
        })
        .map_err(|e| pilot::one_line(&e))?;
        planned
            .run(pilot::Options::new(motor::NibbleOrder::LeftRight), false)
            .map_err(|e| pilot::one_line(&e))
    });
    let f = done.map_err(value_error)?;
    let s = &f.summary;
    let d = PyDict::new(py);
    d.set_item("world", &s.world)?;
    d.set_item("policy", f.policy.name())?;
    d.set_item("collisions", s.collisions)?;
    d.set_item(
        "collision_times_s",
        s.collision_points
            .iter()
            .map(|c| c.time_s)
            .collect::<Vec<_>>(),
    )?;
    d.set_item("distance_m", s.distance_m)?;
    d.set_item("min_clearance_m", s.min_clearance_m)?;
    d.set_item("frames", s.frames)?;
    d.set_item("seconds", s.seconds)?;
    d.set_item("path_digest", simulate::path_digest(&s.path))?;
    d.set_item("match_ms", f.match_ms)?;
    Ok(d)
}

/// The native module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyMatcher>()?;
    m.add("DeviceUnavailable", m.py().get_type::<DeviceUnavailable>())?;
    let devices: Vec<&str> = Device::ALL
        .into_iter()
        .filter(|d| d.built())
        .map(Device::name)
        .collect();
    m.add("DEVICES", devices)?;
    m.add_function(wrap_pyfunction!(encode, m)?)?;
    m.add_function(wrap_pyfunction!(decide, m)?)?;
    m.add_function(wrap_pyfunction!(load_scene, m)?)?;
    m.add_function(wrap_pyfunction!(score, m)?)?;
    m.add_function(wrap_pyfunction!(read_pfm, m)?)?;
    m.add_function(wrap_pyfunction!(write_pfm, m)?)?;
    m.add_function(wrap_pyfunction!(sim_run, m)?)?;
    let presets: Vec<&str> = Preset::NAMES.iter().map(|(n, _)| *n).collect();
    m.add("PRESETS", presets)?;
    m.add("VECTOR_UNIT", stereo::vector_unit().1)?;
    Ok(())
}
