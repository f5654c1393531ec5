//! Video files through an `ffmpeg` pipe.
//!
//! Decoding video in-process would mean a codec library and its system packages; ffmpeg
//! already reads everything, so this module runs
//! `ffmpeg -i FILE -f rawvideo -pix_fmt gray -` and reads fixed-size grey frames from its
//! standard output. Frame size and rate come from `ffprobe` (shipped with ffmpeg). When
//! either program is missing, opening fails with [`SourceError::MissingProgram`] saying
//! how to install it.
//!
//! Two layouts:
//!
//! * [`VideoInput::Pair`]: one file per camera, paired frame by frame (frame *n* of
//!   the left file with frame *n* of the right). The stream ends with the shorter file.
//!   Both files must have the same frame size.
//! * [`VideoInput::SideBySide`]: one file whose frames hold the left view in the left
//!   half and the right view in the right half (what many dual-lens USB stereo cameras
//!   record). The width must be even.
//!
//! Pairs are stamped `n / fps` with the file's frame rate and a skew of zero.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::frame::{GrayFrame, StereoPair};
use crate::source::{FrameSource, Pacer, Pacing, SourceError, SourceInfo, SourceStats};

/// Which files make up the stereo video.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum VideoInput {
    /// One file per camera, paired frame by frame.
    Pair {
        /// The left camera's file.
        left: PathBuf,
        /// The right camera's file.
        right: PathBuf,
    },
    /// One file with both views side by side.
    SideBySide(PathBuf),
}

/// Options for [`VideoSource`].
#[derive(Debug, Clone, PartialEq)]
pub struct VideoOptions {
    /// How fast to hand out pairs. Default [`Pacing::Recorded`] (the file's frame rate).
    pub pacing: Pacing,
    /// The ffmpeg program. Default `ffmpeg`, looked up on `PATH`.
    pub ffmpeg: PathBuf,
    /// The ffprobe program. Default `ffprobe`, looked up on `PATH`.
    pub ffprobe: PathBuf,
}

impl Default for VideoOptions {
    fn default() -> Self {
        Self {
            pacing: Pacing::Recorded,
            ffmpeg: "ffmpeg".into(),
            ffprobe: "ffprobe".into(),
        }
    }
}

/// What ffprobe says about a file's first video stream.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Probe {
    /// Frame width.
    pub width: usize,
    /// Frame height.
    pub height: usize,
    /// Frame rate; 30 when the file does not say.
    pub fps: f64,
}

/// Parses `ffprobe -of default=noprint_wrappers=1 -show_entries
/// stream=width,height,avg_frame_rate,r_frame_rate` output.
pub fn parse_probe(text: &str) -> Result<Probe, String> {
    let mut width = None;
    let mut height = None;
    let mut avg = None;
    let mut r = None;
    for line in text.lines() {
        let Some((k, v)) = line.trim().split_once('=') else {
            continue;
        };
        match k {
            "width" => width = v.parse::<usize>().ok(),
            "height" => height = v.parse::<usize>().ok(),
            "avg_frame_rate" => avg = parse_rate(v),
            "r_frame_rate" => r = parse_rate(v),
            _ => {}
        }
    }
    match (width, height) {
        (Some(w), Some(h)) if w > 0 && h > 0 && w <= 16384 && h <= 16384 => Ok(Probe {
            width: w,
            height: h,
            fps: avg.or(r).unwrap_or(30.0),
        }),
        _ => Err("no video stream with a frame size".into()),
    }
}

fn parse_rate(v: &str) -> Option<f64> {
    let (n, d) = v.split_once('/').unwrap_or((v, "1"));
    let (n, d) = (n.trim().parse::<f64>().ok()?, d.trim().parse::<f64>().ok()?);
    let fps = n / d;
    (fps.is_finite() && fps > 0.0 && fps < 10_000.0).then_some(fps)
}

/// Finds a program the way a shell would: a path with a slash as is, otherwise on `PATH`.
pub fn find_program(name: &Path) -> Option<PathBuf> {
    if name.components().count() > 1 {
        return name.is_file().then(|| name.to_path_buf());
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|dir| dir.join(name))
        .find(|p| p.is_file())
}

fn missing(program: &Path) -> SourceError {
    SourceError::MissingProgram {
        program: program.display().to_string(),
        hint: "video: sources need ffmpeg and ffprobe; install them (Debian/Ubuntu: sudo apt-get install ffmpeg)".into(),
    }
}

/// Runs ffprobe on `file`.
fn probe(ffprobe: &Path, file: &Path) -> Result<Probe, SourceError> {
    if !file.is_file() {
        return Err(SourceError::io(
            file,
            std::io::Error::new(std::io::ErrorKind::NotFound, "no such video file"),
        ));
    }
    let out = Command::new(ffprobe)
        .args(["-v", "error", "-select_streams", "v:0", "-show_entries"])
        .arg("stream=width,height,avg_frame_rate,r_frame_rate")
        .args(["-of", "default=noprint_wrappers=1"])
        .arg(file)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| SourceError::io(ffprobe, e))?;
    if !out.status.success() {
        return Err(SourceError::invalid(
            file.display(),
            format!(
                "ffprobe failed: {}",
                String::from_utf8_lossy(&out.stderr).trim()
            ),
        ));
    }
    parse_probe(&String::from_utf8_lossy(&out.stdout))
        .map_err(|e| SourceError::invalid(file.display(), e))
}

enum Chunk {
    Frame(Vec<u8>),
    End,
    Failed(String),
}

/// One ffmpeg process and the thread reading its frames.
struct Decoder {
    file: PathBuf,
    child: Child,
    frames: mpsc::Receiver<Chunk>,
    done: bool,
}

impl Drop for Decoder {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Decoder {
    fn spawn(ffmpeg: &Path, file: &Path, frame_bytes: usize) -> Result<Self, SourceError> {
        let mut child = Command::new(ffmpeg)
            .args(["-nostdin", "-v", "error", "-i"])
            .arg(file)
            .args(["-map", "0:v:0", "-f", "rawvideo", "-pix_fmt", "gray", "-"])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| SourceError::io(ffmpeg, e))?;
        let mut stdout = child.stdout.take().expect("stdout was piped");
        let mut stderr = child.stderr.take().expect("stderr was piped");
        // Keep the tail of ffmpeg's complaints for the error message; reading stderr also
        // keeps ffmpeg from blocking on a full pipe.
        let tail = Arc::new(Mutex::new(Vec::<u8>::new()));
        let tail_w = tail.clone();
        std::thread::spawn(move || {
            let mut buf = [0u8; 1024];
            while let Ok(n) = stderr.read(&mut buf) {
                if n == 0 {
                    break;
                }
                if let Ok(mut t) = tail_w.lock() {
                    t.extend_from_slice(&buf[..n]);
                    let excess = t.len().saturating_sub(2048);
                    t.drain(..excess);
                }
            }
        });
        let (tx, rx) = mpsc::sync_channel(2);
        std::thread::spawn(move || {
            loop {
                let mut frame = vec![0u8; frame_bytes];
                let mut filled = 0;
                while filled < frame_bytes {
                    match stdout.read(&mut frame[filled..]) {
                        Ok(0) => break,
                        Ok(n) => filled += n,
                        Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                        Err(e) => {
                            let _ = tx.send(Chunk::Failed(e.to_string()));
                            return;
                        }
                    }
                }
                let chunk = if filled == frame_bytes {
                    Chunk::Frame(frame)
                } else {
                    // Give ffmpeg's stderr reader a moment to collect the reason.
                    std::thread::sleep(Duration::from_millis(50));
                    let why = tail
                        .lock()
                        .map(|t| String::from_utf8_lossy(&t).trim().to_string())
                        .unwrap_or_default();
                    match (filled, why.is_empty()) {
                        (0, true) => Chunk::End,
                        (0, false) => Chunk::Failed(format!("ffmpeg: {why}")),
                        _ => Chunk::Failed(format!(
                            "stream ended inside a frame ({filled} of {frame_bytes} bytes){}",
                            if why.is_empty() {
                                String::new()
                            } else {
                                format!("; ffmpeg: {why}")
                            }
                        )),
                    }
                };
                let last = !matches!(chunk, Chunk::Frame(_));
                if tx.send(chunk).is_err() || last {
                    return;
                }
            }
        });
        Ok(Self {
            file: file.to_path_buf(),
            child,
            frames: rx,
            done: false,
        })
    }

    /// The next frame, `Ok(None)` at the end, `Err(None)` on timeout.
    fn next(&mut self, deadline: Instant) -> Result<Option<Vec<u8>>, Option<SourceError>> {
        if self.done {
            return Ok(None);
        }
        let wait = deadline.saturating_duration_since(Instant::now());
        match self.frames.recv_timeout(wait) {
            Ok(Chunk::Frame(f)) => Ok(Some(f)),
            Ok(Chunk::End) | Err(mpsc::RecvTimeoutError::Disconnected) => {
                self.done = true;
                Ok(None)
            }
            Ok(Chunk::Failed(why)) => {
                self.done = true;
                Err(Some(SourceError::invalid(self.file.display(), why)))
            }
            Err(mpsc::RecvTimeoutError::Timeout) => Err(None),
        }
    }
}

/// Stereo video from files; see the module docs.
pub struct VideoSource {
    input: VideoInput,
    decoders: Vec<Decoder>,
    pending: Vec<Option<Vec<u8>>>,
    width: usize,
    height: usize,
    fps: f64,
    pacing: Pacing,
    pacer: Pacer,
    index: u64,
    ready: Option<StereoPair>,
    stats: SourceStats,
}

impl std::fmt::Debug for VideoSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VideoSource")
            .field("input", &self.input)
            .field("width", &self.width)
            .field("height", &self.height)
            .field("fps", &self.fps)
            .finish_non_exhaustive()
    }
}

impl VideoSource {
    /// Probes the file(s) and starts ffmpeg.
    pub fn open(input: VideoInput, options: &VideoOptions) -> Result<Self, SourceError> {
        let ffmpeg = find_program(&options.ffmpeg).ok_or_else(|| missing(&options.ffmpeg))?;
        let ffprobe = find_program(&options.ffprobe).ok_or_else(|| missing(&options.ffprobe))?;
        let (files, width, height, fps): (Vec<PathBuf>, usize, usize, f64) = match &input {
            VideoInput::Pair { left, right } => {
                let (l, r) = (probe(&ffprobe, left)?, probe(&ffprobe, right)?);
                if (l.width, l.height) != (r.width, r.height) {
                    return Err(SourceError::invalid(
                        right.display(),
                        format!(
                            "is {}x{} but {} is {}x{}; both videos must have one size",
                            r.width,
                            r.height,
                            left.display(),
                            l.width,
                            l.height
                        ),
                    ));
                }
                (vec![left.clone(), right.clone()], l.width, l.height, l.fps)
            }
            VideoInput::SideBySide(file) => {
                let p = probe(&ffprobe, file)?;
                if p.width % 2 != 0 || p.width < 2 {
                    return Err(SourceError::invalid(
                        file.display(),
                        format!(
                            "side-by-side video must have an even width, this one is {}",
                            p.width
                        ),
                    ));
                }
                (vec![file.clone()], p.width / 2, p.height, p.fps)
            }
        };
        let frame_bytes = match &input {
            VideoInput::Pair { .. } => width * height,
            VideoInput::SideBySide(_) => width * 2 * height,
        };
        let decoders = files
            .iter()
            .map(|f| Decoder::spawn(&ffmpeg, f, frame_bytes))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            pending: vec![None; decoders.len()],
            decoders,
            input,
            width,
            height,
            fps,
            pacing: options.pacing,
            pacer: Pacer::new(options.pacing),
            index: 0,
            ready: None,
            stats: SourceStats::default(),
        })
    }

    fn assemble(&mut self) -> Result<StereoPair, SourceError> {
        let (w, h) = (self.width, self.height);
        let frames: Vec<Vec<u8>> = self
            .pending
            .iter_mut()
            .map(|p| p.take().unwrap_or_default())
            .collect();
        let (left, right) = if frames.len() == 2 {
            let mut it = frames.into_iter();
            let l = it.next().unwrap_or_default();
            let r = it.next().unwrap_or_default();
            (GrayFrame::new(w, h, l), GrayFrame::new(w, h, r))
        } else {
            let sbs = &frames[0];
            let mut l = Vec::with_capacity(w * h);
            let mut r = Vec::with_capacity(w * h);
            for row in sbs.chunks_exact(2 * w) {
                l.extend_from_slice(&row[..w]);
                r.extend_from_slice(&row[w..]);
            }
            (GrayFrame::new(w, h, l), GrayFrame::new(w, h, r))
        };
        let err = |e| SourceError::invalid("video frame", e);
        let ts = Duration::from_secs_f64(self.index as f64 / self.fps);
        let pair = StereoPair::new(
            left.map_err(err)?,
            right.map_err(err)?,
            ts,
            Duration::ZERO,
            self.index,
        )
        .map_err(err)?;
        self.index += 1;
        Ok(pair)
    }
}

impl FrameSource for VideoSource {
    fn next_pair(&mut self, timeout: Duration) -> Result<Option<StereoPair>, SourceError> {
        let deadline = Instant::now() + timeout;
        if self.ready.is_none() {
            for i in 0..self.decoders.len() {
                if self.pending[i].is_some() {
                    continue;
                }
                match self.decoders[i].next(deadline) {
                    Ok(Some(f)) => self.pending[i] = Some(f),
                    Ok(None) => return Ok(None),
                    Err(Some(e)) => return Err(e),
                    Err(None) => return Err(SourceError::Timeout { waited: timeout }),
                }
            }
            self.ready = Some(self.assemble()?);
        }
        let ts = self
            .ready
            .as_ref()
            .map(StereoPair::timestamp)
            .unwrap_or_default();
        let remaining = deadline.saturating_duration_since(Instant::now());
        if !self.pacer.wait(ts, remaining) {
            return Err(SourceError::Timeout { waited: timeout });
        }
        self.pacer.delivered(ts);
        let pair = self.ready.take();
        if let Some(p) = &pair {
            self.stats.count_pair(p);
        }
        Ok(pair)
    }

    fn info(&self) -> SourceInfo {
        let what = match &self.input {
            VideoInput::Pair { left, right } => format!("{} + {}", left.display(), right.display()),
            VideoInput::SideBySide(f) => format!("{} (side by side)", f.display()),
        };
        SourceInfo {
            description: format!(
                "video {what}, {}x{} @ {} fps, {:?}",
                self.width,
                self.height,
                crate::negotiate::fmt_fps(self.fps),
                self.pacing
            ),
            width: self.width,
            height: self.height,
            nominal_fps: Some(match self.pacing {
                Pacing::Fps(f) => f,
                _ => self.fps,
            }),
            details: Vec::new(),
        }
    }

    fn stats(&self) -> SourceStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn probe_output_parses() {
        let p = parse_probe("width=64\nheight=48\nr_frame_rate=10/1\navg_frame_rate=30000/1001\n")
            .unwrap();
        assert_eq!((p.width, p.height), (64, 48));
        assert!((p.fps - 29.97).abs() < 0.01);
        let p =
            parse_probe("width=64\nheight=48\navg_frame_rate=0/0\nr_frame_rate=25/1\n").unwrap();
        assert_eq!(p.fps, 25.0);
        assert_eq!(parse_probe("width=64\nheight=48\n").unwrap().fps, 30.0);
        assert!(parse_probe("").is_err());
        assert!(parse_probe("width=0\nheight=48\n").is_err());
        assert!(parse_probe("width=abc\nheight=48\n").is_err());
    }

    #[test]
    fn a_missing_ffmpeg_is_a_clear_error() {
        let opts = VideoOptions {
            ffmpeg: "/nonexistent/bin/ffmpeg".into(),
            ..VideoOptions::default()
        };
        let err = VideoSource::open(VideoInput::SideBySide("x.mp4".into()), &opts).unwrap_err();
        assert!(matches!(err, SourceError::MissingProgram { .. }), "{err}");
        let text = err.to_string();
        assert!(
            text.contains("/nonexistent/bin/ffmpeg not found on PATH"),
            "{text}"
        );
        assert!(text.contains("apt-get install ffmpeg"), "{text}");
        assert_eq!(err.recovery(), crate::Recovery::Fatal);
    }

    #[test]
    fn find_program_searches_path_only_for_bare_names() {
        assert!(find_program(Path::new("sh")).is_some());
        assert!(find_program(Path::new("/nonexistent/sh")).is_none());
        assert!(find_program(Path::new("definitely-not-a-program-xyz")).is_none());
    }
}
