//! Why a file could not be written, and what was found where it goes.

use std::fmt;
use std::io;
use std::path::{Path, PathBuf};

/// Why a file could not be written. The target is untouched in every case, and the error
/// names the target (never the temporary file it was being written under).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum AtomicError {
    /// Creating, writing, syncing or renaming failed (a full disk, a missing or read-only
    /// folder, …).
    #[error("{path}: {source}")]
    Io {
        /// The target file.
        path: PathBuf,
        /// The underlying error.
        source: io::Error,
    },
    /// The target exists and is not a regular file.
    #[error("{path}: is a {kind}; cafm writes only regular files and will not replace it")]
    NotRegular {
        /// The target.
        path: PathBuf,
        /// What is there.
        kind: TargetKind,
    },
}

impl AtomicError {
    /// The target file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            AtomicError::Io { path, .. } | AtomicError::NotRegular { path, .. } => path,
        }
    }

    /// The target and an `io::Error` whose message does not repeat the path: for crates whose
    /// error type has an `Io { path, source }` variant of its own.
    pub fn into_parts(self) -> (PathBuf, io::Error) {
        match self {
            AtomicError::Io { path, source } => (path, source),
            AtomicError::NotRegular { path, kind } => (
                path,
                io::Error::new(
                    io::ErrorKind::InvalidInput,
                    format!("is a {kind}; cafm writes only regular files and will not replace it"),
                ),
            ),
        }
    }

    /// The same error about `path` instead: for a writer that stages a file under a name of
    /// its own (a generation folder) and reports the name the user asked for.
    pub fn with_path(self, path: impl Into<PathBuf>) -> Self {
        match self {
            AtomicError::Io { source, .. } => AtomicError::Io {
                path: path.into(),
                source,
            },
            AtomicError::NotRegular { kind, .. } => AtomicError::NotRegular {
                path: path.into(),
                kind,
            },
        }
    }

    pub(crate) fn io(path: &Path, source: io::Error) -> Self {
        AtomicError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

impl From<AtomicError> for io::Error {
    fn from(e: AtomicError) -> Self {
        let kind = match &e {
            AtomicError::Io { source, .. } => source.kind(),
            AtomicError::NotRegular { .. } => io::ErrorKind::InvalidInput,
        };
        io::Error::new(kind, e)
    }
}

/// What a non-regular target is, for the error message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum TargetKind {
    /// A symbolic link (dangling or not).
    Symlink,
    /// A folder.
    Directory,
    /// A named pipe.
    Fifo,
    /// A character device such as `/dev/full` or `/dev/null`.
    CharDevice,
    /// A block device.
    BlockDevice,
    /// A Unix socket.
    Socket,
    /// Anything else that is not a regular file.
    Other,
}

impl fmt::Display for TargetKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            TargetKind::Symlink => "symbolic link",
            TargetKind::Directory => "folder",
            TargetKind::Fifo => "named pipe (FIFO)",
            TargetKind::CharDevice => "character device",
            TargetKind::BlockDevice => "block device",
            TargetKind::Socket => "socket",
            TargetKind::Other => "special file",
        })
    }
}
