//! The error type of the build crate.

use std::path::PathBuf;

/// Errors of model building; each names the file, mesh or option at fault.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BuildError {
    /// A folder could not be listed.
    #[error("{path}: {source}")]
    Io {
        /// The folder or file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A mesh could not be read or written.
    #[error(transparent)]
    Mesh(#[from] cafm_mesh::MeshError),
    /// The model could not be made, read or written.
    #[error(transparent)]
    Model(#[from] cafm_model::ModelError),
    /// Too few meshes to build (or evaluate) a model.
    #[error("{source_name}: {found} meshes, need at least {needed}")]
    TooFewMeshes {
        /// The folder (or "meshes" for an in-memory set).
        source_name: String,
        /// Meshes found.
        found: usize,
        /// Meshes needed.
        needed: usize,
    },
    /// A mesh has a different vertex count than the first mesh.
    #[error(
        "{path}: {found} vertices, but {reference} has {expected} (meshes must be in dense correspondence)"
    )]
    VertexCount {
        /// The offending mesh.
        path: PathBuf,
        /// Its vertex count.
        found: usize,
        /// The first mesh, which sets the count.
        reference: PathBuf,
        /// The first mesh's vertex count.
        expected: usize,
    },
    /// A mesh has a different number of triangles than the first mesh.
    #[error(
        "{path}: {found} triangles, but {reference} has {expected} (meshes must share one triangulation)"
    )]
    TriangleCount {
        /// The offending mesh.
        path: PathBuf,
        /// Its triangle count.
        found: usize,
        /// The first mesh.
        reference: PathBuf,
        /// The first mesh's triangle count.
        expected: usize,
    },
    /// A mesh has a triangle that differs from the first mesh's.
    #[error(
        "{path}: triangle {index} is {found:?}, but in {reference} it is {expected:?} (meshes must share one triangulation)"
    )]
    Triangle {
        /// The offending mesh.
        path: PathBuf,
        /// Triangle number (0-based).
        index: usize,
        /// Its vertex indices.
        found: [u32; 3],
        /// The first mesh.
        reference: PathBuf,
        /// The first mesh's vertex indices.
        expected: [u32; 3],
    },
    /// A vertex coordinate is NaN or infinite.
    #[error("{path}: vertex {vertex} is not finite")]
    NotFinite {
        /// The offending mesh.
        path: PathBuf,
        /// Vertex index.
        vertex: usize,
    },
    /// A vertex coordinate is finite but beyond any real mesh's size (the file is corrupt,
    /// and squaring it would overflow Procrustes' sums).
    #[error(
        "{path}: vertex {vertex} has coordinate {position:?}, beyond ±{limit:e} (no real mesh is that large; the file is corrupt)"
    )]
    CoordinateTooLarge {
        /// The offending mesh.
        path: PathBuf,
        /// Vertex index.
        vertex: usize,
        /// The vertex's position.
        position: [f64; 3],
        /// The largest magnitude accepted.
        limit: f64,
    },
    /// Procrustes alignment of one mesh failed.
    #[error("{name}: cannot align it (Procrustes): {reason}")]
    Alignment {
        /// The mesh (its path or file name) or shape number.
        name: String,
        /// What went wrong.
        reason: &'static str,
    },
    /// A shape cannot be aligned (all its vertices coincide, so it has no size or orientation).
    #[error("{name}: degenerate shape (all vertices coincide), cannot align")]
    Degenerate {
        /// The mesh (file name) or shape number.
        name: String,
    },
    /// The aligned meshes do not vary: no principal component exists.
    #[error("the {meshes} aligned meshes are identical: no principal component")]
    NoVariation {
        /// Number of meshes.
        meshes: usize,
    },
    /// More components requested than the data has.
    #[error(
        "{requested} components asked: the data has only {available} (at most meshes − 1, and numerically non-zero)"
    )]
    TooManyComponents {
        /// Requested.
        requested: usize,
        /// Available.
        available: usize,
    },
    /// An alignment name is not `similarity`, `rigid` or `none`.
    #[error("alignment {text:?}: expected similarity, rigid or none")]
    UnknownAlignment {
        /// The name given.
        text: String,
    },
    /// Zero components requested.
    #[error("the number of components must be at least 1")]
    NoComponents,
    /// A variance fraction outside (0, 1].
    #[error("the variance fraction {value} must be in (0, 1]")]
    VarianceRange {
        /// The fraction given.
        value: f64,
    },
    /// Meshes to measure a model with have another vertex count than the model.
    #[error("the meshes have {meshes} vertices, the model {model}")]
    MeshVertexCount {
        /// The meshes' vertex count.
        meshes: usize,
        /// The model's vertex count.
        model: usize,
    },
    /// A linear-algebra routine failed (does not converge on NaN input).
    #[error("{what}: singular value decomposition did not converge")]
    Svd {
        /// Which decomposition.
        what: &'static str,
    },
}
