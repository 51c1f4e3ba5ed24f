//! The crate's error type, [`MeshError`], and the typed problems it carries.

use std::path::{Path, PathBuf};

use cafm_trimesh::{InvalidMesh, InvalidMeshKind};

/// Errors of mesh I/O; each names the file where one is involved.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MeshError {
    /// The file could not be read or written.
    #[error("{path}: {source}", path = .path.display())]
    Io {
        /// The file (`<stream>` for the `*_to` writers).
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file's content is malformed.
    #[error("{path}: {message}", path = .path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the line or element where known.
        message: String,
    },
    /// The path names a folder, FIFO, device or socket: meshes (and glTF buffers) are
    /// read from regular files only, so a FIFO cannot block a run and `/dev/zero`
    /// cannot fill memory.
    #[error("{path}: {kind}, not a regular file; meshes are read from regular files only", path = .path.display())]
    NotRegularFile {
        /// The path.
        path: PathBuf,
        /// What it is instead (`a folder`, `a FIFO`, `a device`, …).
        kind: &'static str,
    },
    /// The extension does not name a supported format.
    #[error(
        "{path}: unsupported mesh format (expected .obj, .ply, .gltf or .glb)",
        path = .path.display()
    )]
    UnsupportedFormat {
        /// The file.
        path: PathBuf,
    },
    /// A glTF primitive names an accessor the file does not have.
    #[error(
        "{path}: mesh {mesh} primitive {primitive} refers to accessor {accessor}, but the file has {accessors}",
        path = .path.display()
    )]
    AccessorIndex {
        /// The file.
        path: PathBuf,
        /// The glTF mesh.
        mesh: usize,
        /// The primitive within it.
        primitive: usize,
        /// The accessor it names.
        accessor: usize,
        /// How many accessors the file has.
        accessors: usize,
    },
    /// A glTF primitive's triangle index names a vertex the primitive does not have.
    #[error(
        "{path}: mesh {mesh} primitive {primitive}: index {index} out of range ({vertices} vertices)",
        path = .path.display()
    )]
    IndexOutOfRange {
        /// The file.
        path: PathBuf,
        /// The glTF mesh.
        mesh: usize,
        /// The primitive within it.
        primitive: usize,
        /// The first index out of range.
        index: u32,
        /// The primitive's vertex count.
        vertices: usize,
    },
    /// A glTF sparse accessor's substitution names an element the accessor does not have,
    /// or its indices do not increase strictly, as glTF 2.0 requires of sparse accessors;
    /// a reader would drop such a substitution without a word.
    #[error(
        "{path}: accessor {accessor}: sparse index {index} (entry {entry}) {problem}",
        path = .path.display()
    )]
    SparseIndex {
        /// The file.
        path: PathBuf,
        /// The accessor.
        accessor: usize,
        /// The substitution's position in the sparse index list.
        entry: usize,
        /// The index it holds.
        index: u32,
        /// What is wrong with it.
        problem: SparseIndexProblem,
    },
    /// The mesh itself is invalid (triangle index out of range, non-finite vertex, …), or
    /// the format cannot hold it.
    #[error("{}invalid mesh: {problem}", prefix(.path))]
    InvalidMesh {
        /// The file that was to be written, if any (`None` from [`cafm_trimesh::TriMesh::validate`]
        /// and the `*_to` writers).
        path: Option<PathBuf>,
        /// What is wrong, naming the triangle or vertex.
        problem: MeshProblem,
    },
    /// A morph target's displacement count differs from the mesh's vertex count.
    #[error(
        "{}morph target {index} ({name:?}) has {actual} displacements, the mesh has {expected} vertices",
        prefix(.path)
    )]
    MorphTargetLength {
        /// The file that was to be written, if any.
        path: Option<PathBuf>,
        /// The target's position in the list.
        index: usize,
        /// The target's name.
        name: String,
        /// The mesh's vertex count.
        expected: usize,
        /// The target's displacement count.
        actual: usize,
    },
    /// Morph targets or their default weights are otherwise invalid (non-finite
    /// displacement, weight count differing from the target count).
    #[error("{}invalid morph targets: {problem}", prefix(.path))]
    InvalidMorphTargets {
        /// The file that was to be written, if any.
        path: Option<PathBuf>,
        /// What is wrong.
        problem: MorphProblem,
    },
}

/// What is wrong with a mesh that is to be written ([`MeshError::InvalidMesh`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MeshProblem {
    /// The mesh fails [`cafm_trimesh::TriMesh::validate`].
    #[error(transparent)]
    Geometry(InvalidMeshKind),
    /// A GLB needs at least one triangle.
    #[error("a GLB needs at least one triangle (glTF accessors cannot be empty)")]
    NoTriangles,
    /// A per-vertex attribute has not one value per vertex.
    #[error("{attribute} has {got} values for {vertices} vertices")]
    AttributeCount {
        /// The attribute (`TEXCOORD_0`, `NORMAL`).
        attribute: &'static str,
        /// Values given.
        got: usize,
        /// Vertices of the mesh.
        vertices: usize,
    },
    /// A texture coordinate is not finite.
    #[error("vertex {vertex} has a texture coordinate that is not finite")]
    NonFiniteUv {
        /// The vertex.
        vertex: usize,
    },
    /// The texture given is not PNG bytes.
    #[error("the texture is not a PNG (no PNG signature)")]
    NotPng,
    /// A vertex leaves the `f32` range that glTF stores.
    #[error("vertex {vertex} {position:?} is outside the f32 range of glTF")]
    OutsideF32 {
        /// The vertex.
        vertex: usize,
        /// Its position.
        position: [f64; 3],
    },
    /// The colour count differs from the vertex count.
    #[error("{colors} vertex colours for {vertices} vertices")]
    ColorCount {
        /// Colours given.
        colors: usize,
        /// The mesh's vertex count.
        vertices: usize,
    },
    /// More vertices than PLY's `int` indices can name.
    #[error("{vertices} vertices exceed the PLY `int` index range")]
    PlyIndexRange {
        /// The mesh's vertex count.
        vertices: usize,
    },
    /// The GLB would exceed the 4 GiB its header can state.
    #[error("a GLB of {bytes} bytes exceeds 4 GiB")]
    GlbSize {
        /// The GLB's size.
        bytes: usize,
    },
    /// The glTF JSON could not be encoded.
    #[error("cannot encode the glTF JSON: {message}")]
    Json {
        /// The encoder's message.
        message: String,
    },
}

/// What is wrong with morph targets that are to be written
/// ([`MeshError::InvalidMorphTargets`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MorphProblem {
    /// A displacement is NaN or infinite.
    #[error(
        "morph target {target} ({name:?}) vertex {vertex} has a non-finite displacement {displacement:?}"
    )]
    NonFinite {
        /// The target's position in the list.
        target: usize,
        /// The target's name.
        name: String,
        /// The vertex.
        vertex: usize,
        /// Its displacement.
        displacement: [f64; 3],
    },
    /// A displacement leaves the `f32` range that glTF stores.
    #[error(
        "morph target {target} ({name:?}) vertex {vertex} {displacement:?} is outside the f32 range of glTF"
    )]
    OutsideF32 {
        /// The target's position in the list.
        target: usize,
        /// The target's name.
        name: String,
        /// The vertex.
        vertex: usize,
        /// Its displacement.
        displacement: [f64; 3],
    },
    /// The default weights are neither empty nor one per target.
    #[error("{weights} default weights for {targets} morph targets")]
    WeightCount {
        /// Weights given.
        weights: usize,
        /// Targets given.
        targets: usize,
    },
    /// A default weight is NaN or infinite.
    #[error("default weight {weight} is not finite")]
    NonFiniteWeight {
        /// The weight.
        weight: f64,
    },
}

/// What is wrong with a sparse substitution index ([`MeshError::SparseIndex`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum SparseIndexProblem {
    /// The index is not below the accessor's element count.
    #[error("is beyond the accessor's {count} elements")]
    OutOfRange {
        /// The accessor's element count.
        count: usize,
    },
    /// The index does not exceed the one before it.
    #[error("does not follow {previous} (sparse indices must increase strictly)")]
    NotIncreasing {
        /// The index of the entry before.
        previous: u32,
    },
}

/// `"path: "` for an error message, or nothing.
fn prefix(path: &Option<PathBuf>) -> String {
    path.as_ref()
        .map(|p| format!("{}: ", p.display()))
        .unwrap_or_default()
}

/// The placeholder file name of I/O errors from the `*_to` stream writers.
pub(crate) const STREAM: &str = "<stream>";

impl MeshError {
    /// Names `path` in an error produced without one (stream writers, validation).
    pub(crate) fn at(self, path: &Path) -> Self {
        let named = Some(path.to_path_buf());
        match self {
            MeshError::Io { source, .. } => MeshError::Io {
                path: path.to_path_buf(),
                source,
            },
            MeshError::InvalidMesh {
                path: None,
                problem,
            } => MeshError::InvalidMesh {
                path: named,
                problem,
            },
            MeshError::MorphTargetLength {
                path: None,
                index,
                name,
                expected,
                actual,
            } => MeshError::MorphTargetLength {
                path: named,
                index,
                name,
                expected,
                actual,
            },
            MeshError::InvalidMorphTargets {
                path: None,
                problem,
            } => MeshError::InvalidMorphTargets {
                path: named,
                problem,
            },
            other => other,
        }
    }

    /// An I/O error of a stream writer.
    pub(crate) fn stream(source: std::io::Error) -> Self {
        MeshError::Io {
            path: PathBuf::from(STREAM),
            source,
        }
    }

    /// A malformed-content error for `path`.
    pub(crate) fn format(path: &Path, message: impl Into<String>) -> Self {
        MeshError::Format {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }

    /// An invalid-mesh error not yet tied to a file.
    pub(crate) fn invalid(problem: MeshProblem) -> Self {
        MeshError::InvalidMesh {
            path: None,
            problem,
        }
    }

    /// An invalid-morph-targets error not yet tied to a file.
    pub(crate) fn morph(problem: MorphProblem) -> Self {
        MeshError::InvalidMorphTargets {
            path: None,
            problem,
        }
    }
}

impl From<InvalidMesh> for MeshError {
    fn from(e: InvalidMesh) -> Self {
        MeshError::InvalidMesh {
            path: e.path,
            problem: MeshProblem::Geometry(e.kind),
        }
    }
}
