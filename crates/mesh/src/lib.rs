//! Triangle-mesh I/O for CAFM: read OBJ, PLY and glTF/GLB (via gltf); write
//! OBJ, PLY (ASCII and binary little-endian) and binary glTF with normals and optional
//! morph targets, and textured meshes (GLB with `TEXCOORD_0` and an embedded PNG; OBJ with
//! `vt`, a `.mtl` and the PNG beside it). Every writer to a path writes a temporary file and renames it, so a
//! failed or interrupted write never leaves a half-written file.
//!
//! OBJ and PLY store positions as shortest round-trip decimal (resp. `double`), so a mesh
//! written and read back is bit-identical, vertex order included (the model's landmark
//! vertex indices depend on it). GLB stores `f32`, as glTF requires.

mod atomic;
mod error;
mod file;
mod format;
mod gltf;
mod obj;
mod ply;
mod read;

use std::path::Path;

pub use crate::error::{MeshError, MeshProblem, MorphProblem, SparseIndexProblem};
pub use crate::format::MeshFormat;
pub use crate::gltf::{
    GlbTexture, MorphTarget, write_glb, write_glb_colored, write_glb_colored_to,
    write_glb_textured, write_glb_textured_to, write_glb_to, write_glb_with_morph_targets,
    write_glb_with_morph_targets_to,
};
pub use crate::obj::{write_obj, write_obj_textured, write_obj_to};
pub use crate::ply::{write_ply, write_ply_colored, write_ply_colored_to, write_ply_to};
pub use crate::read::read_bytes;

// The mesh type is pure geometry and lives in cafm-trimesh, so pure crates use it
// without compiling file formats; it is re-exported here so `cafm_mesh::TriMesh` works.
pub use cafm_trimesh::{InvalidMesh, InvalidMeshKind, MAX_ABS_COORDINATE, TriMesh, vertex_normals};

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
