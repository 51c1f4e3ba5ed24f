//! The file formats, named by a path's extension.

use std::path::Path;

use crate::error::MeshError;

/// A file format that [`write()`](crate::write()) produces.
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
pub(crate) fn extension(path: &Path) -> Option<String> {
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
