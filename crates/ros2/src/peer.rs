//! [`Peer`]: the other end of the node (a second participant that reads what the tap
//! publishes and sends Twists and modes), for tests, the cost example and anyone checking
//! a robot from Rust.

use std::time::{Duration, Instant};

use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher,
    QosProfile, Subscription,
    qos::{Durability, History, WhenFull},
};
use serde::de::DeserializeOwned;

use crate::msg::{CameraInfo, Image, StringMsg, Twist};
use crate::{Error, Settings, topic};

/// A second node in the tap's domain and namespace.
pub struct Peer {
    _context: Context,
    _node: Node,
    /// `<ns>/disparity`.
    pub disparity: Subscription<Image>,
    /// `<ns>/camera_info`.
    pub camera_info: Subscription<CameraInfo>,
    /// `<ns>/cmd_vel`.
    pub cmd_vel: Subscription<Twist>,
    /// `<ns>/status`.
    pub status: Subscription<StringMsg>,
    cmd_vel_in: Publisher<Twist>,
    mode: Publisher<StringMsg>,
}

impl Peer {
    /// Joins `settings`' domain as node `<ns>/peer`.
    pub fn join(settings: &Settings) -> Result<Self, Error> {
        settings.validate()?;
        fn e<E: std::fmt::Debug>(what: &str) -> impl FnOnce(E) -> Error + use<E> {
            let what = what.to_string();
            move |e: E| Error::Dds {
                what,
                why: format!("{e:?}"),
            }
        }
        let context = Context::with_options(ContextOptions::new().domain_id(settings.domain))
            .map_err(e("joining the domain"))?;
        let mut node = context
            .new_node(
                NodeName::new(&settings.namespace, "peer").map_err(|x| Error::Dds {
                    what: "node name".into(),
                    why: format!("{x:?}"),
                })?,
                NodeOptions::new(),
            )
            .map_err(e("creating the node"))?;
        let reader = QosProfile::subscription_default()
            .reliability_reliable(WhenFull::DEFAULT)
            .durability(Durability::Volatile)
            .history(History::KeepLast { depth: 1 });
        let writer = QosProfile::publisher_default()
            .reliability_reliable(WhenFull::DEFAULT)
            .durability(Durability::Volatile)
            .history(History::KeepLast { depth: 1 });
        let t = |base: &str, pkg: &str, ty: &str, q: &QosProfile| {
            let name = Name::parse(&settings.topic(base)).map_err(|x| Error::Dds {
                what: "topic name".into(),
                why: format!("{x:?}"),
            })?;
            node.create_topic(&name, MessageTypeName::new(pkg, ty), q)
                .map_err(e(base))
        };
        let td = t(topic::DISPARITY, "sensor_msgs", "Image", &reader)?;
        let ti = t(topic::CAMERA_INFO, "sensor_msgs", "CameraInfo", &reader)?;
        let tv = t(topic::CMD_VEL, "geometry_msgs", "Twist", &reader)?;
        let ts = t(topic::STATUS, "std_msgs", "String", &reader)?;
        let tin = t(topic::CMD_VEL_IN, "geometry_msgs", "Twist", &writer)?;
        let tm = t(topic::MODE, "std_msgs", "String", &writer)?;
        Ok(Self {
            disparity: node
                .create_subscription(&td, Some(reader.clone()))
                .map_err(e("disparity reader"))?,
            camera_info: node
                .create_subscription(&ti, Some(reader.clone()))
                .map_err(e("camera_info reader"))?,
            cmd_vel: node
                .create_subscription(&tv, Some(reader.clone()))
                .map_err(e("cmd_vel reader"))?,
            status: node
                .create_subscription(&ts, Some(reader.clone()))
                .map_err(e("status reader"))?,
            cmd_vel_in: node
                .create_publisher(&tin, Some(writer.clone()))
                .map_err(e("cmd_vel_in writer"))?,
            mode: node
                .create_publisher(&tm, Some(writer.clone()))
                .map_err(e("mode writer"))?,
            _node: node,
            _context: context,
        })
    }

    /// Sends a Twist on `<ns>/cmd_vel_in`; false if the writer refused it.
    pub fn send_twist(&self, twist: Twist) -> bool {
        self.cmd_vel_in.publish(twist).is_ok()
    }

    /// Sends a mode (`auto`, `manual`, `stopped`) on `<ns>/mode`.
    pub fn send_mode(&self, mode: &str) -> bool {
        self.mode
            .publish(StringMsg {
                data: mode.to_string(),
            })
            .is_ok()
    }
}

/// The next message on `sub` within `timeout` (polling every 5 ms).
pub fn wait_for<M: 'static + DeserializeOwned>(
    sub: &Subscription<M>,
    timeout: Duration,
) -> Option<M> {
    let end = Instant::now() + timeout;
    loop {
        if let Ok(Some((m, _))) = sub.take() {
            return Some(m);
        }
        if Instant::now() >= end {
            return None;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}
