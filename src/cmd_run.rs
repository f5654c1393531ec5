//! `stereopilot run`: cameras (or a video, or a recording) in, motor bytes out.

use std::io::Write;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use camera::calib::StereoCalibration;
use camera::replay::Recorder;
use camera::video::{VideoInput, VideoOptions, VideoSource};
use camera::{FrameSource, Pacing};
use motor::{MotorSink, SerialConfig, SerialSink};

use crate::budget::BudgetArgs;
use crate::cmd_decide::DecisionArgs;
use crate::method::{MethodArgs, describe};
use crate::perception::Matching;
use avoid::floor::{FloorDetector, FloorParams};
use avoid::memory::{CameraGeometry, MemoryParams, MotionModel, ObstacleMemory};
use pilot::{
    Clock, EchoSink, End, Label, Memory, Motors, OpenSink, Options, RecordTap, Remembering,
    StatusLine, run_loop,
};

#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("input").required(true).args(["left", "replay"])))]
pub struct Args {
    /// Read the settings from this TOML file (see `stereopilot config example`); flags given
    /// here win over its keys.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// The merged settings in force (file, command line, defaults), for the recording: set by
    /// main from the parsed command line.
    #[arg(skip)]
    pub settings: serde_json::Value,
    /// Left camera: /dev/videoN, video:FILE (ffmpeg) or replay:DIR (same as --replay DIR).
    #[arg(long, value_name = "SRC")]
    pub left: Option<String>,
    /// Right camera: /dev/videoN or video:FILE; not needed with replay:DIR.
    #[arg(long, value_name = "SRC")]
    pub right: Option<String>,
    /// Replay a recording (from --record, or an MCAP file from --mcap) or a folder with
    /// left/ and right/ PNGs.
    #[arg(long, value_name = "DIR|FILE.mcap", conflicts_with_all = ["left", "right"])]
    pub replay: Option<PathBuf>,
    /// Where the bytes go: a serial port (/dev/ttyUSB0) or dry-run (print one line per byte).
    #[arg(long, value_name = "SINK")]
    pub motor: String,
    /// Serial baud rate.
    #[arg(long, default_value_t = 9600)]
    pub baud: u32,
    /// Stereo calibration: one OpenCV YAML (or intrinsics.yml + extrinsics.yml), or two ROS
    /// camera_info YAMLs (left, right). Frames are rectified before matching.
    #[arg(long, value_name = "FILE", num_args = 1..=2)]
    pub calib: Vec<PathBuf>,
    /// Record pairs, timestamps, decisions and bytes to this new folder.
    #[arg(long, value_name = "DIR")]
    pub record: Option<PathBuf>,
    /// Rewrite this PNG once a second: left, right, disparity, regions and decision.
    #[arg(long, value_name = "FILE.png")]
    pub preview: Option<PathBuf>,
    #[command(flatten)]
    pub remote: crate::phone::RemoteArgs,
    #[command(flatten)]
    pub foxglove: crate::fox::FoxgloveArgs,
    #[command(flatten)]
    pub ros2: crate::ros::Ros2Args,
    /// Replay and video speed: recorded, fastest or a frame rate.
    #[arg(long, default_value = "recorded")]
    pub pace: Pacing,
    /// Camera capture size WxH.
    #[arg(long, default_value = "320x240", value_name = "WxH")]
    pub size: String,
    /// Camera frame rate.
    #[arg(long, default_value_t = 30.0)]
    pub fps: f64,
    /// Camera pixel format: auto, yuyv or mjpeg.
    #[arg(long, default_value = "auto")]
    pub format: String,
    /// Largest time between the left and right frame of a pair, in milliseconds.
    #[arg(long, default_value_t = 20)]
    pub max_skew: u64,
    /// A camera control, e.g. left:brightness=120 or both:white_balance_automatic=0; repeat.
    #[arg(long, value_name = "[SIDE:]NAME=VALUE")]
    pub control: Vec<String>,
    /// Stop the motors when no pair came for this many milliseconds.
    #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u64).range(10..=5000))]
    pub stall_ms: u64,
    /// Height of the cameras above the floor, metres: turns on the obstacle memory (needs
    /// --calib for the camera model), which keeps what was seen when it can no longer be
    /// (a plain wall up close). Mount the cameras level.
    #[arg(long, value_name = "M", requires = "calib")]
    pub camera_height: Option<f32>,
    /// Wheel speed at motor speed 7, m/s, for the memory's dead reckoning.
    #[arg(long, value_name = "M/S", default_value_t = 0.25)]
    pub top_speed: f32,
    /// Distance between the wheels, metres, for the memory's dead reckoning.
    #[arg(long, value_name = "M", default_value_t = 0.15)]
    pub wheel_base: f32,
    /// No status line.
    #[arg(long)]
    pub quiet: bool,
    /// The status line, where the config file says `quiet = true`.
    #[arg(long, conflicts_with = "quiet")]
    pub no_quiet: bool,
    #[command(flatten)]
    pub decision: DecisionArgs,
    #[command(flatten)]
    pub method: MethodArgs,
    #[command(flatten)]
    pub device: crate::device::DeviceArgs,
    #[command(flatten)]
    pub budget: BudgetArgs,
}

impl Args {
    fn source(&self) -> Result<Box<dyn FrameSource + Send>> {
        if let Some(dir) = &self.replay {
            return crate::fox::open_replay(dir.as_ref(), self.pace);
        }
        let left = self
            .left
            .as_deref()
            .expect("clap requires --left or --replay");
        if let Some(dir) = left.strip_prefix("replay:") {
            if self.right.is_some() {
                bail!("--left replay:DIR replays both cameras; drop --right");
            }
            return crate::fox::open_replay(dir.as_ref(), self.pace);
        }
        let right = self
            .right
            .as_deref()
            .context("--left needs --right (or use --left replay:DIR)")?;
        match (left.strip_prefix("video:"), right.strip_prefix("video:")) {
            (Some(l), Some(r)) => {
                let input = VideoInput::Pair {
                    left: l.into(),
                    right: r.into(),
                };
                let options = VideoOptions {
                    pacing: self.pace,
                    ..Default::default()
                };
                Ok(Box::new(VideoSource::open(input, &options)?))
            }
            (None, None) => self.cameras(left, right),
            _ => bail!("--left and --right must both be cameras or both be video:FILE"),
        }
    }

    #[cfg(target_os = "linux")]
    fn cameras(&self, left: &str, right: &str) -> Result<Box<dyn FrameSource + Send>> {
        use camera::v4l2::{V4l2Config, V4l2Source};
        let (w, h) = parse_size(&self.size)?;
        let format = parse_format(&self.format)?;
        let mut b = V4l2Config::builder(left, right)
            .size(w, h)
            .fps(self.fps)
            .format(format)
            .max_skew(Duration::from_millis(self.max_skew));
        for c in &self.control {
            b = b.control(c.parse().with_context(|| format!("--control {c}"))?);
        }
        Ok(Box::new(V4l2Source::open(b.build()?)?))
    }

    #[cfg(not(target_os = "linux"))]
    fn cameras(&self, _left: &str, _right: &str) -> Result<Box<dyn FrameSource + Send>> {
        bail!("camera capture needs Video4Linux (Linux); use video:FILE or --replay")
    }
}

/// `--format`: auto, or one pixel format.
#[cfg(target_os = "linux")]
pub fn parse_format(s: &str) -> Result<camera::negotiate::FormatChoice> {
    use camera::negotiate::FormatChoice;
    Ok(match s {
        "auto" => FormatChoice::Auto,
        other => FormatChoice::Only(
            camera::convert::PixelFormat::parse(other)
                .with_context(|| format!("--format {other}: expected auto, yuyv or mjpeg"))?,
        ),
    })
}

pub fn parse_size(s: &str) -> Result<(u32, u32)> {
    let bad = || anyhow::anyhow!("--size {s}: expected WxH, e.g. 320x240");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    Ok((
        w.trim().parse().map_err(|_| bad())?,
        h.trim().parse().map_err(|_| bad())?,
    ))
}

/// The motor sink factory for `--motor`: dry-run echoes to stdout with the decision.
pub fn sink_factory(port: &str, serial: SerialConfig, label: Label) -> OpenSink {
    let port = port.to_string();
    Box::new(move || -> Result<Box<dyn MotorSink + Send>, motor::Error> {
        if port == motor::DRY_RUN_PORT {
            Ok(Box::new(EchoSink::new(std::io::stdout(), label.clone())))
        } else {
            Ok(Box::new(SerialSink::open(&port, &serial)?))
        }
    })
}

/// The settings a recording keeps, so a replay can be compared with the same flags.
pub fn settings_json(
    source: &str,
    method: &stereo::MatchParams,
    decision: &DecisionArgs,
    extra: serde_json::Value,
) -> String {
    let v = serde_json::json!({
        "stereopilot": env!("CARGO_PKG_VERSION"),
        "source": source,
        "method": describe(method),
        "max_disp": method.range.max(),
        "policy": decision.policy.to_string(),
        "close": decision.close,
        "order": decision.order.to_string(),
        "rows": [decision.rows.top, decision.rows.bottom],
        "when_blind": format!("{:?}", decision.when_blind).to_lowercase(),
        "extra": extra,
    });
    serde_json::to_string_pretty(&v).expect("JSON of plain values")
}

pub fn run(a: Args) -> Result<()> {
    // Everything that can be refused is refused before a port opens, a camera starts or a
    // file is written: a run that exits 2 leaves nothing behind.
    let params = a.method.params(64)?;
    a.device.check()?;
    a.device.check_params(&params)?;
    let decision_params = a.decision.params();
    let mut decider = decision_params.build()?;
    let calib = if a.calib.is_empty() {
        None
    } else {
        Some(StereoCalibration::load(&a.calib)?)
    };
    if let Some(p) = &a.preview {
        crate::output::check_output(p)?;
    }
    if let Some(dir) = &a.record {
        Recorder::check(dir)?;
    }
    a.foxglove.check()?;
    let serial = SerialConfig::with_baud(a.baud);
    serial.validate()?;
    let mut source = a.source()?;
    let info = source.info();
    let mut perception = Matching::new(
        params,
        a.method.threads_or_all_cores() as usize,
        calib,
        a.budget.budget(),
    )
    .on(a.device.device);
    perception
        .prepare(info.width, info.height)
        .with_context(|| format!("frames of {}x{}", info.width, info.height))?;
    let mut memory = match a.camera_height {
        Some(height_m) => {
            let r = perception
                .rectification()
                .context("--camera-height needs --calib")?;
            let geometry = CameraGeometry {
                focal_px: r.focal_length() as f32,
                cx: r.p1[0][2] as f32,
                cy: r.p1[1][2] as f32,
                baseline_m: r.baseline() as f32,
                height_m,
            };
            let params = MemoryParams {
                motion: MotionModel {
                    metres_per_second_per_step: a.top_speed / 7.0,
                    wheel_base_m: a.wheel_base,
                },
                ..Default::default()
            };
            let memory = ObstacleMemory::new(geometry, params)
                .map_err(|e| anyhow::anyhow!("obstacle memory: {e}"))?;
            let floor =
                FloorDetector::new(geometry, FloorParams::default(), info.width, info.height)?;
            Some(Remembering::new(
                memory,
                Some(floor),
                decision_params.regions,
            ))
        }
        None => None,
    };
    let ros_robot = crate::ros::Robot {
        top_speed_mps: a.top_speed.into(),
        wheel_base_m: a.wheel_base.into(),
        camera: perception
            .rectification()
            .map(|r| (r.focal_length(), r.p1[0][2], r.p1[1][2], r.baseline())),
    };
    a.ros2.check(&ros_robot)?;
    let mut perception = crate::perception::with_test_faults(Box::new(perception));
    let label = Label::new(a.decision.order);
    let mut motors = Motors::open(
        sink_factory(&a.motor, serial, label.clone()),
        label,
        Clock::Wall,
    )?;
    let stopper = motors.stopper();
    crate::safety::arm(&stopper);
    let mut opts = Options::new(a.decision.order);
    let caught = crate::safety::on_signals(stopper, opts.interrupted.clone())?;
    let note = |line: &str| eprintln!("{line}");
    let _remote = match a.remote.start(&note)? {
        Some(s) => {
            opts.command = Some(s.command);
            opts.taps.push(s.tap);
            Some(s.server)
        }
        None => None,
    };
    // The last thing that can fail before the loop, after everything that can be refused.
    if let Some(dir) = &a.record {
        opts.taps
            .push(Box::new(RecordTap::new(Recorder::create_with_columns(
                dir,
                &settings_json(&info.description, &params, &a.decision, a.settings.clone()),
                &pilot::RECORD_COLUMNS,
            )?)));
    }
    if let Some(path) = &a.preview {
        opts.taps.push(Box::new(crate::preview::tap(path.clone())?));
    }
    let fox_meter = match a.foxglove.start(
        settings_json(&info.description, &params, &a.decision, a.settings.clone()),
        &note,
    )? {
        Some(s) => {
            let meter = s.meter();
            opts.taps.push(s.tap());
            Some(meter)
        }
        None => None,
    };
    let ros_meter = if a.ros2.ros2 {
        // The phone's command input when it is on too: one input, whoever sends.
        let command = opts.command.get_or_insert_with(Default::default).clone();
        a.ros2.start(&ros_robot, &command, &note)?.map(|s| {
            let meter = s.meter();
            opts.taps.push(s.tap());
            meter
        })
    } else {
        None
    };
    opts.stall = Duration::from_millis(a.stall_ms);
    if !a.quiet {
        opts.taps.push(Box::new(StatusLine::new(
            Duration::from_secs(1),
            |line: &str| eprintln!("{line}"),
        )));
    }

    let mut log = |line: &str| {
        let _ = writeln!(std::io::stderr(), "{line}");
    };
    log(&format!("source: {}", info.description));
    for d in &info.details {
        log(&format!("  {d}"));
    }
    log(&format!("method: {}", describe(&params)));
    let result = run_loop(
        &mut *source,
        &mut *perception,
        &mut decider,
        memory.as_mut().map(|m| m as &mut dyn Memory),
        &mut motors,
        &mut opts,
        &mut log,
    );
    let shutdown = motors.shutdown();
    let (end, summary) = result?;
    if let Some(dir) = &a.record {
        log(&format!("recorded to {}", dir.display()));
    }
    if let Some(m) = &fox_meter {
        log(&m.line());
    }
    if let Some(p) = &a.foxglove.mcap {
        log(&format!("recorded to {}", p.display()));
    }
    if let Some(m) = &ros_meter {
        log(&m.line());
    }
    shutdown?;
    let how = match (end, caught.name()) {
        (End::Interrupted, Some(sig)) => format!("interrupted by {sig}"),
        (End::Interrupted, None) => "interrupted".into(),
        (End::Finished, _) => "finished".into(),
    };
    log(&format!("{how}: {}", summary.line()));
    Ok(())
}
