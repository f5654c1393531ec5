//! The matcher: built once for an image size, then run on every frame without allocating.
//!
//! A frame goes through these stages, each owning its scratch from construction; this module
//! only builds them and runs them in turn:
//!
//! 1. **Prepare** ([`crate::prepare::frame`]): the x-Sobel prefilter or census transform,
//!    and integral images for ZNCC statistics and the texture measure.
//! 2. **Match**, one mode's frame, all reading the frame through [`crate::cost::window`]:
//!    - dense ([`crate::aggregate::dense::frame`]): per-pixel costs ([`crate::cost`]) summed
//!      into window costs row by row, each row then texture-checked and x-widened,
//!      ZNCC-transformed, selected ([`crate::select`]: winner-take-all, uniqueness,
//!      sub-pixel) and left-right checked ([`crate::post::lr`]);
//!    - grid ([`crate::aggregate::grid::frame`]): one cost curve per block, selected;
//!    - SGM ([`crate::aggregate::sgm::frame`]): window costs normalised into the cost
//!      volume, aggregated along the paths ([`crate::sgm`]) and selected row by row.
//! 3. **Map**: speckle filter ([`crate::post::speckle`]), the segmentation-guided plane fill
//!    ([`crate::segment`], its segmentation beside step 2), hole filling
//!    ([`crate::post::holes`]), and each pixel's [`Confidence`]: measured, plane-filled,
//!    hole-filled or invalid.

use crate::aggregate::dense::{self, Strip};
use crate::aggregate::grid::{self, GridScratch};
use crate::aggregate::sgm::frame::{self as sgm_frame, SgmScratch};
use crate::base::disparity::DisparityMap;
use crate::base::error::{MatchError, bytes_of, try_zeroed};
use crate::base::image::{ImageView, Plane};
use crate::base::par::both;
use crate::base::params::{ConfigError, Cost, MatchParams, Mode};
use crate::cost::window::Ctx;
use crate::cost::{Hamming, Hamming32, PixelCost, Product, Sad, Ssd, fits_u16, pixel_max};
use crate::post::segment::{Confidence, SegmentFill};
use crate::post::{self, SpeckleScratch};
use crate::prepare::frame::Prepared;
use crate::prepare::rows::{PxKind, StripPx};
use crate::select::row::RowScratch;

#[derive(Debug)]
enum Engine {
    /// One strip per thread, each with its own scratch and its own row scratch.
    Dense(Vec<(Strip, RowScratch)>),
    Grid(GridScratch),
    Sgm(Box<SgmScratch>),
}

impl Engine {
    /// Matches a frame into `map` with the per-pixel cost `C`.
    #[allow(clippy::too_many_arguments)]
    fn run<C: PixelCost>(
        &mut self,
        ctx: &Ctx,
        rs: &mut RowScratch,
        pool: Option<&rayon::ThreadPool>,
        left: Plane<C::Px>,
        right: Plane<C::Px>,
        map: &mut [f32],
    ) where
        C::Px: StripPx,
    {
        match self {
            Engine::Dense(strips) => dense::frame::run::<C>(ctx, strips, pool, left, right, map),
            Engine::Grid(s) => grid::frame::run::<C>(ctx, s, pool, left, right, map),
            Engine::Sgm(s) => sgm_frame::run::<C>(ctx, s, rs, pool, left, right, map),
        }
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
        let mut parts: Vec<(&'static str, u64)> = Vec::new();
        match params.mode {
            Mode::Dense => parts.push((
                "dense cost rows (width x disparities, per thread)",
                dense::frame::bytes(params, (w, h), threads),
            )),
            Mode::Grid => grid::frame::bytes(params, (w, h), threads, &mut parts),
            Mode::Sgm => SgmScratch::bytes(params, (w, h), threads, &mut parts),
        }
        Prepared::bytes(params, (w, h), &mut parts);
        parts.push(("selection rows", RowScratch::bytes(w, params)));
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
        let (avx2, neon) = (
            crate::base::cpu::detect_avx2(),
            cfg!(target_arch = "aarch64"),
        );
        let engine = match params.mode {
            Mode::Dense => Engine::Dense(dense::frame::strips(
                &params,
                (width, height),
                1,
                (avx2, neon),
            )),
            Mode::Grid => {
                let n = params.window.size();
                let narrow = fits_u16(pixel_max(&params), (n * n) as u64);
                let shape = (n, nd, params.range.min() as usize);
                let kind = PxKind::of(&params);
                Engine::Grid(GridScratch::new(shape, (width, height), narrow, kind))
            }
            Mode::Sgm => Engine::Sgm(Box::new(SgmScratch::new(&params, width, height)?)),
        };
        let prepared = Prepared::new(&params, width, height)?;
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
            rows: RowScratch::new(width, &params),
            pool: None,
            speckle: params
                .post
                .speckle
                .map(|_| SpeckleScratch::new(width, height)),
            segments,
            confidence: try_zeroed(Some(pixels), "the confidence map")?,
            avx2,
            neon,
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
        self.prepared
            .run(&p, left, right, pool, (self.avx2, self.neon));
        let ctx = Ctx {
            p: &p,
            w,
            h,
            prepared: &self.prepared,
        };
        let (e, rs, map) = (&mut self.engine, &mut self.rows, out.as_mut_slice());
        let pr = &self.prepared;
        let (lb, rb) = pr.grey(&p, left, right);
        let mut matching = || match p.cost {
            Cost::Sad => e.run::<Sad>(&ctx, rs, pool, lb, rb, map),
            Cost::Ssd => e.run::<Ssd>(&ctx, rs, pool, lb, rb, map),
            Cost::Zncc => e.run::<Product>(&ctx, rs, pool, lb, rb, map),
            Cost::Census if PxKind::of(&p) == PxKind::Codes32 => {
                let (l, r) = pr.codes32(w);
                e.run::<Hamming32>(&ctx, rs, pool, l, r, map)
            }
            Cost::Census => {
                let (l, r) = pr.codes(w);
                e.run::<Hamming>(&ctx, rs, pool, l, r, map)
            }
        };
        // The segmentation needs only the left image: it runs beside the matching.
        let mut segmented = Ok(());
        match &mut self.segments {
            Some(s) => both(pool, matching, || segmented = s.segment(left)),
            None => matching(),
        }
        segmented?;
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
                self.engine =
                    Engine::Dense(dense::frame::strips(&p, (w, h), threads, (avx2, neon)));
            }
            Engine::Grid(g) => {
                if threads > 1 || g.workers.len() > 1 {
                    let n = p.window.size();
                    let narrow = fits_u16(pixel_max(&p), (n * n) as u64);
                    g.set_threads(threads, (n, nd, dmin), w, narrow, PxKind::of(&p), avx2);
                }
            }
            Engine::Sgm(s) => s.set_threads(&p, (w, h), threads, (avx2, neon)),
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
        match &mut self.engine {
            Engine::Dense(strips) => {
                for (s, _) in strips {
                    s.scratch.avx2 = false;
                    s.scratch.neon = false;
                }
            }
            Engine::Sgm(s) => s.use_portable_kernels(),
            Engine::Grid(s) => s.use_portable_kernels(),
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
