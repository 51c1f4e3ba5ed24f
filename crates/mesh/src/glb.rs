//! glTF 2.0: reading `.gltf`/`.glb` through the `gltf` crate, writing binary glTF
//! (GLB) with `f32` positions, unit normals, `u32` indices and optional morph targets.

use std::io::Write;
use std::path::Path;

use ::gltf::accessor::{DataType, Dimensions};
use serde_json::{Value, json};

use crate::atomic::write_atomic;
use crate::{MeshError, TriMesh, vertex_normals};

/// A morph target (blend shape): a displacement per vertex added to the base positions,
/// scaled by the target's weight (glTF 2.0 §3.7.2.2).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MorphTarget {
    /// The name shown for the target's slider (stored in `mesh.extras.targetNames`,
    /// which Blender and three.js read).
    pub name: String,
    /// One displacement per mesh vertex.
    pub displacements: Vec<[f64; 3]>,
}

const GLB_MAGIC: &[u8; 4] = b"glTF";
const CHUNK_JSON: u32 = 0x4E4F_534A;
const CHUNK_BIN: u32 = 0x004E_4942;
const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const FLOAT: u32 = 5126;
const UNSIGNED_INT: u32 = 5125;
const TRIANGLES: u32 = 4;

/// Writes a mesh as GLB atomically (see [`write_glb_to`]).
pub fn write_glb(path: &Path, mesh: &TriMesh) -> Result<(), MeshError> {
    write_glb_with_morph_targets(path, mesh, &[], &[])
}

/// Writes a mesh as binary glTF 2.0 to `w`: one mesh with one triangle primitive, `f32`
/// POSITION (with the min/max the spec requires), unit `f32` NORMAL from
/// [`vertex_normals`], and `u32` indices.
///
/// Fails if the mesh is invalid, has no triangle (glTF accessors need at least one
/// element), or has a coordinate outside the `f32` range.
pub fn write_glb_to(w: &mut dyn Write, mesh: &TriMesh) -> Result<(), MeshError> {
    write_glb_with_morph_targets_to(w, mesh, &[], &[])
}

/// Writes a mesh with morph targets as GLB atomically (see
/// [`write_glb_with_morph_targets_to`]).
pub fn write_glb_with_morph_targets(
    path: &Path,
    mesh: &TriMesh,
    targets: &[MorphTarget],
    default_weights: &[f64],
) -> Result<(), MeshError> {
    let glb = encode_glb(mesh, targets, default_weights, None).map_err(|e| e.at(path))?;
    write_atomic(path, |w| w.write_all(&glb).map_err(MeshError::stream))
}

/// Writes a mesh with morph targets as binary glTF 2.0 to `w`.
///
/// Each target becomes a POSITION displacement accessor (`f32`, with min/max, which the
/// spec requires for POSITION targets); `default_weights` become `mesh.weights` (empty
/// means all zero, otherwise one weight per target); target names go to
/// `mesh.extras.targetNames`. Normals are those of the base mesh; targets carry no
/// NORMAL displacements, so viewers keep the base normals.
pub fn write_glb_with_morph_targets_to(
    w: &mut dyn Write,
    mesh: &TriMesh,
    targets: &[MorphTarget],
    default_weights: &[f64],
) -> Result<(), MeshError> {
    let glb = encode_glb(mesh, targets, default_weights, None)?;
    w.write_all(&glb).map_err(MeshError::stream)?;
    w.flush().map_err(MeshError::stream)
}

/// Writes a mesh with one sRGB colour per vertex as GLB atomically (see
/// [`write_glb_colored_to`]).
pub fn write_glb_colored(path: &Path, mesh: &TriMesh, colors: &[[u8; 3]]) -> Result<(), MeshError> {
    let glb = encode_glb(mesh, &[], &[], Some(colors)).map_err(|e| e.at(path))?;
    write_atomic(path, |w| w.write_all(&glb).map_err(MeshError::stream))
}

/// As [`write_glb_to`], with a `COLOR_0` attribute: `f32` VEC3, the sRGB colours
/// converted to the linear values glTF specifies (`((c/255 + 0.055)/1.055)^2.4`, `c/12.92`
/// near black), which viewers multiply into the base colour. Fails unless there is
/// exactly one colour per vertex.
pub fn write_glb_colored_to(
    w: &mut dyn Write,
    mesh: &TriMesh,
    colors: &[[u8; 3]],
) -> Result<(), MeshError> {
    let glb = encode_glb(mesh, &[], &[], Some(colors))?;
    w.write_all(&glb).map_err(MeshError::stream)?;
    w.flush().map_err(MeshError::stream)
}

/// An 8-bit sRGB channel as the linear value glTF's `COLOR_0` holds.
fn srgb_to_linear(c: u8) -> f32 {
    let c = f64::from(c) / 255.0;
    (if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }) as f32
}

/// `v` as `f32`, failing when it leaves the `f32` range (finite `f64` only).
fn to_f32(v: [f64; 3], what: &dyn Fn() -> String) -> Result<[f32; 3], String> {
    let f = v.map(|x| x as f32);
    if f.iter().all(|x| x.is_finite()) {
        Ok(f)
    } else {
        Err(format!("{} {v:?} is outside the f32 range of glTF", what()))
    }
}

/// Component-wise min and max of `f32` vectors, as JSON numbers that parse back to the
/// same `f32` (written via `f64`, so any reader's double parse is exact).
fn bounds(v: &[[f32; 3]]) -> (Value, Value) {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in v {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let j = |a: [f32; 3]| json!(a.map(f64::from));
    (j(lo), j(hi))
}

/// Appends little-endian `f32` vectors to the binary buffer.
fn push_vec3(bin: &mut Vec<u8>, v: &[[f32; 3]]) {
    for p in v {
        for x in p {
            bin.extend_from_slice(&x.to_le_bytes());
        }
    }
}

/// The whole GLB file in memory (meshes here are small; this keeps the writer simple
/// and lets every check run before the first byte is written).
fn encode_glb(
    mesh: &TriMesh,
    targets: &[MorphTarget],
    default_weights: &[f64],
    colors: Option<&[[u8; 3]]>,
) -> Result<Vec<u8>, MeshError> {
    mesh.validate()?;
    if let Some(c) = colors {
        crate::ply::check_colors(mesh, c)?;
    }
    if mesh.triangles.is_empty() {
        return Err(MeshError::invalid(
            "a GLB needs at least one triangle (glTF accessors cannot be empty)",
        ));
    }
    let n = mesh.positions.len();
    let positions = mesh
        .positions
        .iter()
        .enumerate()
        .map(|(i, &p)| to_f32(p, &|| format!("vertex {i}")))
        .collect::<Result<Vec<_>, _>>()
        .map_err(MeshError::invalid)?;
    for (index, t) in targets.iter().enumerate() {
        if t.displacements.len() != n {
            return Err(MeshError::MorphTargetLength {
                path: None,
                index,
                name: t.name.clone(),
                expected: n,
                actual: t.displacements.len(),
            });
        }
    }
    let displacements = targets
        .iter()
        .enumerate()
        .map(|(ti, t)| {
            t.displacements
                .iter()
                .enumerate()
                .map(|(i, &d)| {
                    if d.iter().all(|x| x.is_finite()) {
                        to_f32(d, &|| format!("morph target {ti} ({:?}) vertex {i}", t.name))
                    } else {
                        Err(format!(
                            "morph target {ti} ({:?}) vertex {i} has a non-finite displacement {d:?}",
                            t.name
                        ))
                    }
                })
                .collect::<Result<Vec<_>, _>>()
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(|message| MeshError::InvalidMorphTargets {
            path: None,
            message,
        })?;
    if !default_weights.is_empty() && default_weights.len() != targets.len() {
        return Err(MeshError::InvalidMorphTargets {
            path: None,
            message: format!(
                "{} default weights for {} morph targets",
                default_weights.len(),
                targets.len()
            ),
        });
    }
    if let Some(w) = default_weights.iter().find(|w| !w.is_finite()) {
        return Err(MeshError::InvalidMorphTargets {
            path: None,
            message: format!("default weight {w} is not finite"),
        });
    }
    let normals: Vec<[f32; 3]> = vertex_normals(mesh)
        .into_iter()
        .map(|v| v.map(|x| x as f32))
        .collect();

    // Binary chunk layout: positions | normals | indices | target displacements. Every
    // element is 4 bytes, so every view starts 4-byte aligned as accessors require.
    let vec3_len = 12 * n;
    let mut bin = Vec::with_capacity(vec3_len * (2 + targets.len()) + 12 * mesh.triangles.len());
    let mut views = Vec::new();
    let mut accessors = Vec::new();
    let mut view = |bin: &Vec<u8>, start: usize, target: u32| {
        views.push(json!({
            "buffer": 0,
            "byteOffset": start,
            "byteLength": bin.len() - start,
            "target": target,
        }));
        views.len() - 1
    };

    let start = bin.len();
    push_vec3(&mut bin, &positions);
    let v = view(&bin, start, ARRAY_BUFFER);
    let (min, max) = bounds(&positions);
    accessors.push(json!({
        "bufferView": v, "componentType": FLOAT, "count": n, "type": "VEC3",
        "min": min, "max": max,
    }));

    let start = bin.len();
    push_vec3(&mut bin, &normals);
    let v = view(&bin, start, ARRAY_BUFFER);
    accessors.push(json!({
        "bufferView": v, "componentType": FLOAT, "count": n, "type": "VEC3",
    }));

    let start = bin.len();
    for i in mesh.triangles.iter().flatten() {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    let v = view(&bin, start, ELEMENT_ARRAY_BUFFER);
    accessors.push(json!({
        "bufferView": v, "componentType": UNSIGNED_INT,
        "count": 3 * mesh.triangles.len(), "type": "SCALAR",
    }));

    let mut target_refs = Vec::new();
    for d in &displacements {
        let start = bin.len();
        push_vec3(&mut bin, d);
        let v = view(&bin, start, ARRAY_BUFFER);
        let (min, max) = bounds(d);
        accessors.push(json!({
            "bufferView": v, "componentType": FLOAT, "count": n, "type": "VEC3",
            "min": min, "max": max,
        }));
        target_refs.push(json!({ "POSITION": accessors.len() - 1 }));
    }

    let mut primitive = json!({
        "attributes": { "POSITION": 0, "NORMAL": 1 },
        "indices": 2,
        "mode": TRIANGLES,
    });
    if let Some(cs) = colors {
        let linear: Vec<[f32; 3]> = cs.iter().map(|c| c.map(srgb_to_linear)).collect();
        let start = bin.len();
        push_vec3(&mut bin, &linear);
        let v = view(&bin, start, ARRAY_BUFFER);
        accessors.push(json!({
            "bufferView": v, "componentType": FLOAT, "count": n, "type": "VEC3",
        }));
        primitive["attributes"]["COLOR_0"] = json!(accessors.len() - 1);
    }
    let mut gl_mesh = json!({ "primitives": [] });
    if !targets.is_empty() {
        primitive["targets"] = Value::Array(target_refs);
        let weights: Vec<f64> = if default_weights.is_empty() {
            vec![0.0; targets.len()]
        } else {
            default_weights.to_vec()
        };
        gl_mesh["weights"] = json!(weights);
        let names: Vec<&str> = targets.iter().map(|t| t.name.as_str()).collect();
        gl_mesh["extras"] = json!({ "targetNames": names });
    }
    gl_mesh["primitives"] = json!([primitive]);

    let root = json!({
        "asset": { "version": "2.0", "generator": "cafm" },
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0 }],
        "meshes": [gl_mesh],
        "buffers": [{ "byteLength": bin.len() }],
        "bufferViews": views,
        "accessors": accessors,
    });
    let mut json_bytes = serde_json::to_vec(&root)
        .map_err(|e| MeshError::invalid(format!("cannot encode the glTF JSON: {e}")))?;
    // Chunks are padded to 4 bytes: JSON with spaces, BIN with zeros (GLB spec).
    while json_bytes.len() % 4 != 0 {
        json_bytes.push(b' ');
    }
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let total = 12 + 8 + json_bytes.len() + 8 + bin.len();
    let total = u32::try_from(total)
        .map_err(|_| MeshError::invalid(format!("a GLB of {total} bytes exceeds 4 GiB")))?;
    let mut out = Vec::with_capacity(total as usize);
    out.extend_from_slice(GLB_MAGIC);
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&total.to_le_bytes());
    // Both lengths are below `total`, which fits in u32.
    out.extend_from_slice(&(json_bytes.len() as u32).to_le_bytes());
    out.extend_from_slice(&CHUNK_JSON.to_le_bytes());
    out.extend_from_slice(&json_bytes);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(&CHUNK_BIN.to_le_bytes());
    out.extend_from_slice(&bin);
    Ok(out)
}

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
    check_accessor_indices(bytes).map_err(fmt)?;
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
            check_accessor(
                &pos_acc,
                &[DataType::F32],
                Dimensions::Vec3,
                &buffers,
                total,
            )
            .map_err(|m| fmt(format!("{}: POSITION accessor: {m}", what())))?;
            if let Some(acc) = prim.indices() {
                check_accessor(
                    &acc,
                    &[DataType::U8, DataType::U16, DataType::U32],
                    Dimensions::Scalar,
                    &buffers,
                    total,
                )
                .map_err(|m| fmt(format!("{}: index accessor: {m}", what())))?;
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
            if let Some(&bad) = indices.iter().find(|&&i| i as usize >= count) {
                return Err(fmt(format!(
                    "{}: index {bad} out of range ({count} vertices)",
                    what()
                )));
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
fn check_accessor_indices(bytes: &[u8]) -> Result<(), String> {
    let Ok(unchecked) = ::gltf::Gltf::from_slice_without_validation(bytes) else {
        // Not parseable at all: `from_slice` reports why.
        return Ok(());
    };
    let root = unchecked.document.as_json();
    let count = root.accessors.len();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            let attributes = prim.attributes.values().map(|i| i.value());
            if let Some(bad) = attributes
                .chain(prim.indices.iter().map(|i| i.value()))
                .find(|&i| i >= count)
            {
                return Err(format!(
                    "mesh {m} primitive {p} refers to accessor {bad}, but the file has {count}"
                ));
            }
        }
    }
    Ok(())
}

/// Why a buffer could not be loaded: a message for the glTF file, or an error that
/// names the buffer's own file.
enum BufferError {
    Message(String),
    Mesh(MeshError),
}

impl From<String> for BufferError {
    fn from(m: String) -> Self {
        BufferError::Message(m)
    }
}

/// The data of every buffer, each exactly its declared `byteLength` (a GLB's binary
/// chunk may carry up to 3 padding bytes more, which are dropped).
///
/// A buffer without a URI is the GLB binary chunk. A `data:` URI must be base64. Any
/// other URI must be a relative path (percent-decoded) with no `..` component and no
/// scheme, whose canonical path lies inside the canonical `folder` (so a symlink
/// cannot lead out) and is a regular file, of which only `byteLength` bytes are read.
/// Without a `folder` (bytes read from memory) no external file is read at all.
fn load_buffers(
    doc: &::gltf::Document,
    blob: Option<&[u8]>,
    folder: Option<&Path>,
) -> Result<Vec<Vec<u8>>, BufferError> {
    use base64::Engine as _;
    let mut out = Vec::new();
    for buffer in doc.buffers() {
        let i = buffer.index();
        let len = buffer.length();
        let (data, source) = match buffer.source() {
            ::gltf::buffer::Source::Bin => {
                let blob = blob.ok_or_else(|| {
                    format!("buffer {i} has no URI and the file has no GLB binary chunk")
                })?;
                (blob.to_vec(), "the GLB binary chunk".to_string())
            }
            ::gltf::buffer::Source::Uri(uri) if uri.starts_with("data:") => {
                let (head, payload) = uri
                    .split_once(',')
                    .ok_or_else(|| format!("buffer {i}: malformed data: URI (no comma)"))?;
                if !head.ends_with(";base64") {
                    return Err(format!(
                        "buffer {i}: only base64 data: URIs are supported, found {head:?}"
                    )
                    .into());
                }
                let data = base64::engine::general_purpose::STANDARD
                    .decode(payload)
                    .map_err(|e| format!("buffer {i}: bad base64 in its data: URI: {e}"))?;
                (data, "its data: URI".to_string())
            }
            ::gltf::buffer::Source::Uri(uri) => {
                let path = external_path(folder, uri).map_err(|m| format!("buffer {i}: {m}"))?;
                let data = crate::read::read_regular_file(&path, Some(len as u64))
                    .map_err(BufferError::Mesh)?;
                (data, format!("{}", path.display()))
            }
        };
        if data.len() < len {
            return Err(format!(
                "buffer {i} declares {len} bytes, {source} holds {}",
                data.len()
            )
            .into());
        }
        let mut data = data;
        data.truncate(len);
        out.push(data);
    }
    Ok(out)
}

/// The file a buffer URI names, if it is a relative path that stays inside `folder`.
fn external_path(folder: Option<&Path>, uri: &str) -> Result<std::path::PathBuf, String> {
    let Some(folder) = folder else {
        return Err(format!(
            "external file {uri:?} is not read: the glTF was given as bytes, without a folder"
        ));
    };
    let refuse = |why: &str| {
        Err(format!(
            "refusing buffer URI {uri:?}: {why}; only the GLB binary chunk, data: URIs and \
             relative paths inside the glTF file's folder are read"
        ))
    };
    // A scheme (`http:`, `file:`) or a drive letter (`C:`) before the first slash.
    if uri
        .split(['/', '\\'])
        .next()
        .is_some_and(|first| first.contains(':'))
    {
        return refuse("a URI scheme");
    }
    let decoded = match urlencoding::decode(uri) {
        Ok(d) => d.into_owned(),
        Err(_) => return refuse("its percent-encoding is not UTF-8"),
    };
    if decoded.contains('\0') {
        return refuse("a NUL byte");
    }
    let rel = Path::new(&decoded);
    if decoded.starts_with(['/', '\\']) || rel.is_absolute() || rel.has_root() {
        return refuse("an absolute path");
    }
    if rel.components().any(|c| {
        !matches!(
            c,
            std::path::Component::Normal(_) | std::path::Component::CurDir
        )
    }) || decoded.split(['/', '\\']).any(|c| c == "..")
    {
        return refuse("a path leaving the folder (`..`)");
    }
    let base = folder
        .canonicalize()
        .map_err(|e| format!("cannot resolve the folder {}: {e}", folder.display()))?;
    let joined = folder.join(rel);
    let target = joined
        .canonicalize()
        .map_err(|e| format!("cannot open {}: {e}", joined.display()))?;
    if !target.starts_with(&base) {
        return refuse(&format!(
            "it resolves to {}, outside {} (a symlink)",
            target.display(),
            base.display()
        ));
    }
    Ok(target)
}

/// Checks what the gltf crate's accessor readers assume without checking (they
/// `debug_assert`, `unreachable!`, compute unchecked offsets or allocate `count`
/// elements): the component type and shape, a non-zero count, byte ranges that fit in
/// their buffer views, and views that fit in the bytes actually loaded (`buffers`).
/// A sparse accessor without a view is all zeros plus its substitutions; its `count`
/// is bounded by no data, so it must not describe more bytes than the file's buffers
/// hold in all (`total`). Keeps a malformed file an error rather than a panic or an
/// allocation of terabytes.
fn check_accessor(
    acc: &::gltf::Accessor<'_>,
    types: &[DataType],
    dims: Dimensions,
    buffers: &[Vec<u8>],
    total: usize,
) -> Result<(), String> {
    if !types.contains(&acc.data_type()) || acc.dimensions() != dims {
        return Err(format!(
            "unexpected type {:?} {:?}",
            acc.dimensions(),
            acc.data_type()
        ));
    }
    if acc.count() == 0 {
        return Err("count is 0".into());
    }
    if let Some(view) = acc.view() {
        check_range(&view, acc.offset(), acc.count(), acc.size(), buffers)?;
    } else if acc.sparse().is_some() {
        let bytes = acc.count().checked_mul(acc.size());
        if bytes.is_none_or(|b| b > total) {
            return Err(format!(
                "sparse accessor of {} elements without a buffer view describes more bytes \
                 than the file's buffers hold ({total})",
                acc.count()
            ));
        }
    } else {
        return Err("no buffer view and not sparse".into());
    }
    if let Some(sp) = acc.sparse() {
        if sp.count() == 0 || sp.count() > acc.count() {
            return Err(format!(
                "sparse count {} is not in 1..={}",
                sp.count(),
                acc.count()
            ));
        }
        let (idx, val) = (sp.indices(), sp.values());
        check_range(
            &idx.view(),
            idx.offset(),
            sp.count(),
            idx.index_type().size(),
            buffers,
        )
        .map_err(|m| format!("sparse indices: {m}"))?;
        check_range(&val.view(), val.offset(), sp.count(), acc.size(), buffers)
            .map_err(|m| format!("sparse values: {m}"))?;
    }
    Ok(())
}

/// `count` elements of `size` bytes from `offset` fit in `view`, and `view` in the
/// bytes its buffer actually has.
fn check_range(
    view: &::gltf::buffer::View<'_>,
    offset: usize,
    count: usize,
    size: usize,
    buffers: &[Vec<u8>],
) -> Result<(), String> {
    let stride = view.stride().unwrap_or(size);
    if stride < size {
        return Err(format!(
            "byte stride {stride} below the element size {size}"
        ));
    }
    let have = buffers.get(view.buffer().index()).map_or(0, Vec::len);
    let view_end = view.offset().checked_add(view.length());
    if view_end.is_none_or(|e| e > have) {
        return Err(format!(
            "buffer view {} (bytes {}..+{}) exceeds its buffer {} ({have} bytes)",
            view.index(),
            view.offset(),
            view.length(),
            view.buffer().index()
        ));
    }
    let end = count
        .checked_sub(1)
        .and_then(|c| c.checked_mul(stride))
        .and_then(|b| b.checked_add(offset))
        .and_then(|b| b.checked_add(size));
    match end {
        Some(end) if end <= view.length() => Ok(()),
        None if count == 0 => Err("count is 0".into()),
        _ => Err(format!(
            "{count} elements from byte {offset} exceed buffer view {} ({} bytes)",
            view.index(),
            view.length()
        )),
    }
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
