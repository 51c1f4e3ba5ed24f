//! Triangle-mesh I/O for CAFM: read OBJ, PLY and glTF/GLB (via gltf); write
//! OBJ, PLY (ASCII and binary little-endian) and binary glTF with normals and optional
//! morph targets. Every writer to a path writes a temporary file and renames it, so a
//! failed or interrupted write never leaves a half-written file.
//!
//! OBJ and PLY store positions as shortest round-trip decimal (resp. `double`), so a mesh
//! written and read back is bit-identical, vertex order included (the model's landmark
//! vertex indices depend on it). GLB stores `f32`, as glTF requires.

mod atomic;
mod glb;
mod obj;
mod ply;
mod read;

use std::path::{Path, PathBuf};

pub use crate::glb::{
    MorphTarget, write_glb, write_glb_colored, write_glb_colored_to, write_glb_to,
    write_glb_with_morph_targets, write_glb_with_morph_targets_to,
};
pub use crate::obj::{write_obj, write_obj_to};
pub use crate::ply::{write_ply, write_ply_colored, write_ply_colored_to, write_ply_to};
pub use crate::read::read_bytes;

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
    /// The mesh itself is invalid (triangle index out of range, non-finite vertex, …).
    #[error("{}invalid mesh: {message}", prefix(.path))]
    InvalidMesh {
        /// The file that was to be written, if any (`None` from [`TriMesh::validate`]
        /// and the `*_to` writers).
        path: Option<PathBuf>,
        /// What is wrong, naming the triangle or vertex.
        message: String,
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
    #[error("{}invalid morph targets: {message}", prefix(.path))]
    InvalidMorphTargets {
        /// The file that was to be written, if any.
        path: Option<PathBuf>,
        /// What is wrong.
        message: String,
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
        match self {
            MeshError::Io { source, .. } => MeshError::Io {
                path: path.to_path_buf(),
                source,
            },
            MeshError::InvalidMesh {
                path: None,
                message,
            } => MeshError::InvalidMesh {
                path: Some(path.to_path_buf()),
                message,
            },
            MeshError::MorphTargetLength {
                path: None,
                index,
                name,
                expected,
                actual,
            } => MeshError::MorphTargetLength {
                path: Some(path.to_path_buf()),
                index,
                name,
                expected,
                actual,
            },
            MeshError::InvalidMorphTargets {
                path: None,
                message,
            } => MeshError::InvalidMorphTargets {
                path: Some(path.to_path_buf()),
                message,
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
    pub(crate) fn invalid(message: impl Into<String>) -> Self {
        MeshError::InvalidMesh {
            path: None,
            message: message.into(),
        }
    }
}

// The mesh type is pure geometry and lives in cafm-trimesh, so pure crates use it
// without compiling file formats; it is re-exported here so `cafm_mesh::TriMesh` works.
pub use cafm_trimesh::{InvalidMesh, InvalidMeshKind, TriMesh, vertex_normals};

impl From<InvalidMesh> for MeshError {
    fn from(e: InvalidMesh) -> Self {
        MeshError::InvalidMesh {
            path: e.path,
            message: e.kind.to_string(),
        }
    }
}

/// A file format that [`write()`] produces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum MeshFormat {
    /// Wavefront OBJ (text).
    Obj,
    /// PLY, ASCII.
    PlyAscii,
    /// PLY, binary little-endian.
    PlyBinary,
    /// Binary glTF 2.0 with vertex normals.
    Glb,
}

/// A path's extension, lower-cased.
fn extension(path: &Path) -> Option<String> {
    path.extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
}

impl MeshFormat {
    /// The format named by a path's extension (`.ply` means binary PLY); `.gltf` is
    /// readable but not a write format.
    pub fn from_path(path: &Path) -> Result<Self, MeshError> {
        match extension(path).as_deref() {
            Some("obj") => Ok(MeshFormat::Obj),
            Some("ply") => Ok(MeshFormat::PlyBinary),
            Some("glb") => Ok(MeshFormat::Glb),
            _ => Err(MeshError::UnsupportedFormat {
                path: path.to_path_buf(),
            }),
        }
    }
}

/// Reads a mesh, choosing the reader by extension (`.obj`, `.ply`, `.gltf`, `.glb`,
/// case-insensitive). glTF primitives are taken as stored, without node transforms.
///
/// Only regular files are read (symlinks followed), never more bytes than the file
/// has. A glTF's buffers come from its GLB binary chunk, `data:` URIs, or relative
/// paths that stay inside the glTF file's own folder once symlinks are resolved;
/// absolute paths, other URI schemes, `..` and non-regular files are refused.
pub fn read(path: &Path) -> Result<TriMesh, MeshError> {
    read::read_path(path)
}

/// Writes a mesh atomically in `format`.
pub fn write(path: &Path, mesh: &TriMesh, format: MeshFormat) -> Result<(), MeshError> {
    match format {
        MeshFormat::Obj => write_obj(path, mesh),
        MeshFormat::PlyAscii => write_ply(path, mesh, false),
        MeshFormat::PlyBinary => write_ply(path, mesh, true),
        MeshFormat::Glb => write_glb(path, mesh),
    }
}
