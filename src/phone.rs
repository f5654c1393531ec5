//! `--remote`: the phone remote's flags and start-up, shared by `run` and `sim`.

use std::net::SocketAddr;

use anyhow::{Context, Result, bail};
use pilot::{CommandInput, Detached};
use remote::{Config, Remote};

/// The remote's flags.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct RemoteArgs {
    /// Serve the phone remote (live views, driving) on ADDR:PORT [default: 127.0.0.1:8443].
    /// Plain HTTP for now: on loopback only, unless --remote-insecure.
    #[arg(long, value_name = "ADDR:PORT", num_args = 0..=1, default_missing_value = "127.0.0.1:8443")]
    pub remote: Option<String>,
    /// The pairing token the page needs [default: a random one, printed at start].
    #[arg(long, value_name = "TOKEN", requires = "remote")]
    pub remote_token: Option<String>,
    /// Allow the remote on an address other than loopback over plain HTTP: anyone on the
    /// network can read the traffic (the token included), and phones give tilt to secure
    /// pages only (the page falls back to its joystick).
    #[arg(long, requires = "remote")]
    pub remote_insecure: bool,
}

/// A started remote: its command input and the tap feeding its views.
pub struct Started {
    pub remote: Remote,
    pub command: CommandInput,
    pub tap: Detached,
}

impl RemoteArgs {
    /// Starts the remote if asked for; prints where to open it.
    pub fn start(&self, note: &dyn Fn(&str)) -> Result<Option<Started>> {
        let Some(spec) = &self.remote else {
            return Ok(None);
        };
        let addr: SocketAddr = spec
            .parse()
            .with_context(|| format!("--remote {spec}: expected ADDR:PORT, e.g. 0.0.0.0:8443"))?;
        if !addr.ip().is_loopback() && !self.remote_insecure {
            bail!(
                "--remote {addr}: plain HTTP is allowed on loopback only (HTTPS is not built yet); \
                 add --remote-insecure to serve it on the network anyway"
            );
        }
        let token = match &self.remote_token {
            Some(t) if t.len() < 8 || !t.bytes().all(|b| b.is_ascii_alphanumeric()) => {
                bail!("--remote-token: at least 8 letters or digits")
            }
            Some(t) => t.clone(),
            None => remote::random_token()?,
        };
        let command = CommandInput::default();
        let remote = Remote::start(
            Config {
                addr,
                token,
                fps: 10.0,
            },
            command.clone(),
            |line| eprintln!("{line}"),
        )?;
        let tap = remote.tap(|f| {
            [
                crate::preview::rgb(&f.left),
                crate::preview::rgb(&f.right),
                crate::preview::disparity_panel(&f.map, f.max_disp, &f.params, &f.outcome),
            ]
        })?;
        let host = if addr.ip().is_unspecified() {
            "THIS-MACHINE".to_string()
        } else {
            addr.ip().to_string()
        };
        note(&format!("remote: open {}", remote.url(&host)));
        Ok(Some(Started {
            remote,
            command,
            tap,
        }))
    }
}
