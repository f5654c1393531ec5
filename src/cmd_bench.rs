//! `stereopilot bench`: matching time alone, repeated, for speed comparisons.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Result, bail};
use stereo::DisparityMap;
use stereopilot_io as sio;

use crate::budget::{BudgetArgs, check_matching};
use crate::device::{AnyMatcher, DeviceArgs};
use crate::method::{MethodArgs, describe};
use crate::output::{check_output, read_image};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Left image (PNG, PGM or PPM).
    pub left: PathBuf,
    /// Right image, the same size as the left.
    pub right: PathBuf,
    /// Frames to time (after one warm-up frame), 1 to 100000.
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub repeat: u32,
    /// Also write the timings as JSON here.
    #[arg(long, value_name = "OUT.json")]
    pub json: Option<PathBuf>,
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
    if let Some(p) = &a.json {
        check_output(p)?;
    }
    let budget = a.budget.budget();
    let left = read_image(&a.left, budget)?;
    let right = read_image(&a.right, budget)?;
    let (w, h) = (left.width(), left.height());
    if (right.width(), right.height()) != (w, h) {
        bail!(
            "left and right images differ in size: {w}x{h} and {}x{}",
            right.width(),
            right.height()
        );
    }
    params.validate_for(w, h)?;
    check_matching(budget, &params, w, h, a.method.threads() as usize, 0)?;
    let mut matcher = AnyMatcher::new(a.device.device, params, w, h, a.method.threads())?;
    let mut map = DisparityMap::new(w, h);
    let (l, r) = (left.view(), right.view());
    let mut frame = || -> Result<f64> {
        let t = Instant::now();
        matcher.compute(&l, &r, &mut map)?;
        Ok(t.elapsed().as_secs_f64() * 1e3)
    };
    frame()?;
    let mut times = (0..a.repeat)
        .map(|_| frame())
        .collect::<Result<Vec<f64>>>()?;
    times.sort_by(f64::total_cmp);
    let (median, min) = (times[times.len() / 2], times[0]);
    let method = describe(&params);
    crate::outln!(
        "{w}x{h}, disparities {}..{}, {method}, {}: median {median:.3} ms, min {min:.3} ms over {} frames",
        params.range.min(),
        params.range.max(),
        matcher.runs_on(),
        a.repeat
    )?;
    if let Some(path) = &a.json {
        let json = serde_json::json!({
            "width": w, "height": h, "method": method,
            "min_disp": params.range.min(), "max_disp": params.range.max(),
            "median_ms": median, "min_ms": min, "frames": a.repeat, "threads": matcher.threads(),
            "device": matcher.runs_on(),
        });
        sio::write_atomic(path, json.to_string().as_bytes())?;
    }
    Ok(())
}
