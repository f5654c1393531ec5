//! Where stereopilot matches: [`Device::Cpu`] ([`stereo::Matcher`]) or [`Device::Gpu`]
//! (`stereopilot_gpu::GpuMatcher`, whose maps equal the CPU's bit for bit), behind one type,
//! [`AnyMatcher`], that the command line and the Python package both build.
//!
//! Without the cargo feature `gpu` the device still exists (so a script or a config means the
//! same on every build) and asking for it is refused with [`DeviceError::NotBuilt`]; with it,
//! settings the GPU does not match are refused with [`DeviceError::Gpu`] before anything is
//! matched. Nothing here panics on bad input: every refusal is an error.
#![deny(missing_docs)]

use stereo::{DisparityMap, ImageView, MatchParams};
use thiserror::Error;

/// Where to match.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Device {
    /// This machine's CPU (the default).
    #[default]
    Cpu,
    /// The GPU through wgpu (Vulkan, Metal or DX12): SGM on census, dense on census, SAD or
    /// SSD, grid on census, SAD or SSD.
    Gpu,
}

impl Device {
    /// Every device, in the order their names are listed.
    pub const ALL: [Device; 2] = [Device::Cpu, Device::Gpu];

    /// Its name: `cpu` or `gpu`.
    pub fn name(self) -> &'static str {
        match self {
            Device::Cpu => "cpu",
            Device::Gpu => "gpu",
        }
    }

    /// Whether this build can match on it (the GPU needs the cargo feature `gpu`; whether an
    /// adapter exists is only known when a matcher is built).
    pub fn built(self) -> bool {
        self == Device::Cpu || cfg!(feature = "gpu")
    }
}

impl std::fmt::Display for Device {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A device name that is neither `cpu` nor `gpu`.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("device {0:?}: expected \"cpu\" or \"gpu\"")]
pub struct UnknownDevice(pub String);

impl std::str::FromStr for Device {
    type Err = UnknownDevice;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Device::ALL
            .into_iter()
            .find(|d| d.name() == s)
            .ok_or_else(|| UnknownDevice(s.to_string()))
    }
}

/// What this build says when the GPU is asked for but not compiled in.
pub const NOT_BUILT: &str = "this stereopilot was built without the GPU path (cargo feature gpu)";

/// Why a matcher could not be built on a device or could not match a frame.
#[derive(Debug, Error)]
pub enum DeviceError {
    /// The GPU was asked for in a build without the feature `gpu`.
    #[error("{NOT_BUILT}")]
    NotBuilt,
    /// The parameters are invalid for this size (the CPU matcher's refusal).
    #[error(transparent)]
    Config(#[from] stereo::ConfigError),
    /// The CPU matcher refused a frame (a size other than it was built for).
    #[error(transparent)]
    Match(#[from] stereo::MatchError),
    /// The GPU refused: unsupported settings, no adapter, a lost device, a size mismatch.
    #[cfg(feature = "gpu")]
    #[error(transparent)]
    Gpu(#[from] stereopilot_gpu::GpuError),
}

impl DeviceError {
    /// Whether this is the GPU path's "no adapter at all" (a test may skip on it).
    pub fn is_no_adapter(&self) -> bool {
        #[cfg(feature = "gpu")]
        if let DeviceError::Gpu(stereopilot_gpu::GpuError::NoAdapter(_)) = self {
            return true;
        }
        false
    }

    /// Whether the input was at fault (settings or sizes this device cannot match), not the
    /// device (missing, lost): a caller's bad-input error rather than a failure.
    pub fn is_bad_input(&self) -> bool {
        match self {
            DeviceError::NotBuilt => false,
            DeviceError::Config(_) | DeviceError::Match(_) => true,
            #[cfg(feature = "gpu")]
            DeviceError::Gpu(g) => {
                use stereopilot_gpu::GpuError as G;
                matches!(
                    g,
                    G::Config(_)
                        | G::Unsupported { .. }
                        | G::TooLarge { .. }
                        | G::SizeMismatch { .. }
                )
            }
        }
    }
}

/// Refuses a device this build cannot match on (the GPU without the feature `gpu`).
pub fn check(device: Device) -> Result<(), DeviceError> {
    if device.built() {
        Ok(())
    } else {
        Err(DeviceError::NotBuilt)
    }
}

/// Refuses, with no adapter needed and before anything is matched, parameters that `device`
/// cannot match (and, as [`check`], a device this build lacks).
pub fn check_params(device: Device, params: &MatchParams) -> Result<(), DeviceError> {
    check(device)?;
    #[cfg(feature = "gpu")]
    if device == Device::Gpu {
        stereopilot_gpu::check_supported(params)?;
    }
    let _ = params;
    Ok(())
}

/// Where `device` would match, without building a matcher: `cpu`, or the GPU adapter wgpu
/// would open and its kind; [`DeviceError::NotBuilt`] without the
/// feature, [`DeviceError::Gpu`] with no adapter at all ([`DeviceError::is_no_adapter`]).
pub fn probe(device: Device) -> Result<String, DeviceError> {
    check(device)?;
    #[cfg(feature = "gpu")]
    if device == Device::Gpu {
        return Ok(adapter_name(&stereopilot_gpu::probe()?));
    }
    Ok("cpu".to_string())
}

#[cfg(feature = "gpu")]
fn adapter_name(a: &stereopilot_gpu::AdapterInfo) -> String {
    format!(
        "GPU adapter {} ({:?}, {:?})",
        a.name, a.device_type, a.backend
    )
}

/// A matcher on either device, built once for one image size and run per frame.
pub enum AnyMatcher {
    /// The CPU matcher.
    Cpu(Box<stereo::Matcher>),
    /// The GPU matcher.
    #[cfg(feature = "gpu")]
    Gpu(Box<stereopilot_gpu::GpuMatcher>),
}

impl std::fmt::Debug for AnyMatcher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AnyMatcher")
            .field("device", &self.device())
            .field("size", &self.size())
            .finish_non_exhaustive()
    }
}

impl AnyMatcher {
    /// Builds the matcher for `device` and `width x height` images (the CPU one with
    /// `threads` threads; the GPU one on the first adapter wgpu offers).
    pub fn new(
        device: Device,
        params: MatchParams,
        width: usize,
        height: usize,
        threads: usize,
    ) -> Result<Self, DeviceError> {
        match device {
            Device::Cpu => Ok(Self::Cpu(Box::new(
                stereo::Matcher::new(params, width, height)?.with_threads(threads),
            ))),
            #[cfg(feature = "gpu")]
            Device::Gpu => Ok(Self::Gpu(Box::new(stereopilot_gpu::GpuMatcher::new(
                params, width, height,
            )?))),
            #[cfg(not(feature = "gpu"))]
            Device::Gpu => Err(DeviceError::NotBuilt),
        }
    }

    /// Matches one rectified pair into `out` (the same map on either device).
    pub fn compute(
        &mut self,
        left: &ImageView,
        right: &ImageView,
        out: &mut DisparityMap,
    ) -> Result<(), DeviceError> {
        match self {
            Self::Cpu(m) => m.compute(left, right, out)?,
            #[cfg(feature = "gpu")]
            Self::Gpu(m) => m.compute(left, right, out)?,
        }
        Ok(())
    }

    /// The device it runs on.
    pub fn device(&self) -> Device {
        match self {
            Self::Cpu(_) => Device::Cpu,
            #[cfg(feature = "gpu")]
            Self::Gpu(_) => Device::Gpu,
        }
    }

    /// The image size it was built for, `(width, height)`.
    pub fn size(&self) -> (usize, usize) {
        match self {
            Self::Cpu(m) => m.size(),
            #[cfg(feature = "gpu")]
            Self::Gpu(m) => m.size(),
        }
    }

    /// The parameters it was built with.
    pub fn params(&self) -> &MatchParams {
        match self {
            Self::Cpu(m) => m.params(),
            #[cfg(feature = "gpu")]
            Self::Gpu(m) => m.params(),
        }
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
            Self::Gpu(m) => adapter_name(m.adapter()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_both_ways() {
        for d in Device::ALL {
            assert_eq!(d.name().parse::<Device>(), Ok(d));
            assert_eq!(d.to_string(), d.name());
        }
        let e = "tpu".parse::<Device>().unwrap_err();
        assert_eq!(e.to_string(), "device \"tpu\": expected \"cpu\" or \"gpu\"");
        assert_eq!(Device::default(), Device::Cpu);
    }

    #[test]
    fn the_cpu_matches_as_stereo_does() {
        let params = MatchParams {
            range: stereo::DisparityRange::new(0, 8).unwrap(),
            window: stereo::Window::new(3).unwrap(),
            ..MatchParams::default()
        };
        let pair = stereo::synthetic::slanted_plane(40, 20, 3.0, 0.0, 1);
        let (l, r) = (pair.left.view(), pair.right.view());
        let mut any = AnyMatcher::new(Device::Cpu, params, 40, 20, 1).unwrap();
        assert_eq!(any.device(), Device::Cpu);
        assert_eq!(any.size(), (40, 20));
        assert_eq!(any.threads(), Some(1));
        let mut cpu = stereo::Matcher::new(params, 40, 20).unwrap();
        let (mut a, mut b) = (DisparityMap::new(40, 20), DisparityMap::new(40, 20));
        any.compute(&l, &r, &mut a).unwrap();
        cpu.compute(&l, &r, &mut b).unwrap();
        assert_eq!(a.as_slice(), b.as_slice());
        // A map of another size is an error, not a panic.
        let mut small = DisparityMap::new(8, 8);
        assert!(matches!(
            any.compute(&l, &r, &mut small),
            Err(DeviceError::Match(_))
        ));
        // Invalid parameters are the CPU's refusal.
        assert!(matches!(
            AnyMatcher::new(Device::Cpu, params, 4, 4, 1),
            Err(DeviceError::Config(_))
        ));
    }

    /// With the feature and an adapter (lavapipe will do): the GPU's map is the CPU's; no
    /// adapter skips, unless `STEREOPILOT_GPU_REQUIRED=1`.
    #[cfg(feature = "gpu")]
    #[test]
    fn the_gpu_matches_as_the_cpu() {
        let params = MatchParams {
            mode: stereo::Mode::Grid,
            range: stereo::DisparityRange::new(0, 8).unwrap(),
            window: stereo::Window::new(5).unwrap(),
            ..MatchParams::default()
        };
        assert!(Device::Gpu.built());
        check_params(Device::Gpu, &params).unwrap();
        let mut gpu = match AnyMatcher::new(Device::Gpu, params, 40, 20, 1) {
            Err(e) if e.is_no_adapter() && !stereopilot_gpu::adapter_required() => {
                eprintln!("skipped: {e}");
                return;
            }
            other => other.unwrap(),
        };
        assert!(probe(Device::Gpu).unwrap().starts_with("GPU adapter "));
        assert_eq!((gpu.device(), gpu.threads()), (Device::Gpu, None));
        let pair = stereo::synthetic::slanted_plane(40, 20, 3.0, 0.0, 1);
        let (l, r) = (pair.left.view(), pair.right.view());
        let mut cpu = AnyMatcher::new(Device::Cpu, params, 40, 20, 1).unwrap();
        let (mut a, mut b) = (DisparityMap::new(40, 20), DisparityMap::new(40, 20));
        cpu.compute(&l, &r, &mut a).unwrap();
        gpu.compute(&l, &r, &mut b).unwrap();
        assert_eq!(a.as_slice(), b.as_slice());
        let e = gpu
            .compute(&l, &r, &mut DisparityMap::new(8, 8))
            .unwrap_err();
        assert!(e.is_bad_input(), "{e}");
        // The speckle filter does not run on the GPU: refused by name, no adapter needed.
        let mut speckled = params;
        speckled.mode = stereo::Mode::Dense;
        speckled.post.speckle = Some(stereo::Speckle {
            max_size: 10,
            max_diff: 1.0,
        });
        let e = check_params(Device::Gpu, &speckled).unwrap_err();
        assert!(e.is_bad_input() && e.to_string().contains("speckle"), "{e}");
    }

    #[cfg(not(feature = "gpu"))]
    #[test]
    fn the_gpu_is_refused_without_the_feature() {
        let p = MatchParams::default();
        assert!(!Device::Gpu.built());
        assert!(matches!(check(Device::Gpu), Err(DeviceError::NotBuilt)));
        assert!(matches!(
            check_params(Device::Gpu, &p),
            Err(DeviceError::NotBuilt)
        ));
        let e = AnyMatcher::new(Device::Gpu, p, 64, 32, 1).unwrap_err();
        assert_eq!(e.to_string(), NOT_BUILT);
        assert!(!e.is_no_adapter());
        assert!(check_params(Device::Cpu, &p).is_ok());
    }
}
