//! [`FoxgloveTap`]: the loop's results on Foxglove channels, to a WebSocket server and an
//! MCAP file.

use std::fs::File;
use std::io::BufWriter;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};

use anyhow::{Context as _, Result};
use avoid::Outcome;
use avoid::memory::MemoryCell;
use camera::GrayFrame;
use foxglove::bytes::Bytes;
use foxglove::messages::{
    FrameTransform, Grid, PackedElementField, Pose, Quaternion, RawImage, SceneUpdate, Timestamp,
    Vector2, Vector3, packed_element_field::NumericType,
};
use foxglove::{
    Channel, Context, McapWriteOptions, McapWriterHandle, PartialMetadata, RawChannel, Schema,
    WebSocketServerHandle,
};
use pilot::{FrameReport, Sent, Tap, Tick};
use serde_json::json;
use stereo::DisparityMap;

use crate::scene::{Solid, scene_update, yaw_quaternion};
use crate::{Error, METADATA_NAME, TIME_BASE_KEY};

/// Where the tap publishes; at least one of the two.
#[derive(Debug, Clone, Default)]
pub struct Outputs {
    /// The live server's address (`ADDR:PORT`; port 0 picks a free one). Default: none.
    pub live: Option<String>,
    /// The MCAP file to write (a new file). Default: none.
    pub mcap: Option<PathBuf>,
    /// JSON kept in the recording's metadata (the settings in force). Default: empty.
    pub settings: String,
}

impl Outputs {
    /// Refuses a bad address or MCAP path before anything is started or written.
    pub fn check(&self) -> Result<(), Error> {
        if let Some(a) = &self.live {
            parse_addr(a)?;
        }
        if let Some(p) = &self.mcap {
            check_mcap_path(p)?;
        }
        Ok(())
    }
}

fn parse_addr(s: &str) -> Result<SocketAddr, Error> {
    s.parse().map_err(|_| Error::BadAddress(s.to_string()))
}

/// The name an MCAP file is written under until it is complete: `NAME.partial`.
pub fn partial_path(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(".partial");
    PathBuf::from(s)
}

fn check_mcap_path(p: &Path) -> Result<(), Error> {
    let bad = |why: &str| Error::BadPath {
        path: p.display().to_string(),
        why: why.to_string(),
    };
    if p.extension().and_then(|e| e.to_str()) != Some("mcap") {
        return Err(bad("the file name must end in .mcap"));
    }
    if p.exists() {
        return Err(bad("already exists (not overwritten)"));
    }
    let parent = p.parent().filter(|d| !d.as_os_str().is_empty());
    if parent.is_some_and(|d| !d.is_dir()) {
        return Err(bad("its folder does not exist"));
    }
    Ok(())
}

/// What the tap's `frame` took on the loop's thread (the copy into the queue), and the
/// frames it dropped.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TapCost {
    /// Frames handed to the publishing thread.
    pub frames: u64,
    /// Frames dropped because the thread was [`QUEUE`] frames behind (live view only).
    pub dropped: u64,
    /// The loop's time in `frame`, all frames, seconds.
    pub total_s: f64,
    /// The slowest frame, seconds.
    pub max_s: f64,
}

impl TapCost {
    /// Mean milliseconds per frame.
    pub fn mean_ms(&self) -> f64 {
        self.total_s * 1e3 / self.frames.max(1) as f64
    }
}

struct Mcap {
    writer: McapWriterHandle<BufWriter<File>>,
    partial: PathBuf,
    path: PathBuf,
}

/// The running simulation, for the robot's true pose.
struct SimView {
    handle: sim::SimHandle,
}

/// Frames waiting for the publishing thread; one more is dropped (and counted).
const QUEUE: usize = 4;

/// The obstacle memory as the thread needs it: its live cells and estimated pose.
struct Cells {
    cells: Vec<MemoryCell>,
    pose: avoid::memory::Pose,
    cell_m: f32,
    extent_m: f32,
}

/// One frame's results, owned, for the publishing thread.
struct Owned {
    left: GrayFrame,
    right: GrayFrame,
    timestamp: Duration,
    sequence: u64,
    map: DisparityMap,
    outcome: Outcome,
    remembered: Option<Vec<f32>>,
    sent: Sent,
    byte: u8,
    label: String,
    match_ms: f64,
    latency_ms: f64,
    memory: Option<Cells>,
    sim_pose: Option<sim::Pose>,
}

enum Job {
    Frame(Box<Owned>),
    Status(Vec<u8>, u64),
}

/// The channels and what publishing keeps between frames; lives on the thread.
struct Publisher {
    base_ns: u64,
    left: Channel<RawImage>,
    right: Channel<RawImage>,
    disparity: Channel<RawImage>,
    decision: Arc<RawChannel>,
    motor: Arc<RawChannel>,
    status: Arc<RawChannel>,
    tf: Channel<FrameTransform>,
    grid: Channel<Grid>,
    /// The world's channel, its solids and the robot's start (sim only: `run` has no world
    /// to advertise).
    scene: Option<(Channel<SceneUpdate>, Vec<Solid>, sim::Pose)>,
    last_world: Option<Duration>,
    bytes: Vec<u8>,
}

/// The loop's results on Foxglove channels (see the [crate docs](crate) for the list).
///
/// On the loop's thread, `frame` only copies the frame's results (the pair, the map, the
/// decision: about 0.5 MB at 320x240) into a queue of [`QUEUE`] frames; a thread of its own
/// encodes them and hands them to the SDK, whose WebSocket server queues them per client (a
/// slow client loses messages, never the loop) and whose MCAP writer appends them to a
/// buffered file. When the thread falls behind by more than the queue, a recording makes
/// the loop wait (every frame is recorded; at a camera's rate the thread never falls
/// behind, a replay at `--pace fastest` can outrun it), and a live view alone drops the
/// frame (counted in [`TapCost::dropped`]). What `frame` costs
/// the loop is kept in [`meter`](Self::meter) (`scripts/loop-bench.sh` prints it).
pub struct FoxgloveTap {
    /// Binds the channels to the sinks; dropping it stops all logging.
    _ctx: Arc<Context>,
    runtime: Option<tokio::runtime::Runtime>,
    server: Option<WebSocketServerHandle>,
    local: Option<SocketAddr>,
    mcap: Option<Mcap>,
    publisher: Option<Publisher>,
    queue: Option<SyncSender<Job>>,
    /// Frames the thread has published, back for their buffers to be reused: the loop
    /// copies into them instead of allocating half a megabyte a frame.
    spent: Option<Receiver<Box<Owned>>>,
    thread: Option<std::thread::JoinHandle<()>>,
    sim: Option<SimView>,
    base_ns: u64,
    last_status: Option<Duration>,
    cost: Arc<Mutex<TapCost>>,
}

fn json_channel(
    ctx: &Arc<Context>,
    topic: &str,
    name: &str,
    schema: serde_json::Value,
) -> Result<Arc<RawChannel>, Error> {
    ctx.channel_builder(topic)
        .message_encoding("json")
        .schema(Schema::new(
            name,
            "jsonschema",
            serde_json::to_vec(&schema).expect("JSON of plain values"),
        ))
        .build_raw()
        .map_err(|source| Error::Foxglove {
            what: format!("creating channel {topic}"),
            source,
        })
}

fn number() -> serde_json::Value {
    json!({"type": "number"})
}

fn stamp(base_ns: u64, t: Duration) -> (u64, Timestamp) {
    let ns = base_ns.saturating_add(t.as_nanos() as u64);
    let ts = Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32);
    (ns, ts)
}
impl FoxgloveTap {
    /// Starts the outputs: binds the server, creates `NAME.mcap.partial`. Call
    /// [`Outputs::check`] first, with the other refusals, so that a refused run leaves
    /// nothing behind.
    pub fn start(outputs: &Outputs) -> Result<Self, Error> {
        outputs.check()?;
        let ctx = Context::new();
        let base_ns = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        let mcap = match &outputs.mcap {
            Some(path) => {
                let partial = partial_path(path);
                let file = File::create(&partial).map_err(|source| Error::Io {
                    what: format!("creating {}", partial.display()),
                    source,
                })?;
                // No compression (the SDK is built without its C codecs) and no chunk
                // CRCs: the data section's CRC is still written and checked on reading.
                let options = McapWriteOptions::new()
                    .compression(None)
                    .calculate_chunk_crcs(false);
                let writer = ctx
                    .mcap_writer_with_options(options)
                    .create(BufWriter::with_capacity(1 << 20, file))
                    .map_err(|source| Error::Foxglove {
                        what: format!("writing {}", partial.display()),
                        source,
                    })?;
                let meta = [
                    (TIME_BASE_KEY.to_string(), base_ns.to_string()),
                    ("settings".to_string(), outputs.settings.clone()),
                ];
                writer
                    .write_metadata(METADATA_NAME, meta.into_iter().collect())
                    .map_err(|source| Error::Foxglove {
                        what: format!("writing {}", partial.display()),
                        source,
                    })?;
                Some(Mcap {
                    writer,
                    partial,
                    path: path.clone(),
                })
            }
            None => None,
        };
        let (runtime, server, local) = match &outputs.live {
            Some(a) => {
                let addr = parse_addr(a)?;
                // One worker thread: the server only forwards what the loop logged.
                let runtime = tokio::runtime::Builder::new_multi_thread()
                    .worker_threads(1)
                    .thread_name("foxglove")
                    .enable_all()
                    .build()
                    .map_err(|source| Error::Io {
                        what: "starting the Foxglove server's thread".into(),
                        source,
                    })?;
                let server = ctx
                    .websocket_server()
                    .name("stereopilot")
                    .bind(addr.ip().to_string(), addr.port())
                    .tokio_runtime(runtime.handle())
                    .start_blocking()
                    .map_err(|source| Error::Foxglove {
                        what: format!("--foxglove {a}"),
                        source,
                    })?;
                let local = SocketAddr::new(addr.ip(), server.port());
                (Some(runtime), Some(server), Some(local))
            }
            None => (None, None, None),
        };
        // The schemas keep to the JSON Schema subset that Foxglove-compatible viewers parse into
        // datatypes (one "type" a property, objects with their "properties", arrays with their
        // "items"): Foxglove Studio and Lichtblick refuse a channel whose schema has a type list
        // such as ["number", "null"] or an object without properties, and then show none of its
        // messages. A value that can be missing is declared with its type and sent as null
        // (last_skew_ms before the first pair, remembered without the memory, a region's
        // nearest and near without a valid pixel); the viewers decode the JSON as it is.
        let speeds = json!({"type": "object", "properties": {"left": number(), "right": number()}});
        let decision = json_channel(
            &ctx,
            "/decision",
            "stereopilot.Decision",
            json!({
                "type": "object",
                "properties": {
                    "sequence": number(),
                    "label": {"type": "string"},
                    "decision": {"type": "string"},
                    "reason": {"type": "string"},
                    "speeds": speeds,
                    "sent": {"type": "object", "properties": {
                        "left": number(), "right": number(), "mode": {"type": "string"},
                        "guard_on": {"type": "boolean"}, "guard_cut": {"type": "boolean"},
                        "expired": {"type": "boolean"}}},
                    "regions": {"type": "array", "items": {"type": "object", "properties": {
                        "columns": {"type": "object", "properties": {"start": number(), "end": number()}},
                        "pixels": number(), "valid_share": number(), "close_share": number(),
                        "nearest": number(), "near": number(), "close": {"type": "boolean"}}}},
                    "remembered": {"type": "array", "items": number()},
                    "match_ms": number(),
                    "latency_ms": number(),
                }
            }),
        )?;
        let motor = json_channel(
            &ctx,
            "/motor",
            "stereopilot.Motor",
            json!({"type": "object", "properties": {"byte": number(), "label": {"type": "string"}}}),
        )?;
        let status = json_channel(
            &ctx,
            "/status",
            "stereopilot.Status",
            json!({"type": "object", "properties": {
                "health": {"type": "string"}, "pairs": number(), "dropped_frames": number(),
                "corrupt_frames": number(), "last_skew_ms": number(),
                "max_skew_ms": number(), "reopens": number()}}),
        )?;
        let publisher = Publisher {
            base_ns,
            left: ctx.channel_builder(crate::LEFT_TOPIC).build(),
            right: ctx.channel_builder(crate::RIGHT_TOPIC).build(),
            disparity: ctx.channel_builder("/disparity").build(),
            tf: ctx.channel_builder("/tf").build(),
            grid: ctx.channel_builder("/memory").build(),
            decision,
            motor,
            status,
            scene: None,
            last_world: None,
            bytes: Vec::new(),
        };
        Ok(Self {
            _ctx: ctx,
            runtime,
            server,
            local,
            mcap,
            publisher: Some(publisher),
            queue: None,
            spent: None,
            thread: None,
            sim: None,
            base_ns,
            last_status: None,
            cost: Arc::new(Mutex::new(TapCost::default())),
        })
    }

    /// A simulation: also the robot's true pose and the world.
    pub fn with_sim(mut self, handle: sim::SimHandle, world: &sim::World) -> Self {
        if let Some(p) = &mut self.publisher {
            let channel = self._ctx.channel_builder("/world").build();
            p.scene = Some((channel, crate::scene_of(world), world.start));
        }
        self.sim = Some(SimView { handle });
        self
    }

    /// The live server's address (its port when 0 was asked), if it runs.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.local
    }

    /// What `frame` has cost so far; read it after the loop.
    pub fn meter(&self) -> Arc<Mutex<TapCost>> {
        self.cost.clone()
    }

    /// The queue to the publishing thread, started on first use.
    fn queue(&mut self) -> Result<&SyncSender<Job>> {
        if self.queue.is_none() {
            let mut p = self
                .publisher
                .take()
                .expect("the publisher until the thread has it");
            let (tx, rx) = sync_channel::<Job>(QUEUE);
            let (back, spent) = sync_channel::<Box<Owned>>(QUEUE + 2);
            let thread = std::thread::Builder::new()
                .name("foxglove-publish".into())
                .spawn(move || {
                    for job in rx {
                        match job {
                            Job::Frame(f) => {
                                p.frame(&f);
                                let _ = back.try_send(f);
                            }
                            Job::Status(v, ns) => p
                                .status
                                .log_with_meta(&v, PartialMetadata::with_log_time(ns)),
                        }
                    }
                })
                .context("starting the foxglove-publish thread")?;
            self.queue = Some(tx);
            self.spent = Some(spent);
            self.thread = Some(thread);
        }
        Ok(self.queue.as_ref().expect("just set"))
    }
}

fn image(frame: &GrayFrame, ts: Timestamp) -> RawImage {
    RawImage {
        timestamp: Some(ts),
        frame_id: "camera".into(),
        width: frame.width() as u32,
        height: frame.height() as u32,
        encoding: "mono8".into(),
        step: frame.stride() as u32,
        data: Bytes::copy_from_slice(frame.data()),
    }
}

fn transform(parent: &str, child: &str, x: f64, y: f64, yaw: f64, ts: Timestamp) -> FrameTransform {
    FrameTransform {
        timestamp: Some(ts),
        parent_frame_id: parent.into(),
        child_frame_id: child.into(),
        translation: Some(Vector3 { x, y, z: 0.0 }),
        rotation: Some(yaw_quaternion(yaw)),
    }
}

impl Publisher {
    fn frame(&mut self, f: &Owned) {
        let (ns, ts) = stamp(self.base_ns, f.timestamp);
        let at = PartialMetadata::with_log_time(ns);
        self.left.log_with_meta(&image(&f.left, ts), at);
        self.right.log_with_meta(&image(&f.right, ts), at);
        if self.disparity.has_sinks() {
            let map = &f.map;
            self.bytes.clear();
            self.bytes.reserve(map.as_slice().len() * 4);
            for d in map.as_slice() {
                self.bytes.extend_from_slice(&d.to_le_bytes());
            }
            self.disparity.log_with_meta(
                &RawImage {
                    timestamp: Some(ts),
                    frame_id: "camera".into(),
                    width: map.width() as u32,
                    height: map.height() as u32,
                    encoding: "32FC1".into(),
                    step: map.width() as u32 * 4,
                    data: Bytes::copy_from_slice(&self.bytes),
                },
                at,
            );
        }
        if self.decision.has_sinks() {
            let mut v = serde_json::to_value(&f.outcome).unwrap_or_default();
            v["sequence"] = json!(f.sequence);
            v["label"] = json!(f.label);
            v["sent"] = json!({
                "left": f.sent.speeds.left, "right": f.sent.speeds.right,
                "mode": format!("{:?}", f.sent.mode).to_lowercase(),
                "guard_on": f.sent.guard.on, "guard_cut": f.sent.guard.cut,
                "expired": f.sent.expired,
            });
            v["remembered"] = match &f.remembered {
                Some(r) => json!(
                    r.iter()
                        .map(|&d| avoid::is_valid(d).then_some(d))
                        .collect::<Vec<_>>()
                ),
                None => serde_json::Value::Null,
            };
            v["match_ms"] = json!(f.match_ms);
            v["latency_ms"] = json!(f.latency_ms);
            self.decision
                .log_with_meta(&serde_json::to_vec(&v).unwrap_or_default(), at);
        }
        self.motor.log_with_meta(
            &serde_json::to_vec(&json!({"byte": f.byte, "label": f.label})).unwrap_or_default(),
            at,
        );
        if let (Some((world, solids, start)), Some(pose)) = (&self.scene, f.sim_pose) {
            self.tf.log_with_meta(
                &transform("world", "robot", pose.x, pose.y, pose.heading, ts),
                at,
            );
            self.tf.log_with_meta(
                &transform("world", "odom", start.x, start.y, start.heading, ts),
                at,
            );
            let t = f.timestamp;
            if self
                .last_world
                .is_none_or(|w| t.saturating_sub(w) >= Duration::from_secs(1))
            {
                self.last_world = Some(t);
                world.log_with_meta(&scene_update(solids, ts), at);
            }
        } else if let Some(m) = &f.memory {
            let p = m.pose;
            self.tf.log_with_meta(
                &transform(
                    "odom",
                    "robot",
                    p.x_m.into(),
                    p.y_m.into(),
                    p.heading_rad.into(),
                    ts,
                ),
                at,
            );
        }
        if let Some(m) = &f.memory
            && self.grid.has_sinks()
        {
            self.grid.log_with_meta(&memory_grid(m, ts), at);
        }
    }
}

/// The memory's cells in a square around its estimated pose, in `odom`: one byte a cell,
/// the cell's strength (0: nothing remembered, 255: just seen).
fn memory_grid(m: &Cells, ts: Timestamp) -> Grid {
    let cell = m.cell_m;
    let side = ((m.extent_m / cell).round() as i64).max(1);
    let p = m.pose;
    let ox = (p.x_m / cell).floor() as i64 - side / 2;
    let oy = (p.y_m / cell).floor() as i64 - side / 2;
    let mut data = vec![0u8; (side * side) as usize];
    for c in &m.cells {
        let i = (c.x_m / cell).floor() as i64 - ox;
        let j = (c.y_m / cell).floor() as i64 - oy;
        if (0..side).contains(&i) && (0..side).contains(&j) {
            let v = &mut data[(j * side + i) as usize];
            *v = (*v).max((c.strength * 255.0).round().clamp(1.0, 255.0) as u8);
        }
    }
    Grid {
        timestamp: Some(ts),
        frame_id: "odom".into(),
        pose: Some(Pose {
            position: Some(Vector3 {
                x: ox as f64 * cell as f64,
                y: oy as f64 * cell as f64,
                z: 0.0,
            }),
            orientation: Some(Quaternion {
                x: 0.0,
                y: 0.0,
                z: 0.0,
                w: 1.0,
            }),
        }),
        column_count: side as u32,
        cell_size: Some(Vector2 {
            x: cell as f64,
            y: cell as f64,
        }),
        row_stride: side as u32,
        cell_stride: 1,
        fields: vec![PackedElementField {
            name: "strength".into(),
            offset: 0,
            r#type: NumericType::Uint8 as i32,
        }],
        data: Bytes::from(data),
    }
}

/// Copies `src` into `dst`, reusing `dst`'s buffer when the sizes agree.
fn copy_frame(dst: &mut GrayFrame, src: &GrayFrame) {
    if (dst.width(), dst.height()) == (src.width(), src.height()) {
        dst.data_mut().copy_from_slice(src.data());
    } else {
        *dst = src.clone();
    }
}

impl Tap for FoxgloveTap {
    fn frame(&mut self, f: &FrameReport<'_>) -> Result<()> {
        let began = Instant::now();
        let memory = f.memory.map(|m| Cells {
            cells: m.cells().collect(),
            pose: m.pose(),
            cell_m: m.params().cell_m,
            extent_m: m.params().extent_m,
        });
        let sim_pose = self.sim.as_ref().map(|s| s.handle.with(|sim| sim.pose()));
        self.queue()?;
        let reused = self.spent.as_ref().and_then(|r| r.try_recv().ok());
        let owned = match reused {
            Some(mut o) => {
                copy_frame(&mut o.left, f.pair.left());
                copy_frame(&mut o.right, f.pair.right());
                if (o.map.width(), o.map.height()) == (f.map.width(), f.map.height()) {
                    o.map.as_mut_slice().copy_from_slice(f.map.as_slice());
                } else {
                    o.map = f.map.clone();
                }
                o.timestamp = f.pair.timestamp();
                o.sequence = f.pair.sequence();
                o.outcome.clone_from(f.outcome);
                o.remembered = f.remembered.map(<[f32]>::to_vec);
                o.sent = f.sent;
                o.byte = f.byte;
                o.label.clear();
                o.label.push_str(f.label);
                o.match_ms = f.match_ms;
                o.latency_ms = f.latency_ms;
                o.memory = memory;
                o.sim_pose = sim_pose;
                o
            }
            None => Box::new(Owned {
                left: f.pair.left().clone(),
                right: f.pair.right().clone(),
                timestamp: f.pair.timestamp(),
                sequence: f.pair.sequence(),
                map: f.map.clone(),
                outcome: f.outcome.clone(),
                remembered: f.remembered.map(<[f32]>::to_vec),
                sent: f.sent,
                byte: f.byte,
                label: f.label.to_string(),
                match_ms: f.match_ms,
                latency_ms: f.latency_ms,
                memory,
                sim_pose,
            }),
        };
        let recording = self.mcap.is_some();
        let queue = self.queue()?;
        let ended = || anyhow::anyhow!("the foxglove-publish thread ended");
        let job = Job::Frame(owned);
        // A recording keeps every frame: the loop waits for room (only ever when the loop
        // outruns the thread, as a replay at --pace fastest can). Live only, it drops.
        let dropped = if recording {
            queue.send(job).map_err(|_| ended())?;
            false
        } else {
            match queue.try_send(job) {
                Ok(()) => false,
                Err(TrySendError::Full(_)) => true,
                Err(TrySendError::Disconnected(_)) => return Err(ended()),
            }
        };
        let took = began.elapsed().as_secs_f64();
        let mut c = self.cost.lock().unwrap_or_else(PoisonError::into_inner);
        c.frames += 1;
        c.dropped += dropped as u64;
        c.total_s += took;
        c.max_s = c.max_s.max(took);
        Ok(())
    }

    fn tick(&mut self, t: &Tick) -> Result<()> {
        if self
            .last_status
            .is_some_and(|l| t.now.saturating_sub(l) < Duration::from_millis(100))
        {
            return Ok(());
        }
        self.last_status = Some(t.now);
        let (ns, _) = stamp(self.base_ns, t.now);
        let s = t.source;
        let v = json!({
            "health": t.health.as_str(),
            "pairs": s.pairs,
            "dropped_frames": s.dropped_frames,
            "corrupt_frames": s.corrupt_frames,
            "last_skew_ms": s.last_skew.map(|d| d.as_secs_f64() * 1e3),
            "max_skew_ms": s.max_skew.as_secs_f64() * 1e3,
            "reopens": s.reopens,
        });
        let job = Job::Status(serde_json::to_vec(&v).unwrap_or_default(), ns);
        // A status line lost to a full queue is replaced by the next one.
        let _ = self.queue()?.try_send(job);
        Ok(())
    }

    /// Stops the server, writes the MCAP summary and gives the file its name.
    fn finish(&mut self) -> Result<()> {
        // The thread publishes what is queued, then ends.
        self.queue = None;
        if let Some(t) = self.thread.take() {
            t.join()
                .map_err(|_| anyhow::anyhow!("the foxglove-publish thread panicked"))?;
        }
        if let Some(server) = self.server.take() {
            server.stop().detach_all();
        }
        if let Some(rt) = self.runtime.take() {
            rt.shutdown_timeout(Duration::from_millis(200));
        }
        if let Some(m) = self.mcap.take() {
            m.writer
                .close()
                .map_err(|e| anyhow::anyhow!("writing {}: {e}", m.partial.display()))?
                .into_inner()
                .map_err(|e| anyhow::anyhow!("writing {}: {}", m.partial.display(), e.error()))?
                .sync_all()
                .map_err(|e| anyhow::anyhow!("writing {}: {e}", m.partial.display()))?;
            std::fs::rename(&m.partial, &m.path).map_err(|e| {
                anyhow::anyhow!(
                    "renaming {} to {}: {e}",
                    m.partial.display(),
                    m.path.display()
                )
            })?;
        }
        Ok(())
    }
}

impl Drop for FoxgloveTap {
    fn drop(&mut self) {
        self.queue = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        // A tap dropped without `finish` (the loop failed to start) leaves no file under
        // the asked-for name; the partial one is removed as well.
        if let Some(m) = self.mcap.take() {
            drop(m.writer);
            let _ = std::fs::remove_file(&m.partial);
        }
    }
}
