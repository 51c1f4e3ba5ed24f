//! Reading meshes from files and from bytes: the reader chosen by extension, the bytes
//! from a regular file only, and glTF buffers only from the file itself or from its own
//! folder (see [`read_bytes`] and [`read`](crate::read)).

use std::path::Path;

use cafm_trimesh::TriMesh;

use crate::error::MeshError;
use crate::file::read_regular_file;
use crate::format::extension;
use crate::{gltf, obj, ply};

/// The reader for a path's extension (case-insensitive).
type Parser = fn(&Path, &[u8], Option<&Path>) -> Result<TriMesh, MeshError>;

fn parser(path: &Path) -> Result<Parser, MeshError> {
    match extension(path).as_deref() {
        Some("obj") => Ok(|p, b, _| obj::parse_obj(p, b)),
        Some("ply") => Ok(|p, b, _| ply::parse_ply(p, b)),
        Some("gltf" | "glb") => Ok(gltf::parse_gltf),
        _ => Err(MeshError::UnsupportedFormat {
            path: path.to_path_buf(),
        }),
    }
}

/// Parses a mesh held in memory; `name` chooses the reader by its extension (as
/// [`read`](crate::read) does) and names the mesh in errors.
///
/// A glTF read this way has no folder, so only its GLB binary chunk and `data:` URIs
/// can supply buffers; a buffer naming another file is an error. This is the entry
/// point the fuzz targets use.
pub fn read_bytes(name: &Path, bytes: &[u8]) -> Result<TriMesh, MeshError> {
    parser(name)?(name, bytes, None)
}

/// [`read`](crate::read): the file's bytes, then the parser, with `.gltf` buffers
/// resolved in the file's folder.
pub(crate) fn read_path(path: &Path) -> Result<TriMesh, MeshError> {
    let parse = parser(path)?;
    let bytes = read_regular_file(path, None)?;
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    parse(path, &bytes, Some(folder))
}
