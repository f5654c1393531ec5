//! `stereopilot disparity`: one pair in, a disparity map out.

use anyhow::Result;
use std::path::PathBuf;
use stereopilot_io as sio;

use crate::method::{MethodArgs, describe};
use crate::output::{match_files, write_picture};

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
}

pub fn run(a: Args) -> Result<()> {
    let params = a.method.params(64)?;
    let (map, ms) = match_files(&a.left, &a.right, params, a.method.threads)?;
    let (w, h) = (map.width(), map.height());
    if let Some(p) = &a.output {
        write_picture(p, &map, &params, a.color)?;
    }
    if let Some(p) = &a.pfm {
        sio::write_pfm(p, &map)?;
    }
    println!(
        "{w}x{h}, disparities {}..{}, {}: {ms:.2} ms matching",
        params.range.min(),
        params.range.max(),
        describe(&params)
    );
    Ok(())
}
