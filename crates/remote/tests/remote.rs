//! The remote over loopback with real clients, in front of the real loop: paced synthetic
//! pairs, a fixed map (far, or near in the middle), motors that keep every byte.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use camera::{FrameSource, GrayFrame, SourceError, SourceInfo, StereoPair};
use motor::{Command, MotorSink, NibbleOrder, STOP_BYTE};
use pilot::{Clock, CommandInput, Label, Motors, Options, Perception, run_loop};
use remote::{Config, Remote};
use stereo::DisparityMap;
use stereopilot_io::RgbImage;
use tungstenite::{Message, WebSocket};

const W: usize = 64;
const H: usize = 48;
const MAX_DISP: f32 = 16.0;
const TOKEN: &str = "0123456789abcdef0123456789abcdef";

/// Pairs every 20 ms until told to stop; none while paused (a stalled camera).
struct Paced {
    n: u64,
    stop: Arc<AtomicBool>,
    paused: Arc<AtomicBool>,
}

impl FrameSource for Paced {
    fn next_pair(&mut self, timeout: Duration) -> Result<Option<StereoPair>, SourceError> {
        std::thread::sleep(Duration::from_millis(20).min(timeout));
        if self.stop.load(Ordering::SeqCst) {
            return Ok(None);
        }
        if self.paused.load(Ordering::SeqCst) {
            return Err(SourceError::Timeout { waited: timeout });
        }
        let f = GrayFrame::new(W, H, vec![(self.n % 200) as u8; W * H]).unwrap();
        let p = StereoPair::new(
            f.clone(),
            f,
            Duration::from_millis(self.n * 20),
            Duration::ZERO,
            self.n,
        )
        .unwrap();
        self.n += 1;
        Ok(Some(p))
    }

    fn info(&self) -> SourceInfo {
        SourceInfo {
            description: "paced test pairs".into(),
            width: W,
            height: H,
            nominal_fps: Some(50.0),
            details: Vec::new(),
        }
    }
}

/// A map far everywhere, or near in the middle third when `near` is set.
struct Fixed {
    near: Arc<AtomicBool>,
    map: DisparityMap,
}

impl Perception for Fixed {
    fn perceive(&mut self, _pair: &StereoPair) -> anyhow::Result<f64> {
        let near = self.near.load(Ordering::SeqCst);
        let mut data = vec![2.0f32; W * H];
        if near {
            for y in 0..H {
                for x in W / 3..2 * W / 3 {
                    data[y * W + x] = 15.0;
                }
            }
        }
        self.map = DisparityMap::from_vec(W, H, data).unwrap();
        Ok(0.0)
    }
    fn map(&self) -> &DisparityMap {
        &self.map
    }
    fn max_disp(&self) -> f32 {
        MAX_DISP
    }
    fn images<'a>(&'a self, pair: &'a StereoPair) -> (&'a GrayFrame, &'a GrayFrame) {
        (pair.left(), pair.right())
    }
}

#[derive(Clone, Default)]
struct Kept(Arc<Mutex<Vec<(Instant, u8)>>>);

impl MotorSink for Kept {
    fn send(&mut self, byte: u8) -> Result<(), motor::Error> {
        self.0.lock().unwrap().push((Instant::now(), byte));
        Ok(())
    }
}

impl Kept {
    /// The loop's bytes since `t` (the keepalive's resends included).
    fn since(&self, t: Instant) -> Vec<u8> {
        let b = self.0.lock().unwrap();
        b.iter()
            .filter(|(at, _)| *at >= t)
            .map(|&(_, v)| v)
            .collect()
    }
}

struct Rig {
    remote: Remote,
    command: CommandInput,
    sink: Kept,
    near: Arc<AtomicBool>,
    stop: Arc<AtomicBool>,
    paused: Arc<AtomicBool>,
    lines: Arc<Mutex<Vec<String>>>,
    thread: Option<JoinHandle<anyhow::Result<()>>>,
}

impl Rig {
    fn start() -> Rig {
        Rig::start_with(None)
    }

    fn start_with(tls: Option<Arc<rustls::ServerConfig>>) -> Rig {
        let command = CommandInput::default();
        let lines = Arc::new(Mutex::new(Vec::new()));
        let theirs = lines.clone();
        let remote = Remote::start(
            Config {
                addr: "127.0.0.1:0".parse().unwrap(),
                token: TOKEN.into(),
                fps: 20.0,
                tls,
                fingerprint: None,
            },
            command.clone(),
            move |l| theirs.lock().unwrap().push(l.to_string()),
        )
        .unwrap();
        let tap = remote
            .tap(|f| {
                let rgb = |g: &GrayFrame| RgbImage::new(g.width(), g.height());
                [
                    rgb(&f.left),
                    rgb(&f.right),
                    stereopilot_io::colorize(&f.map, f.max_disp),
                ]
            })
            .unwrap();
        let sink = Kept::default();
        let near = Arc::new(AtomicBool::new(false));
        let stop = Arc::new(AtomicBool::new(false));
        let paused = Arc::new(AtomicBool::new(false));
        let (s, n, st, c) = (sink.clone(), near.clone(), stop.clone(), command.clone());
        let p = paused.clone();
        let thread = std::thread::spawn(move || {
            let mut motors = Motors::open(
                Box::new(move || Ok(Box::new(s.clone()) as Box<dyn MotorSink + Send>)),
                Label::new(NibbleOrder::LeftRight),
                Clock::Wall,
            )?;
            let mut opts = Options::new(NibbleOrder::LeftRight);
            opts.taps.push(Box::new(tap));
            opts.command = Some(c);
            let mut decider = avoid::DecisionParams::default().build()?;
            let r = run_loop(
                &mut Paced {
                    n: 0,
                    stop: st,
                    paused: p,
                },
                &mut Fixed {
                    near: n,
                    map: DisparityMap::new(W, H),
                },
                &mut decider,
                None,
                &mut motors,
                &mut opts,
                &mut |_| {},
            );
            motors.shutdown()?;
            r.map(|_| ())
        });
        Rig {
            remote,
            command,
            sink,
            near,
            stop,
            paused,
            lines,
            thread: Some(thread),
        }
    }

    fn addr(&self) -> SocketAddr {
        self.remote.local_addr()
    }

    fn ws(&self) -> WebSocket<TcpStream> {
        let stream = TcpStream::connect(self.addr()).unwrap();
        stream
            .set_read_timeout(Some(Duration::from_secs(5)))
            .unwrap();
        let url = format!("ws://{}/ws?token={TOKEN}", self.addr());
        let (ws, _) = tungstenite::client(url, stream).unwrap();
        ws
    }

    /// Ends the loop; its result.
    fn finish(mut self) -> anyhow::Result<()> {
        self.stop.store(true, Ordering::SeqCst);
        self.thread.take().unwrap().join().unwrap()
    }
}

/// The reply of a GET: status line and body prefix.
fn get(addr: SocketAddr, target: &str, headers: &str) -> (String, Vec<u8>) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    write!(s, "GET {target} HTTP/1.1\r\nHost: test\r\n{headers}\r\n").unwrap();
    let mut r = BufReader::new(s);
    let mut status = String::new();
    r.read_line(&mut status).unwrap();
    let mut rest = Vec::new();
    let _ = r.take(1 << 16).read_to_end(&mut rest);
    (status.trim().to_string(), rest)
}

fn next_json(ws: &mut WebSocket<TcpStream>, kind: &str) -> serde_json::Value {
    let until = Instant::now() + Duration::from_secs(5);
    while Instant::now() < until {
        if let Message::Text(t) = ws.read().unwrap() {
            let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
            if v["t"] == kind {
                return v;
            }
        }
    }
    panic!("no {kind} message within 5 s");
}

/// The first status (within 5 s) for which `pred` holds: older ones may be queued.
fn status_where(
    ws: &mut WebSocket<TcpStream>,
    pred: impl Fn(&serde_json::Value) -> bool,
) -> serde_json::Value {
    let until = Instant::now() + Duration::from_secs(5);
    while Instant::now() < until {
        let v = next_json(ws, "status");
        if pred(&v) {
            return v;
        }
    }
    panic!("no such status within 5 s");
}

fn say(ws: &mut WebSocket<TcpStream>, v: serde_json::Value) {
    ws.send(Message::text(v.to_string())).unwrap();
}

/// Sends `left, right` at 10 Hz for `for_`.
fn drive(ws: &mut WebSocket<TcpStream>, left: i8, right: i8, for_: Duration) {
    let until = Instant::now() + for_;
    while Instant::now() < until {
        say(
            ws,
            serde_json::json!({"t": "drive", "left": left, "right": right}),
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn byte(l: i8, r: i8) -> u8 {
    Command::new(l.into(), r.into())
        .unwrap()
        .encode(NibbleOrder::LeftRight)
}

#[test]
fn every_request_needs_the_token_and_failures_are_rate_limited() {
    let rig = Rig::start();
    let a = rig.addr();
    assert!(get(a, "/", "").0.contains("401"), "no token");
    assert!(get(a, "/stream/left.mjpg", "").0.contains("401"));
    assert!(get(a, "/?token=wrong", "").0.contains("401"));
    let (status, body) = get(a, &format!("/?token={TOKEN}"), "");
    assert!(status.contains("200"), "{status}");
    let body = String::from_utf8_lossy(&body);
    assert!(
        body.contains("Set-Cookie: stereopilot="),
        "the page sets the cookie"
    );
    assert!(body.contains("<title>stereopilot remote</title>"));
    // The cookie alone is enough afterwards.
    let cookie = format!("Cookie: stereopilot={TOKEN}\r\n");
    assert!(get(a, "/", &cookie).0.contains("200"));
    // A burst of failures: refused for a while, even with the token; logged once.
    for _ in 0..remote::MAX_FAILURES {
        get(a, "/?token=guess", "");
    }
    assert!(get(a, &format!("/?token={TOKEN}"), "").0.contains("429"));
    let logged = rig
        .lines
        .lock()
        .unwrap()
        .iter()
        .filter(|l| l.contains("token"))
        .count();
    assert_eq!(logged, 1, "{:?}", rig.lines.lock().unwrap());
    rig.finish().unwrap();
}

#[test]
fn the_streams_are_jpegs_of_the_views_and_status_messages_arrive() {
    let rig = Rig::start();
    let mut s = TcpStream::connect(rig.addr()).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    write!(
        s,
        "GET /stream/disparity.mjpg?token={TOKEN} HTTP/1.1\r\nHost: t\r\n\r\n"
    )
    .unwrap();
    let mut r = BufReader::new(s);
    let mut line = String::new();
    r.read_line(&mut line).unwrap();
    assert!(line.contains("200"), "{line}");
    let mut multipart = false;
    loop {
        line.clear();
        r.read_line(&mut line).unwrap();
        multipart |= line.contains("multipart/x-mixed-replace");
        if line == "\r\n" {
            break;
        }
    }
    assert!(multipart);
    for _ in 0..2 {
        // A part: boundary, headers with the length, the JPEG.
        let mut len = 0;
        loop {
            line.clear();
            r.read_line(&mut line).unwrap();
            if let Some(v) = line.strip_prefix("Content-Length: ") {
                len = v.trim().parse().unwrap();
            }
            if line == "\r\n" && len > 0 {
                break;
            }
        }
        let mut jpeg = vec![0; len];
        r.read_exact(&mut jpeg).unwrap();
        let mut d = zune_jpeg::JpegDecoder::new(std::io::Cursor::new(&jpeg));
        d.decode_headers().unwrap();
        let info = d.info().unwrap();
        assert_eq!((info.width as usize, info.height as usize), (W, H));
    }
    let mut ws = rig.ws();
    let hello = next_json(&mut ws, "hello");
    assert_eq!(hello["expiry_ms"], 300);
    let st = next_json(&mut ws, "status");
    assert_eq!(st["mode"], "auto");
    assert_eq!(st["decision"], "forward");
    assert_eq!(st["you_drive"], false);
    assert_eq!(st["health"], "running");
    // A stalled camera sends no frames: the page still hears of it, and of it ending.
    rig.paused.store(true, Ordering::SeqCst);
    let st = status_where(&mut ws, |s| s["health"] != "running");
    assert_eq!(st["health"], "stalled");
    assert_eq!(
        (&st["sent"], &st["left"], &st["right"]),
        (&"stop".into(), &0.into(), &0.into())
    );
    rig.paused.store(false, Ordering::SeqCst);
    status_where(&mut ws, |s| s["health"] == "running");
    rig.finish().unwrap();
}

#[test]
fn a_manual_command_drives_expires_and_a_dropped_driver_stops() {
    let rig = Rig::start();
    let mut ws = rig.ws();
    say(&mut ws, serde_json::json!({"t": "take"}));
    assert_eq!(next_json(&mut ws, "control")["you_drive"], true);
    say(&mut ws, serde_json::json!({"t": "mode", "mode": "manual"}));
    let t = Instant::now();
    drive(&mut ws, 3, -2, Duration::from_millis(600));
    assert!(
        rig.sink.since(t).contains(&byte(3, -2)),
        "the command reached the motors"
    );
    // Silence: within the expiry (300 ms) and a frame, only stop goes out.
    std::thread::sleep(Duration::from_millis(400));
    let t = Instant::now();
    std::thread::sleep(Duration::from_millis(300));
    let after = rig.sink.since(t);
    assert!(
        !after.is_empty() && after.iter().all(|&b| b == STOP_BYTE),
        "{after:02x?}"
    );
    // Driving again, then the connection drops: stopped, and the robot stays stopped.
    drive(&mut ws, 3, 3, Duration::from_millis(300));
    drop(ws);
    std::thread::sleep(Duration::from_millis(500));
    assert_eq!(rig.command.mode(), pilot::Mode::Stopped);
    let t = Instant::now();
    std::thread::sleep(Duration::from_millis(300));
    assert!(rig.sink.since(t).iter().all(|&b| b == STOP_BYTE));
    rig.finish().unwrap();
}

#[test]
fn a_second_client_watches_and_the_guard_cuts_forward_near_an_obstacle() {
    let rig = Rig::start();
    let mut driver = rig.ws();
    let mut other = rig.ws();
    say(&mut driver, serde_json::json!({"t": "take"}));
    assert_eq!(next_json(&mut driver, "control")["you_drive"], true);
    say(&mut other, serde_json::json!({"t": "take"}));
    assert!(
        next_json(&mut other, "error")["error"]
            .as_str()
            .unwrap()
            .contains("another client")
    );
    say(
        &mut other,
        serde_json::json!({"t": "mode", "mode": "stopped"}),
    );
    assert!(
        next_json(&mut other, "error")["error"]
            .as_str()
            .unwrap()
            .contains("watching")
    );
    assert_eq!(
        rig.command.mode(),
        pilot::Mode::Auto,
        "the watcher changed nothing"
    );
    let st = next_json(&mut other, "status");
    assert_eq!(
        (st["you_drive"].clone(), st["driven"].clone()),
        (false.into(), true.into())
    );

    // Something near in the middle: forward is cut to a turn in place, and it says so.
    rig.near.store(true, Ordering::SeqCst);
    say(
        &mut driver,
        serde_json::json!({"t": "mode", "mode": "manual"}),
    );
    let t = Instant::now();
    drive(&mut driver, 5, 3, Duration::from_millis(600));
    let sent = rig.sink.since(t);
    assert!(!sent.contains(&byte(5, 3)), "{sent:02x?}");
    assert!(sent.contains(&byte(1, -1)), "{sent:02x?}");
    let st = status_where(&mut driver, |s| {
        s["mode"] == "manual" && s["expired"] == false
    });
    assert_eq!(
        (st["guard"].clone(), st["guard_cut"].clone()),
        (true.into(), true.into()),
        "{st}"
    );
    // Turned off from the page: the speeds go through.
    say(&mut driver, serde_json::json!({"t": "guard", "on": false}));
    std::thread::sleep(Duration::from_millis(100));
    let t = Instant::now();
    drive(&mut driver, 5, 3, Duration::from_millis(400));
    assert!(rig.sink.since(t).contains(&byte(5, 3)));
    rig.finish().unwrap();
}

#[test]
fn malformed_and_oversized_messages_are_refused_and_the_loop_goes_on() {
    let rig = Rig::start();
    let mut ws = rig.ws();
    ws.send(Message::text("{not json")).unwrap();
    assert_eq!(next_json(&mut ws, "error")["error"], "not JSON");
    say(&mut ws, serde_json::json!({"t": "take"}));
    next_json(&mut ws, "control");
    say(
        &mut ws,
        serde_json::json!({"t": "drive", "left": 99, "right": 0}),
    );
    assert!(
        next_json(&mut ws, "error")["error"]
            .as_str()
            .unwrap()
            .contains("-8..7")
    );
    say(&mut ws, serde_json::json!({"t": "fly"}));
    assert_eq!(next_json(&mut ws, "error")["error"], "unknown message");
    // Still connected and served.
    next_json(&mut ws, "status");
    // Too big: the connection is closed.
    let big = "x".repeat(remote::MAX_MESSAGE + 1);
    let _ = ws.send(Message::text(big));
    let until = Instant::now() + Duration::from_secs(5);
    let closed = loop {
        match ws.read() {
            Ok(Message::Close(_)) | Err(_) => break true,
            Ok(_) if Instant::now() > until => break false,
            Ok(_) => {}
        }
    };
    assert!(closed, "an oversized message closes the connection");
    // The loop and the server go on: a new client gets fresh status.
    let mut again = rig.ws();
    let a = next_json(&mut again, "status")["sequence"]
        .as_u64()
        .unwrap();
    let b = next_json(&mut again, "status")["sequence"]
        .as_u64()
        .unwrap();
    assert!(b > a);
    rig.finish().unwrap();
}

#[test]
fn over_https_with_the_generated_certificate() {
    let dir = tempfile::tempdir().unwrap();
    let addr: SocketAddr = "127.0.0.1:0".parse().unwrap();
    let names = remote::tls::names_for(addr);
    let id = remote::tls::load_or_create(dir.path(), &names).unwrap();
    assert!(id.created);
    assert_eq!(id.fingerprint.len(), 32 * 3 - 1, "{}", id.fingerprint);
    // Kept: the second start loads the same one.
    let again = remote::tls::load_or_create(dir.path(), &names).unwrap();
    assert!(!again.created);
    assert_eq!(again.fingerprint, id.fingerprint);
    // The key is its owner's only.
    use std::os::unix::fs::PermissionsExt;
    let mode = std::fs::metadata(dir.path().join("remote-key.pem"))
        .unwrap()
        .permissions()
        .mode();
    assert_eq!(mode & 0o077, 0, "{mode:o}");
    // Another address: a new certificate that names it.
    let moved = remote::tls::load_or_create(
        dir.path(),
        &[names.clone(), vec!["10.1.2.3".into()]].concat(),
    )
    .unwrap();
    assert!(moved.created);
    assert_ne!(moved.fingerprint, id.fingerprint);

    let rig = Rig::start_with(Some(remote::tls::server_config(&moved).unwrap()));
    assert!(rig.remote.url("127.0.0.1").starts_with("https://"));
    // A client that trusts the certificate (as a phone does once told to).
    let mut roots = rustls::RootCertStore::empty();
    use rustls::pki_types::pem::PemObject;
    roots
        .add(rustls::pki_types::CertificateDer::from_pem_slice(moved.cert_pem.as_bytes()).unwrap())
        .unwrap();
    #[allow(deprecated)]
    let provider = Arc::new(rustls::crypto::ring::default_provider());
    let config = Arc::new(
        rustls::ClientConfig::builder_with_provider(provider)
            .with_safe_default_protocol_versions()
            .unwrap()
            .with_root_certificates(roots)
            .with_no_client_auth(),
    );
    let connect = || {
        let tcp = TcpStream::connect(rig.addr()).unwrap();
        tcp.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        let name = rustls::pki_types::ServerName::try_from("127.0.0.1").unwrap();
        rustls::StreamOwned::new(
            rustls::ClientConnection::new(config.clone(), name).unwrap(),
            tcp,
        )
    };
    let mut s = connect();
    write!(s, "GET /?token={TOKEN} HTTP/1.1\r\nHost: t\r\n\r\n").unwrap();
    let mut head = String::new();
    BufReader::new(&mut s).read_line(&mut head).unwrap();
    assert!(head.contains("200"), "{head}");
    let (mut ws, _) =
        tungstenite::client(format!("ws://{}/ws?token={TOKEN}", rig.addr()), connect()).unwrap();
    let until = Instant::now() + Duration::from_secs(5);
    let mut status = false;
    while !status && Instant::now() < until {
        if let Message::Text(t) = ws.read().unwrap() {
            status = t.as_str().contains("\"t\":\"status\"");
        }
    }
    assert!(status, "status over wss");
    // A plain-HTTP request to the HTTPS port gets nothing served.
    let mut plain = TcpStream::connect(rig.addr()).unwrap();
    plain
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    write!(plain, "GET /?token={TOKEN} HTTP/1.1\r\nHost: t\r\n\r\n").unwrap();
    let mut reply = Vec::new();
    let _ = plain.read_to_end(&mut reply);
    assert!(!String::from_utf8_lossy(&reply).contains("200 OK"));
    rig.finish().unwrap();
}
