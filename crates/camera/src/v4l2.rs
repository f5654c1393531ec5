//! Two USB webcams through Video4Linux2.
//!
//! This module owns everything that touches `/dev/video*`: enumeration and the
//! `stereopilot cameras` listing, opening with format negotiation and controls, and one
//! capture thread per camera feeding the [`Pairer`]. The decisions inside (which format,
//! which control, which frames make a pair, how a buffer becomes grey) are pure functions
//! in [`negotiate`], [`controls`],
//! [`pairing`](crate::pairing) and [`convert`], tested without a camera.
//!
//! It talks to the kernel through [`sys`], our own small layer over `libc` (the requests
//! capture needs, with the kernel's structure layouts for 32- and 64-bit targets), so the
//! build needs no system packages (no libv4l, no libclang) and every call goes through the
//! C library, where the tests' fake webcam (`LD_PRELOAD`) can answer it.
//!
//! # Threads and time
//!
//! Each camera gets a thread that waits for a filled buffer (`poll` with a 100 ms tick so
//! it notices when it should stop), converts it to grey right there (two cameras decode
//! MJPEG in parallel), stamps it with the monotonic time of dequeueing, and sends it down
//! one channel shared by both threads. A frame's time is the driver's buffer timestamp
//! when it is on the monotonic clock (UVC: the start of the frame's transfer), so that two
//! frames keep their true skew even when a thread is late to dequeue; otherwise (or when
//! the stamp is implausible) the time of dequeueing.
//!
//! A thread that gets `ENODEV` (or any other error from the device) sends a
//! "disconnected" event and ends; [`FrameSource::next_pair`] then returns
//! [`SourceError::Disconnected`] until [`FrameSource::reopen`] succeeds.
//!
//! # Device names
//!
//! `/dev/videoN` numbers can change when a camera is replugged. For a robot, name the
//! cameras by `/dev/v4l/by-path/...` (the USB port) or `/dev/v4l/by-id/...` (the camera's
//! serial), which reopen finds again after a replug.

use std::fmt::Write as _;
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

mod sys;

use sys::{Device, Fract};

use crate::controls::{self, ControlError, ControlInfo, ControlKind, ControlSetting};
use crate::convert::{self, FourCc, PixelFormat};
use crate::frame::{GrayFrame, Side, StereoPair};
use crate::negotiate::{
    self, CaptureRequest, FormatChoice, Negotiated, OfferedFormat, SizeOffer, fmt_fps,
};
use crate::pairing::Pairer;
use crate::source::{FrameSource, SourceError, SourceInfo, SourceStats};

/// The folder scanned for devices.
pub const DEVICE_DIR: &str = "/dev";

/// What one `/dev/video*` node is.
#[derive(Debug, Clone, PartialEq)]
pub struct DeviceInfo {
    /// The node's path.
    pub path: PathBuf,
    /// The camera's name (`card`), e.g. `HD Webcam C270`.
    pub card: String,
    /// The kernel driver, e.g. `uvcvideo`.
    pub driver: String,
    /// Where it is plugged in, e.g. `usb-0000:00:14.0-2`.
    pub bus: String,
    /// Whether the node captures video. UVC cameras have a second node for metadata,
    /// which cannot be used as a camera.
    pub capture: bool,
    /// Formats offered, with sizes and rates.
    pub formats: Vec<OfferedFormat>,
    /// Controls with ranges and current values.
    pub controls: Vec<ControlInfo>,
}

/// One entry of a scan: a device that could be inspected, or why not.
#[derive(Debug, Clone, PartialEq)]
pub enum DeviceEntry {
    /// Inspected.
    Found(DeviceInfo),
    /// The node exists but could not be opened or queried.
    Unusable {
        /// The node.
        path: PathBuf,
        /// Why, with a hint.
        reason: String,
    },
}

/// The `video*` entries of `dir` (normally [`DEVICE_DIR`]), sorted by number, each
/// inspected. A missing `dir` gives an empty list.
pub fn scan_devices(dir: &Path) -> Vec<DeviceEntry> {
    let mut paths: Vec<PathBuf> = match std::fs::read_dir(dir) {
        Ok(rd) => rd
            .filter_map(|e| e.ok())
            .filter(|e| {
                let name = e.file_name();
                let name = name.to_string_lossy();
                name.strip_prefix("video")
                    .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
            })
            .map(|e| e.path())
            .collect(),
        Err(_) => Vec::new(),
    };
    paths.sort_by_key(|p| {
        let n = p
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        (n.len(), n)
    });
    paths.iter().map(|p| entry(p)).collect()
}

/// One node inspected ([`inspect`]), or why it could not be.
pub fn entry(path: &Path) -> DeviceEntry {
    match inspect(path) {
        Ok(info) => DeviceEntry::Found(info),
        Err(reason) => DeviceEntry::Unusable {
            path: path.to_path_buf(),
            reason,
        },
    }
}

/// Reads everything [`DeviceInfo`] holds from one node.
pub fn inspect(path: &Path) -> Result<DeviceInfo, String> {
    let device = Device::open(path).map_err(|e| open_hint(path, &e))?;
    let caps = device.capability().map_err(|e| query_hint(&e))?;
    let capture = caps.node_caps() & sys::CAP_VIDEO_CAPTURE != 0;
    let formats = if capture {
        read_formats(&device)
    } else {
        Vec::new()
    };
    let controls = if capture {
        read_controls(&device)
    } else {
        Vec::new()
    };
    Ok(DeviceInfo {
        path: path.to_path_buf(),
        card: sys::text(&caps.card),
        driver: sys::text(&caps.driver),
        bus: sys::text(&caps.bus_info),
        capture,
        formats,
        controls,
    })
}

/// A failed `VIDIOC_QUERYCAP`: a file or device that is not a V4L2 node (`ENOSYS` is what
/// qemu-user says for a request it does not know).
fn query_hint(e: &std::io::Error) -> String {
    match e.raw_os_error() {
        Some(libc::ENOTTY) | Some(libc::EINVAL) | Some(libc::ENOSYS) => {
            format!("{e} (not a V4L2 device)")
        }
        _ => e.to_string(),
    }
}

/// An explanation of an open error that says what to do about it.
fn open_hint(path: &Path, e: &std::io::Error) -> String {
    match e.raw_os_error() {
        Some(libc::EACCES) | Some(libc::EPERM) => format!(
            "{e} (add your user to the `video` group: sudo usermod -aG video $USER, then log in again)"
        ),
        Some(libc::ENOENT) => {
            format!("{e} (is the camera plugged in? `stereopilot cameras` lists what is)")
        }
        Some(libc::EBUSY) => format!("{e} (another program is using {})", path.display()),
        Some(libc::ENOTTY) | Some(libc::EINVAL) => format!("{e} (not a V4L2 device)"),
        _ => e.to_string(),
    }
}

fn read_formats(device: &Device) -> Vec<OfferedFormat> {
    let mut out = Vec::new();
    for desc in device.formats() {
        let pf = desc.pixelformat;
        let mut sizes = Vec::new();
        for s in device.frame_sizes(pf) {
            let z = s.size;
            if s.type_ != sys::FRMSIZE_TYPE_DISCRETE {
                sizes.push(SizeOffer::Stepwise {
                    min_width: z.min_width,
                    max_width: z.max_width,
                    step_width: z.step_width,
                    min_height: z.min_height,
                    max_height: z.max_height,
                    step_height: z.step_height,
                });
                continue;
            }
            // Discrete: width and height are the union's first two words.
            let (width, height) = (z.min_width, z.max_width);
            let fps = device
                .frame_intervals(pf, width, height)
                .iter()
                .flat_map(|i| {
                    if i.type_ == sys::FRMIVAL_TYPE_DISCRETE {
                        vec![fract_fps(&i.ival[0])]
                    } else {
                        vec![fract_fps(&i.ival[0]), fract_fps(&i.ival[1])]
                    }
                })
                .flatten()
                .collect();
            sizes.push(SizeOffer::Discrete { width, height, fps });
        }
        out.push(OfferedFormat {
            fourcc: FourCc(pf.to_le_bytes()),
            description: sys::text(&desc.description),
            sizes,
        });
    }
    out
}

/// Frames per second of a frame interval (`numerator / denominator` seconds).
fn fract_fps(f: &Fract) -> Option<f64> {
    (f.numerator > 0 && f.denominator > 0)
        .then(|| f64::from(f.denominator) / f64::from(f.numerator))
}

fn read_controls(device: &Device) -> Vec<ControlInfo> {
    let mut out = Vec::new();
    for q in device.controls() {
        let kind = match q.type_ {
            sys::CTRL_TYPE_CTRL_CLASS => continue,
            sys::CTRL_TYPE_INTEGER => ControlKind::Integer,
            sys::CTRL_TYPE_BOOLEAN => ControlKind::Boolean,
            sys::CTRL_TYPE_MENU => ControlKind::Menu(device.menu(&q)),
            sys::CTRL_TYPE_BUTTON => ControlKind::Button,
            other => ControlKind::Other(other),
        };
        let settable = matches!(
            kind,
            ControlKind::Integer | ControlKind::Boolean | ControlKind::Menu(_)
        );
        let current = if settable && q.flags & sys::CTRL_FLAG_WRITE_ONLY == 0 {
            device.get_control(q.id).ok()
        } else {
            None
        };
        out.push(ControlInfo {
            id: q.id,
            name: sys::text(&q.name),
            kind,
            min: q.minimum,
            max: q.maximum,
            step: q.step,
            default: q.default_value,
            current,
            read_only: q.flags & sys::CTRL_FLAG_READ_ONLY != 0,
        });
    }
    out
}

/// The human-readable listing behind `stereopilot cameras`.
///
/// With no devices at all it says so plainly, naming where it looked; metadata nodes and
/// nodes that cannot be opened are listed with the reason.
pub fn format_listing(entries: &[DeviceEntry], looked_in: &Path) -> String {
    let mut s = String::new();
    if entries.is_empty() {
        let _ = writeln!(
            s,
            "no video devices found (looked for {}/video*)",
            looked_in.display()
        );
        let _ = writeln!(
            s,
            "plug in two USB webcams; or run from a recording (replay:DIR), a folder of left/*.png + right/*.png, or video files"
        );
        return s;
    }
    let cameras = entries
        .iter()
        .filter(|e| matches!(e, DeviceEntry::Found(d) if d.capture))
        .count();
    for entry in entries {
        match entry {
            DeviceEntry::Unusable { path, reason } => {
                let _ = writeln!(s, "{}: cannot open: {reason}", path.display());
            }
            DeviceEntry::Found(d) if !d.capture => {
                let _ = writeln!(
                    s,
                    "{}: {} ({}), not a capture node (UVC metadata), skip it",
                    d.path.display(),
                    d.card,
                    d.driver
                );
            }
            DeviceEntry::Found(d) => {
                let _ = writeln!(
                    s,
                    "{}: {} ({}, {})",
                    d.path.display(),
                    d.card,
                    d.driver,
                    d.bus
                );
                let _ = writeln!(s, "  formats:");
                for f in &d.formats {
                    let decodable = if PixelFormat::from_fourcc(f.fourcc).is_some() {
                        ""
                    } else {
                        "  [not supported by stereopilot]"
                    };
                    let _ = writeln!(s, "    {} ({}){decodable}", f.fourcc, f.description);
                    for size in &f.sizes {
                        match size {
                            SizeOffer::Discrete { width, height, fps } => {
                                let rates: Vec<String> = fps.iter().map(|r| fmt_fps(*r)).collect();
                                let rates = if rates.is_empty() {
                                    String::new()
                                } else {
                                    format!(" @ {} fps", rates.join(", "))
                                };
                                let _ = writeln!(s, "      {width}x{height}{rates}");
                            }
                            SizeOffer::Stepwise {
                                min_width,
                                max_width,
                                step_width,
                                min_height,
                                max_height,
                                step_height,
                            } => {
                                let _ = writeln!(
                                    s,
                                    "      {min_width}..{max_width} step {step_width} x {min_height}..{max_height} step {step_height}"
                                );
                            }
                        }
                    }
                }
                if d.controls.is_empty() {
                    let _ = writeln!(s, "  controls: none");
                } else {
                    let _ = writeln!(s, "  controls (set with --control left:NAME=VALUE):");
                }
                for c in &d.controls {
                    let now = c.current.map(|v| format!(" = {v}")).unwrap_or_default();
                    let ro = if c.read_only { " (read-only)" } else { "" };
                    let range = match &c.kind {
                        ControlKind::Integer => format!(
                            "int {}..={} step {} default {}",
                            c.min, c.max, c.step, c.default
                        ),
                        ControlKind::Boolean => format!("bool default {}", c.default),
                        ControlKind::Menu(items) => {
                            let items: Vec<String> =
                                items.iter().map(|(i, n)| format!("{i}: {n}")).collect();
                            format!("menu [{}] default {}", items.join(", "), c.default)
                        }
                        ControlKind::Button => "button".to_string(),
                        ControlKind::Other(t) => format!("type {t}"),
                    };
                    let _ = writeln!(s, "    {:<32} {range}{now}{ro}", c.key());
                }
            }
        }
    }
    if cameras < 2 {
        let _ = writeln!(
            s,
            "{cameras} capture device(s) found; stereopilot needs two cameras"
        );
    }
    s
}

/// Scans [`DEVICE_DIR`] and formats the listing: all of `stereopilot cameras`.
pub fn list_cameras() -> String {
    let dir = Path::new(DEVICE_DIR);
    format_listing(&scan_devices(dir), dir)
}

/// Inspects the given nodes (e.g. `/dev/v4l/by-id/*`) and formats the listing.
pub fn list_devices(paths: &[PathBuf]) -> String {
    let entries: Vec<DeviceEntry> = paths.iter().map(|p| entry(p)).collect();
    format_listing(&entries, Path::new(DEVICE_DIR))
}

/// Settings for [`V4l2Source`], built with [`V4l2Config::builder`].
#[derive(Debug, Clone)]
pub struct V4l2Config {
    left: PathBuf,
    right: PathBuf,
    request: CaptureRequest,
    max_skew: Duration,
    controls: Vec<ControlSetting>,
}

/// Invalid [`V4l2Config`] values, carrying what was given.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// Both cameras are the same node.
    #[error("left and right camera are both {0}")]
    SameDevice(PathBuf),
    /// Zero or huge size.
    #[error("invalid capture size {width}x{height}")]
    Size {
        /// Width.
        width: u32,
        /// Height.
        height: u32,
    },
    /// Not a positive, finite frame rate up to 1000.
    #[error("invalid frame rate {0} (must be > 0 and <= 1000)")]
    Fps(f64),
    /// A skew limit of zero or over a second.
    #[error("invalid maximum skew {0:?} (must be between 1 ms and 1 s)")]
    MaxSkew(Duration),
}

/// Builder for [`V4l2Config`]; every setter names its default.
#[derive(Debug, Clone)]
pub struct V4l2ConfigBuilder {
    config: V4l2Config,
}

impl V4l2Config {
    /// Starts a configuration for these two device nodes.
    pub fn builder(left: impl Into<PathBuf>, right: impl Into<PathBuf>) -> V4l2ConfigBuilder {
        V4l2ConfigBuilder {
            config: V4l2Config {
                left: left.into(),
                right: right.into(),
                request: CaptureRequest::default(),
                max_skew: Duration::from_millis(20),
                controls: Vec::new(),
            },
        }
    }

    /// The device of one side.
    pub fn device(&self, side: Side) -> &Path {
        match side {
            Side::Left => &self.left,
            Side::Right => &self.right,
        }
    }

    /// The capture request.
    pub fn request(&self) -> &CaptureRequest {
        &self.request
    }

    /// The pairing limit.
    pub fn max_skew(&self) -> Duration {
        self.max_skew
    }

    /// The control settings, in the order they are applied.
    pub fn controls(&self) -> &[ControlSetting] {
        &self.controls
    }
}

impl V4l2ConfigBuilder {
    /// Frame size to ask for. Default 320x240, the original robot's.
    pub fn size(mut self, width: u32, height: u32) -> Self {
        self.config.request.width = width;
        self.config.request.height = height;
        self
    }

    /// Frame rate to ask for. Default 30.
    pub fn fps(mut self, fps: f64) -> Self {
        self.config.request.fps = fps;
        self
    }

    /// Pixel formats allowed. Default [`FormatChoice::Auto`] (YUYV preferred, MJPEG as a
    /// fallback); force MJPEG when two YUYV streams exceed a USB 1.1 hub's bandwidth.
    pub fn format(mut self, format: FormatChoice) -> Self {
        self.config.request.format = format;
        self
    }

    /// Largest time between the two frames of a pair. Default 20 ms: more than the
    /// 16.7 ms two free-running 30 fps cameras can be apart, less than a frame.
    pub fn max_skew(mut self, max_skew: Duration) -> Self {
        self.config.max_skew = max_skew;
        self
    }

    /// Adds a control setting; applied in order at every open. Default none.
    pub fn control(mut self, setting: ControlSetting) -> Self {
        self.config.controls.push(setting);
        self
    }

    /// Checks the values.
    pub fn build(self) -> Result<V4l2Config, ConfigError> {
        let c = self.config;
        if c.left == c.right {
            return Err(ConfigError::SameDevice(c.left));
        }
        let r = c.request;
        if r.width == 0 || r.height == 0 || r.width > 8192 || r.height > 8192 {
            return Err(ConfigError::Size {
                width: r.width,
                height: r.height,
            });
        }
        if !(r.fps.is_finite() && r.fps > 0.0 && r.fps <= 1000.0) {
            return Err(ConfigError::Fps(r.fps));
        }
        if c.max_skew < Duration::from_millis(1) || c.max_skew > Duration::from_secs(1) {
            return Err(ConfigError::MaxSkew(c.max_skew));
        }
        Ok(c)
    }
}

/// What one camera ended up with.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraReport {
    /// The node.
    pub path: PathBuf,
    /// The camera's name.
    pub card: String,
    /// What negotiation asked for.
    pub asked: Negotiated,
    /// What the driver actually gave.
    pub format: PixelFormat,
    /// Actual width.
    pub width: u32,
    /// Actual height.
    pub height: u32,
    /// Actual frame rate, if the driver reported one.
    pub fps: Option<f64>,
    /// Controls that were set, as `key=value`.
    pub controls_set: Vec<String>,
}

impl CameraReport {
    fn line(&self, side: Side) -> String {
        let fps = self.fps.map(fmt_fps).unwrap_or_else(|| "?".into());
        let mut s = format!(
            "{side} {} ({}): {} {}x{} @ {fps} fps",
            self.path.display(),
            self.card,
            self.format,
            self.width,
            self.height
        );
        if (self.format, self.width, self.height)
            != (self.asked.format, self.asked.width, self.asked.height)
        {
            let _ = write!(s, " (asked for {})", self.asked);
        }
        if !self.controls_set.is_empty() {
            let _ = write!(s, ", set {}", self.controls_set.join(" "));
        }
        s
    }
}

enum Event {
    /// A frame, with the frames the driver skipped before it (sequence gaps).
    Frame(Side, Duration, GrayFrame, u32),
    Corrupt(Side, String),
    Lost(Side, String),
}

struct Capture {
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<()>>,
}

impl Drop for Capture {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            // The thread notices `stop` within one poll tick (100 ms).
            let _ = h.join();
        }
    }
}

/// Two V4L2 cameras as a [`FrameSource`].
pub struct V4l2Source {
    config: V4l2Config,
    epoch: Instant,
    reports: [Option<CameraReport>; 2],
    captures: Vec<Capture>,
    events: Option<mpsc::Receiver<Event>>,
    pairer: Pairer<GrayFrame>,
    lost: Option<(Side, String)>,
    sequence: u64,
    last_timestamp: Duration,
    /// Frames the drivers skipped (gaps in their sequence numbers).
    skipped: u64,
    stats: SourceStats,
}

impl std::fmt::Debug for V4l2Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("V4l2Source")
            .field("config", &self.config)
            .field("reports", &self.reports)
            .finish_non_exhaustive()
    }
}

impl Drop for V4l2Source {
    fn drop(&mut self) {
        self.stop_capture();
    }
}

/// How often a capture thread wakes up to check whether it should stop.
const POLL_TICK_MS: i32 = 100;

impl V4l2Source {
    /// Opens both cameras, negotiates, applies the controls and starts capturing.
    pub fn open(config: V4l2Config) -> Result<Self, SourceError> {
        let mut s = Self {
            pairer: Pairer::new(config.max_skew),
            config,
            epoch: Instant::now(),
            reports: [None, None],
            captures: Vec::new(),
            events: None,
            lost: None,
            sequence: 0,
            last_timestamp: Duration::ZERO,
            skipped: 0,
            stats: SourceStats::default(),
        };
        s.start()?;
        Ok(s)
    }

    /// What each camera negotiated, left then right.
    pub fn reports(&self) -> impl Iterator<Item = &CameraReport> {
        self.reports.iter().flatten()
    }

    /// Stops the capture threads. The receiver goes first: a thread blocked on a full
    /// channel then wakes up with an error instead of waiting forever for the join.
    fn stop_capture(&mut self) {
        self.events = None;
        self.captures.clear();
    }

    fn start(&mut self) -> Result<(), SourceError> {
        self.stop_capture();
        let (tx, rx) = mpsc::sync_channel(8);
        let mut opened = Vec::new();
        for side in [Side::Left, Side::Right] {
            opened.push(open_camera(&self.config, side)?);
        }
        let (l, r) = (&opened[0].1, &opened[1].1);
        if (l.width, l.height) != (r.width, r.height) {
            return Err(SourceError::Open {
                what: "camera pair".into(),
                reason: format!(
                    "left gives {}x{} but right gives {}x{}; ask for a size both offer",
                    l.width, l.height, r.width, r.height
                ),
            });
        }
        for (side, (stream, report, stride)) in [Side::Left, Side::Right].into_iter().zip(opened) {
            let stop = Arc::new(AtomicBool::new(false));
            let job = CaptureJob {
                side,
                stream,
                sequence: None,
                format: report.format,
                width: report.width as usize,
                height: report.height as usize,
                stride,
                epoch: self.epoch,
                stop: stop.clone(),
                tx: tx.clone(),
            };
            let handle = std::thread::Builder::new()
                .name(format!("capture-{side}"))
                .spawn(move || job.run())
                .map_err(|e| SourceError::Open {
                    what: format!("{side} capture thread"),
                    reason: e.to_string(),
                })?;
            self.captures.push(Capture {
                stop,
                handle: Some(handle),
            });
            self.reports[side as usize] = Some(report);
        }
        self.events = Some(rx);
        self.lost = None;
        self.pairer.clear();
        Ok(())
    }
}

/// Buffers per camera: one being filled, one being read, two to absorb a late thread.
const BUFFERS: u32 = 4;

/// Opens one camera: negotiation, controls, format, rate, streaming.
fn open_camera(
    config: &V4l2Config,
    side: Side,
) -> Result<(sys::Stream, CameraReport, usize), SourceError> {
    let path = config.device(side);
    let what = format!("{side} camera {}", path.display());
    let fail = |reason: String| SourceError::Open {
        what: what.clone(),
        reason,
    };
    let device = Device::open(path).map_err(|e| fail(open_hint(path, &e)))?;
    let caps = device.capability().map_err(|e| fail(query_hint(&e)))?;
    if caps.node_caps() & sys::CAP_VIDEO_CAPTURE == 0 {
        return Err(fail(
            "not a video capture node (a UVC camera's second node carries metadata; try the other one)".into(),
        ));
    }
    if caps.node_caps() & sys::CAP_STREAMING == 0 {
        return Err(fail(
            "the driver cannot stream (no V4L2 streaming I/O)".into(),
        ));
    }
    let offered = read_formats(&device);
    let asked = negotiate::negotiate(&offered, &config.request).map_err(|e| fail(e.to_string()))?;
    let infos = read_controls(&device);
    let device_name = path.display().to_string();
    let mut controls_set = Vec::new();
    for setting in config.controls.iter().filter(|s| s.target.includes(side)) {
        let (id, value) = controls::resolve(&device_name, setting, &infos)
            .map_err(|e: ControlError| fail(e.to_string()))?;
        device
            .set_control(id, value)
            .map_err(|e| fail(format!("setting {setting}: {e}")))?;
        let key = infos
            .iter()
            .find(|i| i.id == id)
            .map(ControlInfo::key)
            .unwrap_or_default();
        controls_set.push(format!("{key}={value}"));
    }
    let actual = device
        .set_format(
            asked.width,
            asked.height,
            u32::from_le_bytes(asked.format.fourcc().0),
        )
        .map_err(|e| fail(format!("setting format {asked}: {e}")))?;
    let format =
        PixelFormat::from_fourcc(FourCc(actual.pixelformat.to_le_bytes())).ok_or_else(|| {
            fail(format!(
                "driver switched to {} which stereopilot cannot decode",
                FourCc(actual.pixelformat.to_le_bytes())
            ))
        })?;
    let (width, height, stride) = (actual.width, actual.height, actual.bytesperline as usize);
    let den = (asked.fps * 1000.0).round().max(1.0) as u32;
    let fps = device
        .set_frame_interval(Fract {
            numerator: 1000,
            denominator: den,
        })
        .ok()
        .flatten()
        .and_then(|f| fract_fps(&f));
    let stream = device
        .stream(BUFFERS)
        .map_err(|e| fail(format!("starting the stream: {e}")))?;
    Ok((
        stream,
        CameraReport {
            path: path.to_path_buf(),
            card: sys::text(&caps.card),
            asked,
            format,
            width,
            height,
            fps,
            controls_set,
        },
        stride,
    ))
}

struct CaptureJob {
    side: Side,
    stream: sys::Stream,
    /// The driver's sequence number of the last frame.
    sequence: Option<u32>,
    format: PixelFormat,
    width: usize,
    height: usize,
    stride: usize,
    epoch: Instant,
    stop: Arc<AtomicBool>,
    tx: mpsc::SyncSender<Event>,
}

impl CaptureJob {
    fn run(mut self) {
        let side = self.side;
        while !self.stop.load(Ordering::Relaxed) {
            match wait_readable(&self.stream, POLL_TICK_MS) {
                Ok(false) => continue,
                Ok(true) => {}
                Err(e) => {
                    let _ = self.tx.send(Event::Lost(side, e));
                    return;
                }
            }
            let (format, w, h, stride) = (self.format, self.width, self.height, self.stride);
            let epoch = self.epoch;
            let last = self.sequence;
            let result = self.stream.dequeue(|buf| {
                let at = frame_time(epoch, &buf);
                let skipped = last.map_or(0, |l| buf.sequence.wrapping_sub(l).wrapping_sub(1));
                // A wrap or a restarted counter is no gap.
                let skipped = if skipped < 1000 { skipped } else { 0 };
                let sequence = buf.sequence;
                if buf.flags & sys::BUF_FLAG_ERROR != 0 {
                    return Err("driver flagged the buffer as corrupt".to_string());
                }
                convert::to_gray(format, buf.data, w, h, stride)
                    .map(|f| (at, f, skipped, sequence))
                    .map_err(|e| e.to_string())
            });
            let event = match result {
                Ok(None) => continue,
                Ok(Some(Ok((at, frame, skipped, sequence)))) => {
                    self.sequence = Some(sequence);
                    Event::Frame(side, at, frame, skipped)
                }
                Ok(Some(Err(reason))) => Event::Corrupt(side, reason),
                Err(e) => {
                    let _ = self.tx.send(Event::Lost(side, e.to_string()));
                    return;
                }
            };
            // A full channel means the consumer is behind: waiting here keeps the freshest
            // frames in the driver's queue instead of piling up stale ones in memory.
            if self.tx.send(event).is_err() {
                return;
            }
        }
    }
}

/// A dequeued frame's time since `epoch`: the driver's stamp when it is on the monotonic
/// clock (which `Instant` also reads on Linux) and at most a second old, else now.
// The casts widen on 32-bit ARM (i32 fields) and are no-ops elsewhere.
#[allow(clippy::unnecessary_cast, clippy::useless_conversion)]
fn frame_time(epoch: Instant, buf: &sys::Filled<'_>) -> Duration {
    let now = epoch.elapsed();
    if buf.flags & sys::BUF_FLAG_TIMESTAMP_MASK != sys::BUF_FLAG_TIMESTAMP_MONOTONIC {
        return now;
    }
    let mut mono: libc::timespec = sys::zeroed();
    // SAFETY: `mono` is a valid timespec for the call to fill.
    if unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut mono) } != 0 {
        return now;
    }
    // i32 fields on 32-bit ARM, i64 elsewhere.
    let (ts, tu) = (
        i64::from(buf.timestamp.tv_sec),
        i64::from(buf.timestamp.tv_usec),
    );
    let age_us = (i64::from(mono.tv_sec) - ts) * 1_000_000 + (i64::from(mono.tv_nsec) / 1000 - tu);
    match u64::try_from(age_us) {
        Ok(age) if age <= 1_000_000 && (ts, tu) != (0, 0) => {
            now.saturating_sub(Duration::from_micros(age))
        }
        _ => now,
    }
}

/// Waits up to `tick_ms` for a filled buffer. `Ok(false)` on timeout; `Err` when the
/// device reports an error or hang-up (unplugged).
fn wait_readable(fd: &impl AsRawFd, tick_ms: i32) -> Result<bool, String> {
    let mut pfd = libc::pollfd {
        fd: fd.as_raw_fd(),
        events: libc::POLLIN,
        revents: 0,
    };
    // SAFETY: `pfd` is a valid, initialised `pollfd` that lives across the call, and we
    // pass a count of exactly one; the descriptor stays open because `fd` is borrowed.
    let n = unsafe { libc::poll(&mut pfd, 1, tick_ms) };
    if n < 0 {
        let e = std::io::Error::last_os_error();
        if e.kind() == std::io::ErrorKind::Interrupted {
            return Ok(false);
        }
        return Err(e.to_string());
    }
    if n == 0 {
        return Ok(false);
    }
    if pfd.revents & (libc::POLLERR | libc::POLLHUP | libc::POLLNVAL) != 0
        && pfd.revents & libc::POLLIN == 0
    {
        return Err("device hung up (unplugged?)".into());
    }
    Ok(true)
}

impl FrameSource for V4l2Source {
    fn next_pair(&mut self, timeout: Duration) -> Result<Option<StereoPair>, SourceError> {
        if let Some((side, reason)) = &self.lost {
            return Err(SourceError::Disconnected {
                what: format!("{side} camera {}", self.config.device(*side).display()),
                reason: reason.clone(),
            });
        }
        let deadline = Instant::now() + timeout;
        let rx = self
            .events
            .as_ref()
            .ok_or_else(|| SourceError::Unsupported("cameras are not open".into()))?;
        loop {
            if let Some(m) = self.pairer.pop() {
                self.stats.dropped_frames = self.pairer.dropped() + self.skipped;
                // Pairs of one camera pair can never go backwards, but reopening restarts
                // the queues; clamp so timestamps stay monotonic.
                let ts = m.timestamp.max(self.last_timestamp);
                self.last_timestamp = ts;
                let pair = StereoPair::new(m.left, m.right, ts, m.skew, self.sequence)
                    .map_err(|e| SourceError::invalid("camera pair", e))?;
                self.sequence += 1;
                self.stats.count_pair(&pair);
                return Ok(Some(pair));
            }
            let now = Instant::now();
            let remaining = deadline.saturating_duration_since(now);
            let event = match rx.recv_timeout(remaining) {
                Ok(e) => e,
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    self.stats.dropped_frames = self.pairer.dropped() + self.skipped;
                    return Err(SourceError::Timeout { waited: timeout });
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    Event::Lost(Side::Left, "capture threads ended".into())
                }
            };
            match event {
                Event::Frame(side, at, frame, skipped) => {
                    self.skipped += u64::from(skipped);
                    self.pairer.push(side, at, frame)
                }
                Event::Corrupt(side, reason) => {
                    self.stats.corrupt_frames += 1;
                    return Err(SourceError::Corrupt {
                        what: format!("{side} camera {}", self.config.device(side).display()),
                        reason,
                    });
                }
                Event::Lost(side, reason) => {
                    self.stop_capture();
                    self.lost = Some((side, reason.clone()));
                    return Err(SourceError::Disconnected {
                        what: format!("{side} camera {}", self.config.device(side).display()),
                        reason,
                    });
                }
            }
        }
    }

    fn captured_at(&self, pair: &StereoPair) -> Option<Instant> {
        // Frames are stamped at dequeue against `epoch`, on the monotonic clock.
        self.epoch.checked_add(pair.timestamp())
    }

    fn info(&self) -> SourceInfo {
        let (w, h, fps, fmt) = match &self.reports[0] {
            Some(r) => (
                r.width as usize,
                r.height as usize,
                r.fps,
                r.format.to_string(),
            ),
            None => (
                self.config.request.width as usize,
                self.config.request.height as usize,
                Some(self.config.request.fps),
                "?".into(),
            ),
        };
        SourceInfo {
            description: format!(
                "v4l2 {} + {}, {fmt} {w}x{h} @ {} fps",
                self.config.left.display(),
                self.config.right.display(),
                fps.map(fmt_fps).unwrap_or_else(|| "?".into())
            ),
            width: w,
            height: h,
            nominal_fps: fps,
            details: [Side::Left, Side::Right]
                .into_iter()
                .filter_map(|s| self.reports[s as usize].as_ref().map(|r| r.line(s)))
                .chain(std::iter::once(format!(
                    "max skew {} ms",
                    self.config.max_skew.as_millis()
                )))
                .collect(),
        }
    }

    fn reopen(&mut self) -> Result<(), SourceError> {
        let before = self.reports.clone();
        if let Err(e) = self.start() {
            // Whatever was open is closed now: stay "lost" until a reopen succeeds.
            self.stop_capture();
            if self.lost.is_none() {
                self.lost = Some((Side::Left, format!("reopen failed: {e}")));
            }
            return Err(e);
        }
        // The loop expects the same geometry after a reopen (its matcher and
        // rectification maps are sized for it).
        let sizes = |r: &Option<CameraReport>| r.as_ref().map(|r| (r.width, r.height));
        if let (Some(old), Some(new)) = (sizes(&before[0]), sizes(&self.reports[0]))
            && old != new
        {
            self.stop_capture();
            self.lost = Some((Side::Left, "size changed on reopen".into()));
            return Err(SourceError::invalid(
                "reopened cameras",
                format!(
                    "now give {}x{} instead of {}x{}",
                    new.0, new.1, old.0, old.1
                ),
            ));
        }
        self.stats.reopens += 1;
        Ok(())
    }

    fn stats(&self) -> SourceStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_device_folder_says_so() {
        let dir = tempfile::tempdir().unwrap();
        let entries = scan_devices(dir.path());
        assert!(entries.is_empty());
        let text = format_listing(&entries, Path::new("/dev"));
        assert!(
            text.starts_with("no video devices found (looked for /dev/video*)"),
            "{text}"
        );
    }

    #[test]
    fn list_cameras_on_this_machine_is_readable() {
        let text = list_cameras();
        if scan_devices(Path::new(DEVICE_DIR)).is_empty() {
            // Machines without cameras (CI, this one) get the plain message.
            assert!(
                text.starts_with("no video devices found (looked for /dev/video*)"),
                "{text}"
            );
        } else {
            assert!(text.contains("/dev/video"), "{text}");
        }
    }

    #[test]
    fn a_missing_device_folder_is_an_empty_scan() {
        assert!(scan_devices(Path::new("/nonexistent/stereopilot")).is_empty());
    }

    #[test]
    fn non_v4l2_nodes_are_listed_with_the_reason() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("video0"), b"not a device").unwrap();
        std::fs::write(dir.path().join("video10"), b"").unwrap();
        std::fs::write(dir.path().join("video2"), b"").unwrap();
        std::fs::write(dir.path().join("videox"), b"").unwrap();
        std::fs::write(dir.path().join("vbi0"), b"").unwrap();
        let entries = scan_devices(dir.path());
        let paths: Vec<String> = entries
            .iter()
            .map(|e| match e {
                DeviceEntry::Unusable { path, .. } => {
                    path.file_name().unwrap().to_string_lossy().into_owned()
                }
                DeviceEntry::Found(d) => panic!("a regular file inspected as a camera: {d:?}"),
            })
            .collect();
        assert_eq!(paths, ["video0", "video2", "video10"]);
        let text = format_listing(&entries, dir.path());
        assert!(text.contains("video0: cannot open:"), "{text}");
        assert!(text.contains("0 capture device(s) found"), "{text}");
    }

    #[test]
    fn listing_shows_formats_controls_and_metadata_nodes() {
        let cam = DeviceInfo {
            path: "/dev/video0".into(),
            card: "HD Webcam C270".into(),
            driver: "uvcvideo".into(),
            bus: "usb-0000:00:14.0-2".into(),
            capture: true,
            formats: vec![
                OfferedFormat {
                    fourcc: FourCc(*b"YUYV"),
                    description: "YUYV 4:2:2".into(),
                    sizes: vec![SizeOffer::Discrete {
                        width: 320,
                        height: 240,
                        fps: vec![30.0, 15.0],
                    }],
                },
                OfferedFormat {
                    fourcc: FourCc(*b"H264"),
                    description: "H.264".into(),
                    sizes: vec![],
                },
            ],
            controls: vec![ControlInfo {
                id: controls::cid::BRIGHTNESS,
                name: "Brightness".into(),
                kind: ControlKind::Integer,
                min: 0,
                max: 255,
                step: 1,
                default: 128,
                current: Some(120),
                read_only: false,
            }],
        };
        let meta = DeviceInfo {
            path: "/dev/video1".into(),
            capture: false,
            formats: vec![],
            controls: vec![],
            ..cam.clone()
        };
        let text = format_listing(
            &[DeviceEntry::Found(cam), DeviceEntry::Found(meta)],
            Path::new("/dev"),
        );
        assert!(
            text.contains("/dev/video0: HD Webcam C270 (uvcvideo, usb-0000:00:14.0-2)"),
            "{text}"
        );
        assert!(text.contains("320x240 @ 30, 15 fps"), "{text}");
        assert!(
            text.contains("H264 (H.264)  [not supported by stereopilot]"),
            "{text}"
        );
        assert!(text.contains("brightness"), "{text}");
        assert!(
            text.contains("int 0..=255 step 1 default 128 = 120"),
            "{text}"
        );
        assert!(
            text.contains("/dev/video1: HD Webcam C270 (uvcvideo), not a capture node"),
            "{text}"
        );
        assert!(
            text.contains("1 capture device(s) found; stereopilot needs two cameras"),
            "{text}"
        );
    }

    #[test]
    fn config_is_validated_once() {
        assert!(
            V4l2Config::builder("/dev/video0", "/dev/video2")
                .build()
                .is_ok()
        );
        assert_eq!(
            V4l2Config::builder("/dev/video0", "/dev/video0")
                .build()
                .unwrap_err(),
            ConfigError::SameDevice("/dev/video0".into())
        );
        assert!(matches!(
            V4l2Config::builder("a", "b").size(0, 240).build(),
            Err(ConfigError::Size {
                width: 0,
                height: 240
            })
        ));
        assert!(matches!(
            V4l2Config::builder("a", "b").fps(f64::NAN).build(),
            Err(ConfigError::Fps(_))
        ));
        assert!(matches!(
            V4l2Config::builder("a", "b")
                .max_skew(Duration::ZERO)
                .build(),
            Err(ConfigError::MaxSkew(_))
        ));
        let c = V4l2Config::builder("a", "b")
            .control("left:gain=3".parse().unwrap())
            .build()
            .unwrap();
        assert_eq!(c.request(), &CaptureRequest::default());
        assert_eq!(c.max_skew(), Duration::from_millis(20));
        assert_eq!(c.controls().len(), 1);
    }

    #[test]
    fn opening_a_missing_camera_is_a_clear_reopenable_error() {
        let c = V4l2Config::builder("/nonexistent/video0", "/nonexistent/video1")
            .build()
            .unwrap();
        let err = V4l2Source::open(c).unwrap_err();
        let text = err.to_string();
        assert!(text.contains("left camera /nonexistent/video0"), "{text}");
        assert!(text.contains("plugged in"), "{text}");
        assert_eq!(err.recovery(), crate::Recovery::Reopen);
    }

    #[test]
    fn opening_a_regular_file_says_it_is_not_a_v4l2_device() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("video0"), dir.path().join("video1"));
        std::fs::write(&a, b"").unwrap();
        std::fs::write(&b, b"").unwrap();
        let err = V4l2Source::open(V4l2Config::builder(&a, &b).build().unwrap()).unwrap_err();
        assert!(err.to_string().contains("not a V4L2 device"), "{err}");
    }

    #[test]
    fn poll_reports_a_quiet_descriptor_as_not_ready() {
        // A pipe with nothing written: not readable within the tick, no error.
        let (reader, _writer) = std::os::unix::net::UnixStream::pair().unwrap();
        assert_eq!(wait_readable(&reader, 1), Ok(false));
    }
}
