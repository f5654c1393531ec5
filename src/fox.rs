//! `--foxglove` and `--mcap`: the Foxglove tap's flags and start-up, shared by `run` and
//! `sim`.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use anyhow::Result;
use stereopilot_foxglove::{FoxgloveTap, Outputs, TapCost};

/// The Foxglove flags.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct FoxgloveArgs {
    /// Serve a live view for the Foxglove app (Foxglove WebSocket protocol) on ADDR:PORT
    /// [default: 127.0.0.1:8765, this machine only]; in Foxglove: Open connection,
    /// ws://ADDR:PORT.
    #[arg(long, value_name = "ADDR:PORT", num_args = 0..=1, default_missing_value = stereopilot_foxglove::DEFAULT_ADDR)]
    pub foxglove: Option<String>,
    /// Record the images, disparity, decision and byte of every frame to this new MCAP file
    /// (written as NAME.partial, renamed when complete); replay it with run --replay FILE.mcap.
    #[arg(long, value_name = "FILE.mcap")]
    pub mcap: Option<PathBuf>,
}

/// A started tap and its cost meter.
pub struct Started {
    pub tap: FoxgloveTap,
    pub meter: Arc<Mutex<TapCost>>,
}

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
        if self.foxglove.is_none() && self.mcap.is_none() {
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
        let meter = tap.meter();
        Ok(Some(Started { tap, meter }))
    }
}

/// The closing line on what the tap cost the loop.
pub fn cost_line(meter: &Mutex<TapCost>) -> String {
    let c = *meter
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
