//! Helpers shared by the tests that run the built binary.
#![allow(dead_code)] // each test crate uses its own subset

use std::path::Path;
use std::process::{Command, Output};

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
