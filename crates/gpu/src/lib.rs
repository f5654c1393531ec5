//! stereopilot's matcher on the GPU: wgpu with WGSL compute shaders, bit-identical to the CPU
//! [`stereo::Matcher`].
//!
//! Why it looks like this:
//!
//! * **Bit for bit, or refused.** The CPU matcher's arithmetic is integer from the census
//!   codes to the winner (costs normalised to `0..=63` by integer division, `u16` path sums,
//!   integer uniqueness and left-right rules); the shaders repeat exactly that, in `u32`. The
//!   one floating-point step, the sub-pixel division, is not done in WGSL (whose division is
//!   not correctly rounded): the GPU writes each winner's integer numerator and denominator
//!   and the host divides in `f64` as [`stereo`] does. Settings the shaders do not implement
//!   are refused by [`GpuMatcher::new`] with [`GpuError::Unsupported`], never approximated.
//! * **Geometry fixed at construction.** As [`stereo::Matcher`]: [`GpuMatcher::new`] checks
//!   the parameters, picks the adapter, compiles the pipelines and creates every buffer and
//!   bind group for one image size and disparity count; [`GpuMatcher::compute`] checks only
//!   sizes and writes into a caller-owned map, creating no buffer (wgpu itself still records
//!   a command buffer and stages the upload per frame).
//! * **Stages as the CPU's.** One shader per stage (`census.wgsl`; for SGM `cost.wgsl` and
//!   one `path.wgsl` dispatch per direction; for dense `dense_cols.wgsl` then
//!   `dense_rows.wgsl`; for grid `grid_cost.wgsl`; then `select.wgsl` for all three), each a
//!   plain transcription of the stage in `stereo::reference`, so a reader can hold the two
//!   side by side. The dense and grid stages share `pixel.wgsl`'s per-pixel costs. The
//!   select stage reads one `u32` volume each way: SGM's path totals, dense's raw window
//!   sums or the grid's block sums (which, as the CPU's, are not normalised), searched up to
//!   the same left-edge clamp, per pixel or (grid) per block; the host repeats each block's
//!   disparity over its pixels.
//!
//! What runs here: [`stereo::Mode::Sgm`] with [`stereo::Cost::Census`] (any census window,
//! any SGM window, 4 or 8 paths, any P1/P2), [`stereo::Mode::Dense`] and
//! [`stereo::Mode::Grid`] with [`stereo::Cost::Census`] (any census window),
//! [`stereo::Cost::Sad`] or [`stereo::Cost::Ssd`] (raw or x-Sobel prefiltered), any window or
//! block; in all, the texture threshold, uniqueness, parabola and equiangular sub-pixel fits
//! and (not in the grid, where stereo refuses it) the left-right check. SSD's window sums
//! fit `u32` (63 x 63 x 255^2 < 2^32) but not times the uniqueness rule's 100, so that rule
//! compares in 64 bits built from `u32` halves, as the CPU's `u64`. Not yet: ZNCC, SGM on
//! SAD or SSD, x-widening and the map-level post stages (speckles, segment fill, hole
//! filling).
//!
//! Not tuned yet, as no GPU has timed it: the SGM cost stage sums each window from scratch
//! per disparity (no box sums: right for the one-pixel window SGM presets use, slow for wide
//! ones; the dense passes sum columns then rows, `2 x side` reads per cost), both volumes are
//! `u32` on the device (`8 x width x height x disparities` bytes), and a frame waits for its
//! own readback (no overlap of upload, compute and download).
#![deny(missing_docs)]

use std::sync::{Arc, Mutex};

use stereo::{Cost, DisparityMap, INVALID, ImageView, MatchParams, Mode, Prefilter, Subpixel};
use thiserror::Error;
use wgpu::util::DeviceExt;

/// What [`GpuMatcher::adapter`] and [`probe`] describe: wgpu's adapter information.
pub use wgpu::AdapterInfo;

/// The environment variable that turns a missing adapter from a skipped test into a failed
/// one (`scripts/test.sh` sets it, as lavapipe is installed there).
pub const REQUIRE_ADAPTER_ENV: &str = "STEREOPILOT_GPU_REQUIRED";

/// Why a GPU matcher could not be built or could not match a frame.
#[derive(Debug, Error)]
pub enum GpuError {
    /// The parameters are invalid for this size (as the CPU matcher would say).
    #[error(transparent)]
    Config(#[from] stereo::ConfigError),
    /// A setting the GPU path does not implement yet.
    #[error("the GPU matcher does not support {what} (yet); use --device cpu")]
    Unsupported {
        /// The setting.
        what: &'static str,
    },
    /// No wgpu adapter (no Vulkan, Metal or DX12 device, not even a software one).
    #[error("no GPU adapter found: {0}")]
    NoAdapter(String),
    /// The adapter refused a device.
    #[error("the GPU adapter refused a device: {0}")]
    Device(String),
    /// The volume is larger than the adapter can bind as one buffer.
    #[error(
        "the {what} needs {bytes} bytes, above the adapter's limit of {limit} bytes for one buffer"
    )]
    TooLarge {
        /// Which buffer.
        what: &'static str,
        /// Its size.
        bytes: u64,
        /// The adapter's limit.
        limit: u64,
    },
    /// An image or the output has another size than the matcher was built for.
    #[error("{what} is {got_w}x{got_h}, but the GPU matcher is for {width}x{height}")]
    SizeMismatch {
        /// Which buffer.
        what: &'static str,
        /// Its width.
        got_w: usize,
        /// Its height.
        got_h: usize,
        /// The matcher's width.
        width: usize,
        /// The matcher's height.
        height: usize,
    },
    /// Reading the result back failed (a lost device).
    #[error("reading the result back from the GPU failed: {0}")]
    Readback(String),
}

/// `path.wgsl`'s `MAX_ND`: the disparities one scan line keeps in workgroup memory.
const MAX_PATH_DISPARITIES: usize = 2048;

/// The winner flag in the select stage's output (`select.wgsl`'s `VALID`).
const VALID: u32 = 0x8000_0000;

/// The uniform every stage reads (`common.wgsl`'s `Params`): 20 `u32`.
fn params_words(p: &MatchParams, w: usize, h: usize) -> [u32; 20] {
    let c = p.census;
    let n = p.window.size();
    let (block, bw, bh) = match p.mode {
        Mode::Grid => (n, w.div_ceil(n), h.div_ceil(n)),
        _ => (0, 0, 0),
    };
    [
        w as u32,
        h as u32,
        p.range.count() as u32,
        p.range.min(),
        p.window.radius() as u32,
        (c.width() / 2) as u32,
        (c.height() / 2) as u32,
        c.bits(),
        p.sgm.p1 as u32,
        p.sgm.p2 as u32,
        p.post.uniqueness,
        match p.post.subpixel {
            Subpixel::None => 0,
            Subpixel::Parabola => 1,
            Subpixel::Equiangular => 2,
        },
        p.post.lr_check.is_some() as u32,
        p.post.lr_check.unwrap_or(0),
        (p.post.texture_threshold > 0.0) as u32,
        match p.cost {
            Cost::Sad => 1,
            Cost::Ssd => 2,
            // Census; ZNCC is refused by `check_supported`.
            _ => 0,
        },
        (p.prefilter == Prefilter::XSobel) as u32,
        block as u32,
        bw as u32,
        bh as u32,
    ]
}

/// Bytes of `n` `u32`s.
fn words(n: usize) -> u64 {
    4 * n as u64
}

/// `data` as the little-endian bytes a buffer holds.
fn le_bytes(data: &[u32]) -> Vec<u8> {
    data.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// The matcher on the GPU (SGM, dense or grid) for one image size and parameter set.
///
/// ```no_run
/// use stereo::{CensusWindow, DisparityMap, DisparityRange, MatchParams, Mode, Window};
/// use stereopilot_gpu::GpuMatcher;
/// let params = MatchParams {
///     mode: Mode::Sgm,
///     cost: stereo::Cost::Census,
///     census: CensusWindow::new(5, 5)?,
///     window: Window::new(1)?,
///     range: DisparityRange::new(0, 16)?,
///     ..MatchParams::default()
/// };
/// let pair = stereo::synthetic::slanted_plane(64, 32, 4.0, 0.0, 1);
/// let mut gpu = GpuMatcher::new(params, 64, 32)?;
/// let mut map = DisparityMap::new(64, 32);
/// gpu.compute(&pair.left.view(), &pair.right.view(), &mut map)?;
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct GpuMatcher {
    params: MatchParams,
    width: usize,
    height: usize,
    adapter: wgpu::AdapterInfo,
    device: wgpu::Device,
    queue: wgpu::Queue,
    pipelines: Pipelines,
    pixels: wgpu::Buffer,
    total: wgpu::Buffer,
    out: wgpu::Buffer,
    readback: wgpu::Buffer,
    /// Both images' bytes, packed for the upload (sized once).
    upload: Vec<u8>,
    /// The grid mode's block map, one disparity per block (empty in the other modes).
    blocks: DisparityMap,
    /// The readback's outcome, set by the map callback.
    mapped: Arc<Mutex<Option<Result<(), wgpu::BufferAsyncError>>>>,
}

/// The compiled stages and their bind groups.
struct Pipelines {
    /// The census transform, where the cost is census.
    census: Option<(wgpu::ComputePipeline, wgpu::BindGroup)>,
    aggregate: Aggregate,
    select: (wgpu::ComputePipeline, wgpu::BindGroup),
}

/// The stages that fill the volume the select stage reads.
enum Aggregate {
    /// SGM: the normalised cost volume, then one path dispatch per direction.
    Sgm {
        cost: (wgpu::ComputePipeline, wgpu::BindGroup),
        path: wgpu::ComputePipeline,
        /// One bind group and line count per direction aggregated.
        paths: Vec<(wgpu::BindGroup, u32)>,
    },
    /// Dense: the window's column sums, then its row sums (raw `u32` window costs).
    Dense {
        cols: (wgpu::ComputePipeline, wgpu::BindGroup),
        rows: (wgpu::ComputePipeline, wgpu::BindGroup),
    },
    /// Grid: each block's cost at each disparity (raw `u32` sums over its pixels).
    Grid {
        blocks: (wgpu::ComputePipeline, wgpu::BindGroup),
        /// Blocks across and down.
        size: (u32, u32),
    },
}

impl std::fmt::Debug for GpuMatcher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuMatcher")
            .field("width", &self.width)
            .field("height", &self.height)
            .field("adapter", &self.adapter.name)
            .finish_non_exhaustive()
    }
}

/// Refuses what the shaders do not implement, with no adapter needed (so a command can check
/// every input before the first frame).
pub fn check_supported(p: &MatchParams) -> Result<(), GpuError> {
    let no = |what| Err(GpuError::Unsupported { what });
    match (p.mode, p.cost) {
        (Mode::Sgm, Cost::Census)
        | (Mode::Dense | Mode::Grid, Cost::Census | Cost::Sad | Cost::Ssd) => {}
        (Mode::Sgm, _) => return no("SGM on costs other than census"),
        (Mode::Dense, _) => return no("the dense mode on ZNCC"),
        (Mode::Grid, _) => return no("the grid mode on ZNCC"),
    }
    if p.post.speckle.is_some() {
        return no("the speckle filter");
    }
    if p.post.segments.is_some() {
        return no("the segment fill");
    }
    if p.post.fill_holes {
        return no("hole filling");
    }
    if p.post.widen > 1 {
        return no("x-widening");
    }
    if p.mode == Mode::Sgm && p.range.count() > MAX_PATH_DISPARITIES {
        return no(
            "SGM on more than 2048 disparities (a path's line holds them in workgroup memory)",
        );
    }
    Ok(())
}

/// The adapter [`GpuMatcher::new`] would open (high performance preferred; `WGPU_BACKEND`
/// and `WGPU_ADAPTER_NAME` choose as wgpu documents).
fn request_adapter() -> Result<wgpu::Adapter, GpuError> {
    let instance =
        wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
        power_preference: wgpu::PowerPreference::HighPerformance,
        force_fallback_adapter: false,
        compatible_surface: None,
        ..Default::default()
    }))
    .map_err(|e| GpuError::NoAdapter(e.to_string()))
}

/// Whether an adapter exists, and which one [`GpuMatcher::new`] would open, without building
/// a matcher: [`GpuError::NoAdapter`] where there is none.
pub fn probe() -> Result<wgpu::AdapterInfo, GpuError> {
    Ok(request_adapter()?.get_info())
}

impl GpuMatcher {
    /// Checks `params` for `width x height` images (as [`stereo::Matcher::new`], then what the
    /// GPU path supports), opens the first adapter wgpu offers (high performance preferred;
    /// `WGPU_BACKEND` and `WGPU_ADAPTER_NAME` choose as wgpu documents), and creates every
    /// pipeline and buffer.
    pub fn new(params: MatchParams, width: usize, height: usize) -> Result<Self, GpuError> {
        params.validate_for(width, height)?;
        check_supported(&params)?;
        let adapter = request_adapter()?;
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("stereopilot-gpu"),
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| GpuError::Device(e.to_string()))?;
        let (w, h, nd) = (width, height, params.range.count());
        let grid = params.mode == Mode::Grid;
        // The cells the select stage chooses for: every pixel, or (grid) every block.
        let (cols, rows) = if grid {
            let n = params.window.size();
            (w.div_ceil(n), h.div_ceil(n))
        } else {
            (w, h)
        };
        let cells = cols * rows;
        let volume = words(cells * nd);
        let limit = limits
            .max_storage_buffer_binding_size
            .min(limits.max_buffer_size);
        // SGM: one workgroup per scan line, and a diagonal path has `w + h - 1`; the dense
        // and grid passes dispatch one workgroup layer per disparity.
        let dispatch = match params.mode {
            Mode::Sgm => w + h - 1,
            _ => nd,
        }
        .max(w.div_ceil(8))
        .max(h.div_ceil(8));
        if dispatch as u64 > limits.max_compute_workgroups_per_dimension as u64 {
            return Err(GpuError::Unsupported {
                what: "a dispatch above the adapter's workgroup count (an image too large)",
            });
        }
        for (what, bytes) in [("cost volume", volume), ("census codes", words(4 * w * h))] {
            if bytes > limit {
                return Err(GpuError::TooLarge { what, bytes, limit });
            }
        }
        let storage = wgpu::BufferUsages::STORAGE;
        let buffer = |label, size: u64, usage| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: size.max(4),
                usage,
                mapped_at_creation: false,
            })
        };
        let upload_len = (2 * w * h).div_ceil(4) * 4;
        let pixels = buffer(
            "pixels",
            upload_len as u64,
            storage | wgpu::BufferUsages::COPY_DST,
        );
        let census_on = params.cost == Cost::Census;
        let codes = buffer(
            "census codes",
            // (Not read without census, but bound: one code, the binding's least size.)
            if census_on {
                words(4 * w * h)
            } else {
                words(2)
            },
            storage,
        );
        // The per-pixel stage's volume: SGM's normalised costs, dense's column sums (the
        // grid sums its blocks straight into `total`).
        let cost = buffer("cost volume", if grid { 4 } else { volume }, storage);
        let total = buffer(
            "aggregated volume",
            volume,
            storage | wgpu::BufferUsages::COPY_DST,
        );
        let out_bytes = words(3 * cells);
        let out = buffer("winners", out_bytes, storage | wgpu::BufferUsages::COPY_SRC);
        let readback = buffer(
            "readback",
            out_bytes,
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        );
        let uniform = |label, data: &[u32]| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: &le_bytes(data),
                usage: wgpu::BufferUsages::UNIFORM,
            })
        };
        let p = uniform("params", &params_words(&params, w, h));
        // ceil(T * area) for every window area: `g as f64 >= T as f64 * area as f64` for an
        // integer g is `g >= ceil(T * area)`, and the product is exact in f64 (a 24-bit
        // mantissa times an area below 2^12).
        let side = params.window.size();
        let t = params.post.texture_threshold as f64;
        let texture: Vec<u32> = (0..=side * side)
            .map(|a| (t * a as f64).ceil().min(u32::MAX as f64) as u32)
            .collect();
        let texture = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("texture thresholds"),
            contents: &le_bytes(&texture),
            usage: storage,
        });
        let pipeline = |label, src: &str| {
            let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(label),
                source: wgpu::ShaderSource::Wgsl(
                    format!("{}\n{src}", include_str!("shaders/common.wgsl")).into(),
                ),
            });
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(label),
                layout: None,
                module: &module,
                entry_point: Some("main"),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        let bind = |pipe: &wgpu::ComputePipeline, bufs: &[&wgpu::Buffer]| {
            let entries: Vec<wgpu::BindGroupEntry> = bufs
                .iter()
                .enumerate()
                .map(|(i, b)| wgpu::BindGroupEntry {
                    binding: i as u32,
                    resource: b.as_entire_binding(),
                })
                .collect();
            device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: None,
                layout: &pipe.get_bind_group_layout(0),
                entries: &entries,
            })
        };
        let census = census_on.then(|| {
            let census = pipeline("census", include_str!("shaders/census.wgsl"));
            let census_bg = bind(&census, &[&p, &pixels, &codes]);
            (census, census_bg)
        });
        let with_pixel = |stage: &str| format!("{}\n{stage}", include_str!("shaders/pixel.wgsl"));
        let aggregate = if grid {
            let blocks = pipeline(
                "grid blocks",
                &with_pixel(include_str!("shaders/grid_cost.wgsl")),
            );
            let blocks_bg = bind(&blocks, &[&p, &pixels, &codes, &total]);
            Aggregate::Grid {
                blocks: (blocks, blocks_bg),
                size: (cols as u32, rows as u32),
            }
        } else if params.mode == Mode::Dense {
            let cols = pipeline(
                "dense columns",
                &with_pixel(include_str!("shaders/dense_cols.wgsl")),
            );
            let cols_bg = bind(&cols, &[&p, &pixels, &codes, &cost]);
            let rows = pipeline("dense rows", include_str!("shaders/dense_rows.wgsl"));
            let rows_bg = bind(&rows, &[&p, &cost, &total]);
            Aggregate::Dense {
                cols: (cols, cols_bg),
                rows: (rows, rows_bg),
            }
        } else {
            let cost_p = pipeline("cost", include_str!("shaders/cost.wgsl"));
            let cost_bg = bind(&cost_p, &[&p, &codes, &cost]);
            let path = pipeline("path", include_str!("shaders/path.wgsl"));
            let paths = params
                .sgm
                .paths
                .steps()
                .iter()
                .map(|&(dx, dy)| {
                    // Lines entering along the first row (a vertical step), then along the
                    // first column, less the corner already counted.
                    let n = match (dx, dy) {
                        (_, 0) => h,
                        (0, _) => w,
                        _ => w + h - 1,
                    } as u32;
                    let r = uniform("path", &[dx as u32, dy as u32, n, 0]);
                    (bind(&path, &[&p, &r, &cost, &total]), n)
                })
                .collect();
            Aggregate::Sgm {
                cost: (cost_p, cost_bg),
                path,
                paths,
            }
        };
        let select = pipeline("select", include_str!("shaders/select.wgsl"));
        let select_bg = bind(&select, &[&p, &pixels, &total, &texture, &out]);
        Ok(Self {
            params,
            width,
            height,
            adapter: adapter.get_info(),
            device,
            queue,
            pipelines: Pipelines {
                census,
                aggregate,
                select: (select, select_bg),
            },
            pixels,
            total,
            out,
            readback,
            upload: vec![0; upload_len],
            blocks: if grid {
                DisparityMap::new(cols, rows)
            } else {
                DisparityMap::new(0, 0)
            },
            mapped: Arc::new(Mutex::new(None)),
        })
    }

    /// The adapter in use (name, backend, device type: lavapipe says `llvmpipe` and `Cpu`).
    pub fn adapter(&self) -> &wgpu::AdapterInfo {
        &self.adapter
    }

    /// The parameters it was built with.
    pub fn params(&self) -> &MatchParams {
        &self.params
    }

    /// The image size it was built for, `(width, height)`.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    fn check(&self, what: &'static str, got_w: usize, got_h: usize) -> Result<(), GpuError> {
        if (got_w, got_h) == (self.width, self.height) {
            Ok(())
        } else {
            Err(GpuError::SizeMismatch {
                what,
                got_w,
                got_h,
                width: self.width,
                height: self.height,
            })
        }
    }

    /// Matches a rectified pair into `out` (left-image disparities, [`INVALID`] where none),
    /// equal bit for bit to [`stereo::Matcher::compute`] with the same parameters. Checks only
    /// sizes; uploads both images, runs every stage, waits for the GPU and reads the winners
    /// back.
    pub fn compute(
        &mut self,
        left: &ImageView,
        right: &ImageView,
        out: &mut DisparityMap,
    ) -> Result<(), GpuError> {
        self.check("left image", left.width(), left.height())?;
        self.check("right image", right.width(), right.height())?;
        self.check("output", out.width(), out.height())?;
        let (w, h) = (self.width, self.height);
        for (i, img) in [left, right].into_iter().enumerate() {
            for y in 0..h {
                let at = i * w * h + y * w;
                self.upload[at..at + w].copy_from_slice(&img.row(y)[..w]);
            }
        }
        self.queue.write_buffer(&self.pixels, 0, &self.upload);
        let mut enc = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
        let groups = |n: usize, size: usize| n.div_ceil(size) as u32;
        let (gx, gy) = (groups(w, 8), groups(h, 8));
        let pl = &self.pipelines;
        let nd = self.params.range.count() as u32;
        if let Some((pipe, bg)) = &pl.census {
            let mut pass = enc.begin_compute_pass(&Default::default());
            pass.set_pipeline(pipe);
            pass.set_bind_group(0, bg, &[]);
            pass.dispatch_workgroups(gx, gy, 2);
        }
        match &pl.aggregate {
            Aggregate::Sgm { cost, path, paths } => {
                {
                    let mut pass = enc.begin_compute_pass(&Default::default());
                    pass.set_pipeline(&cost.0);
                    pass.set_bind_group(0, &cost.1, &[]);
                    pass.dispatch_workgroups(gx, gy, 1);
                }
                enc.clear_buffer(&self.total, 0, None);
                // One pass per direction: each adds into `total`, so they must not overlap.
                for (bg, lines) in paths {
                    let mut pass = enc.begin_compute_pass(&Default::default());
                    pass.set_pipeline(path);
                    pass.set_bind_group(0, bg, &[]);
                    pass.dispatch_workgroups(*lines, 1, 1);
                }
            }
            Aggregate::Grid { blocks, size } => {
                let mut pass = enc.begin_compute_pass(&Default::default());
                pass.set_pipeline(&blocks.0);
                pass.set_bind_group(0, &blocks.1, &[]);
                pass.dispatch_workgroups(size.0.div_ceil(8), size.1.div_ceil(8), nd);
            }
            Aggregate::Dense { cols, rows } => {
                // Two passes: the rows read every column sum the first one wrote.
                for (pipe, bg) in [cols, rows] {
                    let mut pass = enc.begin_compute_pass(&Default::default());
                    pass.set_pipeline(pipe);
                    pass.set_bind_group(0, bg, &[]);
                    pass.dispatch_workgroups(gx, gy, nd);
                }
            }
        }
        {
            let (sx, sy) = match &pl.aggregate {
                Aggregate::Grid { size, .. } => (size.0.div_ceil(8), size.1.div_ceil(8)),
                _ => (gx, gy),
            };
            let mut pass = enc.begin_compute_pass(&Default::default());
            pass.set_pipeline(&pl.select.0);
            pass.set_bind_group(0, &pl.select.1, &[]);
            pass.dispatch_workgroups(sx, sy, 1);
        }
        enc.copy_buffer_to_buffer(&self.out, 0, &self.readback, 0, None);
        self.queue.submit([enc.finish()]);
        let mapped = Arc::clone(&self.mapped);
        *mapped.lock().expect("readback flag") = None;
        self.readback
            .slice(..)
            .map_async(wgpu::MapMode::Read, move |r| {
                *mapped.lock().expect("readback flag") = Some(r);
            });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        match self.mapped.lock().expect("readback flag").take() {
            Some(Ok(())) => {}
            Some(Err(e)) => return Err(GpuError::Readback(e.to_string())),
            None => return Err(GpuError::Readback("the map callback did not run".into())),
        }
        {
            let view = self
                .readback
                .slice(..)
                .get_mapped_range()
                .map_err(|e| GpuError::Readback(e.to_string()))?;
            let dmin = self.params.range.min() as f32;
            let subpixel = self.params.post.subpixel;
            // A pixel's map, or (grid) the block map, expanded below.
            let cells = if self.params.mode == Mode::Grid {
                self.blocks.as_mut_slice()
            } else {
                out.as_mut_slice()
            };
            for (d, px) in cells.iter_mut().zip(view.chunks_exact(12)) {
                let word = |i: usize| {
                    u32::from_le_bytes(px[4 * i..4 * i + 4].try_into().expect("4 bytes"))
                };
                let k = word(0);
                *d = if k & VALID == 0 {
                    INVALID
                } else {
                    let pos =
                        (k & !VALID) as f32 + offset(subpixel, word(1) as i32, word(2) as i32);
                    dmin + pos
                };
            }
        }
        self.readback.unmap();
        if self.params.mode == Mode::Grid {
            // Every pixel of a block gets its block's disparity, as stereo's grid.
            let n = self.params.window.size();
            let bw = self.blocks.width();
            let blocks = self.blocks.as_slice();
            for (y, row) in out.as_mut_slice().chunks_exact_mut(w).enumerate() {
                let b = &blocks[(y / n) * bw..(y / n + 1) * bw];
                for (o, &d) in row.chunks_mut(n).zip(b) {
                    o.fill(d);
                }
            }
        }
        Ok(())
    }

    /// In the grid mode, the block map of the last [`compute`](Self::compute): one disparity
    /// per block, as [`stereo::Matcher::block_map`]; `None` in the other modes.
    pub fn block_map(&self) -> Option<&DisparityMap> {
        (self.params.mode == Mode::Grid).then_some(&self.blocks)
    }
}

/// The sub-pixel offset from the select stage's integer terms, in `f64` as stereo's
/// `subpixel_offset`: `(c0 - c2) / (2 den)` clamped to +-0.5, where `den` is
/// `c0 + c2 - 2 c1` (parabola) or `max(c0, c2) - c1` (equiangular); 0 where `den <= 0` or
/// there was no fit (the shader writes `den = 0` then).
fn offset(kind: Subpixel, num: i32, den: i32) -> f32 {
    if kind == Subpixel::None || den <= 0 {
        return 0.0;
    }
    (num as f64 / (2.0 * den as f64)).clamp(-0.5, 0.5) as f32
}

/// Whether a test may skip for want of an adapter: not when [`REQUIRE_ADAPTER_ENV`] is set.
pub fn adapter_required() -> bool {
    std::env::var_os(REQUIRE_ADAPTER_ENV).is_some_and(|v| !v.is_empty() && v != "0")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offset_divides_as_the_cpu_fit() {
        // Parabola through 25, 1, 9 (minimum at +0.25): num = 16, den = 32.
        assert_eq!(offset(Subpixel::Parabola, 16, 32), 0.25);
        // Equiangular through 6, 2, 10 (minimum at -0.25): num = -4, den = 8.
        assert_eq!(offset(Subpixel::Equiangular, -4, 8), -0.25);
        // Clamped to +-0.5; no fit where the denominator is not positive or there is none.
        assert_eq!(offset(Subpixel::Parabola, 90, 10), 0.5);
        assert_eq!(offset(Subpixel::Parabola, -90, 10), -0.5);
        assert_eq!(offset(Subpixel::Parabola, 3, 0), 0.0);
        assert_eq!(offset(Subpixel::None, 16, 32), 0.0);
        // Rounded as f64 then f32, as stereo: 1/3 in f64, then to f32.
        assert_eq!(offset(Subpixel::Parabola, 2, 3), (2.0f64 / 6.0) as f32);
    }
}
