use std::fmt;
use std::path::PathBuf;

use cafm_fit::FitError;
use cafm_mesh::MeshError;
use cafm_model::ModelError;

/// Fatal errors of a dataset run: each stops the run before any output is renamed into place.
///
/// Problems with a single row are not errors of this kind: they become a [`RowFailure`] and the
/// row is reported as `failed` while the rest is fitted.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DatasetError {
    /// A file or folder could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A landmark file's header (or a whole input) is unusable.
    #[error("{path}: {message}")]
    Input {
        /// The landmark file or folder.
        path: PathBuf,
        /// What is wrong, naming the column or field.
        message: String,
    },
    /// The run's options are inconsistent (unknown scheme, bad thread count, …).
    #[error("invalid options: {message}")]
    Options {
        /// What is wrong.
        message: String,
    },
    /// Another run holds the output folder's lock (`.cafm.lock`); this run refuses rather than
    /// wait, so the two never mix their outputs.
    #[error(
        "{path}: another fit-dataset run is writing to this folder (it holds {path}/.cafm.lock); \
         wait for it to finish or choose another --out"
    )]
    Locked {
        /// The output folder.
        path: PathBuf,
    },
    /// Something that is not one of cafm's outputs sits where an output goes.
    #[error("{path}: {message}; refusing to replace it")]
    OutputOccupied {
        /// The path in the output folder.
        path: PathBuf,
        /// What is there and what was expected.
        message: String,
    },
    /// The output folder is, or would overwrite, one of the run's inputs.
    #[error("--out {out}: {input}: {message}; choose another output folder")]
    OutputIsInput {
        /// The output folder.
        out: PathBuf,
        /// The input.
        input: PathBuf,
        /// Which input and how it collides.
        message: String,
    },
    /// The disk holding the output folder has less free space than the outputs need.
    #[error(
        "{path}: the outputs need about {needed} bytes ({needed_h}) but only {available} bytes \
         ({available_h}) are free; nothing was written",
        needed_h = human_bytes(*needed),
        available_h = human_bytes(*available)
    )]
    DiskSpace {
        /// The output folder.
        path: PathBuf,
        /// The estimated size of the outputs.
        needed: u64,
        /// Free space for this user, plus what leftovers of a killed run would free.
        available: u64,
    },
    /// The model or a scheme is unusable.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The fitter could not be prepared for the model and scheme.
    #[error(transparent)]
    Fit(#[from] FitError),
    /// A mesh could not be written.
    #[error(transparent)]
    Mesh(#[from] MeshError),
}

impl DatasetError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }
}

impl From<cafm_atomic::AtomicError> for DatasetError {
    fn from(e: cafm_atomic::AtomicError) -> Self {
        let (path, source) = e.into_parts();
        Self::Io { path, source }
    }
}

/// `1.4 GB`, `512 kB`, `12 B` (decimal units).
pub fn human_bytes(n: u64) -> String {
    const UNITS: [&str; 5] = ["kB", "MB", "GB", "TB", "PB"];
    if n < 1000 {
        return format!("{n} B");
    }
    let mut x = n as f64 / 1000.0;
    let mut unit = 0;
    while x >= 1000.0 && unit + 1 < UNITS.len() {
        x /= 1000.0;
        unit += 1;
    }
    format!("{x:.1} {}", UNITS[unit])
}

/// Why one row could not be fitted: the file, the 1-based line, the field (when one is to blame)
/// and what is wrong. Its `Display` is the `reason` written to `params.csv` and `summary.json`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RowFailure {
    /// The landmark file the row came from.
    pub file: PathBuf,
    /// 1-based line number in that file.
    pub line: u64,
    /// The field to blame, e.g. `field 7 (mouth_x)`, if any.
    pub field: Option<String>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for RowFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}: ", self.file.display(), self.line)?;
        if let Some(field) = &self.field {
            write!(f, "{field}: ")?;
        }
        f.write_str(&self.message)
    }
}
