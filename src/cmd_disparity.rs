//! `stereopilot disparity`: one pair in, a disparity map out.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Result;
use stereopilot_io as sio;

use crate::budget::BudgetArgs;
use crate::device::DeviceArgs;
use crate::method::{MethodArgs, describe};
use crate::output::{check_output, match_files_on, write_picture};

#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("outputs").required(true).multiple(true)))]
pub struct Args {
    /// Left image (PNG, PGM or PPM).
    pub left: PathBuf,
    /// Right image, the same size as the left.
    pub right: PathBuf,
    /// Write the disparity picture here (PNG; grey unless --color).
    #[arg(
        short = 'o',
        long = "output",
        value_name = "OUT.png",
        group = "outputs"
    )]
    pub output: Option<PathBuf>,
    /// Write the disparities here as PFM (MiddEval3 convention: inf = invalid).
    #[arg(long, value_name = "OUT.pfm", group = "outputs")]
    pub pfm: Option<PathBuf>,
    /// Colour-map the picture (turbo; invalid black) instead of scaled grey.
    #[arg(long)]
    pub color: bool,
    #[command(flatten)]
    pub method: MethodArgs,
    #[command(flatten)]
    pub budget: BudgetArgs,
    #[command(flatten)]
    pub device: DeviceArgs,
}

pub fn run(a: Args) -> Result<()> {
    a.device.check()?;
    let params = a.method.params(64)?;
    a.device.check_params(&params)?;
    // Every destination is checked before matching, so a bad one leaves nothing written.
    for p in [&a.output, &a.pfm].into_iter().flatten() {
        check_output(p)?;
    }
    let (map, ms, adapter) = match_files_on(
        a.device.device,
        &a.left,
        &a.right,
        params,
        a.method.threads(),
        a.budget.budget(),
    )?;
    let (w, h) = (map.width(), map.height());
    if let Some(p) = &a.output {
        write_picture(p, &map, &params, a.color)?;
    }
    if let Some(p) = &a.pfm {
        sio::write_pfm(p, &map)?;
    }
    let on = adapter.map_or(String::new(), |a| format!(" on {a}"));
    let line = format!(
        "{w}x{h}, disparities {}..{}, {}{on}: {ms:.2} ms matching",
        params.range.min(),
        params.range.max(),
        describe(&params)
    );
    // With a map on standard output (`-`), the line goes to stderr.
    let dash = |p: &Option<PathBuf>| p.as_ref().is_some_and(|p| p.as_os_str() == "-");
    if dash(&a.output) || dash(&a.pfm) {
        let _ = writeln!(std::io::stderr(), "{line}");
    } else {
        crate::outln!("{line}")?;
    }
    Ok(())
}
