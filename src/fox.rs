//! `--foxglove` and `--mcap`: the Foxglove tap's flags and start-up, shared by `run` and
//! `sim`, and the replay of MCAP recordings. Behind the cargo feature `foxglove` (on by
//! default); a build without it keeps the flags and refuses them in one line.

use std::path::{Path, PathBuf};

use anyhow::Result;
use camera::{FrameSource, Pacing};

#[cfg(feature = "foxglove")]
const DEFAULT_ADDR: &str = stereopilot_foxglove::DEFAULT_ADDR;
#[cfg(not(feature = "foxglove"))]
const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// The Foxglove flags.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct FoxgloveArgs {
    /// Serve a live view for the Foxglove app (Foxglove WebSocket protocol) on ADDR:PORT
    /// [default: 127.0.0.1:8765, this machine only]; in Foxglove: Open connection,
    /// ws://ADDR:PORT.
    #[arg(long, value_name = "ADDR:PORT", num_args = 0..=1, default_missing_value = DEFAULT_ADDR)]
    pub foxglove: Option<String>,
    /// Record the images, disparity, decision and byte of every frame to this new MCAP file
    /// (written as NAME.partial, renamed when complete); replay it with run --replay FILE.mcap.
    #[arg(long, value_name = "FILE.mcap")]
    pub mcap: Option<PathBuf>,
}

impl FoxgloveArgs {
    fn wanted(&self) -> bool {
        self.foxglove.is_some() || self.mcap.is_some()
    }
}

#[cfg(feature = "foxglove")]
mod on {
    use std::sync::{Arc, Mutex};

    use anyhow::Result;
    use stereopilot_foxglove::{FoxgloveTap, Outputs, TapCost};

    use super::FoxgloveArgs;

    /// A started tap, not yet handed to a loop.
    pub struct Started(FoxgloveTap);

    /// What the tap cost the loop, read when it has ended.
    pub struct Meter(Arc<Mutex<TapCost>>);

    impl FoxgloveArgs {
        fn outputs(&self, settings: String) -> Outputs {
            Outputs {
                live: self.foxglove.clone(),
                mcap: self.mcap.clone(),
                settings,
            }
        }

        /// Refuses a bad address or MCAP path (before anything starts).
        pub fn check(&self) -> Result<()> {
            Ok(self.outputs(String::new()).check()?)
        }

        /// Starts the tap if asked for; says where the live view is.
        pub fn start(&self, settings: String, note: &dyn Fn(&str)) -> Result<Option<Started>> {
            if !self.wanted() {
                return Ok(None);
            }
            let tap = FoxgloveTap::start(&self.outputs(settings))?;
            if let Some(a) = tap.local_addr() {
                note(&format!(
                    "foxglove: live on ws://{a} (Foxglove: Open connection; layout docs/foxglove-layout.json)"
                ));
            }
            if let Some(p) = &self.mcap {
                note(&format!("foxglove: recording to {}", p.display()));
            }
            Ok(Some(Started(tap)))
        }
    }

    impl Started {
        /// The meter to read once the loop has ended.
        pub fn meter(&self) -> Meter {
            Meter(self.0.meter())
        }

        /// The tap for `run`.
        pub fn tap(self) -> Box<dyn pilot::Tap> {
            Box::new(self.0)
        }

        /// The tap for `sim`: it also publishes the true pose and the world.
        pub fn sim_tap(self, handle: &sim::SimHandle) -> Box<dyn pilot::Tap> {
            Box::new(handle.with(|s| self.0.with_sim(handle.clone(), s.world())))
        }
    }

    impl Meter {
        /// The closing line on what the tap cost the loop.
        pub fn line(&self) -> String {
            let c = *self
                .0
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            format!(
                "foxglove: {} frames ({} dropped), {:.3} ms per frame on the loop's thread (slowest {:.3} ms)",
                c.frames,
                c.dropped,
                c.mean_ms(),
                c.max_s * 1e3
            )
        }
    }

    /// Opens an MCAP recording as a frame source.
    pub fn open_mcap(
        path: &std::path::Path,
        pace: camera::Pacing,
    ) -> Result<Box<dyn camera::FrameSource + Send>> {
        Ok(Box::new(stereopilot_foxglove::McapSource::open(
            path, pace,
        )?))
    }
}

#[cfg(not(feature = "foxglove"))]
mod on {
    use std::convert::Infallible;

    use anyhow::{Result, bail};

    use super::FoxgloveArgs;

    const MISSING: &str = "this stereopilot was built without Foxglove (cargo feature foxglove)";

    /// Never made: this build cannot start a tap.
    pub struct Started(Infallible);

    /// Never made: this build cannot start a tap.
    pub struct Meter(Infallible);

    impl FoxgloveArgs {
        /// Refuses `--foxglove` and `--mcap`.
        pub fn check(&self) -> Result<()> {
            if self.wanted() {
                bail!("--foxglove/--mcap: {MISSING}");
            }
            Ok(())
        }

        /// Refuses `--foxglove` and `--mcap`.
        pub fn start(&self, _settings: String, _note: &dyn Fn(&str)) -> Result<Option<Started>> {
            self.check().map(|()| None)
        }
    }

    impl Started {
        pub fn meter(&self) -> Meter {
            match self.0 {}
        }

        pub fn tap(self) -> Box<dyn pilot::Tap> {
            match self.0 {}
        }

        pub fn sim_tap(self, _handle: &sim::SimHandle) -> Box<dyn pilot::Tap> {
            match self.0 {}
        }
    }

    impl Meter {
        pub fn line(&self) -> String {
            match self.0 {}
        }
    }

    pub fn open_mcap(
        path: &std::path::Path,
        _pace: camera::Pacing,
    ) -> Result<Box<dyn camera::FrameSource + Send>> {
        bail!("{}: replaying MCAP: {MISSING}", path.display())
    }
}

pub use on::Started;

/// A recording folder, an image folder, or an MCAP file (by its extension).
pub fn open_replay(path: &Path, pace: Pacing) -> Result<Box<dyn FrameSource + Send>> {
    if path.extension().is_some_and(|e| e == "mcap") {
        return on::open_mcap(path, pace);
    }
    Ok(camera::replay::open_replay(path, pace)?)
}
