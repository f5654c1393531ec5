//! [`FoxgloveTap`]: the loop's results on Foxglove channels, to a WebSocket server and an
//! MCAP file.

use std::fs::File;
use std::io::BufWriter;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::Result;
use avoid::memory::ObstacleMemory;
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
use pilot::{FrameReport, Tap, Tick};
use serde_json::json;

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

/// What the tap's `frame` took on the loop's thread, for the README's figures.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TapCost {
    /// Frames published.
    pub frames: u64,
    /// Their total time, seconds.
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

struct SimView {
    handle: sim::SimHandle,
    solids: Vec<Solid>,
    start: sim::Pose,
}

/// The loop's results on Foxglove channels (see the [crate docs](crate) for the list).
///
/// `frame` encodes and hands each message to the SDK on the loop's thread: the WebSocket
/// server queues it per client (a slow client loses messages, never the loop), the MCAP
/// writer appends it to a buffered file. Both together cost well under the 0.5 ms a frame
/// this tap may take at 320x240 (measured: [`meter`](Self::meter), `scripts/loop-bench.sh`).
pub struct FoxgloveTap {
    /// Binds the channels to the sinks; dropping it stops all logging.
    _ctx: Arc<Context>,
    runtime: Option<tokio::runtime::Runtime>,
    server: Option<WebSocketServerHandle>,
    local: Option<SocketAddr>,
    mcap: Option<Mcap>,
    left: Channel<RawImage>,
    right: Channel<RawImage>,
    disparity: Channel<RawImage>,
    decision: Arc<RawChannel>,
    motor: Arc<RawChannel>,
    status: Arc<RawChannel>,
    tf: Channel<FrameTransform>,
    world: Channel<SceneUpdate>,
    grid: Channel<Grid>,
    sim: Option<SimView>,
    base_ns: u64,
    last_world: Option<Duration>,
    last_status: Option<Duration>,
    bytes: Vec<u8>,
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
                    "regions": {"type": "array", "items": {"type": "object"}},
                    "remembered": {"type": ["array", "null"]},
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
                "corrupt_frames": number(), "last_skew_ms": {"type": ["number", "null"]},
                "max_skew_ms": number(), "reopens": number()}}),
        )?;
        Ok(Self {
            left: ctx.channel_builder(crate::LEFT_TOPIC).build(),
            right: ctx.channel_builder(crate::RIGHT_TOPIC).build(),
            disparity: ctx.channel_builder("/disparity").build(),
            tf: ctx.channel_builder("/tf").build(),
            world: ctx.channel_builder("/world").build(),
            grid: ctx.channel_builder("/memory").build(),
            decision,
            motor,
            status,
            _ctx: ctx,
            runtime,
            server,
            local,
            mcap,
            sim: None,
            base_ns,
            last_world: None,
            last_status: None,
            bytes: Vec::new(),
            cost: Arc::new(Mutex::new(TapCost::default())),
        })
    }

    /// A simulation: also the robot's true pose and the world.
    pub fn with_sim(mut self, handle: sim::SimHandle, world: &sim::World) -> Self {
        self.sim = Some(SimView {
            handle,
            solids: crate::scene_of(world),
            start: world.start,
        });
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

    fn stamp(&self, t: Duration) -> (u64, Timestamp) {
        let ns = self.base_ns.saturating_add(t.as_nanos() as u64);
        let ts = Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32);
        (ns, ts)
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

    fn transform(
        parent: &str,
        child: &str,
        x: f64,
        y: f64,
        yaw: f64,
        ts: Timestamp,
    ) -> FrameTransform {
        FrameTransform {
            timestamp: Some(ts),
            parent_frame_id: parent.into(),
            child_frame_id: child.into(),
            translation: Some(Vector3 { x, y, z: 0.0 }),
            rotation: Some(yaw_quaternion(yaw)),
        }
    }

    fn publish_frame(&mut self, f: &FrameReport<'_>) {
        let (ns, ts) = self.stamp(f.pair.timestamp());
        let at = PartialMetadata::with_log_time(ns);
        self.left.log_with_meta(&Self::image(f.pair.left(), ts), at);
        self.right
            .log_with_meta(&Self::image(f.pair.right(), ts), at);
        if self.disparity.has_sinks() {
            let map = f.map;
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
            let mut v = serde_json::to_value(f.outcome).unwrap_or_default();
            v["sequence"] = json!(f.pair.sequence());
            v["label"] = json!(f.label);
            v["sent"] = json!({
                "left": f.sent.speeds.left, "right": f.sent.speeds.right,
                "mode": format!("{:?}", f.sent.mode).to_lowercase(),
                "guard_on": f.sent.guard.on, "guard_cut": f.sent.guard.cut,
                "expired": f.sent.expired,
            });
            v["remembered"] = match f.remembered {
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
        if let Some(s) = &self.sim {
            let pose = s.handle.with(|sim| sim.pose());
            self.tf.log_with_meta(
                &Self::transform("world", "robot", pose.x, pose.y, pose.heading, ts),
                at,
            );
            self.tf.log_with_meta(
                &Self::transform("world", "odom", s.start.x, s.start.y, s.start.heading, ts),
                at,
            );
            let t = f.pair.timestamp();
            if self
                .last_world
                .is_none_or(|w| t.saturating_sub(w) >= Duration::from_secs(1))
            {
                self.last_world = Some(t);
                self.world.log_with_meta(&scene_update(&s.solids, ts), at);
            }
        } else if let Some(m) = f.memory {
            let p = m.pose();
            self.tf.log_with_meta(
                &Self::transform(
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
        if let Some(m) = f.memory
            && self.grid.has_sinks()
        {
            self.grid.log_with_meta(&memory_grid(m, ts), at);
        }
    }
}

/// The memory's cells in a square around its estimated pose, in `odom`: one byte a cell,
/// the cell's strength (0: nothing remembered, 255: just seen).
pub(crate) fn memory_grid(m: &ObstacleMemory, ts: Timestamp) -> Grid {
    let cell = m.params().cell_m;
    let side = ((m.params().extent_m / cell).round() as i64).max(1);
    let p = m.pose();
    let ox = (p.x_m / cell).floor() as i64 - side / 2;
    let oy = (p.y_m / cell).floor() as i64 - side / 2;
    let mut data = vec![0u8; (side * side) as usize];
    for c in m.cells() {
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

impl Tap for FoxgloveTap {
    fn frame(&mut self, f: &FrameReport<'_>) -> Result<()> {
        let began = Instant::now();
        self.publish_frame(f);
        let took = began.elapsed().as_secs_f64();
        let mut c = self.cost.lock().unwrap_or_else(PoisonError::into_inner);
        c.frames += 1;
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
        let (ns, _) = self.stamp(t.now);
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
        self.status.log_with_meta(
            &serde_json::to_vec(&v).unwrap_or_default(),
            PartialMetadata::with_log_time(ns),
        );
        Ok(())
    }

    /// Stops the server, writes the MCAP summary and gives the file its name.
    fn finish(&mut self) -> Result<()> {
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
        // A tap dropped without `finish` (the loop failed to start) leaves no file under
        // the asked-for name; the partial one is removed as well.
        if let Some(m) = self.mcap.take() {
            drop(m.writer);
            let _ = std::fs::remove_file(&m.partial);
        }
    }
}
