//! The phone remote: a page served by stereopilot itself with the left, right and disparity
//! views live (MJPEG) and a WebSocket for the status line and for driving, through the
//! loop's [`CommandInput`] (which owns expiry and the guard).
//!
//! * **Pairing.** Every request needs the token, in the URL (`?token=`, as printed and in
//!   the QR code) or in the cookie the page's first request sets; compared in constant
//!   time. Failed attempts are logged once per burst, and after [`MAX_FAILURES`] within
//!   [`FAILURE_WINDOW`] every request is refused (429) until the window has passed.
//! * **One driver.** A client takes control with `{"t":"take"}`; the others watch. Another
//!   client can take over only once the driver released, disconnected or sent nothing for
//!   [`DRIVER_TIMEOUT`]. When a driver in manual mode disconnects, the robot stops.
//! * **Commands** are small JSON messages ([`MAX_MESSAGE`] bytes at most; a bigger one
//!   closes the connection, a malformed one gets an error reply): `take`, `release`,
//!   `{"t":"mode","mode":"auto"|"manual"|"stopped"}`, `{"t":"drive","left":L,"right":R}`
//!   (wheel speeds -8..7, held for the command input's expiry) and
//!   `{"t":"guard","on":BOOL}`.
//! * **Frames** come from the loop through a [`pilot::Detached`] tap at a capped rate; a
//!   slow client gets the newest frame when it is ready for one, never a queue.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, PoisonError};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use pilot::{CommandInput, Mode, Snapshot};
use serde_json::{Value, json};
use stereopilot_io::RgbImage;

/// Failed attempts within [`FAILURE_WINDOW`] after which every request is refused.
pub const MAX_FAILURES: usize = 10;
/// See [`MAX_FAILURES`].
pub const FAILURE_WINDOW: Duration = Duration::from_secs(10);
/// A driver silent this long may be taken over.
pub const DRIVER_TIMEOUT: Duration = Duration::from_secs(5);
/// The largest WebSocket message accepted, bytes.
pub const MAX_MESSAGE: usize = 4096;
/// Connections served at once; more are refused (503).
pub const MAX_CONNECTIONS: usize = 32;
/// The largest request head accepted, bytes.
const MAX_HEAD: usize = 8192;
const COOKIE: &str = "stereopilot";

const PAGE: &str = include_str!("page.html");

pub mod tls;

/// A client connection: plain TCP or TLS over it.
trait Conn: Read + Write + Send {
    fn tcp(&self) -> &TcpStream;
}

impl Conn for TcpStream {
    fn tcp(&self) -> &TcpStream {
        self
    }
}

impl Conn for rustls::StreamOwned<rustls::ServerConnection, TcpStream> {
    fn tcp(&self) -> &TcpStream {
        &self.sock
    }
}

/// The three views of one frame, encoded.
#[derive(Debug, Clone, Default)]
struct Views {
    sequence: u64,
    jpeg: [Arc<Vec<u8>>; 3],
}

/// Where the failed attempts stand.
#[derive(Debug, Default)]
struct Failures {
    times: Vec<Instant>,
    logged: bool,
}

#[derive(Debug, Default)]
struct Driver {
    id: Option<u64>,
    last: Option<Instant>,
}

struct Shared {
    token: String,
    tls: Option<Arc<rustls::ServerConfig>>,
    page: String,
    command: CommandInput,
    views: Mutex<Views>,
    ready: Condvar,
    /// The newest frame's status message, with a count of the frames so far.
    status: Mutex<(u64, Value)>,
    driver: Mutex<Driver>,
    failures: Mutex<Failures>,
    next_id: AtomicU64,
    connections: AtomicUsize,
    /// WebSocket sessions open: without any, no status message is made.
    watchers: AtomicUsize,
    stop: AtomicBool,
    log: Box<dyn Fn(&str) + Send + Sync>,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The remote's settings.
pub struct Config {
    /// Where to listen.
    pub addr: SocketAddr,
    /// The pairing token.
    pub token: String,
    /// Views per second at most (the loop's clock).
    pub fps: f32,
    /// HTTPS with these settings ([`tls::server_config`]); plain HTTP when `None`.
    pub tls: Option<Arc<rustls::ServerConfig>>,
    /// The certificate's fingerprint, shown on the page.
    pub fingerprint: Option<String>,
}

/// A running remote server.
pub struct Remote {
    shared: Arc<Shared>,
    addr: SocketAddr,
    fps: f32,
    thread: Option<std::thread::JoinHandle<()>>,
}

/// A random token of 16 bytes in hex, from the operating system's generator.
pub fn random_token() -> Result<String> {
    let mut bytes = [0u8; 16];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut bytes))
        .context("reading /dev/urandom for the pairing token")?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

/// Equal in time independent of where they differ (lengths are not secret).
fn same(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

impl Remote {
    /// Listens on `config.addr` and serves clients on threads of their own; manual
    /// commands go to `command`. `log` gets one line per event worth telling (a client
    /// took control, a burst of failed attempts).
    pub fn start(
        config: Config,
        command: CommandInput,
        log: impl Fn(&str) + Send + Sync + 'static,
    ) -> Result<Self> {
        if config.token.is_empty() {
            anyhow::bail!("the remote's token must not be empty");
        }
        if !(config.fps.is_finite() && config.fps > 0.0) {
            anyhow::bail!(
                "the remote's frame rate must be positive, got {}",
                config.fps
            );
        }
        let listener = TcpListener::bind(config.addr)
            .with_context(|| format!("listening on {} for the remote", config.addr))?;
        let addr = listener.local_addr()?;
        let shared = Arc::new(Shared {
            token: config.token,
            tls: config.tls,
            page: PAGE.replace(
                "{{FINGERPRINT}}",
                config
                    .fingerprint
                    .as_deref()
                    .unwrap_or("(none: this page is plain HTTP)"),
            ),
            command,
            views: Mutex::new(Views::default()),
            ready: Condvar::new(),
            status: Mutex::new((0, Value::Null)),
            driver: Mutex::new(Driver::default()),
            failures: Mutex::new(Failures::default()),
            next_id: AtomicU64::new(1),
            connections: AtomicUsize::new(0),
            watchers: AtomicUsize::new(0),
            stop: AtomicBool::new(false),
            log: Box::new(log),
        });
        let theirs = shared.clone();
        let thread = std::thread::Builder::new()
            .name("remote".into())
            .spawn(move || accept(listener, theirs))?;
        Ok(Self {
            shared,
            addr,
            fps: config.fps,
            thread: Some(thread),
        })
    }

    /// The address it listens on (the port chosen when port 0 was asked for).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// The page's address with the token, for `host`.
    pub fn url(&self, host: &str) -> String {
        let scheme = if self.shared.tls.is_some() {
            "https"
        } else {
            "http"
        };
        format!(
            "{scheme}://{host}:{}/?token={}",
            self.addr.port(),
            self.shared.token
        )
    }

    /// The loop tap that feeds the page: the status of every frame while a page is
    /// connected (cheap, on the loop's thread), and the views, which `render` turns a frame into (left, right, disparity) on
    /// a thread of their own, at most `fps` times a second.
    pub fn tap(
        &self,
        mut render: impl FnMut(&Snapshot) -> [RgbImage; 3] + Send + 'static,
    ) -> Result<RemoteTap> {
        let shared = self.shared.clone();
        let every = Duration::from_secs_f32(1.0 / self.fps);
        let views = pilot::Detached::spawn("remote views", every, move |f| {
            let pictures = render(&f);
            let mut jpeg: [Arc<Vec<u8>>; 3] = Default::default();
            for (out, p) in jpeg.iter_mut().zip(&pictures) {
                *out = Arc::new(encode_jpeg(p)?);
            }
            let mut v = lock(&shared.views);
            *v = Views {
                sequence: f.sequence + 1,
                jpeg,
            };
            shared.ready.notify_all();
            Ok(())
        })?;
        Ok(RemoteTap {
            shared: self.shared.clone(),
            views,
            rate: Rate::default(),
            health: pilot::Health::Running,
        })
    }
}

/// The remote's loop tap ([`Remote::tap`]).
pub struct RemoteTap {
    shared: Arc<Shared>,
    views: pilot::Detached,
    rate: Rate,
    health: pilot::Health,
}

impl pilot::Tap for RemoteTap {
    fn frame(&mut self, f: &pilot::FrameReport<'_>) -> Result<()> {
        let fps = self.rate.tick(f.now);
        if self.shared.watchers.load(Ordering::Relaxed) > 0 {
            let value = status(f, fps);
            let mut st = lock(&self.shared.status);
            st.0 += 1;
            st.1 = value;
        }
        self.views.frame(f)
    }

    /// A stall or a lost camera goes out at once (no frame would carry it): the last
    /// status with the motors stopped and the health.
    fn tick(&mut self, t: &pilot::Tick) -> Result<()> {
        if t.health == self.health {
            return Ok(());
        }
        self.health = t.health;
        if t.health != pilot::Health::Running && self.shared.watchers.load(Ordering::Relaxed) > 0 {
            let mut st = lock(&self.shared.status);
            if !st.1.is_object() {
                st.1 = json!({"t": "status"});
            }
            st.1["health"] = json!(t.health.as_str());
            st.1["sent"] = json!("stop");
            st.1["left"] = json!(0);
            st.1["right"] = json!(0);
            st.1["fps"] = json!(0.0);
            st.0 += 1;
        }
        Ok(())
    }

    fn finish(&mut self) -> Result<()> {
        self.views.finish()
    }
}

impl Drop for Remote {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        self.shared.ready.notify_all();
        // Wake the accept loop.
        let _ = TcpStream::connect_timeout(&self.addr, Duration::from_millis(200));
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Frames per second of the loop's clock, over the last second.
#[derive(Default)]
struct Rate {
    times: std::collections::VecDeque<Duration>,
}

impl Rate {
    fn tick(&mut self, now: Duration) -> f64 {
        self.times.push_back(now);
        while self
            .times
            .front()
            .is_some_and(|&t| now.saturating_sub(t) > Duration::from_secs(1))
        {
            self.times.pop_front();
        }
        let span = now
            .saturating_sub(*self.times.front().unwrap_or(&now))
            .as_secs_f64();
        if self.times.len() < 2 || span <= 0.0 {
            0.0
        } else {
            (self.times.len() - 1) as f64 / span
        }
    }
}

fn encode_jpeg(p: &RgbImage) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    let (w, h) = (
        u16::try_from(p.width).context("view too wide for JPEG")?,
        u16::try_from(p.height).context("view too tall for JPEG")?,
    );
    jpeg_encoder::Encoder::new(&mut out, 80)
        .encode(&p.data, w, h, jpeg_encoder::ColorType::Rgb)
        .context("encoding a view as JPEG")?;
    Ok(out)
}

fn status(f: &pilot::FrameReport<'_>, fps: f64) -> Value {
    json!({
        "t": "status",
        "health": "running",
        "sequence": f.pair.sequence(),
        "fps": (fps * 10.0).round() / 10.0,
        "latency_ms": (f.latency_ms * 100.0).round() / 100.0,
        "match_ms": (f.match_ms * 100.0).round() / 100.0,
        "decision": f.outcome.decision.as_str(),
        "reason": f.outcome.reason.as_str(),
        "sent": f.label,
        "left": f.sent.speeds.left,
        "right": f.sent.speeds.right,
        "mode": f.sent.mode.as_str(),
        "guard": f.sent.guard.on,
        "guard_cut": f.sent.guard.cut,
        "expired": f.sent.expired,
    })
}

fn accept(listener: TcpListener, shared: Arc<Shared>) {
    for stream in listener.incoming() {
        if shared.stop.load(Ordering::SeqCst) {
            return;
        }
        let Ok(stream) = stream else { continue };
        if shared.connections.fetch_add(1, Ordering::SeqCst) >= MAX_CONNECTIONS {
            shared.connections.fetch_sub(1, Ordering::SeqCst);
            let mut s = stream;
            let _ = respond(
                &mut s,
                "503 Service Unavailable",
                "text/plain",
                b"busy\n",
                &[],
            );
            continue;
        }
        let theirs = shared.clone();
        let spawned = std::thread::Builder::new()
            .name("remote client".into())
            .spawn(move || {
                let peer = stream.peer_addr().ok();
                let conn: Option<Box<dyn Conn>> = match &theirs.tls {
                    None => Some(Box::new(stream)),
                    Some(cfg) => rustls::ServerConnection::new(cfg.clone())
                        .ok()
                        .map(|c| Box::new(rustls::StreamOwned::new(c, stream)) as Box<dyn Conn>),
                };
                if let Some(conn) = conn {
                    let _ = serve(conn, peer, &theirs);
                }
                theirs.connections.fetch_sub(1, Ordering::SeqCst);
            });
        if spawned.is_err() {
            // Out of threads: the connection is dropped, and not counted.
            shared.connections.fetch_sub(1, Ordering::SeqCst);
        }
    }
}

fn respond(
    s: &mut (impl Write + ?Sized),
    status: &str,
    kind: &str,
    body: &[u8],
    extra: &[String],
) -> std::io::Result<()> {
    let mut head = format!(
        "HTTP/1.1 {status}\r\nContent-Type: {kind}\r\nContent-Length: {}\r\nCache-Control: no-store\r\nConnection: close\r\n",
        body.len()
    );
    for e in extra {
        head.push_str(e);
        head.push_str("\r\n");
    }
    head.push_str("\r\n");
    s.write_all(head.as_bytes())?;
    s.write_all(body)?;
    s.flush()
}

/// One request's head.
struct Request {
    path: String,
    query: String,
    headers: Vec<(String, String)>,
}

impl Request {
    fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(n, _)| n.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }

    fn param(&self, name: &str) -> Option<&str> {
        self.query
            .split('&')
            .filter_map(|kv| kv.split_once('='))
            .find(|(k, _)| *k == name)
            .map(|(_, v)| v)
    }

    fn cookie(&self) -> Option<&str> {
        self.header("cookie")?
            .split(';')
            .filter_map(|kv| kv.trim().split_once('='))
            .find(|(k, _)| *k == COOKIE)
            .map(|(_, v)| v)
    }
}

/// Reads a request head (up to the blank line, at most [`MAX_HEAD`] bytes); also returns
/// the bytes read past it.
fn read_head(r: &mut dyn Conn) -> Result<Option<(Request, Vec<u8>)>> {
    let mut raw = Vec::new();
    let mut chunk = [0u8; 1024];
    let end = loop {
        let n = r.read(&mut chunk)?;
        if n == 0 {
            return Ok(None);
        }
        let from = raw.len().saturating_sub(3);
        raw.extend_from_slice(&chunk[..n]);
        if let Some(i) = raw[from..].windows(4).position(|w| w == b"\r\n\r\n") {
            break from + i + 4;
        }
        if raw.len() > MAX_HEAD {
            anyhow::bail!("request head over {MAX_HEAD} bytes");
        }
    };
    let mut headers = [httparse::EMPTY_HEADER; 32];
    let mut req = httparse::Request::new(&mut headers);
    if !req.parse(&raw[..end])?.is_complete() {
        anyhow::bail!("incomplete request head");
    }
    if req.method != Some("GET") {
        anyhow::bail!("only GET is served");
    }
    let target = req.path.unwrap_or("/");
    let (path, query) = target.split_once('?').unwrap_or((target, ""));
    let request = Request {
        path: path.to_string(),
        query: query.to_string(),
        headers: req
            .headers
            .iter()
            .map(|h| {
                (
                    h.name.to_string(),
                    String::from_utf8_lossy(h.value).into_owned(),
                )
            })
            .collect(),
    };
    Ok(Some((request, raw[end..].to_vec())))
}

impl Shared {
    /// Whether `req` carries the token; counts and logs failures. `Err` while refusing.
    fn authorised(&self, req: &Request, peer: Option<SocketAddr>) -> Result<bool, ()> {
        let now = Instant::now();
        let mut f = lock(&self.failures);
        f.times.retain(|&t| now.duration_since(t) < FAILURE_WINDOW);
        if f.times.is_empty() {
            f.logged = false;
        }
        if f.times.len() >= MAX_FAILURES {
            return Err(());
        }
        let given = req.param("token").or_else(|| req.cookie());
        if given.is_some_and(|t| same(t.as_bytes(), self.token.as_bytes())) {
            return Ok(true);
        }
        f.times.push(now);
        if !f.logged {
            f.logged = true;
            let from = peer.map_or("an unknown address".into(), |p| p.ip().to_string());
            (self.log)(&format!(
                "remote: a request without the right token from {from} (refused; further ones in this burst are not logged)"
            ));
        }
        Ok(false)
    }
}

fn serve(mut out: Box<dyn Conn>, peer: Option<SocketAddr>, shared: &Arc<Shared>) -> Result<()> {
    out.tcp().set_read_timeout(Some(Duration::from_secs(10)))?;
    out.tcp().set_write_timeout(Some(Duration::from_secs(5)))?;
    let (req, leftover) = match read_head(&mut *out) {
        Ok(Some(r)) => r,
        Ok(None) => return Ok(()),
        Err(e) => {
            let _ = respond(
                &mut *out,
                "400 Bad Request",
                "text/plain",
                b"bad request\n",
                &[],
            );
            return Err(e);
        }
    };
    match shared.authorised(&req, peer) {
        Err(()) => {
            return Ok(respond(
                &mut out,
                "429 Too Many Requests",
                "text/plain",
                b"too many failed attempts: wait a few seconds\n",
                &["Retry-After: 10".into()],
            )?);
        }
        Ok(false) => {
            return Ok(respond(
                &mut out,
                "401 Unauthorized",
                "text/plain",
                b"this page needs the token printed by stereopilot (open the URL or scan the QR code)\n",
                &[],
            )?);
        }
        Ok(true) => {}
    }
    let cookie = format!(
        "Set-Cookie: {COOKIE}={}; HttpOnly; SameSite=Strict; Path=/{}",
        shared.token,
        if shared.tls.is_some() { "; Secure" } else { "" }
    );
    match req.path.as_str() {
        "/" => Ok(respond(
            &mut out,
            "200 OK",
            "text/html; charset=utf-8",
            shared.page.as_bytes(),
            &[cookie],
        )?),
        "/stream/left.mjpg" => mjpeg(&mut *out, shared, 0),
        "/stream/right.mjpg" => mjpeg(&mut *out, shared, 1),
        "/stream/disparity.mjpg" => mjpeg(&mut *out, shared, 2),
        "/ws" => websocket(out, leftover, &req, shared),
        _ => Ok(respond(
            &mut out,
            "404 Not Found",
            "text/plain",
            b"not found\n",
            &[],
        )?),
    }
}

/// Waits for views newer than `after` (or a second, or the server's end).
fn next_views(shared: &Shared, after: u64) -> Option<Views> {
    let mut v = lock(&shared.views);
    let deadline = Instant::now() + Duration::from_secs(1);
    while v.sequence <= after && !shared.stop.load(Ordering::SeqCst) {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return None;
        }
        v = shared
            .ready
            .wait_timeout(v, left)
            .unwrap_or_else(PoisonError::into_inner)
            .0;
    }
    (v.sequence > after).then(|| v.clone())
}

fn mjpeg(out: &mut dyn Conn, shared: &Shared, view: usize) -> Result<()> {
    out.write_all(
        b"HTTP/1.1 200 OK\r\nContent-Type: multipart/x-mixed-replace; boundary=frame\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n",
    )?;
    let mut last = 0;
    while !shared.stop.load(Ordering::SeqCst) {
        let Some(v) = next_views(shared, last) else {
            continue;
        };
        last = v.sequence;
        let jpeg = &v.jpeg[view];
        write!(
            out,
            "--frame\r\nContent-Type: image/jpeg\r\nContent-Length: {}\r\n\r\n",
            jpeg.len()
        )?;
        out.write_all(jpeg)?;
        out.write_all(b"\r\n")?;
        out.flush()?;
    }
    Ok(())
}

fn websocket(
    mut out: Box<dyn Conn>,
    leftover: Vec<u8>,
    req: &Request,
    shared: &Arc<Shared>,
) -> Result<()> {
    let key = match (req.header("upgrade"), req.header("sec-websocket-key")) {
        (Some(u), Some(k)) if u.eq_ignore_ascii_case("websocket") => k.to_string(),
        _ => {
            return Ok(respond(
                &mut *out,
                "400 Bad Request",
                "text/plain",
                b"a WebSocket upgrade was expected\n",
                &[],
            )?);
        }
    };
    let accept = tungstenite::handshake::derive_accept_key(key.as_bytes());
    write!(
        out,
        "HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Accept: {accept}\r\n\r\n"
    )?;
    out.flush()?;
    out.tcp()
        .set_read_timeout(Some(Duration::from_millis(50)))?;
    let config = tungstenite::protocol::WebSocketConfig::default()
        .max_message_size(Some(MAX_MESSAGE))
        .max_frame_size(Some(MAX_MESSAGE));
    let mut ws = tungstenite::WebSocket::from_partially_read(
        out,
        leftover,
        tungstenite::protocol::Role::Server,
        Some(config),
    );
    let id = shared.next_id.fetch_add(1, Ordering::SeqCst);
    shared.watchers.fetch_add(1, Ordering::SeqCst);
    let result = session(&mut ws, id, shared);
    shared.watchers.fetch_sub(1, Ordering::SeqCst);
    // Gone: a driver lets go, and a manual robot stops.
    let mut d = lock(&shared.driver);
    if d.id == Some(id) {
        d.id = None;
        if shared.command.mode() == Mode::Manual {
            shared.command.set_mode(Mode::Stopped);
            (shared.log)("remote: the driver disconnected in manual mode: stopped");
        } else {
            (shared.log)("remote: the driver disconnected");
        }
    }
    result
}

fn send(ws: &mut tungstenite::WebSocket<Box<dyn Conn>>, v: &Value) -> tungstenite::Result<()> {
    ws.send(tungstenite::Message::text(v.to_string()))
}

fn session(ws: &mut tungstenite::WebSocket<Box<dyn Conn>>, id: u64, shared: &Shared) -> Result<()> {
    let mut last = 0;
    send(
        ws,
        &json!({"t": "hello", "id": id, "expiry_ms": shared.command.expiry().as_millis() as u64}),
    )?;
    while !shared.stop.load(Ordering::SeqCst) {
        match ws.read() {
            Ok(tungstenite::Message::Text(t)) => {
                let reply = handle(t.as_str(), id, shared);
                if let Some(r) = reply {
                    send(ws, &r)?;
                }
            }
            Ok(tungstenite::Message::Binary(_)) => {
                send(
                    ws,
                    &json!({"t": "error", "error": "binary messages are not understood"}),
                )?;
            }
            Ok(tungstenite::Message::Close(_)) => return Ok(()),
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(tungstenite::Error::ConnectionClosed | tungstenite::Error::AlreadyClosed) => {
                return Ok(());
            }
            Err(e) => return Err(e.into()),
        }
        // The newest status, once per frame.
        let fresh = {
            let st = lock(&shared.status);
            (st.0 > last).then(|| (st.0, st.1.clone()))
        };
        if let Some((seq, mut status)) = fresh {
            last = seq;
            let d = lock(&shared.driver);
            status["you_drive"] = json!(d.id == Some(id));
            status["driven"] = json!(d.id.is_some());
            drop(d);
            send(ws, &status)?;
        }
    }
    Ok(())
}

/// One client message; the reply, if any.
fn handle(text: &str, id: u64, shared: &Shared) -> Option<Value> {
    let err = |e: &str| Some(json!({"t": "error", "error": e}));
    let Ok(msg) = serde_json::from_str::<Value>(text) else {
        return err("not JSON");
    };
    let Some(kind) = msg.get("t").and_then(Value::as_str) else {
        return err("a message needs a \"t\"");
    };
    let now = Instant::now();
    let mut d = lock(&shared.driver);
    let mine = d.id == Some(id);
    match kind {
        "take" => {
            let free = d.id.is_none()
                || mine
                || d.last
                    .is_none_or(|t| now.duration_since(t) >= DRIVER_TIMEOUT);
            if !free {
                return err("another client drives: it must release or go quiet first");
            }
            if !mine {
                (shared.log)(&format!("remote: client {id} took control"));
            }
            d.id = Some(id);
            d.last = Some(now);
            Some(json!({"t": "control", "you_drive": true}))
        }
        "release" => {
            if mine {
                d.id = None;
                if shared.command.mode() == Mode::Manual {
                    shared.command.set_mode(Mode::Stopped);
                }
            }
            Some(json!({"t": "control", "you_drive": false}))
        }
        "mode" | "drive" | "guard" if !mine => err("you are watching: take control first"),
        "mode" => {
            let mode = match msg.get("mode").and_then(Value::as_str) {
                Some("auto") => Mode::Auto,
                Some("manual") => Mode::Manual,
                Some("stopped") => Mode::Stopped,
                _ => return err("mode must be auto, manual or stopped"),
            };
            d.last = Some(now);
            shared.command.set_mode(mode);
            None
        }
        "drive" => {
            let speed = |k: &str| {
                msg.get(k)
                    .and_then(Value::as_i64)
                    .filter(|v| (-8..=7).contains(v))
            };
            let (Some(l), Some(r)) = (speed("left"), speed("right")) else {
                return err("drive needs left and right, whole numbers -8..7");
            };
            d.last = Some(now);
            shared.command.drive(avoid::Speeds {
                left: l as i8,
                right: r as i8,
            });
            None
        }
        "guard" => {
            let Some(on) = msg.get("on").and_then(Value::as_bool) else {
                return err("guard needs on: true or false");
            };
            d.last = Some(now);
            shared.command.set_guard(on);
            (shared.log)(&format!(
                "remote: the guard turned {}",
                if on { "on" } else { "off" }
            ));
            None
        }
        _ => err("unknown message"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_compare_whole() {
        assert!(same(b"abc", b"abc"));
        assert!(!same(b"abc", b"abd"));
        assert!(!same(b"abc", b"ab"));
        let t = random_token().unwrap();
        assert_eq!(t.len(), 32);
        assert_ne!(t, random_token().unwrap());
    }

    #[test]
    fn the_rate_counts_frames_over_the_last_second() {
        let mut r = Rate::default();
        let mut fps = 0.0;
        for i in 0..30 {
            fps = r.tick(Duration::from_millis(i * 100));
        }
        assert!((fps - 10.0).abs() < 1e-9, "{fps}");
    }
}
