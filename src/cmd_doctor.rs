//! `stereopilot doctor`: is this machine ready to drive? One line per check, `OK`, `WARN`
//! or `FAIL`, with what to do; the exit code is 0 when nothing failed.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::Result;

use crate::outln;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The robot's config file (run --config): checked, and its cameras, size, motor port,
    /// calibration and recording folder are what is checked unless given here.
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Left camera (default: the first capture device found).
    #[arg(long, value_name = "DEV")]
    pub left: Option<PathBuf>,
    /// Right camera (default: the second capture device found).
    #[arg(long, value_name = "DEV")]
    pub right: Option<PathBuf>,
    /// Capture size the robot uses, WxH [default: 320x240].
    #[arg(long, value_name = "WxH")]
    pub size: Option<String>,
    /// Camera frame rate the robot uses [default: 30].
    #[arg(long)]
    pub fps: Option<f64>,
    /// Camera pixel format: auto, yuyv or mjpeg [default: auto].
    #[arg(long)]
    pub format: Option<String>,
    /// The motor controller's serial port (default: not checked).
    #[arg(long, value_name = "PORT")]
    pub motor: Option<String>,
    /// Serial baud rate [default: 9600].
    #[arg(long)]
    pub baud: Option<u32>,
    /// Send the stop byte to the firmware (it sends nothing back: see the line printed).
    #[arg(long)]
    pub probe_firmware: bool,
    /// Stereo calibration file(s), as for run.
    #[arg(long, value_name = "FILE", num_args = 1..=2)]
    pub calib: Vec<PathBuf>,
    /// Where recordings go (free space is checked there) [default: the current folder].
    #[arg(long, value_name = "DIR")]
    pub record: Option<PathBuf>,
}

/// What is checked: the flags, else the config file's values, else the defaults.
struct Wanted {
    left: Option<PathBuf>,
    right: Option<PathBuf>,
    size: String,
    fps: f64,
    format: String,
    motor: Option<String>,
    baud: u32,
    probe_firmware: bool,
    calib: Vec<PathBuf>,
    record: PathBuf,
}

impl Wanted {
    fn new(a: Args, run: Option<&crate::cmd_run::Args>) -> Self {
        // Only camera nodes: video:FILE and replay:DIR have nothing to check here.
        let node =
            |s: &Option<String>| s.as_deref().filter(|s| !s.contains(':')).map(PathBuf::from);
        // A recording folder's parent holds it (the folder itself is made by run).
        let record = run
            .and_then(|r| r.record.as_ref())
            .map(|d| match d.parent() {
                Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
                _ => PathBuf::from("."),
            });
        Wanted {
            left: a.left.or_else(|| run.and_then(|r| node(&r.left))),
            right: a.right.or_else(|| run.and_then(|r| node(&r.right))),
            size: a
                .size
                .or_else(|| run.map(|r| r.size.clone()))
                .unwrap_or_else(|| "320x240".into()),
            fps: a.fps.or_else(|| run.map(|r| r.fps)).unwrap_or(30.0),
            format: a
                .format
                .or_else(|| run.map(|r| r.format.clone()))
                .unwrap_or_else(|| "auto".into()),
            motor: a.motor.or_else(|| run.map(|r| r.motor.clone())),
            baud: a.baud.or_else(|| run.map(|r| r.baud)).unwrap_or(9600),
            probe_firmware: a.probe_firmware,
            calib: if a.calib.is_empty() {
                run.map(|r| r.calib.clone()).unwrap_or_default()
            } else {
                a.calib
            },
            record: a.record.or(record).unwrap_or_else(|| PathBuf::from(".")),
        }
    }
}

/// A check's verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    Ok,
    Warn,
    Fail,
}

/// One line of the report.
#[derive(Debug, Clone)]
pub struct Check {
    pub level: Level,
    pub what: &'static str,
    pub text: String,
}

impl Check {
    fn new(level: Level, what: &'static str, text: impl Into<String>) -> Self {
        Self {
            level,
            what,
            text: text.into(),
        }
    }

    pub fn line(&self) -> String {
        let tag = match self.level {
            Level::Ok => "OK  ",
            Level::Warn => "WARN",
            Level::Fail => "FAIL",
        };
        format!("{tag} {:<11} {}", self.what, self.text)
    }
}

pub fn run(a: Args, cli: &clap::Command) -> Result<()> {
    let mut checks = Vec::new();
    let run = match &a.config {
        Some(file) => match crate::config::load_run(cli, file) {
            Ok((run, _)) => {
                checks.push(Check::new(
                    Level::Ok,
                    "config",
                    format!("{}: valid", file.display()),
                ));
                Some(run)
            }
            Err(e) => {
                checks.push(Check::new(Level::Fail, "config", crate::one_line(&e)));
                None
            }
        },
        None => None,
    };
    let a = Wanted::new(a, run.as_deref());
    let (w, h) = crate::cmd_run::parse_size(&a.size)?;
    cameras(&a, w, h, &mut checks);
    checks.push(vector_unit());
    match &a.motor {
        Some(port) => checks.extend(serial(port, a.baud, a.probe_firmware)),
        None if a.probe_firmware => {
            anyhow::bail!("--probe-firmware needs --motor PORT (or a config file with one)")
        }
        None => {}
    }
    if !a.calib.is_empty() {
        checks.push(calibration(&a.calib, w as usize, h as usize));
    }
    checks.push(disk(&a.record));
    for c in &checks {
        outln!("{}", c.line())?;
    }
    let failed = checks.iter().filter(|c| c.level == Level::Fail).count();
    let warned = checks.iter().filter(|c| c.level == Level::Warn).count();
    if failed > 0 {
        anyhow::bail!("doctor: {failed} check(s) failed, {warned} warning(s)");
    }
    outln!("doctor: nothing failed ({warned} warning(s))")?;
    Ok(())
}

#[cfg(target_os = "linux")]
fn cameras(a: &Wanted, w: u32, h: u32, out: &mut Vec<Check>) {
    use camera::v4l2::{self, DeviceEntry};
    let named: Vec<PathBuf> = [&a.left, &a.right].into_iter().flatten().cloned().collect();
    let entries: Vec<DeviceEntry> = if named.is_empty() {
        v4l2::scan_devices(Path::new(v4l2::DEVICE_DIR))
    } else {
        named.iter().map(|p| v4l2::entry(p)).collect()
    };
    let mut found = Vec::new();
    for e in &entries {
        match e {
            DeviceEntry::Unusable { path, reason } => out.push(Check::new(
                Level::Fail,
                "camera",
                format!("{}: {reason}", path.display()),
            )),
            DeviceEntry::Found(d) if !d.capture => {}
            DeviceEntry::Found(d) => {
                let size = d.formats.iter().any(|f| {
                    camera::convert::PixelFormat::from_fourcc(f.fourcc).is_some()
                        && f.sizes.iter().any(|s| s.contains(w, h))
                });
                let formats: Vec<String> = d.formats.iter().map(|f| f.fourcc.to_string()).collect();
                out.push(Check::new(
                    if size { Level::Ok } else { Level::Warn },
                    "camera",
                    format!(
                        "{}: {} on {} ({}){}",
                        d.path.display(),
                        d.card,
                        d.bus,
                        formats.join(", "),
                        if size {
                            format!(", offers {w}x{h}")
                        } else {
                            format!(
                                "; no decodable format offers {w}x{h}: pick a --size it lists (stereopilot cameras)"
                            )
                        }
                    ),
                ));
                found.push(d.clone());
            }
        }
    }
    if found.len() < 2 {
        out.push(Check::new(
            Level::Fail,
            "cameras",
            format!(
                "{} capture device(s) found, two needed: plug in two USB webcams (`stereopilot cameras` lists what is there)",
                found.len()
            ),
        ));
        return;
    }
    let (l, r) = (&found[0], &found[1]);
    // Two streams at once: the real test of USB bandwidth (two YUYV webcams on one bus can
    // each work alone and fail together).
    let same_bus =
        usb_controller(&l.bus).is_some() && usb_controller(&l.bus) == usb_controller(&r.bus);
    out.push(two_streams(a, l, r, w, h, same_bus));
}

#[cfg(not(target_os = "linux"))]
fn cameras(_: &Wanted, _: u32, _: u32, out: &mut Vec<Check>) {
    out.push(Check::new(
        Level::Fail,
        "cameras",
        "this build has no V4L2 capture (Linux only)",
    ));
}

/// The USB host controller of a UVC `bus_info` (`usb-0000:00:14.0-2` is port 2 of the
/// controller `0000:00:14.0`).
pub fn usb_controller(bus: &str) -> Option<&str> {
    let rest = bus.strip_prefix("usb-")?;
    Some(rest.rsplit_once('-').map_or(rest, |(c, _)| c))
}

#[cfg(target_os = "linux")]
fn two_streams(
    a: &Wanted,
    l: &camera::v4l2::DeviceInfo,
    r: &camera::v4l2::DeviceInfo,
    w: u32,
    h: u32,
    same_bus: bool,
) -> Check {
    use camera::FrameSource;
    use camera::v4l2::{V4l2Config, V4l2Source};
    let format = match crate::cmd_run::parse_format(&a.format) {
        Ok(f) => f,
        Err(e) => return Check::new(Level::Fail, "streaming", crate::one_line(&e)),
    };
    let both = format!("{} + {}", l.path.display(), r.path.display());
    let config = match V4l2Config::builder(&l.path, &r.path)
        .size(w, h)
        .fps(a.fps)
        .format(format)
        .build()
    {
        Ok(c) => c,
        Err(e) => return Check::new(Level::Fail, "streaming", e.to_string()),
    };
    let mut source = match V4l2Source::open(config) {
        Ok(s) => s,
        Err(e) => return Check::new(Level::Fail, "streaming", format!("{both}: {e}")),
    };
    let bus = if same_bus {
        " (both on one USB controller: if pairs stop coming, use --format mjpeg or another port)"
    } else {
        ""
    };
    let started = Instant::now();
    let until = started + Duration::from_secs(3);
    let mut pairs = 0;
    while Instant::now() < until && pairs < 5 {
        match source.next_pair(until.saturating_duration_since(Instant::now())) {
            Ok(Some(_)) => pairs += 1,
            Ok(None) => break,
            Err(e) if e.recovery() == camera::Recovery::Retry => {}
            Err(e) => return Check::new(Level::Fail, "streaming", format!("{both}: {e}{bus}")),
        }
    }
    let info = source.info().description;
    if pairs == 0 {
        return Check::new(
            Level::Fail,
            "streaming",
            format!(
                "{both} opened but gave no pair in 3 s{}",
                if same_bus {
                    ": two streams on one USB controller may exceed its bandwidth; use --format mjpeg, a smaller --size, or plug one camera into another controller"
                } else {
                    ""
                }
            ),
        );
    }
    Check::new(
        if same_bus { Level::Warn } else { Level::Ok },
        "streaming",
        format!(
            "{pairs} pairs in {:.1} s: {info}{bus}",
            started.elapsed().as_secs_f64()
        ),
    )
}

/// Whether the matcher's vector kernels run on this CPU.
fn vector_unit() -> Check {
    let (fast, mut text) = stereo::vector_unit();
    let mut level = if fast { Level::Ok } else { Level::Warn };
    // The armv7 build is compiled for NEON: a CPU without it cannot run the kernels.
    if cfg!(target_arch = "arm") {
        match std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|i| cpu_has_neon(&i))
        {
            Some(true) => text.push_str("; this CPU has NEON"),
            Some(false) => {
                level = Level::Fail;
                text.push_str("; this CPU lists no NEON in /proc/cpuinfo: build for armv7 without +neon (.cargo/config.toml)");
            }
            None => {
                level = Level::Warn;
                text.push_str(
                    "; /proc/cpuinfo lists no ARM features (an emulator?): cannot check for NEON",
                );
            }
        }
    }
    Check::new(level, "cpu", text)
}

/// Whether a 32-bit ARM `/proc/cpuinfo` lists NEON among the CPU's features (`None`: it
/// has no `Features` line, as under qemu-user, which shows the host's).
fn cpu_has_neon(cpuinfo: &str) -> Option<bool> {
    let mut seen = None;
    for l in cpuinfo.lines() {
        if let Some((k, v)) = l.split_once(':')
            && k.trim() == "Features"
        {
            let has = v.split_whitespace().any(|f| f == "neon" || f == "asimd");
            seen = Some(seen.unwrap_or(false) || has);
        }
    }
    seen
}

fn serial(port: &str, baud: u32, probe: bool) -> Vec<Check> {
    use motor::{MotorSink, SerialConfig, SerialSink};
    if port == motor::DRY_RUN_PORT {
        return vec![Check::new(Level::Ok, "motor", "dry-run: no port to check")];
    }
    if !Path::new(port).exists() {
        return vec![Check::new(
            Level::Fail,
            "motor",
            format!(
                "{port} does not exist: plug in the USB-serial adapter (ls /dev/ttyUSB* /dev/ttyACM*)"
            ),
        )];
    }
    let mut sink = match SerialSink::open(port, &SerialConfig::with_baud(baud)) {
        Ok(s) => s,
        Err(e) => {
            let denied = std::error::Error::source(&e)
                .map(|s| s.to_string().to_lowercase())
                .unwrap_or_default()
                .contains("permission")
                || e.to_string().to_lowercase().contains("permission");
            let hint = if denied {
                " (add your user to the `dialout` group: sudo usermod -aG dialout $USER, then log in again)"
            } else {
                ""
            };
            return vec![Check::new(Level::Fail, "motor", format!("{e}{hint}"))];
        }
    };
    let mut out = vec![Check::new(
        Level::Ok,
        "motor",
        format!("{port} opens at {baud} baud"),
    )];
    if probe {
        out.push(match sink.send(motor::STOP_BYTE) {
            Ok(()) => Check::new(
                Level::Ok,
                "firmware",
                format!(
                    "sent the stop byte (0x00); the firmware never answers, so this cannot confirm it runs: \
                     the motors must be still now, and `stereopilot motor --port {port} --left 4 --right 4 --for 1` \
                     must turn both wheels slowly for a second"
                ),
            ),
            Err(e) => Check::new(Level::Fail, "firmware", e.to_string()),
        });
    }
    out
}

fn calibration(paths: &[PathBuf], w: usize, h: usize) -> Check {
    let names: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
    let names = names.join(" + ");
    let c = match camera::calib::StereoCalibration::load(paths) {
        Ok(c) => c,
        Err(e) => return Check::new(Level::Fail, "calibration", format!("{names}: {e}")),
    };
    match c.scaled_to(w, h).and_then(|s| s.rectification_for(w, h)) {
        Ok(s) => {
            let size = c
                .image_size
                .map_or("no image size in the file".into(), |(cw, ch)| {
                    format!("calibrated at {cw}x{ch}")
                });
            Check::new(
                Level::Ok,
                "calibration",
                format!(
                    "{names}: {size}, fits {w}x{h}; baseline {:.3} (calibration units), focal length {:.1} px",
                    s.baseline(),
                    s.focal_length()
                ),
            )
        }
        Err(e) => Check::new(
            Level::Fail,
            "calibration",
            format!("{names}: {e}: calibrate at the size you drive at (or the same aspect ratio)"),
        ),
    }
}

/// Free space where recordings go: a minute of 320x240 pairs at 30 fps is about 150 MB.
fn disk(dir: &Path) -> Check {
    match free_bytes(dir) {
        Some(free) => {
            let mb = free / 1_000_000;
            let level = if mb < 200 {
                Level::Fail
            } else if mb < 2000 {
                Level::Warn
            } else {
                Level::Ok
            };
            Check::new(
                level,
                "disk",
                format!(
                    "{mb} MB free in {} (a minute of recording at 320x240, 30 fps takes about 150 MB){}",
                    dir.display(),
                    if level == Level::Ok {
                        ""
                    } else {
                        ": free some space or record elsewhere (--record DIR)"
                    }
                ),
            )
        }
        None => Check::new(
            Level::Warn,
            "disk",
            format!("cannot tell the free space in {}", dir.display()),
        ),
    }
}

#[cfg(unix)]
fn free_bytes(dir: &Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(dir.as_os_str().as_bytes()).ok()?;
    let mut s: libc::statvfs = unsafe { std::mem::zeroed() };
    // SAFETY: `c` is NUL-terminated and `s` a valid statvfs for the call to fill.
    if unsafe { libc::statvfs(c.as_ptr(), &mut s) } != 0 {
        return None;
    }
    Some(s.f_bavail as u64 * s.f_frsize as u64)
}

#[cfg(not(unix))]
fn free_bytes(_: &Path) -> Option<u64> {
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn usb_controllers_are_read_from_bus_info() {
        assert_eq!(usb_controller("usb-0000:00:14.0-2"), Some("0000:00:14.0"));
        assert_eq!(usb_controller("usb-0000:00:14.0-2.1"), Some("0000:00:14.0"));
        assert_eq!(usb_controller("usb-xhci-hcd.0-1"), Some("xhci-hcd.0"));
        assert_eq!(usb_controller("platform:vivid-000"), None);
    }

    #[test]
    fn neon_is_read_from_cpuinfo() {
        let pi = "processor\t: 0\nFeatures\t: half thumb fastmult vfp edsp neon vfpv3 tls\n";
        assert_eq!(cpu_has_neon(pi), Some(true));
        assert_eq!(
            cpu_has_neon("Features\t: half thumb fastmult vfp edsp vfpv3\n"),
            Some(false)
        );
        assert_eq!(cpu_has_neon("flags\t: fpu sse2 neon-like\n"), None);
    }

    #[test]
    fn lines_are_tagged() {
        assert_eq!(
            Check::new(Level::Warn, "disk", "low").line(),
            "WARN disk        low"
        );
    }
}
