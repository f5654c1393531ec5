//! The tap behind the real loop: odd-sized pairs in memory, a fixed map; the MCAP file it
//! writes is played back by `McapSource` and must give the very same pairs.

use std::time::Duration;

use camera::replay::MemorySource;
use camera::{FrameSource, GrayFrame, Pacing, StereoPair};
use motor::{MotorSink, NibbleOrder};
use pilot::{Clock, Label, Motors, Options, Perception, run_loop};
use stereo::DisparityMap;
use stereopilot_foxglove::{Error, FoxgloveTap, McapSource, Outputs, partial_path};

const W: usize = 37;
const H: usize = 23;

fn pairs(n: u64) -> Vec<StereoPair> {
    (0..n)
        .map(|i| {
            let l = GrayFrame::from_fn(W, H, |x, y| (x * 7 + y * 3 + i as usize) as u8).unwrap();
            let r =
                GrayFrame::from_fn(W, H, |x, y| (x * 5 + y * 11 + 2 * i as usize) as u8).unwrap();
            StereoPair::new(l, r, Duration::from_millis(40 * i + 3), Duration::ZERO, i).unwrap()
        })
        .collect()
}

struct Fixed(DisparityMap);

impl Perception for Fixed {
    fn perceive(&mut self, _pair: &StereoPair) -> anyhow::Result<f64> {
        Ok(0.0)
    }
    fn map(&self) -> &DisparityMap {
        &self.0
    }
    fn max_disp(&self) -> f32 {
        16.0
    }
    fn images<'a>(&'a self, pair: &'a StereoPair) -> (&'a GrayFrame, &'a GrayFrame) {
        (pair.left(), pair.right())
    }
}

struct Nothing;

impl MotorSink for Nothing {
    fn send(&mut self, _byte: u8) -> Result<(), motor::Error> {
        Ok(())
    }
}

fn run(tap: FoxgloveTap, input: Vec<StereoPair>) {
    let mut motors = Motors::open(
        Box::new(|| Ok(Box::new(Nothing) as Box<dyn MotorSink + Send>)),
        Label::new(NibbleOrder::LeftRight),
        Clock::Wall,
    )
    .unwrap();
    let mut opts = Options::new(NibbleOrder::LeftRight);
    opts.taps.push(Box::new(tap));
    let mut decider = avoid::DecisionParams::default().build().unwrap();
    let map = DisparityMap::from_vec(W, H, vec![3.0; W * H]).unwrap();
    let r = run_loop(
        &mut MemorySource::new(input),
        &mut Fixed(map),
        &mut decider,
        None,
        &mut motors,
        &mut opts,
        &mut |_| {},
    );
    motors.shutdown().unwrap();
    r.unwrap();
}

#[test]
fn a_recording_replays_as_the_same_pairs_with_their_timestamps() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let tap = FoxgloveTap::start(&Outputs {
        mcap: Some(path.clone()),
        settings: "{}".into(),
        ..Default::default()
    })
    .unwrap();
    assert!(
        partial_path(&path).exists(),
        "written under the partial name"
    );
    assert!(!path.exists(), "not under its name before it is complete");
    let input = pairs(9);
    run(tap, input.clone());
    assert!(path.exists() && !partial_path(&path).exists());

    let mut replay = McapSource::open(&path, Pacing::Fastest).unwrap();
    assert_eq!((replay.info().width, replay.info().height), (W, H));
    let mut got = Vec::new();
    while let Some(p) = replay.next_pair(Duration::from_secs(1)).unwrap() {
        got.push(p);
    }
    assert_eq!(got.len(), input.len());
    for (a, b) in input.iter().zip(&got) {
        assert_eq!(a.left(), b.left());
        assert_eq!(a.right(), b.right());
        assert_eq!(a.timestamp(), b.timestamp());
        assert_eq!(a.sequence(), b.sequence());
    }
    assert_eq!(replay.stats().pairs, input.len() as u64);
}

#[test]
fn the_live_server_binds_port_zero_and_reports_its_port() {
    let tap = FoxgloveTap::start(&Outputs {
        live: Some("127.0.0.1:0".into()),
        ..Default::default()
    })
    .unwrap();
    let addr = tap.local_addr().unwrap();
    assert_ne!(addr.port(), 0);
    std::net::TcpStream::connect(addr).expect("the server listens");
    run(tap, pairs(3));
}

/// The topics a Foxglove WebSocket client is told of on connecting.
fn advertised(addr: std::net::SocketAddr) -> Vec<String> {
    use tungstenite::client::IntoClientRequest;
    let mut request = format!("ws://{addr}").into_client_request().unwrap();
    request
        .headers_mut()
        .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut ws, _) = tungstenite::connect(request).expect("a WebSocket handshake");
    if let tungstenite::stream::MaybeTlsStream::Plain(s) = ws.get_ref() {
        s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    }
    loop {
        let text = match ws.read().expect("the server's messages") {
            tungstenite::Message::Text(t) => t,
            _ => continue,
        };
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        if v["op"] == "advertise" {
            let mut topics: Vec<String> = v["channels"]
                .as_array()
                .unwrap()
                .iter()
                .map(|c| c["topic"].as_str().unwrap().to_string())
                .collect();
            topics.sort_unstable();
            return topics;
        }
    }
}

#[test]
fn a_run_advertises_no_world() {
    let tap = FoxgloveTap::start(&Outputs {
        live: Some("127.0.0.1:0".into()),
        ..Default::default()
    })
    .unwrap();
    let topics = advertised(tap.local_addr().unwrap());
    for t in [
        "/left",
        "/right",
        "/disparity",
        "/decision",
        "/motor",
        "/status",
        "/tf",
    ] {
        assert!(topics.iter().any(|x| x == t), "{t} in {topics:?}");
    }
    // The world is the simulator's: `with_sim` adds its channel.
    assert!(!topics.iter().any(|x| x == "/world"), "{topics:?}");
}

#[test]
fn bad_outputs_are_refused_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let refuse = |o: Outputs| FoxgloveTap::start(&o).err().expect("refused");
    let e = refuse(Outputs {
        live: Some("localhost".into()),
        ..Default::default()
    });
    assert!(matches!(e, Error::BadAddress(_)), "{e}");
    let exists = dir.path().join("old.mcap");
    std::fs::write(&exists, b"keep").unwrap();
    for (path, why) in [
        (dir.path().join("run.txt"), ".mcap"),
        (exists.clone(), "already exists"),
        (dir.path().join("no/such/run.mcap"), "folder does not exist"),
    ] {
        let e = refuse(Outputs {
            mcap: Some(path),
            ..Default::default()
        });
        assert!(e.to_string().contains(why), "{e}");
    }
    assert_eq!(std::fs::read(&exists).unwrap(), b"keep");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn a_file_that_is_no_recording_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("x.mcap");
    std::fs::write(&path, b"not an mcap file at all").unwrap();
    assert!(McapSource::open(&path, Pacing::Fastest).is_err());
}
