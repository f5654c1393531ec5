//! `--remote`: the phone remote's flags and start-up, shared by `run` and `sim`. Behind the
//! cargo feature `remote` (on by default); a build without it keeps the flags and refuses
//! them in one line.

use anyhow::Result;
use pilot::CommandInput;

/// The remote's flags.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct RemoteArgs {
    /// Serve the phone remote (live views, driving) over HTTPS on ADDR:PORT [default:
    /// 0.0.0.0:8443, every interface].
    #[arg(long, value_name = "ADDR:PORT", num_args = 0..=1, default_missing_value = "0.0.0.0:8443")]
    pub remote: Option<String>,
    /// The pairing token the page needs [default: a random one, printed at start].
    #[arg(long, value_name = "TOKEN", requires = "remote")]
    pub remote_token: Option<String>,
    /// Plain HTTP instead of HTTPS: anyone on the network can read the traffic (the token
    /// included), and phones give tilt to secure pages only (the page falls back to its
    /// joystick). Meant for loopback and desktops.
    #[arg(long, requires = "remote")]
    pub remote_http: bool,
    /// HTTPS, where the config file says `http = true` in [remote].
    #[arg(long, conflicts_with = "remote_http")]
    pub no_remote_http: bool,
}

/// A started remote: its command input and the tap feeding its views; the server runs as
/// long as `server` is kept.
pub struct Started {
    pub server: Box<dyn std::any::Any>,
    pub command: CommandInput,
    pub tap: Box<dyn pilot::Tap>,
}

impl RemoteArgs {
    /// Starts the remote if asked for; prints where to open it.
    pub fn start(&self, note: &dyn Fn(&str)) -> Result<Option<Started>> {
        let Some(spec) = &self.remote else {
            return Ok(None);
        };
        serve(self, spec, note).map(Some)
    }
}

#[cfg(not(feature = "remote"))]
fn serve(_args: &RemoteArgs, _spec: &str, _note: &dyn Fn(&str)) -> Result<Started> {
    anyhow::bail!(
        "--remote: this stereopilot was built without the phone remote (cargo feature remote)"
    )
}

#[cfg(feature = "remote")]
fn serve(args: &RemoteArgs, spec: &str, note: &dyn Fn(&str)) -> Result<Started> {
    use anyhow::{Context, bail};
    use remote::{Config, Remote};
    use std::net::SocketAddr;
    let addr: SocketAddr = spec
        .parse()
        .with_context(|| format!("--remote {spec}: expected ADDR:PORT, e.g. 0.0.0.0:8443"))?;
    let token = match &args.remote_token {
        Some(t) if t.len() < 8 || !t.bytes().all(|b| b.is_ascii_alphanumeric()) => {
            bail!("--remote-token: at least 8 letters or digits")
        }
        Some(t) => t.clone(),
        None => remote::random_token()?,
    };
    let tls = if args.remote_http {
        if !addr.ip().is_loopback() {
            note(
                "remote: plain HTTP on the network: the traffic and the token can be read by anyone on it",
            );
        }
        None
    } else {
        let dir = remote::tls::config_dir()?;
        let id = remote::tls::load_or_create(&dir, &remote::tls::names_for(addr))?;
        note(&format!(
            "remote: HTTPS with the {} certificate {} (SHA-256 {})",
            if id.created { "new" } else { "kept" },
            id.cert_path.display(),
            id.fingerprint
        ));
        if id.created {
            note(
                "remote: the phone warns about it once: check the fingerprint and accept it (see the README, Drive from your phone)",
            );
        }
        Some((remote::tls::server_config(&id)?, id.fingerprint))
    };
    let (tls, fingerprint) = tls.unzip();
    let command = CommandInput::default();
    let remote = Remote::start(
        Config {
            addr,
            token,
            fps: 10.0,
            tls,
            fingerprint,
        },
        command.clone(),
        |line| eprintln!("{line}"),
    )?;
    let tap = remote.tap(|f| {
        [
            crate::preview::rgb(&f.left),
            crate::preview::rgb(&f.right),
            crate::preview::with_decision(
                &crate::preview::disparity_panel(&f.map, f.max_disp, &f.params, &f.outcome),
                &f.outcome,
                false,
            ),
        ]
    })?;
    let host = if addr.ip().is_unspecified() {
        remote::tls::route_address().map_or("localhost".to_string(), |ip| ip.to_string())
    } else {
        addr.ip().to_string()
    };
    let url = remote.url(&host);
    note(&format!("remote: open {url}"));
    if let Ok(code) = qrcode::QrCode::new(url.as_bytes()) {
        use qrcode::render::unicode::Dense1x2;
        note(
            &code
                .render::<Dense1x2>()
                .dark_color(Dense1x2::Light)
                .light_color(Dense1x2::Dark)
                .quiet_zone(true)
                .build(),
        );
    }
    Ok(Started {
        server: Box::new(remote),
        command,
        tap: Box::new(tap),
    })
}
