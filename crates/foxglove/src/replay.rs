//! [`McapSource`]: the left and right images of an MCAP recording as a frame source.

use std::collections::HashMap;
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::time::Duration;

use camera::{
    FrameSource, GrayFrame, Pacer, Pacing, SourceError, SourceInfo, SourceStats, StereoPair,
};
use foxglove::Decode;
use foxglove::messages::RawImage;
use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader};

use crate::{LEFT_TOPIC, METADATA_NAME, RIGHT_TOPIC, TIME_BASE_KEY};

/// The largest record read (a 4096x4096 float image is 64 MiB): a corrupt length is
/// refused instead of allocated.
const RECORD_LIMIT: usize = 256 << 20;

/// Plays the `/left` and `/right` `foxglove.RawImage` (`mono8`) messages of an MCAP file
/// as pairs, in file order, reading as it goes (the file is never held whole). A left
/// image and the right one with the same timestamp make a pair; an image whose partner
/// is missing is skipped (counted as dropped).
pub struct McapSource {
    path: PathBuf,
    file: File,
    reader: LinearReader,
    topics: HashMap<u16, String>,
    base_ns: Option<u64>,
    left: Option<(u64, GrayFrame)>,
    pending: Option<StereoPair>,
    size: (usize, usize),
    sequence: u64,
    pacer: Pacer,
    stats: SourceStats,
    ended: bool,
}

impl McapSource {
    /// Opens `path` and reads up to its first pair (for the size).
    pub fn open(path: impl AsRef<Path>, pacing: Pacing) -> Result<Self, SourceError> {
        let path = path.as_ref().to_path_buf();
        let file = File::open(&path).map_err(|e| bad(&path, e))?;
        let mut s = Self {
            path,
            file,
            reader: LinearReader::new_with_options(
                mcap::sans_io::linear_reader::LinearReaderOptions::default()
                    .with_record_length_limit(RECORD_LIMIT),
            ),
            topics: HashMap::new(),
            base_ns: None,
            left: None,
            pending: None,
            size: (0, 0),
            sequence: 0,
            pacer: Pacer::new(pacing),
            stats: SourceStats::default(),
            ended: false,
        };
        s.pending = s.read_pair()?;
        match &s.pending {
            Some(p) => s.size = (p.width(), p.height()),
            None => {
                return Err(bad(
                    &s.path,
                    format!("has no {LEFT_TOPIC} and {RIGHT_TOPIC} mono8 image pairs"),
                ));
            }
        }
        Ok(s)
    }

    fn bad(&self, why: impl std::fmt::Display) -> SourceError {
        bad(&self.path, why)
    }

    fn frame(&self, img: &RawImage) -> Result<GrayFrame, SourceError> {
        if img.encoding != "mono8" {
            return Err(self.bad(format!(
                "image encoding {} (only mono8 is replayed)",
                img.encoding
            )));
        }
        let (w, h, step) = (img.width as usize, img.height as usize, img.step as usize);
        if step < w || img.data.len() < step * h.saturating_sub(1) + w {
            return Err(self.bad(format!(
                "a {w}x{h} image with step {step} holds {} bytes",
                img.data.len()
            )));
        }
        let mut data = Vec::with_capacity(w * h);
        for y in 0..h {
            data.extend_from_slice(&img.data[y * step..y * step + w]);
        }
        GrayFrame::new(w, h, data).map_err(|e| self.bad(e))
    }

    /// Reads records up to the next complete pair; `None` at the end of the file.
    fn read_pair(&mut self) -> Result<Option<StereoPair>, SourceError> {
        if self.ended {
            return Ok(None);
        }
        loop {
            let event = match self.reader.next_event() {
                None => {
                    self.ended = true;
                    return Ok(None);
                }
                Some(e) => e.map_err(|e| bad(&self.path, e))?,
            };
            let (opcode, data) = match event {
                LinearReadEvent::ReadRequest(need) => {
                    let n = self
                        .file
                        .read(self.reader.insert(need))
                        .map_err(|e| bad(&self.path, e))?;
                    self.reader.notify_read(n);
                    continue;
                }
                LinearReadEvent::Record { opcode, data } => (opcode, data),
            };
            let record = mcap::parse_record(opcode, data)
                .map_err(|e| bad(&self.path, format!("a corrupt record: {e}")))?;
            let (topic, time, data) = match record {
                Record::Channel(c) => {
                    self.topics.insert(c.id, c.topic);
                    continue;
                }
                Record::Metadata(m) if m.name == METADATA_NAME => {
                    self.base_ns = m.metadata.get(TIME_BASE_KEY).and_then(|v| v.parse().ok());
                    continue;
                }
                Record::Message { header, data } => match self.topics.get(&header.channel_id) {
                    Some(t) if t == LEFT_TOPIC || t == RIGHT_TOPIC => {
                        (t.clone(), header.log_time, data.into_owned())
                    }
                    _ => continue,
                },
                _ => continue,
            };
            let img = RawImage::decode(data.as_slice())
                .map_err(|e| self.bad(format!("a {topic} message that is no RawImage: {e}")))?;
            let frame = self.frame(&img)?;
            if topic == LEFT_TOPIC {
                if self.left.replace((time, frame)).is_some() {
                    self.stats.dropped_frames += 1;
                }
                continue;
            }
            match self.left.take() {
                Some((t, left)) if t == time => {
                    let base = *self.base_ns.get_or_insert(time);
                    let ts = Duration::from_nanos(time.saturating_sub(base));
                    let pair = StereoPair::new(left, frame, ts, Duration::ZERO, self.sequence)
                        .map_err(|e| self.bad(e))?;
                    self.sequence += 1;
                    return Ok(Some(pair));
                }
                other => {
                    self.stats.dropped_frames += 1 + other.is_some() as u64;
                }
            }
        }
    }
}

impl FrameSource for McapSource {
    fn next_pair(&mut self, timeout: Duration) -> Result<Option<StereoPair>, SourceError> {
        if self.pending.is_none() {
            self.pending = self.read_pair()?;
        }
        let Some(ts) = self.pending.as_ref().map(StereoPair::timestamp) else {
            return Ok(None);
        };
        if !self.pacer.wait(ts, timeout) {
            return Err(SourceError::Timeout { waited: timeout });
        }
        self.pacer.delivered(ts);
        let pair = self.pending.take();
        if let Some(p) = &pair {
            self.stats.pairs += 1;
            self.stats.last_skew = Some(p.skew());
            self.stats.max_skew = self.stats.max_skew.max(p.skew());
        }
        Ok(pair)
    }

    fn info(&self) -> SourceInfo {
        SourceInfo {
            description: format!("mcap {}", self.path.display()),
            width: self.size.0,
            height: self.size.1,
            nominal_fps: None,
            details: Vec::new(),
        }
    }

    fn stats(&self) -> SourceStats {
        self.stats
    }
}

fn bad(path: &Path, why: impl std::fmt::Display) -> SourceError {
    SourceError::Invalid {
        what: path.display().to_string(),
        reason: why.to_string(),
    }
}
