//! Writing binary glTF 2.0 (GLB): `f32` positions, unit normals, `u32` indices, and
//! optional vertex colours, morph targets, or texture coordinates and an embedded texture.

use std::io::Write;
use std::path::Path;

use cafm_trimesh::{TriMesh, vertex_normals};
use serde_json::{Value, json};

use crate::atomic::write_atomic;
use crate::error::{MeshError, MeshProblem, MorphProblem};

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
    let glb = encode_glb(mesh, targets, default_weights, None, None).map_err(|e| e.at(path))?;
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
    let glb = encode_glb(mesh, targets, default_weights, None, None)?;
    w.write_all(&glb).map_err(MeshError::stream)?;
    w.flush().map_err(MeshError::stream)
}

/// Writes a mesh with one sRGB colour per vertex as GLB atomically (see
/// [`write_glb_colored_to`]).
pub fn write_glb_colored(path: &Path, mesh: &TriMesh, colors: &[[u8; 3]]) -> Result<(), MeshError> {
    let glb = encode_glb(mesh, &[], &[], Some(colors), None).map_err(|e| e.at(path))?;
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
    let glb = encode_glb(mesh, &[], &[], Some(colors), None)?;
    w.write_all(&glb).map_err(MeshError::stream)?;
    w.flush().map_err(MeshError::stream)
}

/// A texture for a GLB: one texture coordinate per vertex and the PNG the material's
/// `baseColorTexture` embeds.
#[derive(Debug, Clone, Copy)]
pub struct GlbTexture<'a> {
    /// `[u, v]` per vertex, `(0, 0)` the image's top-left corner (glTF's convention).
    pub uv: &'a [[f32; 2]],
    /// The PNG bytes.
    pub png: &'a [u8],
    /// Unit normals per vertex to store instead of the mesh's own: a mesh split at UV
    /// seams keeps the normals of the unsplit surface, so seams do not show as creases.
    pub normals: Option<&'a [[f64; 3]]>,
}

/// Writes a textured mesh as GLB atomically (see [`write_glb_textured_to`]).
pub fn write_glb_textured(
    path: &Path,
    mesh: &TriMesh,
    texture: &GlbTexture<'_>,
) -> Result<(), MeshError> {
    let glb = encode_glb(mesh, &[], &[], None, Some(texture)).map_err(|e| e.at(path))?;
    write_atomic(path, |w| w.write_all(&glb).map_err(MeshError::stream))
}

/// As [`write_glb_to`], with a `TEXCOORD_0` attribute (`f32` VEC2) and one material whose
/// `pbrMetallicRoughness.baseColorTexture` is the embedded PNG (`image/png` in the binary
/// chunk; linear filtering with mipmaps, clamped at the edges; metallic 0, roughness 1;
/// opaque, so the texture's alpha is not drawn). Fails unless there is one texture
/// coordinate (and normal, when given) per vertex, all finite, and the PNG starts with the
/// PNG signature.
pub fn write_glb_textured_to(
    w: &mut dyn Write,
    mesh: &TriMesh,
    texture: &GlbTexture<'_>,
) -> Result<(), MeshError> {
    let glb = encode_glb(mesh, &[], &[], None, Some(texture))?;
    w.write_all(&glb).map_err(MeshError::stream)?;
    w.flush().map_err(MeshError::stream)
}

/// Checks a texture against its mesh.
fn check_texture(mesh: &TriMesh, t: &GlbTexture<'_>) -> Result<(), MeshError> {
    let n = mesh.positions.len();
    let count = |got: usize, what: &'static str| {
        if got == n {
            Ok(())
        } else {
            Err(MeshError::invalid(MeshProblem::AttributeCount {
                attribute: what,
                got,
                vertices: n,
            }))
        }
    };
    count(t.uv.len(), "TEXCOORD_0")?;
    if let Some(normals) = t.normals {
        count(normals.len(), "NORMAL")?;
    }
    if let Some(vertex) = t.uv.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
        return Err(MeshError::invalid(MeshProblem::NonFiniteUv { vertex }));
    }
    if !t.png.starts_with(b"\x89PNG\r\n\x1a\n") {
        return Err(MeshError::invalid(MeshProblem::NotPng));
    }
    Ok(())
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

/// A normal as a unit `f32` vector (zero stays zero).
fn unit_f32(v: [f64; 3]) -> [f32; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if l > 0.0 && l.is_finite() {
        v.map(|x| (x / l) as f32)
    } else {
        [0.0; 3]
    }
}

/// `v` as `f32`, or `None` when it leaves the `f32` range (finite `f64` only).
fn to_f32(v: [f64; 3]) -> Option<[f32; 3]> {
    let f = v.map(|x| x as f32);
    f.iter().all(|x| x.is_finite()).then_some(f)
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
    texture: Option<&GlbTexture<'_>>,
) -> Result<Vec<u8>, MeshError> {
    mesh.validate()?;
    if let Some(t) = texture {
        check_texture(mesh, t)?;
    }
    if let Some(c) = colors {
        crate::ply::check_colors(mesh, c)?;
    }
    if mesh.triangles.is_empty() {
        return Err(MeshError::invalid(MeshProblem::NoTriangles));
    }
    let n = mesh.positions.len();
    let positions = mesh
        .positions
        .iter()
        .enumerate()
        .map(|(vertex, &position)| {
            to_f32(position).ok_or(MeshProblem::OutsideF32 { vertex, position })
        })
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
        .map(|(target, t)| {
            t.displacements
                .iter()
                .enumerate()
                .map(|(vertex, &displacement)| {
                    to_f32(displacement).ok_or_else(|| {
                        let name = t.name.clone();
                        if displacement.iter().all(|x| x.is_finite()) {
                            MorphProblem::OutsideF32 {
                                target,
                                name,
                                vertex,
                                displacement,
                            }
                        } else {
                            MorphProblem::NonFinite {
                                target,
                                name,
                                vertex,
                                displacement,
                            }
                        }
                    })
                })
                .collect::<Result<Vec<_>, _>>()
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(MeshError::morph)?;
    if !default_weights.is_empty() && default_weights.len() != targets.len() {
        return Err(MeshError::morph(MorphProblem::WeightCount {
            weights: default_weights.len(),
            targets: targets.len(),
        }));
    }
    if let Some(&weight) = default_weights.iter().find(|w| !w.is_finite()) {
        return Err(MeshError::morph(MorphProblem::NonFiniteWeight { weight }));
    }
    let normals: Vec<[f32; 3]> = match texture.and_then(|t| t.normals) {
        Some(given) => given.iter().map(|v| unit_f32(*v)).collect(),
        None => vertex_normals(mesh)
            .into_iter()
            .map(|v| v.map(|x| x as f32))
            .collect(),
    };

    // Binary chunk layout: positions | normals | indices | target displacements. Every
    // element is 4 bytes, so every view starts 4-byte aligned as accessors require.
    let vec3_len = 12 * n;
    let mut bin = Vec::with_capacity(vec3_len * (2 + targets.len()) + 12 * mesh.triangles.len());
    let mut views = Vec::new();
    let mut accessors = Vec::new();
    let mut view = |bin: &Vec<u8>, start: usize, target: u32| {
        let mut v = json!({
            "buffer": 0,
            "byteOffset": start,
            "byteLength": bin.len() - start,
        });
        // An image's view has no target (glTF 2.0 §3.6.2.2).
        if target != 0 {
            v["target"] = json!(target);
        }
        views.push(v);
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
    let mut images = None;
    if let Some(t) = texture {
        let start = bin.len();
        for p in t.uv {
            for x in p {
                bin.extend_from_slice(&x.to_le_bytes());
            }
        }
        let v = view(&bin, start, ARRAY_BUFFER);
        accessors.push(json!({
            "bufferView": v, "componentType": FLOAT, "count": n, "type": "VEC2",
        }));
        primitive["attributes"]["TEXCOORD_0"] = json!(accessors.len() - 1);
        primitive["material"] = json!(0);
        let start = bin.len();
        bin.extend_from_slice(t.png);
        let v = view(&bin, start, 0);
        // Keep the next view 4-byte aligned.
        while bin.len() % 4 != 0 {
            bin.push(0);
        }
        images = Some(json!([{ "bufferView": v, "mimeType": "image/png" }]));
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

    // Padding before the length is taken, so the buffer's byteLength is the chunk's.
    if texture.is_some() {
        while bin.len() % 4 != 0 {
            bin.push(0);
        }
    }
    let mut root = json!({
        "asset": { "version": "2.0", "generator": "cafm" },
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0 }],
        "meshes": [gl_mesh],
        "buffers": [{ "byteLength": bin.len() }],
        "bufferViews": views,
        "accessors": accessors,
    });
    if let Some(images) = images {
        root["images"] = images;
        // LINEAR, LINEAR_MIPMAP_LINEAR, CLAMP_TO_EDGE.
        root["samplers"] = json!([{
            "magFilter": 9729, "minFilter": 9987, "wrapS": 33071, "wrapT": 33071,
        }]);
        root["textures"] = json!([{ "sampler": 0, "source": 0 }]);
        root["materials"] = json!([{
            "name": "cafm texture",
            "pbrMetallicRoughness": {
                "baseColorTexture": { "index": 0 },
                "metallicFactor": 0.0,
                "roughnessFactor": 1.0,
            },
        }]);
    }
    let mut json_bytes = serde_json::to_vec(&root).map_err(|e| {
        MeshError::invalid(MeshProblem::Json {
            message: e.to_string(),
        })
    })?;
    // Chunks are padded to 4 bytes: JSON with spaces, BIN with zeros (GLB spec).
    while json_bytes.len() % 4 != 0 {
        json_bytes.push(b' ');
    }
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let total = 12 + 8 + json_bytes.len() + 8 + bin.len();
    let total = u32::try_from(total)
        .map_err(|_| MeshError::invalid(MeshProblem::GlbSize { bytes: total }))?;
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
