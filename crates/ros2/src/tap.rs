//! [`Ros2Tap`]: the loop's results on ROS 2 topics, and a Twist subscription into the
//! command input, from a thread of its own.

use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::Result;
use avoid::Speeds;
use pilot::{CommandInput, FrameReport, Health, Mode, Sent, Tap, Tick};
use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher,
    QosProfile, Subscription,
    qos::{Durability, History, WhenFull},
};
use serde::Serialize;
use serde_json::json;
use stereo::DisparityMap;

use crate::msg::{CameraInfo, Header, Image, StringMsg, Time, Twist};
use crate::{Error, PUBLISH_WAIT, Pinhole, QUEUE, RobotModel, Settings, topic};

/// What the tap cost, on both threads, and what it dropped.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Cost {
    /// Frames handed to the publishing thread.
    pub frames: u64,
    /// Frames dropped because the thread was [`QUEUE`] frames behind.
    pub dropped: u64,
    /// The loop's time in `frame` (the copy and the hand-off), all frames, seconds.
    pub loop_s: f64,
    /// The slowest `frame`, seconds.
    pub loop_max_s: f64,
    /// Frames the thread published.
    pub published: u64,
    /// The thread's time turning maps into `Image` messages (the NaN convention, the bytes),
    /// seconds, all frames.
    pub convert_s: f64,
    /// The thread's time in the disparity image's `publish` (serialising and writing), all
    /// frames, seconds.
    pub write_s: f64,
    /// The slowest disparity `publish`, seconds.
    pub write_max_s: f64,
    /// Messages the DDS writer refused (no room within [`PUBLISH_WAIT`], or an error).
    pub write_errors: u64,
    /// Twists received on `cmd_vel_in`.
    pub twists_in: u64,
}

impl Cost {
    /// Mean milliseconds of `frame` on the loop's thread.
    pub fn loop_ms(&self) -> f64 {
        self.loop_s * 1e3 / self.frames.max(1) as f64
    }
    /// Mean milliseconds the thread spent per published frame on the disparity: converting
    /// and writing.
    pub fn publish_ms(&self) -> f64 {
        (self.convert_s + self.write_s) * 1e3 / self.published.max(1) as f64
    }
}

/// One frame, owned, for the thread.
struct Frame {
    map: DisparityMap,
    timestamp: Duration,
    sent: Sent,
}

/// The numbers the status message shows, kept on the loop's thread between frames.
#[derive(Debug, Clone, Default, Serialize)]
struct Status {
    health: &'static str,
    mode: &'static str,
    label: String,
    decision: &'static str,
    reason: &'static str,
    byte: u8,
    sequence: u64,
    /// Sent motor levels.
    left: i8,
    right: i8,
    /// The decider's motor levels.
    decided_left: i8,
    decided_right: i8,
    guard_on: bool,
    guard_cut: bool,
    expired: bool,
    pairs: u64,
}

enum Job {
    Frame(Box<Frame>),
    Status(Box<Status>),
}

/// The loop's results on ROS 2 topics (see the [crate docs](crate) for the list), and
/// the Twist input.
///
/// `frame` and `tick` only copy onto a queue of [`QUEUE`] jobs; the thread `ros2-publish`
/// owns the DDS participant, publishes, and takes what arrives on `cmd_vel_in` and `mode`
/// (at least every 20 ms) into the command input.
pub struct Ros2Tap {
    queue: Option<SyncSender<Job>>,
    /// Frames the thread has published, back for their buffers to be reused.
    spent: Receiver<Box<Frame>>,
    thread: Option<std::thread::JoinHandle<()>>,
    cost: Arc<Mutex<Cost>>,
    status: Status,
    last_status: Option<Duration>,
}

/// How often the thread looks for commands when no frame comes.
const POLL: Duration = Duration::from_millis(20);

fn dds<E: std::fmt::Debug>(what: impl Into<String>) -> impl FnOnce(E) -> Error {
    let what = what.into();
    move |e| Error::Dds {
        what,
        why: format!("{e:?}"),
    }
}

/// The participant, the node and its endpoints; lives on the thread.
/// Fields drop in order: the endpoints, then the node, then the participant.
struct Endpoints {
    disparity: Publisher<Image>,
    camera_info: Publisher<CameraInfo>,
    cmd_vel: Publisher<Twist>,
    status: Publisher<StringMsg>,
    cmd_vel_in: Subscription<Twist>,
    mode: Subscription<StringMsg>,
    _node: Node,
    _context: Context,
}

fn publisher_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Wait(PUBLISH_WAIT))
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 1 })
}

fn subscription_qos() -> QosProfile {
    QosProfile::subscription_default()
        .reliability_best_effort()
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 1 })
}

impl Endpoints {
    fn open(s: &Settings) -> Result<Self, Error> {
        let context = Context::with_options(ContextOptions::new().domain_id(s.domain))
            .map_err(dds(format!("joining domain {}", s.domain)))?;
        let mut node = context
            .new_node(
                NodeName::new(&s.namespace, "stereopilot").map_err(|e| Error::Dds {
                    what: format!("node name in {}", s.namespace),
                    why: format!("{e:?}"),
                })?,
                NodeOptions::new(),
            )
            .map_err(dds("creating the node"))?;
        let name = |base: &str| {
            Name::parse(&s.topic(base)).map_err(|e| Error::Dds {
                what: format!("topic name {}", s.topic(base)),
                why: format!("{e:?}"),
            })
        };
        let pq = publisher_qos();
        let sq = subscription_qos();
        let topic_of = |base: &str, pkg: &str, ty: &str, q: &QosProfile| {
            node.create_topic(&name(base)?, MessageTypeName::new(pkg, ty), q)
                .map_err(dds(format!("topic {}", s.topic(base))))
        };
        let t_disp = topic_of(topic::DISPARITY, "sensor_msgs", "Image", &pq)?;
        let t_info = topic_of(topic::CAMERA_INFO, "sensor_msgs", "CameraInfo", &pq)?;
        let t_vel = topic_of(topic::CMD_VEL, "geometry_msgs", "Twist", &pq)?;
        let t_status = topic_of(topic::STATUS, "std_msgs", "String", &pq)?;
        let t_in = topic_of(topic::CMD_VEL_IN, "geometry_msgs", "Twist", &sq)?;
        let t_mode = topic_of(topic::MODE, "std_msgs", "String", &sq)?;
        let w = |t: &str| dds(format!("writer of {}", s.topic(t)));
        let r = |t: &str| dds(format!("reader of {}", s.topic(t)));
        Ok(Self {
            disparity: node
                .create_publisher(&t_disp, Some(pq.clone()))
                .map_err(w(topic::DISPARITY))?,
            camera_info: node
                .create_publisher(&t_info, Some(pq.clone()))
                .map_err(w(topic::CAMERA_INFO))?,
            cmd_vel: node
                .create_publisher(&t_vel, Some(pq.clone()))
                .map_err(w(topic::CMD_VEL))?,
            status: node
                .create_publisher(&t_status, Some(pq.clone()))
                .map_err(w(topic::STATUS))?,
            cmd_vel_in: node
                .create_subscription(&t_in, Some(sq.clone()))
                .map_err(r(topic::CMD_VEL_IN))?,
            mode: node
                .create_subscription(&t_mode, Some(sq.clone()))
                .map_err(r(topic::MODE))?,
            _node: node,
            _context: context,
        })
    }
}

/// Writes `map` as a `32FC1` image's bytes: little-endian floats, NaN where invalid.
pub(crate) fn disparity_bytes(map: &DisparityMap, out: &mut Vec<u8>) {
    out.clear();
    out.reserve(map.as_slice().len() * 4);
    for &d in map.as_slice() {
        let v = if stereo::is_valid(d) { d } else { f32::NAN };
        out.extend_from_slice(&v.to_le_bytes());
    }
}

/// What the thread keeps.
struct Worker {
    ends: Endpoints,
    base_ns: u64,
    robot: RobotModel,
    camera: Option<Pinhole>,
    command: Option<CommandInput>,
    cost: Arc<Mutex<Cost>>,
    /// The image's bytes, kept between frames (`publish` takes the message by value, so
    /// one allocation a frame remains: the message's own).
    bytes: Vec<u8>,
    baseline_m: Option<f64>,
}

fn lock(c: &Mutex<Cost>) -> std::sync::MutexGuard<'_, Cost> {
    c.lock().unwrap_or_else(PoisonError::into_inner)
}

impl Worker {
    fn header(&self, t: Duration) -> Header {
        Header {
            stamp: Time::from_nanos(self.base_ns.saturating_add(t.as_nanos() as u64)),
            frame_id: "camera".into(),
        }
    }

    fn frame(&mut self, f: &Frame) {
        let header = self.header(f.timestamp);
        let began = Instant::now();
        disparity_bytes(&f.map, &mut self.bytes);
        let (w, h) = (f.map.width() as u32, f.map.height() as u32);
        let image = Image {
            header: header.clone(),
            height: h,
            width: w,
            encoding: "32FC1".into(),
            is_bigendian: 0,
            step: w * 4,
            data: self.bytes.clone(),
        };
        let converted = began.elapsed().as_secs_f64();
        let wrote = Instant::now();
        let ok_image = self.ends.disparity.publish(image).is_ok();
        let write_s = wrote.elapsed().as_secs_f64();
        let camera = self
            .camera
            .unwrap_or_else(|| Pinhole::guess(w as usize, h as usize));
        let ok_info = self
            .ends
            .camera_info
            .publish(camera.camera_info(w, h, header))
            .is_ok();
        let ok_vel = self
            .ends
            .cmd_vel
            .publish(self.robot.twist(f.sent.speeds))
            .is_ok();
        let mut c = lock(&self.cost);
        c.published += 1;
        c.convert_s += converted;
        c.write_s += write_s;
        c.write_max_s = c.write_max_s.max(write_s);
        c.write_errors += [ok_image, ok_info, ok_vel]
            .iter()
            .filter(|ok| !**ok)
            .count() as u64;
    }

    fn status(&mut self, s: &Status) {
        let c = *lock(&self.cost);
        let mut v = serde_json::to_value(s).unwrap_or_default();
        v["robot"] = json!({
            "top_speed_mps": self.robot.top_speed_mps,
            "wheel_base_m": self.robot.wheel_base_m,
        });
        v["baseline_m"] = json!(self.baseline_m);
        v["frames"] = json!(c.frames);
        v["dropped"] = json!(c.dropped);
        v["twists_in"] = json!(c.twists_in);
        let msg = StringMsg {
            data: v.to_string(),
        };
        if self.ends.status.publish(msg).is_err() {
            lock(&self.cost).write_errors += 1;
        }
    }

    /// Takes what has arrived on the subscriptions into the command input.
    fn commands(&mut self) {
        while let Ok(Some((m, _))) = self.ends.mode.take() {
            let mode = match m.data.trim() {
                "auto" => Mode::Auto,
                "manual" => Mode::Manual,
                "stopped" => Mode::Stopped,
                _ => continue,
            };
            if let Some(c) = &self.command {
                c.set_mode(mode);
            }
        }
        let mut newest = None;
        while let Ok(Some((t, _))) = self.ends.cmd_vel_in.take() {
            newest = Some(t);
            lock(&self.cost).twists_in += 1;
        }
        if let (Some(t), Some(c)) = (newest, &self.command) {
            drive(c, &self.robot, &t);
        }
    }
}

/// What a Twist on `cmd_vel_in` does: manual mode (from auto or stopped), the nearest
/// motor levels given now. Expiry and the guard are the command input's.
pub fn drive(command: &CommandInput, robot: &RobotModel, twist: &Twist) -> Speeds {
    if command.mode() != Mode::Manual {
        command.set_mode(Mode::Manual);
    }
    let speeds = robot.speeds(twist);
    command.drive(speeds);
    speeds
}

impl Ros2Tap {
    /// Joins the DDS domain, creates the node and its topics and starts the thread; with a
    /// `command`, Twists on `cmd_vel_in` drive the robot through it.
    pub fn start(settings: &Settings, command: Option<CommandInput>) -> Result<Self, Error> {
        settings.validate()?;
        let base_ns = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        let cost = Arc::new(Mutex::new(Cost::default()));
        let (tx, rx) = sync_channel::<Job>(QUEUE);
        let (back, spent) = sync_channel::<Box<Frame>>(QUEUE + 2);
        let (ready_tx, ready) = sync_channel::<Result<(), Error>>(1);
        let s = settings.clone();
        let thread_cost = cost.clone();
        // The participant is made on the thread that uses it (its types need not be Send);
        // `start` waits for it, so a refusal is `start`'s error.
        let thread = std::thread::Builder::new()
            .name("ros2-publish".into())
            .spawn(move || {
                let ends = match Endpoints::open(&s) {
                    Ok(e) => {
                        let _ = ready_tx.send(Ok(()));
                        e
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                        return;
                    }
                };
                let mut w = Worker {
                    ends,
                    base_ns,
                    robot: s.robot,
                    camera: s.camera,
                    command,
                    cost: thread_cost,
                    bytes: Vec::new(),
                    baseline_m: s.camera.map(|c| c.baseline_m),
                };
                loop {
                    match rx.recv_timeout(POLL) {
                        Ok(Job::Frame(f)) => {
                            w.frame(&f);
                            let _ = back.try_send(f);
                        }
                        Ok(Job::Status(st)) => w.status(&st),
                        Err(RecvTimeoutError::Timeout) => {}
                        Err(RecvTimeoutError::Disconnected) => break,
                    }
                    w.commands();
                }
                drop(w);
            })
            .map_err(Error::Thread)?;
        match ready.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                let _ = thread.join();
                return Err(e);
            }
            Err(_) => {
                let _ = thread.join();
                return Err(Error::Dds {
                    what: "starting the node".into(),
                    why: "the ros2-publish thread ended".into(),
                });
            }
        }
        Ok(Self {
            queue: Some(tx),
            spent,
            thread: Some(thread),
            cost,
            status: Status::default(),
            last_status: None,
        })
    }

    /// What the tap has cost so far; read it after the loop.
    pub fn meter(&self) -> Arc<Mutex<Cost>> {
        self.cost.clone()
    }

    fn stop(&mut self) {
        self.queue = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Tap for Ros2Tap {
    fn frame(&mut self, f: &FrameReport<'_>) -> Result<()> {
        let began = Instant::now();
        let frame = match self.spent.try_recv() {
            Ok(mut o) => {
                if (o.map.width(), o.map.height()) == (f.map.width(), f.map.height()) {
                    o.map.as_mut_slice().copy_from_slice(f.map.as_slice());
                } else {
                    o.map = f.map.clone();
                }
                o.timestamp = f.pair.timestamp();
                o.sent = f.sent;
                o
            }
            Err(_) => Box::new(Frame {
                map: f.map.clone(),
                timestamp: f.pair.timestamp(),
                sent: f.sent,
            }),
        };
        let st = &mut self.status;
        st.mode = f.sent.mode.as_str();
        st.label.clear();
        st.label.push_str(f.label);
        st.decision = f.outcome.decision.as_str();
        st.reason = f.outcome.reason.as_str();
        st.byte = f.byte;
        st.sequence = f.pair.sequence();
        st.left = f.sent.speeds.left;
        st.right = f.sent.speeds.right;
        st.decided_left = f.outcome.speeds.left;
        st.decided_right = f.outcome.speeds.right;
        st.guard_on = f.sent.guard.on;
        st.guard_cut = f.sent.guard.cut;
        st.expired = f.sent.expired;
        let queue = self
            .queue
            .as_ref()
            .ok_or_else(|| anyhow::anyhow!("the ROS 2 tap has finished"))?;
        let dropped = match queue.try_send(Job::Frame(frame)) {
            Ok(()) => false,
            Err(TrySendError::Full(_)) => true,
            Err(TrySendError::Disconnected(_)) => {
                anyhow::bail!("the ros2-publish thread ended")
            }
        };
        let took = began.elapsed().as_secs_f64();
        let mut c = lock(&self.cost);
        c.frames += 1;
        c.dropped += dropped as u64;
        c.loop_s += took;
        c.loop_max_s = c.loop_max_s.max(took);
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
        self.status.health = t.health.as_str();
        if t.health != Health::Running {
            self.status.left = 0;
            self.status.right = 0;
        }
        self.status.pairs = t.source.pairs;
        if let Some(q) = &self.queue {
            // A status lost to a full queue is replaced by the next one.
            let _ = q.try_send(Job::Status(Box::new(self.status.clone())));
        }
        Ok(())
    }

    /// Publishes what is queued, then leaves the domain.
    fn finish(&mut self) -> Result<()> {
        self.stop();
        Ok(())
    }
}

impl Drop for Ros2Tap {
    fn drop(&mut self) {
        self.stop();
    }
}
