//! `--device cpu|gpu`: where the matching runs (crates/device, shared with the Python
//! package). Without the cargo feature `gpu` the flag stays (so a script means the same on
//! every build) and `--device gpu` is refused in one line; with it, `gpu` runs crates/gpu's
//! shaders, whose maps equal the CPU's bit for bit.

use anyhow::Result;
use stereo::{DisparityMap, MatchParams};
pub use stereopilot_device::Device;

/// The `--device` flag.
#[derive(Debug, Clone, Copy, Default, clap::Args)]
pub struct DeviceArgs {
    /// Where to match: cpu, or gpu (wgpu compute shaders, bit-identical to cpu: --mode sgm
    /// with --cost census, --mode dense with --cost census, sad or ssd, or --mode grid with
    /// --cost census, sad or ssd; no speckle filter, segment fill, hole filling or widening,
    /// so --speckle-size 0 with the steer preset; needs the cargo feature gpu).
    #[arg(long, value_enum, value_name = "DEVICE", default_value_t = Device::Cpu)]
    pub device: Device,
}

impl DeviceArgs {
    /// Refuses `--device gpu` in a build without the feature.
    pub fn check(&self) -> Result<()> {
        Ok(stereopilot_device::check(self.device)?)
    }

    /// Refuses, before anything is matched, parameters that this device cannot match.
    pub fn check_params(&self, params: &MatchParams) -> Result<()> {
        Ok(stereopilot_device::check_params(self.device, params)?)
    }
}

/// A matcher on either device ([`stereopilot_device::AnyMatcher`]), built once and run per
/// frame, whose frame errors are internal ones (sizes were checked before the first frame).
pub struct AnyMatcher(stereopilot_device::AnyMatcher);

impl AnyMatcher {
    /// Builds the matcher for `device` (the CPU one with `threads` threads).
    pub fn new(
        device: Device,
        params: MatchParams,
        width: usize,
        height: usize,
        threads: u32,
    ) -> Result<Self> {
        Ok(Self(stereopilot_device::AnyMatcher::new(
            device,
            params,
            width,
            height,
            threads as usize,
        )?))
    }

    /// Matches one frame.
    pub fn compute(
        &mut self,
        left: &stereo::ImageView,
        right: &stereo::ImageView,
        out: &mut DisparityMap,
    ) -> Result<()> {
        self.0
            .compute(left, right, out)
            .map_err(|e| crate::Internal(e.to_string()))?;
        Ok(())
    }

    /// The CPU matcher's threads; `None` on the GPU.
    pub fn threads(&self) -> Option<usize> {
        self.0.threads()
    }

    /// Where it runs, for a report: `2 thread(s)`, or the adapter and its kind (lavapipe says
    /// `llvmpipe ..., Cpu`: a software driver, whose times are no GPU's).
    pub fn runs_on(&self) -> String {
        self.0.runs_on()
    }
}
