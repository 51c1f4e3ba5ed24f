//! The viewer's errors: what is wrong with the folder it was asked to serve, or the socket.

use std::path::PathBuf;

/// Why the viewer cannot start or cannot read its run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ViewError {
    /// `OUT` does not exist or is not a folder.
    #[error("{}: no such folder", path.display())]
    NoFolder {
        /// The folder given.
        path: PathBuf,
    },
    /// `OUT` holds no fitted run: neither `current` nor a `params.csv`.
    #[error(
        "{}: no fitted run here (no `current` generation and no params.csv); write one with \
`cargo xtask fit-dataset --out {}`",
        path.display(),
        path.display()
    )]
    NoRun {
        /// The folder given.
        path: PathBuf,
    },
    /// A file of the run could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// `params.csv` is not what fit-dataset writes.
    #[error("{}: line {line}: {reason}", path.display())]
    Params {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// What is wrong.
        reason: String,
    },
    /// The address could not be listened on.
    #[error("cannot listen on {addr}: {reason}")]
    Bind {
        /// `HOST:PORT` as asked.
        addr: String,
        /// What the system said.
        reason: String,
    },
}

impl ViewError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> ViewError {
        ViewError::Io {
            path: path.into(),
            source,
        }
    }
}
