//! The serial sink on a real tty: a socat pty pair stands in for the USB-serial adapter.
//!
//! Skipped (with a message) only when socat is not installed; `scripts/install-deps.sh`
//! installs it, so CI runs these.

use std::io::{BufRead, BufReader, Read};
use std::process::{Child, Command as Process, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use motor::{Error, Keepalive, MotorSink, STOP_BYTE, SerialConfig, SerialSink};

/// A running `socat -d -d pty,raw,echo=0 pty,raw,echo=0` and its two pty paths.
struct PtyPair {
    child: Child,
    a: String,
    b: String,
}

impl PtyPair {
    /// `None` when socat is not installed.
    fn open() -> Option<PtyPair> {
        let spawned = Process::new("socat")
            .args(["-d", "-d", "pty,raw,echo=0", "pty,raw,echo=0"])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn();
        let mut child = match spawned {
            Ok(c) => c,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                eprintln!("SKIPPED: socat is not installed (scripts/install-deps.sh installs it)");
                return None;
            }
            Err(e) => panic!("cannot run socat: {e}"),
        };
        // socat logs "... N PTY is /dev/pts/3" once per pty; read both, with a deadline.
        let stderr = child.stderr.take().unwrap();
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if let Some((_, path)) = line.split_once("PTY is ") {
                    let _ = tx.send(path.trim().to_owned());
                }
            }
        });
        let mut paths = Vec::new();
        let deadline = Instant::now() + Duration::from_secs(20);
        while paths.len() < 2 {
            let left = deadline.saturating_duration_since(Instant::now());
            match rx.recv_timeout(left) {
                Ok(p) => paths.push(p),
                Err(_) => {
                    let _ = child.kill();
                    panic!("socat did not report two ptys: {paths:?}");
                }
            }
        }
        let b = paths.pop().unwrap();
        let a = paths.pop().unwrap();
        Some(PtyPair { child, a, b })
    }

    /// Ends socat and waits for it, which hangs up both ptys.
    fn close(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for PtyPair {
    fn drop(&mut self) {
        self.close();
    }
}

/// The far end, opened like a device, with a read timeout so a missing byte fails the test
/// instead of hanging it.
fn far_end(path: &str) -> Box<dyn serialport::SerialPort> {
    serialport::new(path, 9600)
        .timeout(Duration::from_secs(10))
        .open()
        .unwrap_or_else(|e| panic!("open {path}: {e}"))
}

fn read_n(port: &mut dyn Read, n: usize) -> Vec<u8> {
    let mut buf = vec![0; n];
    port.read_exact(&mut buf).expect("bytes did not arrive");
    buf
}

#[test]
fn bytes_arrive_on_the_other_end_at_the_configured_baud() {
    let Some(pty) = PtyPair::open() else { return };
    let mut far = far_end(&pty.b);

    let mut sink = SerialSink::open(&pty.a, &SerialConfig::default()).unwrap();
    assert_eq!(sink.name(), pty.a);
    assert_eq!(sink.baud_rate().unwrap(), 9600, "default 9600");
    let sent = [0x77, 0x00, 0x8F, 0xF8, 0x5B];
    for b in sent {
        sink.send(b).unwrap();
    }
    assert_eq!(read_n(&mut far, sent.len()), sent);
    drop(sink);

    // Another baud rate is set on the port (a pty keeps the setting though it ignores it).
    let mut sink = SerialSink::open(&pty.a, &SerialConfig::with_baud(115_200)).unwrap();
    assert_eq!(sink.baud_rate().unwrap(), 115_200);
    sink.send(0x42).unwrap();
    assert_eq!(read_n(&mut far, 1), [0x42]);
}

#[test]
fn keepalive_over_a_pty_resends_and_stops_on_drop() {
    let Some(pty) = PtyPair::open() else { return };
    let mut far = far_end(&pty.b);
    let sink = SerialSink::open(&pty.a, &SerialConfig::default()).unwrap();
    let k = Keepalive::start(sink).unwrap();
    k.set(0x33).unwrap();
    // stop from start, the set, then at least three resends.
    assert_eq!(read_n(&mut far, 5), [STOP_BYTE, 0x33, 0x33, 0x33, 0x33]);
    drop(k);
    // Bytes keep their order through the pty: more resends, then stop (drop joins the
    // resending thread before it sends stop), then nothing.
    let mut rest = Vec::new();
    loop {
        let b = read_n(&mut far, 1)[0];
        rest.push(b);
        if b == STOP_BYTE {
            break;
        }
        assert_eq!(b, 0x33, "{rest:x?}");
    }
    far.set_timeout(Duration::from_millis(300)).unwrap();
    let mut buf = [0u8; 16];
    match far.read(&mut buf) {
        Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
        other => panic!("bytes after stop: {other:?} {:x?}", buf),
    }
}

#[test]
fn a_port_that_disappears_gives_a_clear_error() {
    let Some(mut pty) = PtyPair::open() else {
        return;
    };
    let mut sink = SerialSink::open(&pty.a, &SerialConfig::default()).unwrap();
    sink.send(0x11).unwrap();
    pty.close(); // the adapter is unplugged
    // The hang-up may take a moment to reach the tty; a write fails soon after.
    let deadline = Instant::now() + Duration::from_secs(10);
    let err = loop {
        match sink.send(0x11) {
            Err(e) => break e,
            Ok(()) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(10)),
            Ok(()) => panic!("writes still succeed after the pty went away"),
        }
    };
    let msg = err.to_string();
    assert!(matches!(err, Error::Write { .. }), "{msg}");
    assert!(
        msg.starts_with(&format!("writing to serial port {} failed", pty.a)),
        "{msg}"
    );
}
