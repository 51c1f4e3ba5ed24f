//! The crate's error type.

use std::path::PathBuf;

/// Errors of the model crate; each names the file and what was expected.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A `.npy` file is malformed or not what the model needs.
    #[error("{path}: {message}")]
    Npy {
        /// The file.
        path: PathBuf,
        /// What was expected and what was found.
        message: String,
    },
    /// An array holds NaN or infinity.
    #[error("{path}: non-finite value at element {index}")]
    NotFinite {
        /// The file (or the name of the array when built in memory).
        path: PathBuf,
        /// Flat element index.
        index: usize,
    },
    /// A triangle refers to a vertex that does not exist.
    #[error("{path}: triangle {triangle} has vertex index {index} ≥ vertex count {vertices}")]
    TriangleIndex {
        /// The file.
        path: PathBuf,
        /// Triangle number.
        triangle: usize,
        /// Offending index.
        index: i64,
        /// Number of vertices.
        vertices: usize,
    },
    /// A project model file is wrong, truncated, or from a future version.
    #[error("{path}: {message}")]
    ModelFile {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A landmark scheme is invalid.
    #[error("landmark scheme {scheme}{}: {message}", .path.as_ref().map(|p| format!(" ({})", p.display())).unwrap_or_default())]
    Scheme {
        /// Scheme name.
        scheme: String,
        /// The scheme file, if read from one.
        path: Option<PathBuf>,
        /// What is wrong, naming the landmark.
        message: String,
    },
    /// Coefficients of the wrong length or value.
    #[error("coefficients: {message}")]
    Coefficients {
        /// What is wrong.
        message: String,
    },
    /// Arrays given to [`MorphableModel::new`](crate::MorphableModel::new) do not fit together.
    #[error("model arrays: {message}")]
    Shape {
        /// What is wrong.
        message: String,
    },
}

impl ModelError {
    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        ModelError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}
