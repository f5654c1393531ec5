//! Whole-file writes that never leave a partial file behind, and never replace what is not a
//! plain file.
//!
//! Where an output path leads decides how it is written ([`check_output`] says it before any
//! work starts, [`write_atomic`] does it):
//!
//! * a new file, or an existing plain file: through a temporary file in the same folder and a
//!   rename, so the target is the old file, absent, or the complete new file;
//! * a symbolic link: the same, to the file it points to (the link stays a link);
//! * `-`, `/dev/stdout`, `/dev/stderr`, `/dev/null` and `/dev/fd/N`: written directly, as a
//!   user who names them means;
//! * a folder, any other device, a fifo or a socket: refused.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::IoError;

/// How an output path is written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Destination {
    /// Replaced atomically: this file (a link's target, or the path itself).
    File(PathBuf),
    /// Standard output (`-`).
    Stdout,
    /// Opened and written as it is (a stream the user named: `/dev/stdout`, `/dev/null`).
    Stream(PathBuf),
}

/// The paths written directly, as streams, when they are not plain files.
fn is_stream_name(path: &Path) -> bool {
    let p = path.to_string_lossy();
    matches!(&*p, "/dev/stdout" | "/dev/stderr" | "/dev/null")
        || p.strip_prefix("/dev/fd/")
            .or_else(|| p.strip_prefix("/proc/self/fd/"))
            .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
}

fn refuse(path: &Path, why: &str) -> IoError {
    IoError::io(path, std::io::Error::other(why.to_string()))
}

/// Says where `path` would be written, or why it cannot be, without writing anything.
pub fn check_output(path: &Path) -> Result<Destination, IoError> {
    if path.as_os_str() == "-" {
        return Ok(Destination::Stdout);
    }
    if is_stream_name(path) {
        return Ok(Destination::Stream(path.to_path_buf()));
    }
    if path.file_name().is_none() {
        return Err(refuse(path, "not a file name"));
    }
    match fs::metadata(path) {
        Ok(m) if m.is_file() => {
            // Through any links, to the file itself.
            let target = fs::canonicalize(path).map_err(|e| IoError::io(path, e))?;
            Ok(Destination::File(target))
        }
        Ok(m) if m.is_dir() => Err(refuse(path, "is a folder, not a file")),
        Ok(m) => {
            use std::os::unix::fs::FileTypeExt;
            let t = m.file_type();
            let what = if t.is_char_device() || t.is_block_device() {
                "is a device"
            } else if t.is_fifo() {
                "is a fifo"
            } else if t.is_socket() {
                "is a socket"
            } else {
                "is not a plain file"
            };
            Err(refuse(
                path,
                &format!("{what}, not a plain file: refusing to replace it"),
            ))
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            if fs::symlink_metadata(path).is_ok() {
                return Err(refuse(path, "is a link to nothing"));
            }
            let dir = match path.parent() {
                Some(d) if !d.as_os_str().is_empty() => d,
                _ => Path::new("."),
            };
            if !dir.is_dir() {
                return Err(refuse(
                    path,
                    &format!("folder {} does not exist", dir.display()),
                ));
            }
            Ok(Destination::File(path.to_path_buf()))
        }
        Err(e) => Err(IoError::io(path, e)),
    }
}

/// Writes `bytes` to `path` as [`check_output`] says: atomically for files (through a
/// temporary file in the same folder and a rename), directly for the streams a user names.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    let target = match check_output(path)? {
        Destination::Stdout => {
            let mut out = std::io::stdout().lock();
            return out
                .write_all(bytes)
                .and_then(|()| out.flush())
                .map_err(|e| IoError::io(path, e));
        }
        Destination::Stream(p) => {
            return fs::OpenOptions::new()
                .write(true)
                .open(&p)
                .and_then(|mut f| f.write_all(bytes))
                .map_err(|e| IoError::io(path, e));
        }
        Destination::File(target) => target,
    };
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = target.file_name().expect("checked above");
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let mut f = fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        fs::rename(&tmp, &target)
    })();
    if let Err(e) = result {
        let _ = fs::remove_file(&tmp);
        return Err(IoError::io(path, e));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn files_links_streams_and_refusals() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let file = d.join("a.txt");
        write_atomic(&file, b"one").unwrap();
        assert_eq!(fs::read(&file).unwrap(), b"one");
        write_atomic(&file, b"two").unwrap();
        assert_eq!(fs::read(&file).unwrap(), b"two");

        // A link is written through: the target changes, the link stays a link.
        let link = d.join("link.txt");
        std::os::unix::fs::symlink(&file, &link).unwrap();
        write_atomic(&link, b"three").unwrap();
        assert!(
            fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(fs::read(&file).unwrap(), b"three");
        let dangling = d.join("dangling");
        std::os::unix::fs::symlink(d.join("nowhere/x"), &dangling).unwrap();
        assert!(write_atomic(&dangling, b"x").is_err());

        // Folders and devices are refused and left as they are.
        let e = write_atomic(d, b"x").unwrap_err().to_string();
        assert!(e.contains("is a folder"), "{e}");
        assert_eq!(
            check_output(Path::new("/dev/null")).unwrap(),
            Destination::Stream("/dev/null".into())
        );
        write_atomic(Path::new("/dev/null"), b"gone").unwrap();
        assert!(
            fs::metadata("/dev/null")
                .map(|m| !m.is_file())
                .unwrap_or(true),
            "/dev/null is still a device"
        );
        let e = check_output(Path::new("/dev/zero"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("is a device"), "{e}");
        assert_eq!(check_output(Path::new("-")).unwrap(), Destination::Stdout);
        let e = check_output(&d.join("missing/x.png"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("does not exist"), "{e}");
        // Nothing but the files written is left in the folder (no temporary files).
        let mut names: Vec<String> = fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(names, ["a.txt", "dangling", "link.txt"]);
    }

    #[test]
    fn a_fifo_is_refused_without_blocking() {
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("fifo");
        let ok = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .is_ok_and(|s| s.success());
        if !ok {
            return; // no mkfifo here: nothing to test
        }
        let e = write_atomic(&fifo, b"x").unwrap_err().to_string();
        assert!(e.contains("is a fifo"), "{e}");
    }
}
