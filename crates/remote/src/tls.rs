//! The remote's HTTPS identity: a self-signed certificate made on first start and kept in
//! the user's config folder, so that a phone trusts it once.
//!
//! Browsers give tilt (DeviceOrientation) to secure pages only, so the remote speaks HTTPS
//! by default. The certificate names `localhost`, the machine's host name and its
//! addresses (loopback, the address it listens on, the one its default route uses); when
//! the robot's address is not among them any more a new one is made (and must be trusted
//! again). It is valid for 800 days and marked for server authentication, as iOS requires
//! of a certificate it is told to trust.

use std::net::{IpAddr, SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, Result};
use rustls::pki_types::pem::PemObject;
use rustls::pki_types::{CertificateDer, PrivateKeyDer};

/// A certificate and its key, as kept on disk.
#[derive(Debug, Clone)]
pub struct Identity {
    pub cert_pem: String,
    pub key_pem: String,
    /// SHA-256 of the certificate, hex pairs with colons (as browsers show it).
    pub fingerprint: String,
    /// Where the certificate is kept.
    pub cert_path: PathBuf,
    /// Made on this start (not loaded).
    pub created: bool,
}

/// The config folder: `$XDG_CONFIG_HOME/stereopilot`, else `~/.config/stereopilot`.
pub fn config_dir() -> Result<PathBuf> {
    if let Some(x) = std::env::var_os("XDG_CONFIG_HOME").filter(|x| !x.is_empty()) {
        return Ok(PathBuf::from(x).join("stereopilot"));
    }
    let home = std::env::var_os("HOME").filter(|h| !h.is_empty()).context(
        "neither XDG_CONFIG_HOME nor HOME is set: no folder for the remote's certificate",
    )?;
    Ok(PathBuf::from(home).join(".config").join("stereopilot"))
}

/// The names the certificate must carry for a server listening on `addr`.
pub fn names_for(addr: SocketAddr) -> Vec<String> {
    let mut names = vec![
        "localhost".to_string(),
        "127.0.0.1".to_string(),
        "::1".to_string(),
    ];
    if let Ok(h) = std::fs::read_to_string("/etc/hostname") {
        let h = h.trim();
        if !h.is_empty() {
            names.push(h.to_string());
            names.push(format!("{h}.local"));
        }
    }
    let mut ips = vec![];
    if !addr.ip().is_unspecified() {
        ips.push(addr.ip());
    }
    ips.extend(route_address());
    for ip in ips {
        let s = ip.to_string();
        if !names.contains(&s) {
            names.push(s);
        }
    }
    names
}

/// The address this machine's default route leaves from (no packet is sent).
pub fn route_address() -> Option<IpAddr> {
    let s = UdpSocket::bind("0.0.0.0:0").ok()?;
    s.connect("192.0.2.1:9").ok()?;
    Some(s.local_addr().ok()?.ip())
}

fn fingerprint(der: &[u8]) -> String {
    let d = ring::digest::digest(&ring::digest::SHA256, der);
    d.as_ref()
        .iter()
        .map(|b| format!("{b:02X}"))
        .collect::<Vec<_>>()
        .join(":")
}

/// Loads the certificate kept in `dir`, or makes (and keeps) a new one when there is none
/// or it lacks one of `names`.
pub fn load_or_create(dir: &Path, names: &[String]) -> Result<Identity> {
    let cert_path = dir.join("remote-cert.pem");
    let key_path = dir.join("remote-key.pem");
    // The names it was made for, one a line, beside it.
    let names_path = dir.join("remote-cert.names");
    if let (Ok(cert_pem), Ok(key_pem), Ok(kept)) = (
        std::fs::read_to_string(&cert_path),
        std::fs::read_to_string(&key_path),
        std::fs::read_to_string(&names_path),
    ) && names.iter().all(|n| kept.lines().any(|k| k == n))
    {
        let der = CertificateDer::from_pem_slice(cert_pem.as_bytes())
            .with_context(|| format!("reading {}", cert_path.display()))?;
        return Ok(Identity {
            fingerprint: fingerprint(&der),
            cert_pem,
            key_pem,
            cert_path,
            created: false,
        });
    }
    let mut params =
        rcgen::CertificateParams::new(names.to_vec()).context("the remote certificate's names")?;
    params
        .distinguished_name
        .push(rcgen::DnType::CommonName, "stereopilot remote");
    let now = time::OffsetDateTime::now_utc();
    params.not_before = now - time::Duration::days(1);
    params.not_after = now + time::Duration::days(800);
    params.extended_key_usages = vec![rcgen::ExtendedKeyUsagePurpose::ServerAuth];
    let key = rcgen::KeyPair::generate().context("making the remote certificate's key")?;
    let cert = params
        .self_signed(&key)
        .context("making the remote certificate")?;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let (cert_pem, key_pem) = (cert.pem(), key.serialize_pem());
    write_private(&key_path, &key_pem)?;
    stereopilot_io::write_atomic(&cert_path, cert_pem.as_bytes())
        .with_context(|| format!("writing {}", cert_path.display()))?;
    stereopilot_io::write_atomic(&names_path, (names.join("\n") + "\n").as_bytes())
        .with_context(|| format!("writing {}", names_path.display()))?;
    Ok(Identity {
        fingerprint: fingerprint(cert.der()),
        cert_pem,
        key_pem,
        cert_path,
        created: true,
    })
}

/// Writes the key readable by its owner only.
fn write_private(path: &Path, text: &str) -> Result<()> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let tmp = path.with_extension("pem.tmp");
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(&tmp)
        .with_context(|| format!("writing {}", tmp.display()))?;
    f.write_all(text.as_bytes())?;
    f.sync_all()?;
    std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// The rustls server settings for `id`.
pub fn server_config(id: &Identity) -> Result<Arc<rustls::ServerConfig>> {
    let cert =
        CertificateDer::from_pem_slice(id.cert_pem.as_bytes()).context("the remote certificate")?;
    let key = PrivateKeyDer::from_pem_slice(id.key_pem.as_bytes())
        .context("the remote certificate's key")?;
    // ring, not aws-lc-rs: it needs no cmake and cross-builds for the robot's ARM boards
    // with a plain C compiler. (Deprecated as the default for lacking post-quantum key
    // exchange, which a robot's LAN remote can do without.)
    #[allow(deprecated)]
    let provider = Arc::new(rustls::crypto::ring::default_provider());
    let mut config = rustls::ServerConfig::builder_with_provider(provider)
        .with_safe_default_protocol_versions()
        .context("TLS versions")?
        .with_no_client_auth()
        .with_single_cert(vec![cert], key)
        .context("the remote certificate")?;
    config.alpn_protocols = vec![b"http/1.1".to_vec()];
    Ok(Arc::new(config))
}
