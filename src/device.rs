//! `--device cpu|gpu`: where the matching runs. Without the cargo feature `gpu` the flag
//! stays (so a script means the same on every build) and `--device gpu` is refused in one
//! line; with it, `gpu` runs crates/gpu's shaders, whose maps equal the CPU's bit for bit.

use anyhow::Result;
use stereo::{DisparityMap, MatchParams};

/// Where to match.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Device {
    /// This machine's CPU (the default).
    #[default]
    Cpu,
    /// The GPU through wgpu (Vulkan, Metal or DX12): SGM on census, dense on census or SAD.
    Gpu,
}

/// The `--device` flag.
#[derive(Debug, Clone, Copy, Default, clap::Args)]
pub struct DeviceArgs {
    /// Where to match: cpu, or gpu (wgpu compute shaders, bit-identical to cpu: --mode sgm
    /// with --cost census, or --mode dense with --cost census or sad; no speckle filter,
    /// segment fill, hole filling or widening, so --speckle-size 0 with the steer preset;
    /// needs the cargo feature gpu).
    #[arg(long, value_enum, value_name = "DEVICE", default_value_t = Device::Cpu)]
    pub device: Device,
}

#[cfg(not(feature = "gpu"))]
const OFF: &str = "this stereopilot was built without the GPU path (cargo feature gpu)";

impl DeviceArgs {
    /// Refuses `--device gpu` in a build without the feature.
    pub fn check(&self) -> Result<()> {
        #[cfg(not(feature = "gpu"))]
        if self.device == Device::Gpu {
            anyhow::bail!(OFF);
        }
        Ok(())
    }

    /// Refuses, before anything is matched, parameters that this device cannot match.
    pub fn check_params(&self, params: &MatchParams) -> Result<()> {
        #[cfg(feature = "gpu")]
        if self.device == Device::Gpu {
            stereopilot_gpu::check_supported(params)?;
        }
        let _ = params;
        Ok(())
    }
}

/// A matcher on either device, built once and run per frame.
pub enum AnyMatcher {
    /// The CPU matcher.
    Cpu(Box<stereo::Matcher>),
    /// The GPU matcher.
    #[cfg(feature = "gpu")]
    Gpu(Box<stereopilot_gpu::GpuMatcher>),
}

impl AnyMatcher {
    /// Builds the matcher for `device` (the CPU one with `threads` threads).
    pub fn new(
        device: Device,
        params: MatchParams,
        width: usize,
        height: usize,
        threads: u32,
    ) -> Result<Self> {
        if device == Device::Gpu {
            #[cfg(feature = "gpu")]
            return Ok(Self::Gpu(Box::new(stereopilot_gpu::GpuMatcher::new(
                params, width, height,
            )?)));
            #[cfg(not(feature = "gpu"))]
            anyhow::bail!(OFF);
        }
        Ok(Self::Cpu(Box::new(
            stereo::Matcher::new(params, width, height)?.with_threads(threads as usize),
        )))
    }

    /// Matches one frame.
    pub fn compute(
        &mut self,
        left: &stereo::ImageView,
        right: &stereo::ImageView,
        out: &mut DisparityMap,
    ) -> Result<()> {
        match self {
            Self::Cpu(m) => m
                .compute(left, right, out)
                .map_err(|e| crate::Internal(e.to_string()))?,
            #[cfg(feature = "gpu")]
            Self::Gpu(m) => m
                .compute(left, right, out)
                .map_err(|e| crate::Internal(e.to_string()))?,
        }
        Ok(())
    }

    /// The CPU matcher's threads; `None` on the GPU.
    pub fn threads(&self) -> Option<usize> {
        match self {
            Self::Cpu(m) => Some(m.threads()),
            #[cfg(feature = "gpu")]
            Self::Gpu(_) => None,
        }
    }

    /// Where it runs, for a report: `2 thread(s)`, or the adapter and its kind (lavapipe says
    /// `llvmpipe ..., Cpu`: a software driver, whose times are no GPU's).
    pub fn runs_on(&self) -> String {
        match self {
            Self::Cpu(m) => format!("{} thread(s)", m.threads()),
            #[cfg(feature = "gpu")]
            Self::Gpu(m) => {
                let a = m.adapter();
                format!(
                    "GPU adapter {} ({:?}, {:?})",
                    a.name, a.device_type, a.backend
                )
            }
        }
    }
}
