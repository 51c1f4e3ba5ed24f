//! Triangle-mesh I/O for CAFM: read OBJ (via tobj), PLY and glTF/GLB (via gltf); write
//! OBJ, PLY (ASCII and binary little-endian) and binary glTF with normals and optional
//! morph targets. Every writer to a path writes a temporary file and renames it, so a
//! failed or interrupted write never leaves a half-written file.

use std::path::{Path, PathBuf};

/// Errors of mesh I/O; each names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MeshError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file's content is malformed.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the line or element where known.
        message: String,
    },
    /// The extension does not name a supported format.
    #[error("{path}: unsupported mesh format (expected .obj, .ply, .gltf or .glb)")]
    UnsupportedFormat {
        /// The file.
        path: PathBuf,
    },
    /// The mesh itself is invalid (triangle index out of range, non-finite vertex, …).
    #[error("invalid mesh: {message}")]
    InvalidMesh {
        /// What is wrong.
        message: String,
    },
}

/// A triangle mesh: vertex positions and counter-clockwise triangles (0-based).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TriMesh {
    /// Vertex positions.
    pub positions: Vec<[f64; 3]>,
    /// Triangles as 0-based vertex indices, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

/// A file format that [`write`] produces.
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

impl MeshFormat {
    /// The format named by a path's extension (`.ply` means binary PLY).
    pub fn from_path(path: &Path) -> Result<Self, MeshError> {
        let _ = path;
        todo!()
    }
}

/// Reads a mesh, choosing the reader by extension (`.obj`, `.ply`, `.gltf`, `.glb`).
pub fn read(path: &Path) -> Result<TriMesh, MeshError> {
    let _ = path;
    todo!()
}

/// Writes a mesh atomically in `format`.
pub fn write(path: &Path, mesh: &TriMesh, format: MeshFormat) -> Result<(), MeshError> {
    let _ = (path, mesh, format);
    todo!()
}
