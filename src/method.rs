//! The matching flags shared by every subcommand that matches, and the presets.
//!
//! Every flag is optional: a flag given on the command line overrides the preset (or, without
//! `--preset`, the library default shown in `--help`). This file holds only the flags' syntax
//! and help: what they mean, the presets and every refusal are `stereo::method`, which the
//! Python package calls too.

use anyhow::Result;
use clap::ValueEnum;
use stereo::method::{self as lib, Overrides};
use stereo::{Cost, MatchParams, Mode, Prefilter, Subpixel};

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
    /// The library's preset of the same name.
    pub fn library(self) -> lib::Preset {
        match self {
            Preset::Fast => lib::Preset::Fast,
            Preset::Balanced => lib::Preset::Balanced,
            Preset::Quality => lib::Preset::Quality,
            Preset::Steer => lib::Preset::Steer,
            Preset::Planes => lib::Preset::Planes,
        }
    }

    pub fn params(self) -> MatchParams {
        self.library().params()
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
        Ok(self.overrides().params(default_max)?)
    }

    /// The flags as the library's settings.
    pub fn overrides(&self) -> Overrides {
        Overrides {
            preset: self.preset.map(Preset::library),
            cost: self.cost.map(|c| match c {
                CostArg::Sad => Cost::Sad,
                CostArg::Ssd => Cost::Ssd,
                CostArg::Census => Cost::Census,
                CostArg::Zncc => Cost::Zncc,
            }),
            census: self.census.clone(),
            prefilter: self.prefilter.map(|f| match f {
                PrefilterArg::None => Prefilter::None,
                PrefilterArg::Xsobel => Prefilter::XSobel,
            }),
            window: self.window,
            min_disp: self.min_disp,
            max_disp: self.max_disp,
            mode: self.mode.map(|m| match m {
                ModeArg::Dense => Mode::Dense,
                ModeArg::Grid => Mode::Grid,
                ModeArg::Sgm => Mode::Sgm,
            }),
            texture: self.texture,
            widen: self.widen,
            uniqueness: self.uniqueness,
            subpixel: self.subpixel.map(|s| match s {
                SubpixelArg::None => Subpixel::None,
                SubpixelArg::Parabola => Subpixel::Parabola,
                SubpixelArg::Equiangular => Subpixel::Equiangular,
            }),
            lr_check: self.lr_check,
            speckle_size: self.speckle_size,
            speckle_range: self.speckle_range,
            fill: self.fill,
            segments: self.segments,
            seg_k: self.seg_k,
            seg_min_size: self.seg_min_size,
            seg_reach: self.seg_reach,
            seg_max_measured: self.seg_max_measured,
            seg_min_inliers: self.seg_min_inliers,
            seg_share: self.seg_share,
            seg_tolerance: self.seg_tolerance,
            p1: self.p1,
            p2: self.p2,
            paths: self.paths,
        }
    }
}

/// A short human name for a method, e.g. `dense SAD 9x9` (`stereo::method::describe`).
pub fn describe(p: &MatchParams) -> String {
    lib::describe(p)
}
