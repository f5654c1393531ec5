//! The matching flags shared by every subcommand that matches, and the presets.
//!
//! Every flag is optional: a flag given on the command line overrides the preset (or, without
//! `--preset`, the library default shown in `--help`).

use anyhow::{Result, bail};
use clap::ValueEnum;
use stereo::segment::SegmentParams;
use stereo::sgm::{Paths, SgmParams};
use stereo::{
    CensusWindow, Cost, DisparityRange, MatchParams, Mode, PostParams, Prefilter, Speckle,
    Subpixel, Window,
};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CostArg {
    /// Sum of absolute differences.
    Sad,
    /// Sum of squared differences.
    Ssd,
    /// Census transform with Hamming distance (robust to brightness differences).
    Census,
    /// Zero-mean normalised cross-correlation (robust to gain and offset).
    Zncc,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    /// One disparity per pixel from a window centred on it.
    Dense,
    /// One disparity per window-sized block (the original design's speed trick).
    Grid,
    /// Semi-global matching: path aggregation over the cost volume.
    Sgm,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SubpixelArg {
    None,
    Parabola,
    Equiangular,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PrefilterArg {
    None,
    Xsobel,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Preset {
    /// Grid census 5x5, block 9: the original design's speed trick, made brightness-robust.
    Fast,
    /// Dense census 5x5, window 9, LR check 1, parabola sub-pixel, speckles (100 px, range 1),
    /// holes filled: the best local method.
    Balanced,
    /// SGM on census 5x5 (window 1, P1 6, P2 60, 8 paths), LR check 1, parabola sub-pixel,
    /// speckles (100 px, range 1), holes filled.
    Quality,
    /// For steering: balanced without hole filling and with a texture threshold of 2, so
    /// that what the matcher is unsure of stays invalid (the decision and the obstacle
    /// memory treat invalid as unknown, never as far). The default of `sim`.
    Steer,
    /// Steer plus the segmentation-guided plane fill (`--segments`, docs/segmentation.md):
    /// a plain surface whose measured border fits one plane is filled from it, the rest
    /// stays invalid. Denser than steer at the same accuracy, for plain rooms.
    Planes,
}

impl Preset {
    pub fn params(self) -> MatchParams {
        let post = PostParams {
            subpixel: Subpixel::Parabola,
            lr_check: Some(1),
            speckle: Some(Speckle {
                max_size: 100,
                max_diff: 1.0,
            }),
            fill_holes: true,
            ..Default::default()
        };
        let base = MatchParams {
            cost: Cost::Census,
            census: CensusWindow::new(5, 5).expect("valid census window"),
            window: Window::new(9).expect("odd"),
            ..Default::default()
        };
        match self {
            Preset::Fast => MatchParams {
                mode: Mode::Grid,
                ..base
            },
            Preset::Balanced => MatchParams {
                mode: Mode::Dense,
                post,
                ..base
            },
            Preset::Steer => MatchParams {
                mode: Mode::Dense,
                post: PostParams {
                    fill_holes: false,
                    texture_threshold: 2.0,
                    ..post
                },
                ..base
            },
            Preset::Planes => {
                let steer = Preset::Steer.params();
                MatchParams {
                    post: PostParams {
                        segments: Some(SegmentParams::default()),
                        ..steer.post
                    },
                    ..steer
                }
            }
            Preset::Quality => MatchParams {
                mode: Mode::Sgm,
                window: Window::new(1).expect("odd"),
                sgm: SgmParams {
                    p1: 6,
                    p2: 60,
                    paths: Paths::Eight,
                },
                post,
                ..base
            },
        }
    }
}

/// The ids of every matching flag but `--max-disp` (which also scales a map read from a
/// file): the flags a command that does not match refuses.
pub const MATCHING_FLAGS: [&str; 27] = [
    "preset",
    "cost",
    "census",
    "prefilter",
    "window",
    "min_disp",
    "mode",
    "texture",
    "widen",
    "uniqueness",
    "subpixel",
    "lr_check",
    "speckle_size",
    "speckle_range",
    "fill",
    "segments",
    "seg_k",
    "seg_min_size",
    "seg_reach",
    "seg_max_measured",
    "seg_min_inliers",
    "seg_share",
    "seg_tolerance",
    "p1",
    "p2",
    "paths",
    "threads",
];

/// Matching method flags.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct MethodArgs {
    /// Start from a preset; other flags override it.
    #[arg(long, value_enum)]
    pub preset: Option<Preset>,
    /// Matching cost [default: sad; census with --mode sgm].
    #[arg(long, value_enum)]
    pub cost: Option<CostArg>,
    /// Census window WxH, odd sides, at most 64 bits [default: 9x7].
    #[arg(long, value_name = "WxH")]
    pub census: Option<String>,
    /// Prefilter for SAD, SSD and ZNCC [default: none].
    #[arg(long, value_enum)]
    pub prefilter: Option<PrefilterArg>,
    /// Window side (dense, SGM) or block side (grid): odd, 1 to 63 [default: 9].
    #[arg(long)]
    pub window: Option<u32>,
    /// Smallest disparity searched [default: 0].
    #[arg(long)]
    pub min_disp: Option<u32>,
    /// One past the largest disparity searched [default: 64; for eval, the scene's ndisp].
    #[arg(long)]
    pub max_disp: Option<u32>,
    /// Dense (per pixel), grid (per block) or sgm (semi-global) [default: dense].
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,
    /// Texture threshold: mean |x-gradient| (grey levels) below which a window is textureless
    /// and invalid [default: 0, off].
    #[arg(long)]
    pub texture: Option<f32>,
    /// Widen textureless windows along x up to N times the window (needs --texture; dense)
    /// [default: off].
    #[arg(long, value_name = "N")]
    pub widen: Option<u32>,
    /// Uniqueness margin in percent [default: 0, off].
    #[arg(long)]
    pub uniqueness: Option<u32>,
    /// Sub-pixel fit [default: none].
    #[arg(long, value_enum)]
    pub subpixel: Option<SubpixelArg>,
    /// Left-right check tolerance in pixels; negative turns it off [default: off].
    #[arg(long, value_name = "PX", allow_negative_numbers = true)]
    pub lr_check: Option<i32>,
    /// Remove speckles up to this many pixels; 0 turns it off [default: 0].
    #[arg(long, value_name = "PIXELS")]
    pub speckle_size: Option<usize>,
    /// Largest disparity step inside a speckle region [default: 1].
    #[arg(long, value_name = "PX")]
    pub speckle_range: Option<f32>,
    /// Fill invalid pixels from the farther neighbour on the scanline (true/false) [default: false].
    #[arg(long, value_name = "BOOL", num_args = 0..=1, default_missing_value = "true")]
    pub fill: Option<bool>,
    /// Segmentation-guided fill (true/false): sparsely measured segments of the left image
    /// get the disparities of a plane fitted to the valid pixels in and around them, only
    /// where the fit is well supported [default: false].
    #[arg(long, value_name = "BOOL", num_args = 0..=1, default_missing_value = "true")]
    pub segments: Option<bool>,
    /// Segmentation scale k (Felzenszwalb-Huttenlocher): larger gives bigger segments
    /// [default: 200].
    #[arg(long, value_name = "K")]
    pub seg_k: Option<u32>,
    /// Smallest segment, in 2x2-pixel blocks [default: 30].
    #[arg(long, value_name = "PIXELS")]
    pub seg_min_size: Option<u32>,
    /// Plane samples come from up to this many 2x2-pixel blocks outside a segment, as well
    /// as inside [default: 2].
    #[arg(long, value_name = "PX")]
    pub seg_reach: Option<u32>,
    /// Fill only segments with fewer than this share of their pixels measured (0 to 1)
    /// [default: 1, every segment with an invalid pixel].
    #[arg(long, value_name = "SHARE")]
    pub seg_max_measured: Option<f32>,
    /// Fewest inliers a segment's plane needs [default: 40].
    #[arg(long, value_name = "N")]
    pub seg_min_inliers: Option<u32>,
    /// Smallest share of a segment's samples that must fit its plane; lower shares (two
    /// depths) are refused [default: 0.9].
    #[arg(long, value_name = "SHARE")]
    pub seg_share: Option<f32>,
    /// A sample within this many pixels of the plane fits it [default: 1].
    #[arg(long, value_name = "PX")]
    pub seg_tolerance: Option<f32>,
    /// SGM penalty for one-disparity steps [default: 10].
    #[arg(long)]
    pub p1: Option<u16>,
    /// SGM penalty for larger steps [default: 120].
    #[arg(long)]
    pub p2: Option<u16>,
    /// SGM paths, 4 or 8 [default: 8].
    #[arg(long)]
    pub paths: Option<u32>,
    /// Threads for matching, every mode (dense row strips, grid block rows, SGM's cost
    /// volume and its two passes; identical results for any count) [default: all cores for
    /// run and sim (one per simulation where sim --suite runs several at once), 1 for the
    /// other subcommands].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=256))]
    pub threads: Option<u32>,
}

/// The machine's cores (`std::thread::available_parallelism`, 1 where unknown).
pub fn all_cores() -> u32 {
    std::thread::available_parallelism().map_or(1, |n| n.get().min(256) as u32)
}

impl MethodArgs {
    /// `--threads`, or 1 where not given (bench, disparity, decide, eval: one thread is the
    /// comparable timing).
    pub fn threads(&self) -> u32 {
        self.threads.unwrap_or(1)
    }

    /// `--threads`, or all cores where not given (run and sim).
    pub fn threads_or_all_cores(&self) -> u32 {
        self.threads.unwrap_or_else(all_cores)
    }

    /// The validated parameters, with `default_max` when `--max-disp` is not given.
    pub fn params(&self, default_max: u32) -> Result<MatchParams> {
        let mut p = self
            .preset
            .map_or_else(MatchParams::default, Preset::params);
        if let Some(c) = self.cost {
            p.cost = match c {
                CostArg::Sad => Cost::Sad,
                CostArg::Ssd => Cost::Ssd,
                CostArg::Census => Cost::Census,
                CostArg::Zncc => Cost::Zncc,
            };
        }
        if let Some(c) = &self.census {
            let parsed = c
                .split_once('x')
                .and_then(|(a, b)| Some((a.parse().ok()?, b.parse().ok()?)));
            let Some((cw, ch)) = parsed else {
                bail!("--census {c:?}: expected WxH, e.g. 9x7");
            };
            p.census = CensusWindow::new(cw, ch)?;
        }
        if let Some(f) = self.prefilter {
            p.prefilter = match f {
                PrefilterArg::None => Prefilter::None,
                PrefilterArg::Xsobel => Prefilter::XSobel,
            };
        }
        if let Some(w) = self.window {
            p.window = Window::new(w)?;
        }
        let min = self.min_disp.unwrap_or(p.range.min());
        p.range = DisparityRange::new(min, self.max_disp.unwrap_or(default_max))?;
        if let Some(m) = self.mode {
            p.mode = match m {
                ModeArg::Dense => Mode::Dense,
                ModeArg::Grid => Mode::Grid,
                ModeArg::Sgm => Mode::Sgm,
            };
            // SGM's cost volume is census unless a cost is asked for.
            if p.mode == Mode::Sgm && self.cost.is_none() && self.preset.is_none() {
                p.cost = Cost::Census;
            }
        }
        let post = &mut p.post;
        if let Some(t) = self.texture {
            post.texture_threshold = t;
        }
        if let Some(n) = self.widen {
            post.widen = n;
        }
        if let Some(u) = self.uniqueness {
            post.uniqueness = u;
        }
        if let Some(s) = self.subpixel {
            post.subpixel = match s {
                SubpixelArg::None => Subpixel::None,
                SubpixelArg::Parabola => Subpixel::Parabola,
                SubpixelArg::Equiangular => Subpixel::Equiangular,
            };
        }
        if let Some(t) = self.lr_check {
            post.lr_check = u32::try_from(t).ok();
        }
        if self.speckle_size.is_some() || self.speckle_range.is_some() {
            let old = post.speckle.unwrap_or(Speckle {
                max_size: 0,
                max_diff: 1.0,
            });
            let size = self.speckle_size.unwrap_or(old.max_size);
            post.speckle = (size > 0).then_some(Speckle {
                max_size: size,
                max_diff: self.speckle_range.unwrap_or(old.max_diff),
            });
        }
        if let Some(f) = self.fill {
            post.fill_holes = f;
        }
        if let Some(on) = self.segments {
            post.segments = on.then(|| post.segments.unwrap_or_default());
        }
        self.segment_flags(post)?;
        let sgm: &mut SgmParams = &mut p.sgm;
        if let Some(v) = self.p1 {
            sgm.p1 = v;
        }
        if let Some(v) = self.p2 {
            sgm.p2 = v;
        }
        if let Some(n) = self.paths {
            sgm.paths = match n {
                4 => Paths::Four,
                8 => Paths::Eight,
                _ => bail!("--paths {n}: SGM aggregates 4 or 8 paths"),
            };
        }
        Ok(p)
    }
}

impl MethodArgs {
    /// The `--seg-*` flags into the segment stage's parameters; refused while the stage is
    /// off, where they would silently do nothing.
    fn segment_flags(&self, post: &mut PostParams) -> Result<()> {
        let given = [
            ("--seg-k", self.seg_k.is_some()),
            ("--seg-min-size", self.seg_min_size.is_some()),
            ("--seg-reach", self.seg_reach.is_some()),
            ("--seg-max-measured", self.seg_max_measured.is_some()),
            ("--seg-min-inliers", self.seg_min_inliers.is_some()),
            ("--seg-share", self.seg_share.is_some()),
            ("--seg-tolerance", self.seg_tolerance.is_some()),
        ];
        let Some(s) = &mut post.segments else {
            if let Some((flag, _)) = given.iter().find(|(_, on)| *on) {
                bail!("{flag} sets the segmentation-guided fill, which is off: add --segments");
            }
            return Ok(());
        };
        let set = |v: Option<u32>, field: &mut u32| *field = v.unwrap_or(*field);
        set(self.seg_k, &mut s.k);
        set(self.seg_min_size, &mut s.min_size);
        set(self.seg_reach, &mut s.reach);
        set(self.seg_min_inliers, &mut s.min_inliers);
        let setf = |v: Option<f32>, field: &mut f32| *field = v.unwrap_or(*field);
        setf(self.seg_max_measured, &mut s.max_measured);
        setf(self.seg_share, &mut s.min_share);
        setf(self.seg_tolerance, &mut s.tolerance);
        s.validate()?;
        Ok(())
    }
}

/// A short human name for a method, e.g. `dense SAD 9x9` or `SGM census 9x7 1x1 +lr+fill`.
pub fn describe(p: &MatchParams) -> String {
    let mode = match p.mode {
        Mode::Dense => "dense",
        Mode::Grid => "grid",
        Mode::Sgm => "SGM",
    };
    let cost = match p.cost {
        Cost::Sad => "SAD".to_string(),
        Cost::Ssd => "SSD".to_string(),
        Cost::Census => format!("census {}x{}", p.census.width(), p.census.height()),
        Cost::Zncc => "ZNCC".to_string(),
    };
    let n = p.window.size();
    let mut s = format!("{mode} {cost} {n}x{n}");
    let q = &p.post;
    let mut tag = |on: bool, t: &str| {
        if on {
            s.push_str(t);
        }
    };
    tag(p.prefilter == Prefilter::XSobel, " +xsobel");
    tag(q.texture_threshold > 0.0, " +texture");
    tag(q.widen > 1, " +widen");
    tag(q.uniqueness > 0, " +unique");
    tag(q.subpixel != Subpixel::None, " +subpixel");
    tag(q.lr_check.is_some(), " +lr");
    tag(q.speckle.is_some(), " +speckle");
    tag(q.segments.is_some(), " +segments");
    tag(q.fill_holes, " +fill");
    s
}
