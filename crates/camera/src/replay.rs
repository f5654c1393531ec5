//! Recordings and image folders: writing them ([`Recorder`]) and playing them back
//! ([`RecordingSource`], [`FolderSource`], [`MemorySource`]).
//!
//! # The recording folder
//!
//! ```text
//! DIR/
//!   settings.json          the run's settings, as the caller wrote them (JSON by convention)
//!   frames.csv             one row per pair, see below
//!   pairs/000000-left.png  8-bit grey PNGs, named by sequence number
//!   pairs/000000-right.png
//! ```
//!
//! `frames.csv` starts with a header. Its first seven columns are fixed:
//!
//! | column | meaning |
//! |---|---|
//! | `sequence` | the pair's sequence number (gaps show pairs the source dropped) |
//! | `timestamp_us` | [`StereoPair::timestamp`] in microseconds |
//! | `skew_us` | [`StereoPair::skew`] in microseconds |
//! | `left`, `right` | the PNG files, relative to `DIR` |
//! | `decision` | what the run loop decided for this pair (free text, may be empty) |
//! | `byte` | the motor byte sent, as `0x..` (may be empty) |
//!
//! Further columns, named at [`Recorder::create_with_columns`], follow; readers keep them
//! as `(name, value)` text. Replays read the fixed columns and hand the rest to whoever
//! compares runs, through [`Recording::rows`].
//!
//! # Image folders
//!
//! A folder with `left/` and `right/` holding PNGs of the same names (`left/0001.png`
//! with `right/0001.png`), taken in name order. Every image is checked up front: names
//! without a partner and sizes that differ are errors before the first pair. Such folders
//! carry no times; pairs are stamped one frame period apart (30 fps unless told).
//!
//! # Pacing
//!
//! See [`Pacing`]: replays never drop pairs, so two replays of one recording hand out
//! the same pairs in the same order.

use std::collections::BTreeMap;
use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::csv;
use crate::frame::{GrayFrame, StereoPair};
use crate::source::{FrameSource, Pacer, Pacing, SourceError, SourceInfo, SourceStats};

/// The file holding one row per pair.
pub const FRAMES_CSV: &str = "frames.csv";
/// The file holding the run's settings.
pub const SETTINGS_FILE: &str = "settings.json";
/// The folder holding the PNGs.
pub const PAIRS_DIR: &str = "pairs";
/// The fixed leading columns of `frames.csv`.
pub const FIXED_COLUMNS: [&str; 7] = [
    "sequence",
    "timestamp_us",
    "skew_us",
    "left",
    "right",
    "decision",
    "byte",
];
/// Frame rate assumed for image folders, which carry no times.
pub const FOLDER_FPS: f64 = 30.0;

/// Errors from writing a recording.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecordError {
    /// The folder exists and is not empty; recordings are never overwritten.
    #[error("{} already exists and is not empty; choose a new folder", .0.display())]
    NotEmpty(PathBuf),
    /// A file could not be written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        #[source]
        source: std::io::Error,
    },
    /// An extra column name collides with a fixed one or repeats, or is empty.
    #[error("bad extra column name `{0}`")]
    BadColumn(String),
    /// A row has the wrong number of extra values.
    #[error("recording has {expected} extra column(s) but {actual} value(s) were given")]
    WrongValueCount {
        /// Extra columns declared.
        expected: usize,
        /// Values given.
        actual: usize,
    },
    /// Sequence numbers must increase.
    #[error("pair {sequence} recorded after pair {previous}; sequence numbers must increase")]
    OutOfOrder {
        /// The offending number.
        sequence: u64,
        /// The previous one.
        previous: u64,
    },
    /// A pair could not be encoded.
    #[error("encoding pair {sequence}: {reason}")]
    Encode {
        /// The pair.
        sequence: u64,
        /// Why.
        reason: String,
    },
}

fn rec_io(path: &Path) -> impl FnOnce(std::io::Error) -> RecordError + '_ {
    move |source| RecordError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// The run loop's annotations of one recorded pair.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Annotation<'a> {
    /// The decision, free text (`forward`, `left`, `stop: no pair`...).
    pub decision: Option<&'a str>,
    /// The motor byte sent.
    pub byte: Option<u8>,
    /// One value per extra column, in order.
    pub extra: &'a [&'a str],
}

/// Writes the recording format described in the module docs.
///
/// Each [`record`](Recorder::record) writes both PNGs and appends (and flushes) one CSV
/// row, so a run cut off by a power switch leaves a readable recording up to its last
/// pair.
#[derive(Debug)]
pub struct Recorder {
    dir: PathBuf,
    csv: fs::File,
    extra_columns: Vec<String>,
    last_sequence: Option<u64>,
    rows: u64,
    line: String,
}

impl Recorder {
    /// Creates `dir` (or uses it if empty) with the fixed columns only, writing
    /// `settings` to `settings.json`.
    pub fn create(dir: impl AsRef<Path>, settings: &str) -> Result<Self, RecordError> {
        Self::create_with_columns(dir, settings, &[])
    }

    /// Whether [`create`](Recorder::create) could record into `dir`, without creating
    /// anything: a new folder whose parent exists, or an empty folder.
    pub fn check(dir: impl AsRef<Path>) -> Result<(), RecordError> {
        let dir = dir.as_ref();
        let refuse = |why: &str| RecordError::Io {
            path: dir.to_path_buf(),
            source: std::io::Error::other(why.to_string()),
        };
        match fs::metadata(dir) {
            Ok(m) if !m.is_dir() => Err(refuse("exists and is not a folder")),
            Ok(_) => match fs::read_dir(dir).map(|mut rd| rd.next().is_some()) {
                Ok(true) => Err(RecordError::NotEmpty(dir.to_path_buf())),
                Ok(false) => Ok(()),
                Err(e) => Err(RecordError::Io {
                    path: dir.to_path_buf(),
                    source: e,
                }),
            },
            Err(_) => {
                let parent = match dir.parent() {
                    Some(p) if !p.as_os_str().is_empty() => p,
                    _ => Path::new("."),
                };
                if parent.is_dir() {
                    Ok(())
                } else {
                    Err(refuse(&format!(
                        "folder {} does not exist",
                        parent.display()
                    )))
                }
            }
        }
    }

    /// As [`create`](Recorder::create), with extra columns after the fixed ones.
    pub fn create_with_columns(
        dir: impl AsRef<Path>,
        settings: &str,
        extra_columns: &[&str],
    ) -> Result<Self, RecordError> {
        let dir = dir.as_ref().to_path_buf();
        let mut seen: Vec<&str> = FIXED_COLUMNS.to_vec();
        for c in extra_columns {
            if c.trim().is_empty() || seen.contains(c) {
                return Err(RecordError::BadColumn(c.to_string()));
            }
            seen.push(c);
        }
        Self::check(&dir)?;
        let pairs = dir.join(PAIRS_DIR);
        fs::create_dir_all(&pairs).map_err(rec_io(&pairs))?;
        let settings_path = dir.join(SETTINGS_FILE);
        fs::write(&settings_path, settings).map_err(rec_io(&settings_path))?;
        let csv_path = dir.join(FRAMES_CSV);
        let mut csv_file = fs::File::create(&csv_path).map_err(rec_io(&csv_path))?;
        let mut header = String::new();
        let columns: Vec<&str> = FIXED_COLUMNS
            .iter()
            .copied()
            .chain(extra_columns.iter().copied())
            .collect();
        csv::write_record(&mut header, &columns);
        csv_file
            .write_all(header.as_bytes())
            .map_err(rec_io(&csv_path))?;
        Ok(Self {
            dir,
            csv: csv_file,
            extra_columns: extra_columns.iter().map(|s| s.to_string()).collect(),
            last_sequence: None,
            rows: 0,
            line: String::new(),
        })
    }

    /// The recording folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Rows written so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Writes one pair and its row. Everything is checked before anything is written.
    pub fn record(&mut self, pair: &StereoPair, note: &Annotation<'_>) -> Result<(), RecordError> {
        if note.extra.len() != self.extra_columns.len() {
            return Err(RecordError::WrongValueCount {
                expected: self.extra_columns.len(),
                actual: note.extra.len(),
            });
        }
        let seq = pair.sequence();
        if let Some(prev) = self.last_sequence
            && seq <= prev
        {
            return Err(RecordError::OutOfOrder {
                sequence: seq,
                previous: prev,
            });
        }
        let left_name = format!("{PAIRS_DIR}/{seq:06}-left.png");
        let right_name = format!("{PAIRS_DIR}/{seq:06}-right.png");
        for (name, frame) in [(&left_name, pair.left()), (&right_name, pair.right())] {
            write_png(&self.dir.join(name), frame).map_err(|reason| match reason {
                PngWriteError::Io(path, source) => RecordError::Io { path, source },
                PngWriteError::Encode(reason) => RecordError::Encode {
                    sequence: seq,
                    reason,
                },
            })?;
        }
        let byte = note.byte.map(|b| format!("{b:#04x}")).unwrap_or_default();
        let mut fields: Vec<String> = vec![
            seq.to_string(),
            pair.timestamp().as_micros().to_string(),
            pair.skew().as_micros().to_string(),
            left_name,
            right_name,
            note.decision.unwrap_or("").to_string(),
            byte,
        ];
        fields.extend(note.extra.iter().map(|s| s.to_string()));
        self.line.clear();
        csv::write_record(&mut self.line, &fields);
        let csv_path = self.dir.join(FRAMES_CSV);
        self.csv
            .write_all(self.line.as_bytes())
            .map_err(rec_io(&csv_path))?;
        self.csv.flush().map_err(rec_io(&csv_path))?;
        self.last_sequence = Some(seq);
        self.rows += 1;
        Ok(())
    }

    /// Syncs the CSV to disk.
    pub fn finish(self) -> Result<PathBuf, RecordError> {
        let csv_path = self.dir.join(FRAMES_CSV);
        self.csv.sync_all().map_err(rec_io(&csv_path))?;
        Ok(self.dir)
    }
}

enum PngWriteError {
    Io(PathBuf, std::io::Error),
    Encode(String),
}

fn write_png(path: &Path, frame: &GrayFrame) -> Result<(), PngWriteError> {
    use image::ImageEncoder;
    let file = fs::File::create(path).map_err(|e| PngWriteError::Io(path.to_path_buf(), e))?;
    let mut w = std::io::BufWriter::new(file);
    // Fast compression: recording at 30 fps on a small board must not slow the loop
    // much; the files are still about half the raw size.
    let enc = image::codecs::png::PngEncoder::new_with_quality(
        &mut w,
        image::codecs::png::CompressionType::Fast,
        image::codecs::png::FilterType::Sub,
    );
    let (width, height) = (
        u32::try_from(frame.width()).map_err(|e| PngWriteError::Encode(e.to_string()))?,
        u32::try_from(frame.height()).map_err(|e| PngWriteError::Encode(e.to_string()))?,
    );
    enc.write_image(frame.data(), width, height, image::ExtendedColorType::L8)
        .map_err(|e| PngWriteError::Encode(e.to_string()))?;
    w.flush()
        .map_err(|e| PngWriteError::Io(path.to_path_buf(), e))
}

/// Reads a PNG as 8-bit grey (colour images are converted to luma).
pub fn read_gray_png(path: &Path) -> Result<GrayFrame, SourceError> {
    let img = image::ImageReader::open(path)
        .map_err(|e| SourceError::io(path, e))?
        .with_guessed_format()
        .map_err(|e| SourceError::io(path, e))?
        .decode()
        .map_err(|e| SourceError::invalid(path.display(), e))?
        .into_luma8();
    let (w, h) = img.dimensions();
    GrayFrame::new(w as usize, h as usize, img.into_raw())
        .map_err(|e| SourceError::invalid(path.display(), e))
}

fn png_size(path: &Path) -> Result<(usize, usize), SourceError> {
    let (w, h) = image::ImageReader::open(path)
        .map_err(|e| SourceError::io(path, e))?
        .with_guessed_format()
        .map_err(|e| SourceError::io(path, e))?
        .into_dimensions()
        .map_err(|e| SourceError::invalid(path.display(), e))?;
    Ok((w as usize, h as usize))
}

/// One row of `frames.csv`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordedRow {
    /// Sequence number.
    pub sequence: u64,
    /// Pair time.
    pub timestamp: Duration,
    /// Pair skew.
    pub skew: Duration,
    /// Left PNG, absolute.
    pub left: PathBuf,
    /// Right PNG, absolute.
    pub right: PathBuf,
    /// The decision column, if not empty.
    pub decision: Option<String>,
    /// The byte column, if not empty.
    pub byte: Option<u8>,
    /// Extra columns as `(name, value)`.
    pub extra: Vec<(String, String)>,
}

/// A recording folder, read and checked.
#[derive(Debug, Clone)]
pub struct Recording {
    dir: PathBuf,
    settings: Option<String>,
    rows: Vec<RecordedRow>,
    width: usize,
    height: usize,
}

impl Recording {
    /// Reads `frames.csv` and checks every row and every PNG's size.
    pub fn open(dir: impl AsRef<Path>) -> Result<Self, SourceError> {
        let dir = dir.as_ref().to_path_buf();
        let csv_path = dir.join(FRAMES_CSV);
        let text = fs::read_to_string(&csv_path).map_err(|e| SourceError::io(&csv_path, e))?;
        let what = csv_path.display().to_string();
        let records = csv::parse(&text).map_err(|(line, reason)| {
            SourceError::invalid(&what, format!("line {line}: {reason}"))
        })?;
        let mut records = records.into_iter();
        let (_, header) = records
            .next()
            .ok_or_else(|| SourceError::invalid(&what, "empty file, no header"))?;
        if header.len() < FIXED_COLUMNS.len()
            || header.iter().zip(FIXED_COLUMNS).any(|(h, f)| h != f)
        {
            return Err(SourceError::invalid(
                &what,
                format!(
                    "header must start with {}, found {}",
                    FIXED_COLUMNS.join(","),
                    header.join(",").escape_debug()
                ),
            ));
        }
        let extra_names = &header[FIXED_COLUMNS.len()..];
        let mut rows = Vec::new();
        for (line, fields) in records {
            let bad =
                |reason: String| SourceError::invalid(&what, format!("line {line}: {reason}"));
            if fields.len() != header.len() {
                return Err(bad(format!(
                    "{} fields, the header has {}",
                    fields.len(),
                    header.len()
                )));
            }
            let num = |i: usize| -> Result<u64, SourceError> {
                fields[i].trim().parse::<u64>().map_err(|_| {
                    bad(format!(
                        "{} `{}` is not a whole number",
                        FIXED_COLUMNS[i],
                        fields[i].escape_debug()
                    ))
                })
            };
            let sequence = num(0)?;
            let timestamp = Duration::from_micros(num(1)?);
            let skew = Duration::from_micros(num(2)?);
            // A control character (a quoted line break) would also break the one-line
            // error that names a missing file.
            let file = |i: usize| -> Result<PathBuf, SourceError> {
                let rel = Path::new(&fields[i]);
                if fields[i].is_empty()
                    || fields[i].contains(char::is_control)
                    || rel.is_absolute()
                    || rel
                        .components()
                        .any(|c| matches!(c, std::path::Component::ParentDir))
                {
                    return Err(bad(format!(
                        "{} `{}` must be a path inside the recording",
                        FIXED_COLUMNS[i],
                        fields[i].escape_debug()
                    )));
                }
                Ok(dir.join(rel))
            };
            let (left, right) = (file(3)?, file(4)?);
            let decision = (!fields[5].is_empty()).then(|| fields[5].clone());
            let byte = match fields[6].trim() {
                "" => None,
                b => Some(parse_byte(b).ok_or_else(|| {
                    bad(format!(
                        "byte `{}` is not 0..=255 (decimal or 0x..)",
                        b.escape_debug()
                    ))
                })?),
            };
            if let Some(prev) = rows.last().map(|r: &RecordedRow| (r.sequence, r.timestamp)) {
                if sequence <= prev.0 {
                    return Err(bad(format!("sequence {sequence} after {}", prev.0)));
                }
                if timestamp < prev.1 {
                    return Err(bad(format!(
                        "timestamp {} us goes back from {} us",
                        timestamp.as_micros(),
                        prev.1.as_micros()
                    )));
                }
            }
            let extra = extra_names
                .iter()
                .cloned()
                .zip(fields[FIXED_COLUMNS.len()..].iter().cloned())
                .collect();
            rows.push(RecordedRow {
                sequence,
                timestamp,
                skew,
                left,
                right,
                decision,
                byte,
                extra,
            });
        }
        let (width, height) = check_sizes(rows.iter().map(|r| (&r.left, &r.right)))?
            .ok_or_else(|| SourceError::invalid(&what, "no pairs recorded"))?;
        let settings = fs::read_to_string(dir.join(SETTINGS_FILE)).ok();
        Ok(Self {
            dir,
            settings,
            rows,
            width,
            height,
        })
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The settings file's text, if there is one.
    pub fn settings(&self) -> Option<&str> {
        self.settings.as_deref()
    }

    /// Every row, in order.
    pub fn rows(&self) -> &[RecordedRow] {
        &self.rows
    }

    /// Frame size shared by every pair.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Plays the recording back.
    pub fn into_source(self, pacing: Pacing) -> RecordingSource {
        RecordingSource {
            recording: self,
            pacer: Pacer::new(pacing),
            pacing,
            next: 0,
            pending: None,
            stats: SourceStats::default(),
        }
    }
}

fn parse_byte(s: &str) -> Option<u8> {
    match s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        Some(hex) => u8::from_str_radix(hex, 16).ok(),
        None => s.parse().ok(),
    }
}

/// Reads every PNG header; all must have one size. `None` for no pairs.
fn check_sizes<'a>(
    pairs: impl Iterator<Item = (&'a PathBuf, &'a PathBuf)>,
) -> Result<Option<(usize, usize)>, SourceError> {
    let mut size: Option<((usize, usize), &Path)> = None;
    for (l, r) in pairs {
        for p in [l, r] {
            let s = png_size(p)?;
            match size {
                None => size = Some((s, p)),
                Some((first, first_path)) if first != s => {
                    return Err(SourceError::invalid(
                        p.display(),
                        format!(
                            "is {}x{} but {} is {}x{}; all images must have one size",
                            s.0,
                            s.1,
                            first_path.display(),
                            first.0,
                            first.1
                        ),
                    ));
                }
                Some(_) => {}
            }
        }
    }
    Ok(size.map(|(s, _)| s))
}

/// Plays a [`Recording`]; see the module docs.
#[derive(Debug)]
pub struct RecordingSource {
    recording: Recording,
    pacer: Pacer,
    pacing: Pacing,
    next: usize,
    pending: Option<StereoPair>,
    stats: SourceStats,
}

impl RecordingSource {
    /// Opens and checks a recording folder.
    pub fn open(dir: impl AsRef<Path>, pacing: Pacing) -> Result<Self, SourceError> {
        Ok(Recording::open(dir)?.into_source(pacing))
    }

    /// The recording being played.
    pub fn recording(&self) -> &Recording {
        &self.recording
    }

    /// The row of the pair most recently handed out, to compare against.
    pub fn last_row(&self) -> Option<&RecordedRow> {
        let delivered = self.next - usize::from(self.pending.is_some());
        delivered.checked_sub(1).map(|i| &self.recording.rows[i])
    }
}

impl FrameSource for RecordingSource {
    fn next_pair(&mut self, timeout: Duration) -> Result<Option<StereoPair>, SourceError> {
        if self.pending.is_none() {
            let Some(row) = self.recording.rows.get(self.next) else {
                return Ok(None);
            };
            let left = read_gray_png(&row.left)?;
            let right = read_gray_png(&row.right)?;
            let pair = StereoPair::new(left, right, row.timestamp, row.skew, row.sequence)
                .map_err(|e| SourceError::invalid(row.left.display(), e))?;
            self.pending = Some(pair);
            self.next += 1;
        }
        deliver(&mut self.pending, &mut self.pacer, &mut self.stats, timeout)
    }

    fn info(&self) -> SourceInfo {
        let rows = &self.recording.rows;
        let fps = match (rows.first(), rows.last()) {
            (Some(a), Some(b)) if rows.len() > 1 && b.timestamp > a.timestamp => {
                Some((rows.len() - 1) as f64 / (b.timestamp - a.timestamp).as_secs_f64())
            }
            _ => None,
        };
        SourceInfo {
            description: format!(
                "replay {} ({} pairs, {}x{}, {:?})",
                self.recording.dir.display(),
                rows.len(),
                self.recording.width,
                self.recording.height,
                self.pacing
            ),
            width: self.recording.width,
            height: self.recording.height,
            nominal_fps: match self.pacing {
                Pacing::Fps(f) => Some(f),
                _ => fps,
            },
            details: Vec::new(),
        }
    }

    fn stats(&self) -> SourceStats {
        self.stats
    }
}

/// Plays a folder of `left/*.png` and `right/*.png`; see the module docs.
#[derive(Debug)]
pub struct FolderSource {
    dir: PathBuf,
    pairs: Vec<(PathBuf, PathBuf)>,
    size: (usize, usize),
    period: Duration,
    pacer: Pacer,
    pacing: Pacing,
    next: usize,
    pending: Option<StereoPair>,
    stats: SourceStats,
}

impl FolderSource {
    /// Lists and checks the folder; pairs are stamped `1 / FOLDER_FPS` apart.
    pub fn open(dir: impl AsRef<Path>, pacing: Pacing) -> Result<Self, SourceError> {
        let dir = dir.as_ref().to_path_buf();
        let list = |side: &str| -> Result<BTreeMap<String, PathBuf>, SourceError> {
            let sub = dir.join(side);
            let rd = fs::read_dir(&sub).map_err(|e| SourceError::io(&sub, e))?;
            let mut out = BTreeMap::new();
            for entry in rd {
                let entry = entry.map_err(|e| SourceError::io(&sub, e))?;
                let path = entry.path();
                let is_png = path
                    .extension()
                    .is_some_and(|e| e.eq_ignore_ascii_case("png"));
                if is_png && path.is_file() {
                    out.insert(entry.file_name().to_string_lossy().into_owned(), path);
                }
            }
            Ok(out)
        };
        let (left, right) = (list("left")?, list("right")?);
        let what = dir.display().to_string();
        if left.len() != right.len() {
            return Err(SourceError::invalid(
                &what,
                format!(
                    "left/ has {} PNGs but right/ has {}",
                    left.len(),
                    right.len()
                ),
            ));
        }
        if let Some(name) = left.keys().find(|k| !right.contains_key(*k)) {
            return Err(SourceError::invalid(
                &what,
                format!("left/{name} has no right/{name}; pairs are matched by file name"),
            ));
        }
        if left.is_empty() {
            return Err(SourceError::invalid(
                &what,
                "left/ and right/ hold no PNG files",
            ));
        }
        let pairs: Vec<(PathBuf, PathBuf)> = left
            .into_iter()
            .map(|(name, l)| (l, right[&name].clone()))
            .collect();
        let size = check_sizes(pairs.iter().map(|(l, r)| (l, r)))?.unwrap_or((0, 0));
        Ok(Self {
            dir,
            pairs,
            size,
            period: Duration::from_secs_f64(1.0 / FOLDER_FPS),
            pacer: Pacer::new(pacing),
            pacing,
            next: 0,
            pending: None,
            stats: SourceStats::default(),
        })
    }

    /// Number of pairs.
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    /// Always false: an empty folder is refused at open.
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }
}

impl FrameSource for FolderSource {
    fn next_pair(&mut self, timeout: Duration) -> Result<Option<StereoPair>, SourceError> {
        if self.pending.is_none() {
            let Some((l, r)) = self.pairs.get(self.next) else {
                return Ok(None);
            };
            let left = read_gray_png(l)?;
            let right = read_gray_png(r)?;
            let seq = self.next as u64;
            let pair = StereoPair::new(
                left,
                right,
                self.period * self.next as u32,
                Duration::ZERO,
                seq,
            )
            .map_err(|e| SourceError::invalid(l.display(), e))?;
            self.pending = Some(pair);
            self.next += 1;
        }
        deliver(&mut self.pending, &mut self.pacer, &mut self.stats, timeout)
    }

    fn info(&self) -> SourceInfo {
        SourceInfo {
            description: format!(
                "images {} ({} pairs, {}x{}, {:?})",
                self.dir.display(),
                self.pairs.len(),
                self.size.0,
                self.size.1,
                self.pacing
            ),
            width: self.size.0,
            height: self.size.1,
            nominal_fps: Some(match self.pacing {
                Pacing::Fps(f) => f,
                _ => FOLDER_FPS,
            }),
            details: Vec::new(),
        }
    }

    fn stats(&self) -> SourceStats {
        self.stats
    }
}

/// Opens `dir` as a recording if it has `frames.csv`, else as an image folder if it has
/// `left/` and `right/`, else explains both layouts.
pub fn open_replay(
    dir: impl AsRef<Path>,
    pacing: Pacing,
) -> Result<Box<dyn FrameSource + Send>, SourceError> {
    let dir = dir.as_ref();
    if dir.join(FRAMES_CSV).is_file() {
        Ok(Box::new(RecordingSource::open(dir, pacing)?))
    } else if dir.join("left").is_dir() && dir.join("right").is_dir() {
        Ok(Box::new(FolderSource::open(dir, pacing)?))
    } else {
        Err(SourceError::invalid(
            dir.display(),
            format!(
                "is neither a recording (no {FRAMES_CSV}) nor an image folder (no left/ and right/)"
            ),
        ))
    }
}

/// Pairs held in memory, handed out in order; for tests and the simulator.
#[derive(Debug, Clone)]
pub struct MemorySource {
    pairs: std::collections::VecDeque<StereoPair>,
    size: (usize, usize),
    pacer: Pacer,
    stats: SourceStats,
}

impl MemorySource {
    /// A source of these pairs, as fast as asked ([`Pacing::Fastest`]).
    pub fn new(pairs: Vec<StereoPair>) -> Self {
        Self::with_pacing(pairs, Pacing::Fastest)
    }

    /// A source of these pairs at the given pacing (by their timestamps).
    pub fn with_pacing(pairs: Vec<StereoPair>, pacing: Pacing) -> Self {
        let size = pairs
            .first()
            .map(|p| (p.width(), p.height()))
            .unwrap_or((0, 0));
        Self {
            pairs: pairs.into(),
            size,
            pacer: Pacer::new(pacing),
            stats: SourceStats::default(),
        }
    }
}

impl FrameSource for MemorySource {
    fn next_pair(&mut self, timeout: Duration) -> Result<Option<StereoPair>, SourceError> {
        let Some(ts) = self.pairs.front().map(StereoPair::timestamp) else {
            return Ok(None);
        };
        if !self.pacer.wait(ts, timeout) {
            return Err(SourceError::Timeout { waited: timeout });
        }
        self.pacer.delivered(ts);
        let pair = self.pairs.pop_front();
        if let Some(p) = &pair {
            self.stats.count_pair(p);
        }
        Ok(pair)
    }

    fn info(&self) -> SourceInfo {
        SourceInfo {
            description: format!("memory ({} pairs left)", self.pairs.len()),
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

/// Hands out the pending pair once the pacer says it is due (`Ok(None)` when there is none:
/// the stream has ended); shared by the replay sources.
fn deliver(
    pending: &mut Option<StereoPair>,
    pacer: &mut Pacer,
    stats: &mut SourceStats,
    timeout: Duration,
) -> Result<Option<StereoPair>, SourceError> {
    let ts = pending
        .as_ref()
        .map(StereoPair::timestamp)
        .unwrap_or_default();
    if !pacer.wait(ts, timeout) {
        return Err(SourceError::Timeout { waited: timeout });
    }
    pacer.delivered(ts);
    let pair = pending.take();
    if let Some(p) = &pair {
        stats.count_pair(p);
    }
    Ok(pair)
}
