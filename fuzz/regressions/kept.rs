//! The kept inputs as the stable replay tests read them (`crates/io/tests/fuzz_regressions.rs`
//! and `crates/camera/tests/fuzz_regressions.rs` include this file).

use std::path::{Path, PathBuf};

/// Every input kept for `target`, sorted by name, with its bytes.
pub fn kept(target: &str) -> Vec<(PathBuf, Vec<u8>)> {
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

/// `r` must be an error, and its message one line.
pub fn refused<T>(path: &Path, r: Result<T, impl std::fmt::Display>) {
    match r {
        Ok(_) => panic!("{}: accepted", path.display()),
        Err(e) => {
            let e = e.to_string();
            assert!(!e.contains('\n'), "{}: {e}", path.display());
        }
    }
}
