//! Helpers shared by the tests that run the built binary.
#![allow(dead_code)] // each test crate uses its own subset

use std::io::{BufRead, BufReader, Read};
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::sync::mpsc::Receiver;
use std::time::Instant;

use stereo::synthetic::Scene;
use stereopilot_io as sio;

pub mod fake;

/// The built `stereopilot` binary.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_stereopilot"))
}

/// Runs the binary with `args` in `cwd` and collects its output.
pub fn run(args: &[&str], cwd: &Path) -> Output {
    bin()
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("binary runs")
}

/// Output bytes as text (lossy).
pub fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// A socat pty pair standing in for a USB-serial adapter: the program writes to `write`; every
/// byte read from the far end arrives on `bytes` with the time it was read.
pub struct Pty {
    pub socat: Child,
    pub write: String,
    pub bytes: Receiver<(Instant, u8)>,
}

impl Drop for Pty {
    fn drop(&mut self) {
        let _ = self.socat.kill();
        let _ = self.socat.wait();
    }
}

/// A pty pair, or `None` (with a message) where socat is not installed
/// (`scripts/install-deps.sh` installs it, so CI runs these).
pub fn pty() -> Option<Pty> {
    let spawned = Command::new("socat")
        .args(["-d", "-d", "pty,raw,echo=0", "pty,raw,echo=0"])
        .stderr(Stdio::piped())
        .spawn();
    let Ok(mut socat) = spawned else {
        eprintln!("SKIPPED: socat is not installed (scripts/install-deps.sh installs it)");
        return None;
    };
    let mut lines = BufReader::new(socat.stderr.take().unwrap()).lines();
    let mut ptys = Vec::new();
    while ptys.len() < 2 {
        let line = lines.next().expect("socat reports its ptys").unwrap();
        if let Some((_, p)) = line.split_once("PTY is ") {
            ptys.push(p.trim().to_string());
        }
    }
    std::thread::spawn(move || for _ in lines {});
    let mut reader = std::fs::File::open(&ptys[1]).unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut b = [0u8; 1];
        while reader.read_exact(&mut b).is_ok() {
            if tx.send((Instant::now(), b[0])).is_err() {
                break;
            }
        }
    });
    Some(Pty {
        socat,
        write: ptys[0].clone(),
        bytes: rx,
    })
}

/// A folder with left/ and right/ PNGs of a box drifting across the view and coming nearer:
/// the decisions change along the way.
pub fn sequence(dir: &Path, n: usize) {
    std::fs::create_dir_all(dir.join("left")).unwrap();
    std::fs::create_dir_all(dir.join("right")).unwrap();
    for i in 0..n {
        let p = Scene::drifting_box(i).render();
        sio::write_png_gray(&dir.join(format!("left/{i:03}.png")), &p.left).unwrap();
        sio::write_png_gray(&dir.join(format!("right/{i:03}.png")), &p.right).unwrap();
    }
}
