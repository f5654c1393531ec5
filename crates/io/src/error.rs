//! The one error type of the io crate.

use std::path::PathBuf;
use thiserror::Error;

/// Why a file or scene could not be read or written. Every variant names the file.
#[derive(Debug, Error)]
pub enum IoError {
    /// The file could not be opened, read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// The file is not a readable image (truncated, corrupt or an unsupported format).
    #[error("{}: {msg}", path.display())]
    Image {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        msg: String,
    },
    /// The file is not a valid PFM.
    #[error("{}: bad PFM: {msg}", path.display())]
    Pfm {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        msg: String,
    },
    /// A scene folder lacks a file or has inconsistent files.
    #[error("{}: {msg}", path.display())]
    Scene {
        /// The scene folder or file.
        path: PathBuf,
        /// What is wrong with it.
        msg: String,
    },
}

impl IoError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }

    /// Replaces the path an error names (for decoders that ran on bytes read from `path`).
    pub(crate) fn at(self, path: impl Into<PathBuf>) -> Self {
        let path = path.into();
        match self {
            Self::Io { source, .. } => Self::Io { path, source },
            Self::Image { msg, .. } => Self::Image { path, msg },
            Self::Pfm { msg, .. } => Self::Pfm { path, msg },
            Self::Scene { msg, .. } => Self::Scene { path, msg },
        }
    }
}
