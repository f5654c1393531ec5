//! Two fake UVC webcams for the binary: `tests/fake-v4l2/fake_v4l2.c` built as a shared
//! library and preloaded, streaming a synthetic pair sequence as YUYV or MJPEG.
//!
//! `STEREOPILOT_FAKE_TARGET=armv7-unknown-linux-gnueabihf` runs the armv7 build of the
//! binary (`cargo build --target armv7-unknown-linux-gnueabihf`, as scripts/arm.sh does)
//! under qemu-arm instead, with the library built by the cross compiler.

use std::path::{Path, PathBuf};
use std::process::Command;

use stereo::synthetic::Scene;

/// What the fake devices stream.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Format {
    Yuyv,
    Mjpeg,
}

/// Where the binary runs: natively, or an ARM build under qemu-user.
pub struct Target {
    /// The binary and, under qemu, the runner in front of it.
    runner: Vec<String>,
    cc: String,
    /// `-E` for qemu-user (the guest's environment), plain variables natively.
    qemu: bool,
}

impl Target {
    pub fn from_env() -> Target {
        match std::env::var("STEREOPILOT_FAKE_TARGET").ok().as_deref() {
            None | Some("") => Target {
                runner: vec![env!("CARGO_BIN_EXE_stereopilot").into()],
                cc: std::env::var("CC").unwrap_or_else(|_| "cc".into()),
                qemu: false,
            },
            Some(t @ "armv7-unknown-linux-gnueabihf") => {
                let root = Path::new(env!("CARGO_MANIFEST_DIR"));
                // The cargo profile it was built with (scripts/arm.sh: `qemu`).
                let profile =
                    std::env::var("STEREOPILOT_FAKE_PROFILE").unwrap_or_else(|_| "debug".into());
                let bin = root.join(format!("target/{t}/{profile}/stereopilot"));
                assert!(bin.exists(), "build it first: {}", bin.display());
                Target {
                    runner: vec![
                        "qemu-arm".into(),
                        "-L".into(),
                        "/usr/arm-linux-gnueabihf".into(),
                        bin.display().to_string(),
                    ],
                    cc: "arm-linux-gnueabihf-gcc".into(),
                    qemu: true,
                }
            }
            Some(t) => panic!("STEREOPILOT_FAKE_TARGET={t}: only armv7-unknown-linux-gnueabihf"),
        }
    }

    /// Builds the fake into `dir`.
    pub fn build_fake(&self, dir: &Path) -> PathBuf {
        let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fake-v4l2/fake_v4l2.c");
        let lib = dir.join("fake_v4l2.so");
        let o = Command::new(&self.cc)
            .args([
                "-O2",
                "-shared",
                "-fPIC",
                "-Wall",
                "-Wno-maybe-uninitialized",
                "-o",
            ])
            .arg(&lib)
            .arg(&src)
            .args(["-ldl", "-lpthread"])
            .output()
            .unwrap_or_else(|e| panic!("{} (a C compiler is needed): {e}", self.cc));
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        lib
    }

    /// The binary with `args`, the fake preloaded and answering for `spec`'s devices.
    pub fn command(&self, lib: &Path, spec: &str, args: &[&str]) -> Command {
        let mut c = Command::new(&self.runner[0]);
        // qemu-user hands its own environment to the guest; only the preload must not
        // reach qemu itself (`-E`, which splits at commas: none in the library's path).
        c.env("FAKE_V4L2", spec);
        if self.qemu {
            c.args(&self.runner[1..self.runner.len() - 1]);
            c.arg("-E").arg(format!("LD_PRELOAD={}", lib.display()));
            c.arg(&self.runner[self.runner.len() - 1]);
        } else {
            c.env("LD_PRELOAD", lib);
        }
        c.args(args);
        c
    }

    /// The binary with `args`, no fake.
    pub fn plain(&self, args: &[&str]) -> Command {
        let mut c = Command::new(&self.runner[0]);
        c.args(&self.runner[1..]).args(args);
        c
    }
}

/// YUYV of a grey image: Y is the grey, U and V neutral.
pub fn yuyv(gray: &[u8]) -> Vec<u8> {
    gray.iter().flat_map(|&y| [y, 128]).collect()
}

fn jpeg(gray: &[u8], w: usize, h: usize) -> Vec<u8> {
    let mut out = Vec::new();
    jpeg_encoder::Encoder::new(&mut out, 95)
        .encode(gray, w as u16, h as u16, jpeg_encoder::ColorType::Luma)
        .unwrap();
    out
}

/// Writes two streams of `n` frames of the drifting-box sequence (left and right views)
/// and two device nodes (plain files) into `dir`; the `FAKE_V4L2` spec with the faults
/// per side (e.g. `",drop@3"`), and the left frames in grey.
pub fn cameras(
    dir: &Path,
    n: usize,
    format: Format,
    faults: [&str; 2],
) -> (String, [PathBuf; 2], Vec<Vec<u8>>) {
    let mut streams: [Vec<u8>; 2] = Default::default();
    let mut lefts = Vec::new();
    let first = Scene::drifting_box(0).render();
    let (w, h) = (first.left.width(), first.left.height());
    let fourcc = match format {
        Format::Yuyv => "YUYV",
        Format::Mjpeg => "MJPG",
    };
    for s in &mut streams {
        s.extend(format!("FAKEV4L2 {fourcc} {w} {h}\n").as_bytes());
    }
    for i in 0..n {
        let p = Scene::drifting_box(i).render();
        for (s, img) in streams.iter_mut().zip([&p.left, &p.right]) {
            let data = match format {
                Format::Yuyv => yuyv(img.as_bytes()),
                Format::Mjpeg => jpeg(img.as_bytes(), w, h),
            };
            s.extend((data.len() as u32).to_le_bytes());
            s.extend(data);
        }
        lefts.push(p.left.as_bytes().to_vec());
    }
    let mut spec = Vec::new();
    let nodes = [dir.join("video0"), dir.join("video1")];
    for (i, (s, node)) in streams.iter().zip(&nodes).enumerate() {
        let file = dir.join(format!("stream{i}"));
        std::fs::write(&file, s).unwrap();
        std::fs::write(node, b"").unwrap();
        spec.push(format!(
            "{}={}{}",
            node.display(),
            file.display(),
            faults[i]
        ));
    }
    (spec.join(";"), nodes, lefts)
}
