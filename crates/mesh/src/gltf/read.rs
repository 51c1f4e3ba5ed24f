//! Reading `.gltf` and `.glb` through the `gltf` crate, with every accessor checked
//! before its readers see it ([`check_accessor`]) and buffers loaded by our own rules
//! ([`load_buffers`]).

use std::path::Path;

use ::gltf::accessor::{DataType, Dimensions};
use cafm_trimesh::TriMesh;

use super::accessor::{AccessorFault, check_accessor};
use super::buffers::{BufferError, load_buffers};
use crate::error::MeshError;

/// Reads a `.gltf` or `.glb` (the `gltf` crate tells them apart by content): all
/// triangle primitives (lists, strips and fans) of all meshes, indexed or not, merged
/// into one mesh, positions as stored (node transforms are not applied).
///
/// Buffers come from the GLB binary chunk, `data:` URIs, or (with a `folder`) relative
/// paths inside that folder ([`load_buffers`]). Every accessor is checked against the
/// bytes actually loaded before the gltf crate's readers see it, so no count in the JSON
/// can make the reader allocate more than the file holds.
pub(crate) fn parse_gltf(
    path: &Path,
    bytes: &[u8],
    folder: Option<&Path>,
) -> Result<TriMesh, MeshError> {
    let fmt = |m: String| MeshError::format(path, m);
    check_accessor_indices(path, bytes)?;
    let gltf = match ::gltf::Gltf::from_slice(bytes) {
        Ok(g) => g,
        // Many exporters omit POSITION min/max although the spec requires them; they
        // are not needed to read the mesh, so accept files whose only fault that is.
        Err(::gltf::Error::Validation(errs))
            if errs.iter().all(|(p, e)| {
                *e == ::gltf::json::validation::Error::Missing
                    && (p.as_str().ends_with(".min") || p.as_str().ends_with(".max"))
            }) =>
        {
            ::gltf::Gltf::from_slice_without_validation(bytes).map_err(|e| fmt(e.to_string()))?
        }
        Err(e) => return Err(fmt(e.to_string())),
    };
    let buffers =
        load_buffers(&gltf.document, gltf.blob.as_deref(), folder).map_err(|e| match e {
            BufferError::Message(m) => fmt(format!("cannot load glTF buffers: {m}")),
            BufferError::Mesh(e) => e,
        })?;
    let total: usize = buffers.iter().map(Vec::len).sum();
    let mut mesh = TriMesh::default();
    for gm in gltf.document.meshes() {
        for prim in gm.primitives() {
            use ::gltf::mesh::Mode;
            let mode = prim.mode();
            if !matches!(
                mode,
                Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
            ) {
                continue;
            }
            let what = || format!("mesh {} primitive {}", gm.index(), prim.index());
            let pos_acc = prim
                .get(&::gltf::Semantic::Positions)
                .ok_or_else(|| fmt(format!("{} has no POSITION", what())))?;
            // An accessor's fault, said of this primitive's `role` accessor.
            let fault = |role: &str, acc: &::gltf::Accessor<'_>, f: AccessorFault| match f {
                AccessorFault::Layout(m) => fmt(format!("{}: {role} accessor: {m}", what())),
                AccessorFault::SparseIndex {
                    entry,
                    index,
                    problem,
                } => MeshError::SparseIndex {
                    path: path.to_path_buf(),
                    accessor: acc.index(),
                    entry,
                    index,
                    problem,
                },
            };
            check_accessor(
                &pos_acc,
                &[DataType::F32],
                Dimensions::Vec3,
                &buffers,
                total,
            )
            .map_err(|f| fault("POSITION", &pos_acc, f))?;
            if let Some(acc) = prim.indices() {
                check_accessor(
                    &acc,
                    &[DataType::U8, DataType::U16, DataType::U32],
                    Dimensions::Scalar,
                    &buffers,
                    total,
                )
                .map_err(|f| fault("index", &acc, f))?;
            }
            let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d[..]));
            let positions: Vec<[f32; 3]> = reader
                .read_positions()
                .ok_or_else(|| fmt(format!("{}: POSITION has no data", what())))?
                .collect();
            let count = positions.len();
            if count != pos_acc.count() {
                return Err(fmt(format!(
                    "{}: POSITION has {count} of {} vertices in its buffer",
                    what(),
                    pos_acc.count()
                )));
            }
            let count32 = u32::try_from(count)
                .map_err(|_| fmt(format!("{}: more than 2^32 vertices", what())))?;
            let indices: Vec<u32> = match reader.read_indices() {
                Some(i) => i.into_u32().collect(),
                None => (0..count32).collect(),
            };
            if let Some(&index) = indices.iter().find(|&&i| i as usize >= count) {
                return Err(MeshError::IndexOutOfRange {
                    path: path.to_path_buf(),
                    mesh: gm.index(),
                    primitive: prim.index(),
                    index,
                    vertices: count,
                });
            }
            let base = u32::try_from(mesh.positions.len())
                .map_err(|_| fmt("more than 2^32 vertices".into()))?;
            base.checked_add(count32)
                .ok_or_else(|| fmt("more than 2^32 vertices".into()))?;
            let tris = assemble(mode, &indices);
            mesh.positions
                .extend(positions.iter().map(|p| p.map(f64::from)));
            mesh.triangles
                .extend(tris.into_iter().map(|t| t.map(|i| i + base)));
        }
    }
    if mesh.triangles.is_empty() {
        return Err(fmt("no triangle primitives".into()));
    }
    Ok(mesh)
}

/// Checks that every primitive's attributes and indices name an accessor that exists,
/// before the gltf crate validates the file: its validation of POSITION indexes the
/// accessor list unchecked and panics on a dangling index (gltf-json 1.4.1,
/// `mesh.rs:151`, found by the `glb` fuzz target).
fn check_accessor_indices(path: &Path, bytes: &[u8]) -> Result<(), MeshError> {
    let Ok(unchecked) = ::gltf::Gltf::from_slice_without_validation(bytes) else {
        // Not parseable at all: `from_slice` reports why.
        return Ok(());
    };
    let root = unchecked.document.as_json();
    let accessors = root.accessors.len();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            let attributes = prim.attributes.values().map(|i| i.value());
            if let Some(accessor) = attributes
                .chain(prim.indices.iter().map(|i| i.value()))
                .find(|&i| i >= accessors)
            {
                return Err(MeshError::AccessorIndex {
                    path: path.to_path_buf(),
                    mesh: m,
                    primitive: p,
                    accessor,
                    accessors,
                });
            }
        }
    }
    Ok(())
}

/// Triangles of a primitive's index list (glTF 2.0 §3.7.2.1 for strips and fans).
fn assemble(mode: ::gltf::mesh::Mode, idx: &[u32]) -> Vec<[u32; 3]> {
    use ::gltf::mesh::Mode;
    match mode {
        Mode::TriangleStrip => (2..idx.len())
            .map(|i| {
                // Every second triangle is flipped to keep the winding consistent.
                if i % 2 == 0 {
                    [idx[i - 2], idx[i - 1], idx[i]]
                } else {
                    [idx[i - 2], idx[i], idx[i - 1]]
                }
            })
            .collect(),
        Mode::TriangleFan => (2..idx.len())
            .map(|i| [idx[i - 1], idx[i], idx[0]])
            .collect(),
        _ => idx.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
    }
}
