//! The matcher: built once for an image size, then run on every frame without allocating.
//!
//! A frame goes through these stages, each owning its scratch from construction:
//!
//! 1. **Prepare**: the x-Sobel prefilter or census transform, and integral images for ZNCC
//!    statistics and the texture measure ([`crate::prepare`]).
//! 2. **Costs**: per-pixel costs ([`crate::cost`]) summed into window costs per row
//!    ([`crate::aggregate::dense`]) or per block row ([`crate::aggregate::grid`]).
//! 3. **Per row**: texture threshold and x-widening, the ZNCC transform, then either
//!    selection ([`crate::select`]: winner-take-all, uniqueness, sub-pixel) and the
//!    left-right check, or (SGM) normalisation into the cost volume, aggregation
//!    ([`crate::sgm`]) and selection from it.
//! 4. **Map**: speckle filter ([`crate::post::speckle`]), the segmentation-guided plane fill
//!    ([`crate::segment`]), hole filling ([`crate::post::holes`]), and each pixel's
//!    [`Confidence`]: measured, plane-filled, hole-filled or invalid.

use crate::aggregate::dense::{self, DenseScratch, PxBuffers, PxKind, Strip, StripPx};
use crate::aggregate::grid::{self, GridScratch};
use crate::aggregate::sgm::rows::{self as sgm_rows, Pass, RowSgm};
use crate::base::disparity::{DisparityMap, INVALID, is_valid};
use crate::base::error::{MatchError, try_zeroed};
use crate::base::image::{ImageView, Plane};
#[cfg(target_arch = "x86_64")]
use crate::base::lanes::avx2::Avx2;
#[cfg(target_arch = "aarch64")]
use crate::base::lanes::neon::Neon;
use crate::base::lanes::scalar::Scalar;
use crate::base::lanes::{Isa, Lanes};
use crate::base::par::{both, each, share};
use crate::base::params::{ConfigError, Cost, MatchParams, Mode, Prefilter, Subpixel};
use crate::cost::UNSEARCHED;
use crate::cost::sgm as sgm_cost;
use crate::cost::zncc::zncc_cost;
use crate::cost::{Hamming, Hamming32, PixelCost, Product, Sad, Ssd, fits_u16};
use crate::post::segment::{Confidence, SegmentFill};
use crate::post::{self, SpeckleScratch};
use crate::prepare::rows::reversed;
use crate::prepare::{self, Integral};
use crate::select;

#[derive(Debug)]
enum Engine {
    /// One strip per thread, each with its own scratch and its own row scratch.
    Dense(Vec<(Strip, RowScratch)>),
    Grid(GridScratch),
    Sgm(Box<SgmScratch>),
}

#[derive(Debug)]
struct SgmScratch {
    rows: DenseScratch,
    /// The normalised cost volume, `[y][x][k]` with `k` padded to [`sgm_rows::padded`].
    volume: Vec<u8>,
    /// The forward paths' sum, the same layout.
    aggregated: Vec<u16>,
    /// One row's total aggregate, `[x][k]`, selected from while in cache.
    total: Vec<u16>,
    /// The census cost rows' split codes ([`sgm_cost::row`]).
    nibbles: Vec<u64>,
    aggregator: RowSgm,
    /// The scratch of the threaded run, with more than one thread ([`SgmThreads`]).
    threads: Option<Box<SgmThreads>>,
}

/// SGM on several threads, bit-identical to one:
///
/// 1. the cost volume in row strips, one per thread, each with its own window sums (with
///    one-pixel costs, cheap beside the aggregation, each pass of step 2 makes its half's);
/// 2. the forward pass over the top half's rows beside the backward pass over the bottom
///    half's, the latter adding its paths to zeros, into the bottom half of `aggregated`;
/// 3. the forward pass over the bottom half, adding the backward sums there, beside the
///    backward pass over the top half, adding the forward sums there: each row's total is
///    then complete and selected at once.
///
/// Integer sums do not depend on their order, so the totals are the one-thread ones; the
/// aggregation runs on two threads (the two passes), the cost volume on all.
#[derive(Debug)]
struct SgmThreads {
    strips: Vec<SgmStrip>,
    /// The backward pass's aggregator (the forward one is [`SgmScratch::aggregator`]).
    back: RowSgm,
    /// A row of zeros: the forward sums of the rows the backward pass runs first.
    zeros: Vec<u16>,
    /// The forward pass's rows in step 3, and the backward pass's totals.
    fwd_row: Vec<u16>,
    back_total: Vec<u16>,
    /// The selection scratch of the backward pass (the forward one is the matcher's).
    back_rows: RowScratch,
}

/// One thread's strip of the cost volume and its scratch.
#[derive(Debug)]
struct SgmStrip {
    strip: Strip,
    nibbles: Vec<u64>,
}

/// Transformed images (prefilter or census), owned so a frame allocates nothing.
#[derive(Debug, Default)]
struct Prepared {
    left: Vec<u8>,
    right: Vec<u8>,
    left_code: Vec<u64>,
    right_code: Vec<u64>,
    /// Census codes of at most 32 bits.
    left_code32: Vec<u32>,
    right_code32: Vec<u32>,
    /// Integral images of L, L^2, R, R^2 (ZNCC).
    zncc: Option<[Integral; 4]>,
    /// Integral image of the left image's horizontal gradient (texture threshold).
    texture: Option<Integral>,
    /// Reversed right rows for the SGM kernels, of grey values or census codes.
    rev: Option<PxBuffers>,
}

/// Per-row scratch of the selection stage.
#[derive(Debug)]
struct RowScratch {
    best_k: Vec<u32>,
    right_k: Vec<u32>,
    textured: Vec<bool>,
    rx: Vec<usize>,
    /// The left-right check's right pixels' running minima and their `k`, indexed `w - 1 -
    /// xr` ([`lr_check_rows`]): `u16` for SGM's totals, `u32` for dense costs.
    right_min: Vec<u16>,
    right_arg: Vec<u16>,
    right_min32: Vec<u32>,
    right_arg32: Vec<u32>,
}

impl RowScratch {
    fn new(width: usize) -> Self {
        Self {
            best_k: vec![0; width],
            right_k: vec![0; width],
            textured: vec![true; width],
            rx: vec![0; width],
            right_min: Vec::new(),
            right_arg: Vec::new(),
            right_min32: Vec::new(),
            right_arg32: Vec::new(),
        }
    }

    /// With the left-right check's scratch for `params` (none without the check).
    fn for_lr(mut self, params: &MatchParams) -> Self {
        if params.post.lr_check.is_some() {
            let n = self.best_k.len() + params.range.count() + params.range.min() as usize;
            if params.mode == Mode::Sgm {
                (self.right_min, self.right_arg) = (vec![0; n], vec![0; n]);
            } else {
                (self.right_min32, self.right_arg32) = (vec![0; n], vec![0; n]);
            }
        }
        self
    }
}

/// A block matcher for one image size and one set of parameters.
///
/// ```
/// use stereo::{DisparityMap, DisparityRange, GrayImage, MatchParams, Matcher, Window};
/// let img = GrayImage::from_vec(64, 16, (0..1024).map(|i| (i * 37 % 251) as u8).collect()).unwrap();
/// let params = MatchParams {
///     window: Window::new(5)?,
///     range: DisparityRange::new(0, 16)?,
///     ..MatchParams::default()
/// };
/// let mut matcher = Matcher::new(params, 64, 16)?;
/// let mut out = DisparityMap::new(64, 16);
/// matcher.compute(&img.view(), &img.view(), &mut out)?;
/// assert_eq!(out.get(32, 8), Some(0.0)); // identical views: zero disparity
/// assert_eq!(out.get(0, 8), None); // the right camera never saw this pixel: invalid
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct Matcher {
    params: MatchParams,
    width: usize,
    height: usize,
    engine: Engine,
    prepared: Prepared,
    rows: RowScratch,
    speckle: Option<SpeckleScratch>,
    /// The segmentation-guided fill, when on.
    segments: Option<SegmentFill>,
    /// Each pixel's confidence after the last frame.
    confidence: Vec<Confidence>,
    /// Whether the AVX2 builds of the kernels run (x86-64 CPUs that have it).
    avx2: bool,
    /// Whether the NEON kernels run (aarch64, unless [`Matcher::use_portable_kernels`]).
    neon: bool,
    /// The threads of [`Matcher::with_threads`], if more than one.
    pool: Option<rayon::ThreadPool>,
}

/// What the per-row stages need to know about the frame.
struct Ctx<'a> {
    p: &'a MatchParams,
    w: usize,
    h: usize,
    prepared: &'a Prepared,
}

impl Ctx<'_> {
    fn rad(&self) -> usize {
        self.p.window.radius()
    }

    fn dmin(&self) -> usize {
        self.p.range.min() as usize
    }

    fn rows_of(&self, y: usize) -> (usize, usize) {
        let r = self.rad();
        (y.saturating_sub(r), (y + r).min(self.h - 1) + 1)
    }

    /// Columns `x - rx ..= x + rx`, clipped on the right, as a half-open range.
    fn cols_of(&self, x: usize, rx: usize) -> (usize, usize) {
        (x - rx, (x + rx).min(self.w - 1) + 1)
    }

    /// Whether the rectangle's mean horizontal gradient reaches the texture threshold.
    fn textured(&self, (x0, x1): (usize, usize), (y0, y1): (usize, usize)) -> bool {
        let Some(t) = &self.prepared.texture else {
            return true;
        };
        let area = ((x1 - x0) * (y1 - y0)) as f64;
        t.sum(x0, x1, y0, y1) as f64 >= self.p.post.texture_threshold as f64 * area
    }

    /// Turns a window sum of `L * R` into the ZNCC cost for disparity `d`.
    /// A pixel's curve of `sum L*R` turned into ZNCC costs in place (entries [`UNSEARCHED`]
    /// stay), for the window `xs x ys` at disparities `dmin + k`: the left window's sums
    /// once, the right one's from the integral images per disparity.
    fn zncc_curve(
        &self,
        curve: &mut [u32],
        dmin: usize,
        (x0, x1): (usize, usize),
        ys: (usize, usize),
    ) {
        let [l, ll, r, rr] = self.prepared.zncc.as_ref().expect("built for ZNCC");
        let (y0, y1) = ys;
        let n = ((x1 - x0) * (y1 - y0)) as u64;
        let (sl, sll) = (l.sum(x0, x1, y0, y1), ll.sum(x0, x1, y0, y1));
        for (k, c) in curve.iter_mut().enumerate() {
            if *c != UNSEARCHED {
                let d = dmin + k;
                let (sr, srr) = (
                    r.sum(x0 - d, x1 - d, y0, y1),
                    rr.sum(x0 - d, x1 - d, y0, y1),
                );
                *c = zncc_cost(n, sl, sll, sr, srr, *c as u64);
            }
        }
    }

    /// The largest per-pixel cost, for SGM normalisation (0: ZNCC, already normalised).
    fn unit(&self) -> u64 {
        let sobel = self.p.prefilter == Prefilter::XSobel;
        match self.p.cost {
            Cost::Sad if sobel => 62,
            Cost::Sad => 255,
            Cost::Ssd if sobel => 62 * 62,
            Cost::Ssd => 255 * 255,
            Cost::Census => self.p.census.bits() as u64,
            Cost::Zncc => 0,
        }
    }
}

/// The pixels the kernels read for these parameters.
fn px_kind(p: &MatchParams) -> PxKind {
    match p.cost {
        Cost::Census if p.census.bits() <= 32 => PxKind::Codes32,
        Cost::Census => PxKind::Codes,
        _ => PxKind::Bytes,
    }
}

/// The largest per-pixel cost: the bound that picks `u16` or `u32` lanes.
fn pixel_max(p: &MatchParams) -> u64 {
    let v: u64 = if p.prefilter == Prefilter::XSobel {
        62
    } else {
        255
    };
    match p.cost {
        Cost::Sad => v,
        Cost::Ssd | Cost::Zncc => v * v,
        Cost::Census => p.census.bits() as u64,
    }
}

/// The dense lanes of the fused kernel ([`dense::select_row`]), where it applies: SAD or
/// census with no stage that needs a whole cost row (texture threshold and widening, ZNCC,
/// the left-right check). Its column sums are `u16`, which needs `pixel_max * window <=
/// 65535` (at most `255 * 63`); its row sums are `u16` where the whole window's bound fits
/// too (`Some(true)`), else `u32` (`Some(false)`).
fn fused_lanes(p: &MatchParams) -> Option<bool> {
    let n = p.window.size() as u64;
    let usable = p.mode == Mode::Dense
        && matches!(p.cost, Cost::Sad | Cost::Census)
        && p.post.lr_check.is_none()
        && p.post.texture_threshold == 0.0
        && fits_u16(pixel_max(p), n);
    usable.then(|| fits_u16(pixel_max(p), n * n))
}

/// What a matcher will allocate, from its parameters alone: see [`Matcher::memory_estimate`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MemoryEstimate {
    /// Each buffer group and its bytes, largest first.
    pub parts: Vec<(&'static str, u64)>,
}

impl MemoryEstimate {
    /// Bytes in all (saturating: a plan too large to count is `u64::MAX`).
    pub fn total(&self) -> u64 {
        self.parts
            .iter()
            .fold(0u64, |t, &(_, b)| t.saturating_add(b))
    }

    /// The largest part, which a refusal should name.
    pub fn largest(&self) -> (&'static str, u64) {
        self.parts.first().copied().unwrap_or(("nothing", 0))
    }
}

/// `n` elements of `T`, saturating.
fn bytes_of<T>(n: u64) -> u64 {
    n.saturating_mul(std::mem::size_of::<T>() as u64)
}

impl Matcher {
    /// An upper bound of the memory [`Matcher::new`] followed by
    /// [`with_threads(threads)`](Matcher::with_threads) allocates for these parameters and
    /// this image size (the old strips and the new coexist for a moment), plus the output map
    /// [`DisparityMap::new`] takes; without allocating anything, so a caller can refuse a plan
    /// over its memory budget before it is attempted. A property test holds it to within a
    /// small margin of the allocations it counts.
    pub fn memory_estimate(
        params: &MatchParams,
        width: usize,
        height: usize,
        threads: usize,
    ) -> MemoryEstimate {
        let (w, h) = (width as u64, height as u64);
        let pixels = w.saturating_mul(h);
        let nd = params.range.count() as u64;
        let dmin = params.range.min() as u64;
        let np = nd.div_ceil(sgm_rows::LANES as u64) * sgm_rows::LANES as u64;
        let px = match px_kind(params) {
            PxKind::Bytes => 1,
            PxKind::Codes32 => 4,
            PxKind::Codes => 8,
        };
        // The reversed right rows of one strip: `2 x (width + nd + dmin)` pixels.
        let rev = w
            .saturating_add(nd)
            .saturating_add(dmin)
            .saturating_mul(2 * px);
        let lr = params.post.lr_check.is_some();
        let rows = |lr_bytes: u64| -> u64 {
            let n = w.saturating_add(nd).saturating_add(dmin);
            let base = bytes_of::<u32>(w.saturating_mul(2))
                .saturating_add(w)
                .saturating_add(bytes_of::<usize>(w));
            if lr {
                base.saturating_add(n.saturating_mul(2 * lr_bytes))
            } else {
                base
            }
        };
        let dense_scratch = |fused: bool| -> u64 {
            let small = bytes_of::<u16>(nd).saturating_add(bytes_of::<u32>(nd));
            if fused {
                bytes_of::<u16>(nd.saturating_mul(w)).saturating_add(small)
            } else {
                bytes_of::<u32>(nd.saturating_mul(w).saturating_mul(2))
                    .saturating_add(bytes_of::<u32>(nd.saturating_mul(w.saturating_add(1))))
                    .saturating_add(small)
            }
        };
        let mut parts: Vec<(&'static str, u64)> = Vec::new();
        match params.mode {
            Mode::Dense => {
                // One strip from `new`, then `threads` more from `with_threads`.
                let strips = 1 + (threads.clamp(1, height.max(1)) as u64);
                let per = dense_scratch(fused_lanes(params).is_some())
                    .saturating_add(rev)
                    .saturating_add(rows(4));
                parts.push((
                    "dense cost rows (width x disparities, per thread)",
                    per.saturating_mul(strips),
                ));
            }
            Mode::Grid => {
                let n = params.window.size() as u64;
                let (bw, bh) = (w.div_ceil(n), h.div_ceil(n));
                let narrow = fits_u16(pixel_max(params), n * n);
                let acc = nd
                    .saturating_mul(bw)
                    .saturating_mul(if narrow { 2 } else { 4 });
                let worker = acc.saturating_add(bytes_of::<u32>(nd));
                parts.push((
                    "grid block costs",
                    worker
                        .saturating_add(bytes_of::<f32>(bw.saturating_mul(bh)))
                        .saturating_add(rev),
                ));
                if threads > 1 {
                    // One worker per thread with its own reversed rows, made beside the first.
                    let workers = threads.clamp(1, bh.max(1) as usize) as u64;
                    parts.push((
                        "grid block costs per thread",
                        worker.saturating_add(rev).saturating_mul(workers),
                    ));
                }
            }
            Mode::Sgm => {
                let volume = pixels.saturating_mul(np);
                parts.push((
                    "SGM cost volume and aggregate (width x height x disparities x 3 bytes)",
                    volume.saturating_add(bytes_of::<u16>(volume)),
                ));
                let state = np.saturating_add(2);
                let paths = bytes_of::<u16>(w.saturating_mul(state).saturating_mul(6))
                    .saturating_add(bytes_of::<u16>(w.saturating_mul(6)))
                    .saturating_add(w.saturating_mul(state).saturating_mul(6))
                    .saturating_add(bytes_of::<u16>(w));
                let nibbles =
                    bytes_of::<u64>(w.saturating_add(nd).saturating_add(dmin).saturating_mul(2));
                let strip = nibbles
                    .saturating_add(dense_scratch(false))
                    .saturating_add(rev);
                parts.push((
                    "SGM path state (width x disparities)",
                    paths
                        .saturating_add(bytes_of::<u16>(w.saturating_mul(np)))
                        .saturating_add(strip),
                ));
                if threads > 1 {
                    // A strip's scratch per thread for the cost volume; the backward pass's
                    // path state, three rows of sums and its selection rows.
                    let strips = threads.clamp(1, height.max(1)) as u64;
                    parts.push((
                        "SGM scratch per thread",
                        strip
                            .saturating_mul(strips)
                            .saturating_add(paths)
                            .saturating_add(bytes_of::<u16>(w.saturating_mul(np).saturating_mul(3)))
                            .saturating_add(rows(2)),
                    ));
                }
            }
        }
        let prepared = if params.prefilter == Prefilter::XSobel {
            pixels.saturating_mul(2)
        } else if params.cost == Cost::Census {
            pixels.saturating_mul(2 * px)
        } else {
            0
        };
        if prepared > 0 {
            parts.push(("transformed images (prefilter or census codes)", prepared));
        }
        let integral = bytes_of::<u64>(w.saturating_add(1).saturating_mul(h.saturating_add(1)));
        let integrals = match (
            params.cost == Cost::Zncc,
            params.post.texture_threshold > 0.0,
        ) {
            (true, true) => 5,
            (true, false) => 4,
            (false, true) => 1,
            (false, false) => 0,
        };
        if integrals > 0 {
            parts.push((
                "integral images (ZNCC, texture threshold)",
                integral.saturating_mul(integrals),
            ));
        }
        let lr_bytes = if params.mode == Mode::Sgm { 2 } else { 4 };
        parts.push(("selection rows", rows(lr_bytes)));
        if params.post.speckle.is_some() {
            parts.push((
                "speckle filter",
                SpeckleScratch::bytes(w, h, threads.clamp(1, height.max(1)) as u64),
            ));
        }
        if let Some(s) = &params.post.segments {
            parts.push(("segmentation and plane fill", SegmentFill::bytes(w, h, s)));
        }
        parts.push((
            "the disparity map and its confidence",
            bytes_of::<f32>(pixels).saturating_add(pixels),
        ));
        parts.sort_by_key(|p| std::cmp::Reverse(p.1));
        MemoryEstimate { parts }
    }

    /// Validates `params` for `width x height` images and allocates all scratch memory.
    ///
    /// Memory: dense keeps `3 x width x disparities` `u32`s; SGM adds a `u8` and a `u16`
    /// volume of `width x height x disparities` (rounded up to 16; the cost volume and its
    /// aggregate) plus the aggregator's row state; census adds two `u64` code images; ZNCC four and the texture
    /// threshold one `u64` integral image of `(width + 1) x (height + 1)`.
    pub fn new(params: MatchParams, width: usize, height: usize) -> Result<Self, ConfigError> {
        params.validate_for(width, height)?;
        let nd = params.range.count();
        let pixels = width.checked_mul(height).ok_or(ConfigError::OutOfMemory {
            what: "an image",
            bytes: u64::MAX,
        })?;
        let engine = match params.mode {
            Mode::Dense => Engine::Dense(
                Strip::split(
                    width,
                    height,
                    nd,
                    params.range.min() as usize,
                    1,
                    px_kind(&params),
                    fused_lanes(&params).is_some(),
                )
                .into_iter()
                .map(|s| (s, RowScratch::new(width).for_lr(&params)))
                .collect(),
            ),
            Mode::Grid => {
                let n = params.window.size();
                let narrow = fits_u16(pixel_max(&params), (n * n) as u64);
                Engine::Grid(GridScratch::new(n, nd, width, height, narrow))
            }
            Mode::Sgm => Engine::Sgm(Box::new(SgmScratch {
                rows: DenseScratch::new(width, nd, false),
                volume: try_zeroed(
                    pixels.checked_mul(sgm_rows::padded(nd)),
                    "the SGM cost volume",
                )?,
                aggregated: try_zeroed(
                    pixels.checked_mul(sgm_rows::padded(nd)),
                    "the SGM aggregate",
                )?,
                total: vec![0; width * sgm_rows::padded(nd)],
                nibbles: vec![0; 2 * (width + nd + params.range.min() as usize)],
                aggregator: RowSgm::new(width, nd),
                threads: None,
            })),
        };
        let mut prepared = Prepared::default();
        match params.cost {
            _ if params.prefilter == Prefilter::XSobel => {
                prepared.left = try_zeroed(Some(pixels), "the prefiltered images")?;
                prepared.right = try_zeroed(Some(pixels), "the prefiltered images")?;
            }
            Cost::Census if px_kind(&params) == PxKind::Codes32 => {
                prepared.left_code32 = try_zeroed(Some(pixels), "the census codes")?;
                prepared.right_code32 = try_zeroed(Some(pixels), "the census codes")?;
            }
            Cost::Census => {
                prepared.left_code = try_zeroed(Some(pixels), "the census codes")?;
                prepared.right_code = try_zeroed(Some(pixels), "the census codes")?;
            }
            _ => {}
        }
        if params.cost == Cost::Zncc {
            prepared.zncc = Some(std::array::from_fn(|_| Integral::new(width, height)));
        }
        let dmin = params.range.min() as usize;
        if matches!(params.mode, Mode::Sgm | Mode::Grid) {
            prepared.rev = Some(PxBuffers::new(px_kind(&params), width, nd, dmin));
        }
        if params.post.texture_threshold > 0.0 {
            prepared.texture = Some(Integral::new(width, height));
        }
        let segments = params
            .post
            .segments
            .map(|s| SegmentFill::new(s, params.range, width, height))
            .transpose()?;
        Ok(Self {
            params,
            width,
            height,
            engine,
            prepared,
            rows: RowScratch::new(width).for_lr(&params),
            pool: None,
            speckle: params
                .post
                .speckle
                .map(|_| SpeckleScratch::new(width, height)),
            segments,
            confidence: try_zeroed(Some(pixels), "the confidence map")?,
            avx2: crate::base::cpu::detect_avx2(),
            neon: cfg!(target_arch = "aarch64"),
        })
    }

    /// The parameters this matcher was built with.
    pub fn params(&self) -> &MatchParams {
        &self.params
    }

    /// The image size this matcher was built for, `(width, height)`.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Matches a rectified pair into `out` (left-image disparities). Checks only sizes.
    pub fn compute(
        &mut self,
        left: &ImageView,
        right: &ImageView,
        out: &mut DisparityMap,
    ) -> Result<(), MatchError> {
        self.check("left image", left.width(), left.height())?;
        self.check("right image", right.width(), right.height())?;
        self.check("output", out.width(), out.height())?;
        let (w, h) = (self.width, self.height);
        let p = self.params;
        let pool = self.pool.as_ref();
        let avx2 = self.avx2;
        let Prepared {
            left: sl,
            right: sr,
            left_code,
            right_code,
            left_code32,
            right_code32,
            zncc,
            texture,
            ..
        } = &mut self.prepared;
        // Each image's prefilter or census codes beside the other's, and the texture
        // measure's integral image beside both.
        let side = |img: &ImageView, sobel: &mut Vec<u8>, c: &mut Vec<u64>, c32: &mut Vec<u32>| {
            if p.prefilter == Prefilter::XSobel {
                prepare::xsobel(img, sobel);
            }
            match px_kind(&p) {
                PxKind::Codes32 => prepare::census(img, p.census, c32, avx2),
                PxKind::Codes => prepare::census(img, p.census, c, avx2),
                PxKind::Bytes => {}
            }
        };
        // (Only where there is something to split: waking a thread costs more than nothing.)
        let sides = p.prefilter == Prefilter::XSobel || px_kind(&p) != PxKind::Bytes;
        both(
            pool.filter(|_| texture.is_some()),
            || {
                both(
                    pool.filter(|_| sides),
                    || side(left, sl, left_code, left_code32),
                    || side(right, sr, right_code, right_code32),
                )
            },
            || {
                if let Some(t) = texture {
                    t.build(h, |x, y| prepare::xgrad(left, x, y));
                }
            },
        );
        if let Some([l, ll, r, rr]) = zncc {
            // The statistics are of the values correlated: prefiltered or raw.
            let sobel = p.prefilter == Prefilter::XSobel;
            let (pl, pr_) = (&*sl, &*sr);
            let lv = |x: usize, y: usize| if sobel { pl[y * w + x] } else { left.get(x, y) } as u64;
            let rv = |x: usize, y: usize| if sobel { pr_[y * w + x] } else { right.get(x, y) } as u64;
            both(
                pool,
                || {
                    both(
                        pool,
                        || l.build(h, lv),
                        || ll.build(h, |x, y| lv(x, y).pow(2)),
                    )
                },
                || {
                    both(
                        pool,
                        || r.build(h, rv),
                        || rr.build(h, |x, y| rv(x, y).pow(2)),
                    )
                },
            );
        }
        // The reversed-row buffers are the one mutable part of the preparation.
        let mut rev = self.prepared.rev.take();
        let pr = &self.prepared;
        let ctx = Ctx {
            p: &p,
            w,
            h,
            prepared: pr,
        };
        let (e, rs, map) = (&mut self.engine, &mut self.rows, out.as_mut_slice());
        let (lb, rb) = if p.prefilter == Prefilter::XSobel {
            (
                Plane::new(&pr.left[..], w, w),
                Plane::new(&pr.right[..], w, w),
            )
        } else {
            (left.plane(), right.plane())
        };
        let (lc, rc) = (
            Plane::new(&pr.left_code[..], w, w),
            Plane::new(&pr.right_code[..], w, w),
        );
        let (lc32, rc32) = (
            Plane::new(&pr.left_code32[..], w, w),
            Plane::new(&pr.right_code32[..], w, w),
        );
        let rv = rev.as_mut();
        let matching = || match p.cost {
            Cost::Sad => run::<Sad>(&ctx, e, rs, pool, rv, lb, rb, map),
            Cost::Ssd => run::<Ssd>(&ctx, e, rs, pool, rv, lb, rb, map),
            Cost::Zncc => run::<Product>(&ctx, e, rs, pool, rv, lb, rb, map),
            Cost::Census if px_kind(&p) == PxKind::Codes32 => {
                run::<Hamming32>(&ctx, e, rs, pool, rv, lc32, rc32, map)
            }
            Cost::Census => run::<Hamming>(&ctx, e, rs, pool, rv, lc, rc, map),
        };
        // The segmentation needs only the left image: it runs beside the matching.
        let mut segmented = Ok(());
        match &mut self.segments {
            Some(s) => both(pool, matching, || segmented = s.segment(left)),
            None => matching(),
        }
        segmented?;
        self.prepared.rev = rev;
        let map = out.as_mut_slice();
        if let (Some(sp), Some(s)) = (p.post.speckle, &mut self.speckle) {
            post::remove_speckles(map, w, sp, s, pool);
        }
        let conf = &mut self.confidence[..];
        if let Some(s) = &mut self.segments {
            s.fill(map, conf, pool);
        }
        post::finish_rows(
            map,
            conf,
            w,
            self.segments.is_none(),
            p.post.fill_holes,
            pool,
        );
        Ok(())
    }

    /// Each pixel's [`Confidence`] after the last [`compute`](Self::compute), row-major:
    /// measured, filled from a segment's plane, filled along the scanline, or invalid
    /// (all [`Confidence::Invalid`] before the first frame).
    pub fn confidence(&self) -> &[Confidence] {
        &self.confidence
    }

    /// The segmentation of the last frame, when the segmentation stage is on.
    pub fn segmenter(&self) -> Option<&crate::post::segment::Segmenter> {
        self.segments.as_ref().map(|s| s.segmenter())
    }

    /// Runs each frame on `threads` threads, a pool the matcher owns (default 1: no threads,
    /// for predictable timing on a robot). Results are identical for any thread count:
    ///
    /// * dense mode matches in horizontal strips, one per thread;
    /// * grid mode in runs of block rows, one per thread;
    /// * SGM computes its cost volume in row strips, one per thread, then aggregates the
    ///   forward and the backward paths on two threads at once, each pass selecting the rows
    ///   it completes (see the module's notes on the stages);
    /// * the preparation (census codes or prefilter of both images, integral images) runs
    ///   the images beside each other;
    /// * the segmentation runs beside the matching, the speckle filter in row strips joined
    ///   at their edges, hole filling in row strips.
    ///
    /// The segment fill's plane fits and the fill run segment by segment and row by row;
    /// only its counting of each segment's samples stays on one thread. More threads cost
    /// scratch per thread ([`Matcher::memory_estimate`] counts it); with more than one a
    /// frame may allocate (the thread pool's bookkeeping).
    pub fn with_threads(mut self, threads: usize) -> Self {
        let threads = threads.max(1);
        let (w, h) = (self.width, self.height);
        let p = self.params;
        let (nd, dmin) = (p.range.count(), p.range.min() as usize);
        let (avx2, neon) = (self.avx2, self.neon);
        match &mut self.engine {
            Engine::Dense(_) => {
                let strips = Strip::split(
                    w,
                    h,
                    nd,
                    dmin,
                    threads,
                    px_kind(&p),
                    fused_lanes(&p).is_some(),
                );
                self.engine = Engine::Dense(
                    strips
                        .into_iter()
                        .map(|mut s| {
                            s.scratch.avx2 = avx2;
                            s.scratch.neon = neon;
                            (s, RowScratch::new(w).for_lr(&p))
                        })
                        .collect(),
                );
            }
            Engine::Grid(g) => {
                if threads > 1 || g.workers.len() > 1 {
                    let n = p.window.size();
                    let narrow = fits_u16(pixel_max(&p), (n * n) as u64);
                    g.set_threads(threads, (n, nd, dmin), w, narrow, px_kind(&p), avx2);
                }
            }
            Engine::Sgm(s) => {
                s.threads = (threads > 1).then(|| {
                    let strips = Strip::split(w, h, nd, dmin, threads, px_kind(&p), false)
                        .into_iter()
                        .map(|mut strip| {
                            strip.scratch.avx2 = avx2;
                            strip.scratch.neon = neon;
                            SgmStrip {
                                strip,
                                nibbles: vec![0; 2 * (w + nd + dmin)],
                            }
                        })
                        .collect();
                    let row_len = w * sgm_rows::padded(nd);
                    let mut back = RowSgm::new(w, nd);
                    if !neon {
                        back.use_portable_kernels();
                    }
                    Box::new(SgmThreads {
                        strips,
                        back,
                        zeros: vec![0; row_len],
                        fwd_row: vec![0; row_len],
                        back_total: vec![0; row_len],
                        back_rows: RowScratch::new(w).for_lr(&p),
                    })
                });
            }
        }
        if let Some(s) = &mut self.speckle {
            s.set_strips(w, h, threads);
        }
        self.pool = (threads > 1)
            .then(|| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .ok()
            })
            .flatten();
        self
    }

    /// The threads a frame runs on: those of [`Matcher::with_threads`].
    pub fn threads(&self) -> usize {
        self.pool.as_ref().map_or(1, |p| p.current_num_threads())
    }

    /// Runs the portable kernels even where AVX2 (x86-64) or NEON (aarch64) ones are
    /// available: for tests and benchmarks that compare the builds (their results are
    /// identical).
    pub fn use_portable_kernels(&mut self) {
        self.avx2 = false;
        self.neon = false;
        if let Engine::Dense(strips) = &mut self.engine {
            for (s, _) in strips {
                s.scratch.avx2 = false;
                s.scratch.neon = false;
            }
        }
        if let Engine::Sgm(s) = &mut self.engine {
            s.rows.avx2 = false;
            s.rows.neon = false;
            s.aggregator.use_portable_kernels();
            if let Some(t) = &mut s.threads {
                t.back.use_portable_kernels();
                for st in &mut t.strips {
                    st.strip.scratch.avx2 = false;
                    st.strip.scratch.neon = false;
                }
            }
        }
        if let Engine::Grid(s) = &mut self.engine {
            s.use_portable_kernels();
        }
    }

    /// In grid mode, the block map of the last [`compute`](Self::compute): one disparity per
    /// `window x window` block, `ceil(width / window) x ceil(height / window)` blocks.
    /// `None` in the other modes.
    pub fn block_map(&self) -> Option<&DisparityMap> {
        match &self.engine {
            Engine::Grid(s) => Some(&s.blocks),
            _ => None,
        }
    }

    fn check(&self, what: &'static str, w: usize, h: usize) -> Result<(), MatchError> {
        if (w, h) == (self.width, self.height) {
            Ok(())
        } else {
            Err(MatchError::SizeMismatch {
                what,
                got_w: w,
                got_h: h,
                want_w: self.width,
                want_h: self.height,
            })
        }
    }
}

// x indexes the row and several per-pixel scratch arrays at once.
#[allow(clippy::needless_range_loop)]
#[allow(clippy::too_many_arguments)]
fn run<C: PixelCost>(
    ctx: &Ctx,
    engine: &mut Engine,
    rs: &mut RowScratch,
    pool: Option<&rayon::ThreadPool>,
    rev: Option<&mut PxBuffers>,
    left: Plane<C::Px>,
    right: Plane<C::Px>,
    map: &mut [f32],
) where
    C::Px: StripPx,
{
    let (w, h, p) = (ctx.w, ctx.h, ctx.p);
    let (rad, dmin, nd) = (ctx.rad(), ctx.dmin(), p.range.count());
    match engine {
        Engine::Dense(strips) => {
            let fused = fused_lanes(p);
            let strip = |(strip, rs): &mut (Strip, RowScratch), out: &mut [f32]| {
                let Strip {
                    rows,
                    scratch: s,
                    bufs,
                } = strip;
                let (first, range) = (rows.start, rows.clone());
                let buf = C::Px::pick(bufs);
                let pad = C::Px::default();
                let (l, r) = (&left, &right);
                let out_row = |y: usize| (y - first) * w..(y - first + 1) * w;
                match fused {
                    Some(narrow) => dense::for_each_row::<C, u16>(
                        s,
                        buf,
                        pad,
                        rad,
                        dmin,
                        h,
                        range,
                        l,
                        r,
                        |y, s| {
                            let row = &mut out[out_row(y)];
                            if narrow {
                                dense::select_row::<u16>(s, rad, dmin, &p.post, row);
                            } else {
                                dense::select_row::<u32>(s, rad, dmin, &p.post, row);
                            }
                        },
                    ),
                    None => dense::for_each_row::<C, u32>(
                        s,
                        buf,
                        pad,
                        rad,
                        dmin,
                        h,
                        range,
                        l,
                        r,
                        |y, s| {
                            dense::horizontal_row(s, rad, dmin);
                            let row = &mut out[out_row(y)];
                            if s.avx2 {
                                // SAFETY: `avx2` is only set when the CPU supports AVX2.
                                #[cfg(target_arch = "x86_64")]
                                unsafe {
                                    dense_row_avx2(ctx, y, s, rs, row)
                                };
                            } else {
                                dense_row::<false>(ctx, y, s, rs, row);
                            }
                        },
                    ),
                }
            };
            let per = strips[0].0.rows.len();
            each(
                pool,
                strips.iter_mut().zip(map.chunks_mut(per * w)),
                |(s, out)| strip(s, out),
            );
        }
        Engine::Sgm(sgm) => {
            let SgmScratch {
                rows,
                volume,
                aggregated,
                total,
                nibbles,
                aggregator,
                threads,
            } = &mut **sgm;
            let rev = C::Px::pick(rev.expect("allocated for SGM mode"));
            let np = sgm_rows::padded(nd);
            let row_len = w * np;
            let avx2 = rows.avx2;
            // A one-pixel SAD or census window: each row's normalised costs straight from
            // the pixels, then the forward paths.
            let unit1 = (rad == 0 && matches!(p.cost, Cost::Sad | Cost::Census))
                .then(|| sgm_cost::Unit::new(ctx.unit()))
                .flatten();
            if let (Some(pool), Some(t)) = (pool, threads.as_deref_mut()) {
                let flags = (rows.avx2, rows.neon);
                let bufs = (&mut volume[..], &mut aggregated[..], &mut map[..]);
                sgm_threaded::<C>(
                    ctx, pool, t, flags, unit1, rs, aggregator, bufs, &left, &right,
                );
                return;
            }
            if let Some(unit) = unit1 {
                let buf = rev.one();
                for y in 0..h {
                    reversed(right.row(y), C::Px::default(), buf);
                    let (c, a) = (
                        &mut volume[y * row_len..(y + 1) * row_len],
                        &mut aggregated[y * row_len..(y + 1) * row_len],
                    );
                    let l = left.row(y);
                    let shape = (dmin, nd, np);
                    if avx2 {
                        // SAFETY: `avx2` is only set when the CPU supports AVX2.
                        #[cfg(target_arch = "x86_64")]
                        unsafe {
                            sgm_forward1_avx2::<C>(
                                ctx, y, l, buf, shape, unit, nibbles, aggregator, c, a,
                            )
                        };
                    } else {
                        sgm_forward1::<C>(
                            ctx, y, l, buf, shape, unit, nibbles, aggregator, c, a, false,
                        );
                    }
                }
            }
            // Forward: each row's costs, normalised into the volume, then the forward paths.
            if unit1.is_none() {
                dense::for_each_row::<C, u32>(
                    rows,
                    rev,
                    C::Px::default(),
                    rad,
                    dmin,
                    h,
                    0..h,
                    &left,
                    &right,
                    |y, s| {
                        dense::horizontal_row(s, rad, dmin);
                        let (c, a) = (
                            &mut volume[y * row_len..(y + 1) * row_len],
                            &mut aggregated[y * row_len..(y + 1) * row_len],
                        );
                        if s.avx2 {
                            // SAFETY: `avx2` is only set when the CPU supports AVX2.
                            #[cfg(target_arch = "x86_64")]
                            unsafe {
                                sgm_forward_avx2(ctx, y, s, aggregator, c, a)
                            };
                        } else {
                            sgm_forward(ctx, y, s, aggregator, c, a);
                        }
                    },
                );
            }
            // Backward: the other paths complete each row's aggregate, then its selection.
            for y in (0..h).rev() {
                let (c, a) = (
                    &volume[y * row_len..(y + 1) * row_len],
                    &aggregated[y * row_len..(y + 1) * row_len],
                );
                let row = &mut map[y * w..(y + 1) * w];
                let t = &mut total[..];
                if rows.avx2 {
                    // SAFETY: `avx2` is only set when the CPU supports AVX2.
                    #[cfg(target_arch = "x86_64")]
                    unsafe {
                        sgm_backward_avx2(ctx, y, rows, rs, aggregator, c, a, t, row)
                    };
                } else {
                    sgm_backward::<false>(ctx, y, rows, rs, aggregator, c, a, t, row);
                }
            }
        }
        Engine::Grid(s) => run_grid::<C>(ctx, s, pool, rev, left, right, map),
    }
}

/// The grid mode: its pieces of block rows shared out on the pool's threads.
fn run_grid<C: PixelCost>(
    ctx: &Ctx,
    s: &mut GridScratch,
    pool: Option<&rayon::ThreadPool>,
    rev: Option<&mut PxBuffers>,
    left: Plane<C::Px>,
    right: Plane<C::Px>,
    map: &mut [f32],
) where
    C::Px: StripPx,
{
    let (w, h, p) = (ctx.w, ctx.h, ctx.p);
    let dmin = ctx.dmin();
    let n = p.window.size();
    let pad = C::Px::default();
    let bw = s.blocks.width();
    let per = s.rows_per_piece();
    let shared = rev.expect("allocated for grid mode");
    let (blocks, workers) = (s.blocks.as_mut_slice(), &mut s.workers);
    // One piece, a run of block rows: their blocks, then each block's disparity over
    // its pixels (one row per block row, then copies).
    let work = |i: usize,
                wk: &mut grid::GridWorker,
                rev: &mut [C::Px],
                blocks: &mut [f32],
                out: &mut [f32]| {
        let rows = i * per..i * per + blocks.len() / bw;
        grid::for_each_block::<C>(
            wk,
            n,
            dmin,
            (w, h),
            rows,
            &left,
            &right,
            pad,
            rev,
            blocks,
            |by, bx, c| grid_block(ctx, by, bx, c),
        );
        for (rows, b) in out.chunks_mut(n * w).zip(blocks.chunks(bw)) {
            let (first, rest) = rows.split_at_mut(w);
            for (o, &d) in first.chunks_mut(n).zip(b) {
                o.fill(d);
            }
            for r in rest.chunks_mut(w) {
                r.copy_from_slice(first);
            }
        }
    };
    let pieces = blocks
        .chunks_mut(per * bw)
        .zip(map.chunks_mut(per * n * w))
        .enumerate();
    match pool {
        Some(pool) if workers.len() > 1 => {
            share(Some(pool), workers, pieces, |wk, (i, (b, out))| {
                let mut own = wk.rev.take().expect("a worker's own buffers");
                work(i, wk, C::Px::pick(&mut own).one(), b, out);
                wk.rev = Some(own);
            });
        }
        _ => {
            let wk = &mut workers[0];
            for (i, (b, out)) in pieces {
                match wk.rev.take() {
                    Some(mut own) => {
                        work(i, wk, C::Px::pick(&mut own).one(), b, out);
                        wk.rev = Some(own);
                    }
                    None => work(i, wk, C::Px::pick(shared).one(), b, out),
                }
            }
        }
    }
}

/// SGM on the pool's threads (see [`SgmThreads`]); the same map as the one-thread run.
#[allow(clippy::too_many_arguments)]
fn sgm_threaded<C: PixelCost>(
    ctx: &Ctx,
    pool: &rayon::ThreadPool,
    t: &mut SgmThreads,
    (avx2, neon): (bool, bool),
    unit1: Option<sgm_cost::Unit>,
    rs: &mut RowScratch,
    fwd: &mut RowSgm,
    (volume, aggregated, map): (&mut [u8], &mut [u16], &mut [f32]),
    left: &Plane<C::Px>,
    right: &Plane<C::Px>,
) where
    C::Px: StripPx,
{
    let (w, h, p) = (ctx.w, ctx.h, ctx.p);
    let (rad, dmin, nd) = (ctx.rad(), ctx.dmin(), p.range.count());
    let np = sgm_rows::padded(nd);
    let row_len = w * np;
    let per = t.strips[0].strip.rows.len();
    let pad = C::Px::default();
    // One-pixel costs are cheap beside the aggregation: there each pass makes the cost rows
    // of the half it starts with (step 2), while they are in cache.
    let own_costs = unit1.filter(|_| t.strips.len() >= 2);
    // 1. The cost volume, one strip of rows per thread.
    if own_costs.is_none() {
        {
            let parts = t.strips.iter_mut().zip(volume.chunks_mut(per * row_len));
            each(Some(pool), parts, |(st, vol)| {
                let SgmStrip { strip, nibbles } = st;
                let Strip {
                    rows,
                    scratch,
                    bufs,
                } = strip;
                let first = rows.start;
                let buf = C::Px::pick(bufs);
                let at = |y: usize| (y - first) * row_len..(y - first + 1) * row_len;
                match unit1 {
                    Some(unit) => {
                        let one = buf.one();
                        for y in rows.clone() {
                            reversed(right.row(y), pad, one);
                            let (l, c) = (left.row(y), &mut vol[at(y)]);
                            sgm_cost::row::<C>(l, one, dmin, nd, np, unit, c, nibbles, avx2, neon);
                        }
                    }
                    None => dense::for_each_row::<C, u32>(
                        scratch,
                        buf,
                        pad,
                        rad,
                        dmin,
                        h,
                        rows.clone(),
                        left,
                        right,
                        |y, s| {
                            dense::horizontal_row(s, rad, dmin);
                            let c = &mut vol[at(y)];
                            if s.avx2 {
                                // SAFETY: `avx2` is only set when the CPU supports AVX2.
                                #[cfg(target_arch = "x86_64")]
                                unsafe {
                                    sgm_normalise_avx2(ctx, y, s, c)
                                };
                            } else {
                                sgm_normalise(ctx, y, s, c);
                            }
                        },
                    ),
                }
            });
        }
    }
    // 2. The forward pass down the top half beside the backward pass up the bottom half.
    let SgmThreads {
        strips,
        back,
        zeros,
        fwd_row,
        back_total,
        back_rows,
    } = t;
    let m = h / 2;
    let (top, bottom) = aggregated.split_at_mut(m * row_len);
    let (map_top, map_bottom) = map.split_at_mut(m * w);
    let (vtop, vbottom) = volume.split_at_mut(m * row_len);
    let sgm = &p.sgm;
    let cost_row = |st: &mut SgmStrip, y: usize, c: &mut [u8]| {
        if let Some(unit) = own_costs {
            let one = C::Px::pick(&mut st.strip.bufs).one();
            reversed(right.row(y), pad, one);
            let l = left.row(y);
            sgm_cost::row::<C>(l, one, dmin, nd, np, unit, c, &mut st.nibbles, avx2, neon);
        }
    };
    let (s0, s1) = strips.split_at_mut(1);
    let (s0, mut s1) = (&mut s0[0], s1.first_mut());
    {
        both(
            Some(pool),
            || {
                let rows = top
                    .chunks_exact_mut(row_len)
                    .zip(vtop.chunks_exact_mut(row_len));
                for (y, (out, c)) in rows.enumerate() {
                    cost_row(s0, y, c);
                    agg_row(fwd, sgm, Pass::Forward, y == 0, c, &[], out, avx2);
                }
            },
            || {
                let rows = bottom
                    .chunks_exact_mut(row_len)
                    .zip(vbottom.chunks_exact_mut(row_len));
                for (i, (out, c)) in rows.enumerate().rev() {
                    let y = m + i;
                    if let Some(s1) = s1.as_deref_mut() {
                        cost_row(s1, y, c);
                    }
                    let last = y + 1 == h;
                    agg_row(back, sgm, Pass::Backward, last, c, zeros, out, avx2);
                }
            },
        );
    }
    let volume = &*volume;
    let vol = |y: usize| &volume[y * row_len..(y + 1) * row_len];
    // 3. Each pass goes on into the other half, whose rows are then complete.
    let (top, bottom) = (&*top, &*bottom);
    {
        both(
            Some(pool),
            || {
                for (i, row) in map_bottom.chunks_exact_mut(w).enumerate() {
                    let y = m + i;
                    agg_row(fwd, sgm, Pass::Forward, y == 0, vol(y), &[], fwd_row, avx2);
                    let b = &bottom[i * row_len..(i + 1) * row_len];
                    for (t, &b) in fwd_row.iter_mut().zip(b) {
                        *t = t.wrapping_add(b);
                    }
                    select_sgm_row(ctx, y, (avx2, neon), rs, None, fwd_row, row);
                }
            },
            || {
                for (y, row) in map_top.chunks_exact_mut(w).enumerate().rev() {
                    let f = &top[y * row_len..(y + 1) * row_len];
                    agg_row(
                        back,
                        sgm,
                        Pass::Backward,
                        y + 1 == h,
                        vol(y),
                        f,
                        back_total,
                        avx2,
                    );
                    let winners = back.winners();
                    select_sgm_row(ctx, y, (avx2, neon), back_rows, winners, back_total, row);
                }
            },
        );
    }
}

/// [`RowSgm::row`], compiled for AVX2 where `avx2` (as the one-thread run's fused stages).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn agg_row(
    agg: &mut RowSgm,
    sgm: &crate::aggregate::sgm::SgmParams,
    pass: Pass,
    first: bool,
    cost: &[u8],
    fwd: &[u16],
    out: &mut [u16],
    avx2: bool,
) {
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        // SAFETY: `avx2` is only set when the CPU supports AVX2.
        return unsafe { agg_row_avx2(agg, sgm, pass, first, cost, fwd, out) };
    }
    agg.row(sgm, pass, first, cost, fwd, out, avx2)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn agg_row_avx2(
    agg: &mut RowSgm,
    sgm: &crate::aggregate::sgm::SgmParams,
    pass: Pass,
    first: bool,
    cost: &[u8],
    fwd: &[u16],
    out: &mut [u16],
) {
    agg.row(sgm, pass, first, cost, fwd, out, true)
}

/// [`sgm_select`], AVX2 where `avx2`.
#[inline(always)]
fn select_sgm_row(
    ctx: &Ctx,
    y: usize,
    (avx2, neon): (bool, bool),
    rs: &mut RowScratch,
    winners: Option<&[u16]>,
    total: &[u16],
    row: &mut [f32],
) {
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        // SAFETY: `avx2` is only set when the CPU supports AVX2.
        return unsafe { sgm_select_avx2(ctx, y, neon, rs, winners, total, row) };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = avx2;
    sgm_select::<false>(ctx, y, neon, rs, winners, total, row)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn sgm_normalise_avx2(ctx: &Ctx, y: usize, s: &mut DenseScratch, cost: &mut [u8]) {
    sgm_normalise(ctx, y, s, cost)
}

/// Row `y`'s window costs normalised into its row of the cost volume.
#[inline(always)]
fn sgm_normalise(ctx: &Ctx, y: usize, s: &mut DenseScratch, cost: &mut [u8]) {
    let (w, p) = (ctx.w, ctx.p);
    let (rad, dmin, nd) = (ctx.rad(), ctx.dmin(), p.range.count());
    let np = sgm_rows::padded(nd);
    let unit = ctx.unit();
    let ys = ctx.rows_of(y);
    for x in 0..w {
        let xs = ctx.cols_of(x.max(rad), rad);
        let area = ((xs.1 - xs.0) * (ys.1 - ys.0)) as u64;
        let rc = &mut s.rowcost[x * nd..(x + 1) * nd];
        if p.cost == Cost::Zncc {
            ctx.zncc_curve(rc, dmin, xs, ys);
        }
        sgm_cost::sgm_normalise_pixel(rc, area, unit, &mut cost[x * np..(x + 1) * np]);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn sgm_forward_avx2(
    ctx: &Ctx,
    y: usize,
    s: &mut DenseScratch,
    agg: &mut RowSgm,
    cost: &mut [u8],
    out: &mut [u16],
) {
    sgm_forward(ctx, y, s, agg, cost, out)
}

/// SGM, forward pass, row `y`: its window costs (ZNCC transformed) normalised into the cost
/// volume's row, then aggregated along the forward paths into `out`.
#[inline(always)]
fn sgm_forward(
    ctx: &Ctx,
    y: usize,
    s: &mut DenseScratch,
    agg: &mut RowSgm,
    cost: &mut [u8],
    out: &mut [u16],
) {
    sgm_normalise(ctx, y, s, cost);
    agg.row(&ctx.p.sgm, Pass::Forward, y == 0, cost, &[], out, s.avx2);
}

/// [`sgm_forward1`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn sgm_forward1_avx2<C: PixelCost>(
    ctx: &Ctx,
    y: usize,
    left: &[C::Px],
    rev: &[C::Px],
    shape: (usize, usize, usize),
    unit: sgm_cost::Unit,
    nibbles: &mut [u64],
    agg: &mut RowSgm,
    cost: &mut [u8],
    out: &mut [u16],
) {
    sgm_forward1::<C>(
        ctx, y, left, rev, shape, unit, nibbles, agg, cost, out, true,
    )
}

/// SGM with a one-pixel window, forward pass, row `y`: its normalised costs straight from
/// the pixels ([`sgm_cost::row`]) into the cost volume's row, then the forward paths.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn sgm_forward1<C: PixelCost>(
    ctx: &Ctx,
    y: usize,
    left: &[C::Px],
    rev: &[C::Px],
    (dmin, nd, np): (usize, usize, usize),
    unit: sgm_cost::Unit,
    nibbles: &mut [u64],
    agg: &mut RowSgm,
    cost: &mut [u8],
    out: &mut [u16],
    avx2: bool,
) {
    sgm_cost::row::<C>(
        left,
        rev,
        dmin,
        nd,
        np,
        unit,
        cost,
        nibbles,
        avx2,
        agg.neon(),
    );
    agg.row(&ctx.p.sgm, Pass::Forward, y == 0, cost, &[], out, avx2);
}

/// [`sgm_backward`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn sgm_backward_avx2(
    ctx: &Ctx,
    y: usize,
    s: &mut DenseScratch,
    rs: &mut RowScratch,
    agg: &mut RowSgm,
    cost: &[u8],
    fwd: &[u16],
    total: &mut [u16],
    row: &mut [f32],
) {
    sgm_backward::<true>(ctx, y, s, rs, agg, cost, fwd, total, row)
}

/// SGM, backward pass, row `y`: the backward paths added into `total`, which then holds the
/// row's aggregate, and selection (texture threshold, winner, LR check) from it.
///
/// Each pixel selects from the `u16` aggregate cut to the disparities it searches (a
/// prefix), which selects exactly what the curve with [`UNSEARCHED`] entries does; with
/// `AVX` (only inside AVX2 code) by the AVX2 argmin.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn sgm_backward<const AVX: bool>(
    ctx: &Ctx,
    y: usize,
    s: &mut DenseScratch,
    rs: &mut RowScratch,
    agg: &mut RowSgm,
    cost: &[u8],
    fwd: &[u16],
    total: &mut [u16],
    row: &mut [f32],
) {
    let p = ctx.p;
    agg.row(
        &p.sgm,
        Pass::Backward,
        y + 1 == ctx.h,
        cost,
        fwd,
        total,
        s.avx2,
    );
    sgm_select::<AVX>(ctx, y, s.neon, rs, agg.winners(), total, row);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn sgm_select_avx2(
    ctx: &Ctx,
    y: usize,
    neon: bool,
    rs: &mut RowScratch,
    winners: Option<&[u16]>,
    total: &[u16],
    row: &mut [f32],
) {
    sgm_select::<true>(ctx, y, neon, rs, winners, total, row)
}

/// Selects row `y`'s disparities from its total aggregate (`[x][np]`), with the kernel's
/// `winners` where it found them.
#[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
#[inline(always)]
fn sgm_select<const AVX: bool>(
    ctx: &Ctx,
    y: usize,
    neon: bool,
    rs: &mut RowScratch,
    winners: Option<&[u16]>,
    total: &[u16],
    row: &mut [f32],
) {
    let (w, p) = (ctx.w, ctx.p);
    let (rad, dmin, nd) = (ctx.rad(), ctx.dmin(), p.range.count());
    let np = sgm_rows::padded(nd);
    let searched = |x: usize| (x + 1).saturating_sub(rad + dmin).min(nd);
    let texture = ctx.prepared.texture.is_some();
    // Where the kernel found the winners and nothing but the winner is selected, the pixels
    // that search all `nd` disparities take it as it is.
    let plain = !texture && p.post.uniqueness == 0 && p.post.subpixel == Subpixel::None;
    let all = (dmin + rad + nd).saturating_sub(1).min(w);
    let general = match winners {
        Some(best) if plain => {
            for x in all..w {
                rs.best_k[x] = best[x] as u32;
                row[x] = (dmin + best[x] as usize) as f32;
            }
            0..all
        }
        _ => 0..w,
    };
    for x in general {
        row[x] = INVALID;
        if x < dmin + rad || (texture && !ctx.textured(ctx.cols_of(x, rad), ctx.rows_of(y))) {
            continue;
        }
        let curve = &total[x * np..x * np + searched(x)];
        let m = match winners {
            // Where all `nd` disparities are searched, the kernel's winner is the curve's.
            Some(best) if curve.len() == nd => {
                let k = best[x] as usize;
                Some((curve[k], k))
            }
            _ => argmin_of::<AVX>(curve),
        };
        if let Some((k, pos)) = select::select_with(curve, &p.post, m) {
            rs.best_k[x] = k as u32;
            row[x] = dmin as f32 + pos;
        }
    }
    if let Some(tol) = p.post.lr_check {
        // The bound checked when the matcher is built, `paths * (63 + p2) <= u16::MAX`, with
        // an even number of paths keeps every total below `u16::MAX`, the lanes' "none".
        lr_check_rows::<u16, AVX>(ctx, tol, total, np, searched, rs, row, neon);
    }
}

/// The lanes [`lr_check_rows`] runs on: `u16` SGM totals, `u32` dense costs; each with its
/// scratch and its vectors.
trait LrLane: Copy + PartialOrd + Into<u32> {
    /// Above every cost ([`UNSEARCHED`] for `u32`): a right pixel's start, and "no `k`".
    const NONE: Self;
    /// The vectors of this lane type in `S`.
    type V<S: Isa>: Lanes<E = Self>;
    fn from_k(k: usize) -> Self;
    fn scratch(rs: &mut RowScratch) -> (&mut [Self], &mut [Self], &mut [u32], &[u32]);
}

impl LrLane for u16 {
    const NONE: Self = u16::MAX;
    type V<S: Isa> = S::U16;
    fn from_k(k: usize) -> Self {
        k as u16
    }
    fn scratch(rs: &mut RowScratch) -> (&mut [u16], &mut [u16], &mut [u32], &[u32]) {
        (
            &mut rs.right_min,
            &mut rs.right_arg,
            &mut rs.right_k,
            &rs.best_k,
        )
    }
}

impl LrLane for u32 {
    const NONE: Self = UNSEARCHED;
    type V<S: Isa> = S::U32;
    fn from_k(k: usize) -> Self {
        k as u32
    }
    fn scratch(rs: &mut RowScratch) -> (&mut [u32], &mut [u32], &mut [u32], &[u32]) {
        (
            &mut rs.right_min32,
            &mut rs.right_arg32,
            &mut rs.right_k,
            &rs.best_k,
        )
    }
}

/// The left-right check of one row: a pixel whose match disagrees with the right image's
/// own winner becomes invalid, the right pixel `xr` taking the best `k` over the left pixels
/// `xr + dmin + k` that see it (ties to the smallest `k`, as [`crate::reference`] does).
/// From a row of costs (`[x][stride]`, [`LrLane::NONE`] or above where not searched), in
/// one pass: pixel `x`'s costs at `k = 0, 1, ..` belong to the right pixels
/// `xr = x - dmin - k`, so with the right pixels' minima stored reversed (`j = w - 1 - xr`)
/// they update the contiguous `j0 + k`. Taking a cost only where it is strictly lower, in
/// increasing `x` (increasing `k` for each `xr`), keeps the smallest `k` of a tie. On AVX2
/// vectors with `AVX` (only inside AVX2 code), on NEON ones with `neon` (aarch64 only,
/// unless the portable kernels were asked for).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn lr_check_rows<T: LrLane, const AVX: bool>(
    ctx: &Ctx,
    tol: u32,
    costs: &[T],
    stride: usize,
    searched: impl Fn(usize) -> usize,
    rs: &mut RowScratch,
    row: &mut [f32],
    neon: bool,
) {
    #[cfg(not(target_arch = "aarch64"))]
    let _ = neon;
    let (w, nd, dmin) = (ctx.w, ctx.p.range.count(), ctx.dmin());
    let (mins, args, right_k, best_k) = T::scratch(rs);
    let (mins, args) = (&mut mins[..w + dmin + nd], &mut args[..w + dmin + nd]);
    mins.fill(T::NONE);
    args.fill(T::NONE);
    for x in 0..w {
        let n = searched(x);
        let j0 = w - 1 - x + dmin;
        let t = &costs[x * stride..x * stride + n];
        let (m, a) = (&mut mins[j0..j0 + n], &mut args[j0..j0 + n]);
        #[cfg(target_arch = "x86_64")]
        if AVX {
            // `AVX` is set only in AVX2 code, run only on AVX2 CPUs.
            right_minima_lanes::<T::V<Avx2>>(t, m, a);
            continue;
        }
        #[cfg(target_arch = "aarch64")]
        if neon {
            right_minima_lanes::<T::V<Neon>>(t, m, a);
            continue;
        }
        right_minima_lanes::<T::V<Scalar>>(t, m, a);
    }
    for (xr, rk) in right_k.iter_mut().enumerate() {
        let a = args[w - 1 - xr];
        *rk = if a == T::NONE { u32::MAX } else { a.into() };
    }
    invalidate_mismatches(dmin, tol, best_k, right_k, row);
}

/// One pixel's costs `t` into the right pixels' minima `m` and their `k` (`a`): where
/// `t[i] < m[i]`, `m[i] = t[i]` and `a[i] = k0 + i`.
#[inline(always)]
fn right_minima<T: LrLane>(t: &[T], m: &mut [T], a: &mut [T], k0: usize) {
    for (k, ((m, a), &c)) in m.iter_mut().zip(a.iter_mut()).zip(t).enumerate() {
        if c < *m {
            (*m, *a) = (c, T::from_k(k0 + k));
        }
    }
}

/// [`right_minima`] `V::N` lanes at a time (`c < m` as not `c >= m`), the scalar one for
/// the last partial chunk.
#[inline(always)]
fn right_minima_lanes<V: Lanes>(t: &[V::E], m: &mut [V::E], a: &mut [V::E])
where
    V::E: LrLane,
{
    let n = t.len().min(m.len()).min(a.len());
    let full = n / V::N * V::N;
    let iota = V::iota();
    let (tp, mp, ap) = (t.as_ptr(), m.as_mut_ptr(), a.as_mut_ptr());
    for k in (0..full).step_by(V::N) {
        // SAFETY: `k + N <= n`, inside all three slices.
        unsafe {
            let c = V::load(tp.add(k));
            let old = V::load(mp.add(k));
            let kv = iota.add(V::splat(V::E::from_k(k)));
            let av = V::select(c.ge(old), V::load(ap.add(k)), kv);
            c.min(old).store(mp.add(k));
            av.store(ap.add(k));
        }
    }
    right_minima(&t[full..n], &mut m[full..n], &mut a[full..n], full);
}

/// The first minimum of a `u16` curve, by the AVX2 kernel with `AVX` (only inside AVX2
/// code).
#[inline(always)]
fn argmin_of<const AVX: bool>(curve: &[u16]) -> Option<(u16, usize)> {
    #[cfg(target_arch = "x86_64")]
    if AVX {
        // SAFETY: `AVX` is set only in AVX2 code (`sgm_backward_avx2`), run only on AVX2 CPUs.
        return unsafe { select::argmin_u16_avx2(curve) };
    }
    select::argmin(curve)
}

/// [`dense_row`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn dense_row_avx2(
    ctx: &Ctx,
    y: usize,
    s: &mut DenseScratch,
    rs: &mut RowScratch,
    row: &mut [f32],
) {
    dense_row::<true>(ctx, y, s, rs, row)
}

/// Texture threshold with x-widening, ZNCC transform, selection and LR check of one row.
#[allow(clippy::needless_range_loop)]
#[inline(always)]
fn dense_row<const AVX: bool>(
    ctx: &Ctx,
    y: usize,
    s: &mut DenseScratch,
    rs: &mut RowScratch,
    row: &mut [f32],
) {
    let (w, p) = (ctx.w, ctx.p);
    let (rad, dmin, nd) = (ctx.rad(), ctx.dmin(), p.range.count());
    let ys = ctx.rows_of(y);
    let first = (dmin + rad).min(w);
    rs.rx.fill(rad);
    rs.textured.fill(true);
    if ctx.prepared.texture.is_some() {
        for x in first..w {
            if ctx.textured(ctx.cols_of(x, rad), ys) {
                continue;
            }
            rs.textured[x] = false;
            let max_rx = (p.window.size() * p.post.widen.max(1) as usize / 2).min(x - dmin);
            let Some(rx) = (rad + 1..=max_rx).find(|&rx| ctx.textured(ctx.cols_of(x, rx), ys))
            else {
                continue;
            };
            rs.textured[x] = true;
            rs.rx[x] = rx;
            let (x0, x1) = ctx.cols_of(x, rx);
            for k in 0..nd {
                let c = if dmin + k + rx > x {
                    UNSEARCHED
                } else {
                    s.columns_cost(y, k, x0, x1 - 1)
                };
                s.rowcost[x * nd + k] = c;
            }
        }
    }
    if p.cost == Cost::Zncc {
        for x in first..w {
            let xs = ctx.cols_of(x, rs.rx[x]);
            ctx.zncc_curve(&mut s.rowcost[x * nd..(x + 1) * nd], dmin, xs, ys);
        }
    }
    for x in 0..w {
        row[x] = INVALID;
        if x < first || !rs.textured[x] {
            continue;
        }
        if let Some((k, pos)) = select::select(&s.rowcost[x * nd..(x + 1) * nd], &p.post) {
            rs.best_k[x] = k as u32;
            row[x] = dmin as f32 + pos;
        }
    }
    if let Some(tol) = p.post.lr_check {
        // Unsearched costs are UNSEARCHED, which never wins: every pixel passes all `nd`.
        let neon = s.neon;
        lr_check_rows::<u32, AVX>(ctx, tol, &s.rowcost, nd, |_| nd, rs, row, neon);
    }
}

/// The left-right check's verdict: a valid pixel whose right pixel picked a `k` more than
/// `tol` away (or none) becomes invalid.
fn invalidate_mismatches(dmin: usize, tol: u32, best_k: &[u32], right_k: &[u32], row: &mut [f32]) {
    for (x, (d, &k)) in row.iter_mut().zip(best_k).enumerate() {
        if !is_valid(*d) {
            continue;
        }
        let rk = right_k[x - dmin - k as usize];
        if rk == u32::MAX || rk.abs_diff(k) > tol {
            *d = INVALID;
        }
    }
}

/// ZNCC transform, texture threshold and selection of one block from its cost curve.
fn grid_block(ctx: &Ctx, by: usize, bx: usize, curve: &mut [u32]) -> f32 {
    let (w, h, p) = (ctx.w, ctx.h, ctx.p);
    let (n, dmin) = (p.window.size(), ctx.dmin());
    let ys = (by * n, ((by + 1) * n).min(h));
    let xs = (bx * n, ((bx + 1) * n).min(w));
    if p.cost == Cost::Zncc {
        ctx.zncc_curve(curve, dmin, xs, ys);
    }
    if ctx.textured(xs, ys) {
        select::select(curve, &p.post).map_or(INVALID, |(_, pos)| dmin as f32 + pos)
    } else {
        INVALID
    }
}
