//! The inputs the fuzzers found (kept under `fuzz/regressions/`), replayed on stable: each
//! must be refused with a one-line error, not a panic, an abort or a huge allocation.

use std::path::{Path, PathBuf};

fn kept(target: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz/regressions")
        .join(target);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert!(!files.is_empty(), "{} is empty", dir.display());
    files
        .into_iter()
        .map(|p| {
            let bytes = std::fs::read(&p).unwrap();
            (p, bytes)
        })
        .collect()
}

fn refused<T>(path: &Path, r: Result<T, impl std::fmt::Display>) {
    match r {
        Ok(_) => panic!("{}: accepted", path.display()),
        Err(e) => {
            let e = e.to_string();
            assert!(!e.contains('\n'), "{}: {e}", path.display());
        }
    }
}

#[test]
fn image_inputs_are_refused() {
    for (path, bytes) in kept("image") {
        refused(&path, stereopilot_io::decode_gray(&bytes, &path));
    }
}

#[test]
fn pfm_inputs_are_refused() {
    for (path, bytes) in kept("pfm") {
        refused(&path, stereopilot_io::decode_pfm(&bytes));
    }
}

#[test]
fn calib_txt_inputs_are_refused() {
    for (path, bytes) in kept("calib_txt") {
        let text = String::from_utf8(bytes).unwrap();
        refused(&path, stereopilot_io::Calib::parse(&text));
    }
}
