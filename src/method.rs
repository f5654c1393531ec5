//! The matching flags shared by every subcommand that matches.

use anyhow::Result;
use clap::ValueEnum;
use stereo::{Cost, DisparityRange, MatchParams, Mode, Window};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CostArg {
    /// Sum of absolute differences.
    Sad,
    /// Sum of squared differences.
    Ssd,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    /// One disparity per pixel from a window centred on it.
    Dense,
    /// One disparity per window-sized block (the original design's speed trick).
    Grid,
}

/// Matching method flags.
#[derive(Debug, Clone, clap::Args)]
pub struct MethodArgs {
    /// Matching cost.
    #[arg(long, value_enum, default_value_t = CostArg::Sad)]
    pub cost: CostArg,
    /// Window side (dense) or block side (grid): odd, 1 to 63.
    #[arg(long, default_value_t = 9)]
    pub window: u32,
    /// Smallest disparity searched.
    #[arg(long, default_value_t = 0)]
    pub min_disp: u32,
    /// One past the largest disparity searched [default: 64; for eval, the scene's ndisp].
    #[arg(long)]
    pub max_disp: Option<u32>,
    /// Dense (per pixel) or grid (per block).
    #[arg(long, value_enum, default_value_t = ModeArg::Dense)]
    pub mode: ModeArg,
}

impl MethodArgs {
    /// The validated parameters, with `default_max` when `--max-disp` is not given.
    pub fn params(&self, default_max: u32) -> Result<MatchParams> {
        let max = self.max_disp.unwrap_or(default_max);
        Ok(MatchParams {
            cost: match self.cost {
                CostArg::Sad => Cost::Sad,
                CostArg::Ssd => Cost::Ssd,
            },
            window: Window::new(self.window)?,
            range: DisparityRange::new(self.min_disp, max)?,
            mode: match self.mode {
                ModeArg::Dense => Mode::Dense,
                ModeArg::Grid => Mode::Grid,
            },
            ..Default::default()
        })
    }
}

/// A short human name for a method, e.g. `dense SAD 9x9`.
pub fn describe(p: &MatchParams) -> String {
    let mode = match p.mode {
        Mode::Dense => "dense",
        Mode::Grid => "grid",
        Mode::Sgm => "SGM",
    };
    let cost = match p.cost {
        Cost::Sad => "SAD",
        Cost::Ssd => "SSD",
        Cost::Census => "census",
        Cost::Zncc => "ZNCC",
    };
    let n = p.window.size();
    format!("{mode} {cost} {n}x{n}")
}
