//! Reading meshes from files and from bytes, with the rules that make a mesh from the
//! internet harmless: regular files only, every read capped by the size the file has,
//! and glTF buffers taken only from the file itself or from its own folder (see
//! [`read_bytes`] and [`read`](crate::read)).

use std::fs::File;
use std::io::Read;
use std::path::Path;

use crate::{MeshError, TriMesh, glb, obj, ply};

/// The reader for a path's extension (case-insensitive).
type Parser = fn(&Path, &[u8], Option<&Path>) -> Result<TriMesh, MeshError>;

fn parser(path: &Path) -> Result<Parser, MeshError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("obj") => Ok(|p, b, _| obj::parse_obj(p, b)),
        Some("ply") => Ok(|p, b, _| ply::parse_ply(p, b)),
        Some("gltf" | "glb") => Ok(glb::parse_gltf),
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

/// The bytes of the regular file `path` (symlinks followed), at most `limit` of them
/// (`None`: the whole file). The type is checked before opening, so a FIFO is never
/// opened (which would block) and a device such as `/dev/zero` is never read; the read
/// is capped by the size the file had when opened.
pub(crate) fn read_regular_file(path: &Path, limit: Option<u64>) -> Result<Vec<u8>, MeshError> {
    let io = |source| MeshError::Io {
        path: path.to_path_buf(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(MeshError::NotRegularFile {
            path: path.to_path_buf(),
            kind: cafm_atomic::kind_name(&meta),
        });
    }
    let file = File::open(path).map_err(io)?;
    // Checked again on the open handle: the path may have been replaced in between.
    let meta = file.metadata().map_err(io)?;
    if !meta.is_file() {
        return Err(MeshError::NotRegularFile {
            path: path.to_path_buf(),
            kind: cafm_atomic::kind_name(&meta),
        });
    }
    let cap = limit.map_or(meta.len(), |l| l.min(meta.len()));
    let mut bytes = Vec::with_capacity(usize::try_from(cap).unwrap_or(0));
    file.take(cap).read_to_end(&mut bytes).map_err(io)?;
    Ok(bytes)
}
