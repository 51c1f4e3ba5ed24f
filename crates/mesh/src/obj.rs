//! Wavefront OBJ: positions (`v`) and faces (`f`); everything else is ignored.
//!
//! The reader is our own rather than `tobj`'s: tobj renumbers vertices by first use
//! in the faces (and per object), which would break the vertex order that landmark
//! indices refer to. Here vertex `k` of the file is vertex `k` of the mesh.

use std::io::Write;
use std::path::Path;

use cafm_trimesh::TriMesh;

use crate::atomic::write_atomic;
use crate::error::MeshError;

/// Writes a mesh as OBJ atomically (see [`write_obj_to`]).
pub fn write_obj(path: &Path, mesh: &TriMesh) -> Result<(), MeshError> {
    mesh.validate().map_err(|e| e.at(path))?;
    write_atomic(path, |w| write_obj_to(w, mesh))
}

/// Writes a mesh as OBJ to `w`: `v x y z` lines in Rust's shortest round-trip float
/// formatting (so every `f64` reads back bit-exactly), then 1-based `f a b c` lines.
pub fn write_obj_to(w: &mut dyn Write, mesh: &TriMesh) -> Result<(), MeshError> {
    mesh.validate()?;
    let io = MeshError::stream;
    writeln!(
        w,
        "# cafm mesh: {} vertices, {} triangles",
        mesh.positions.len(),
        mesh.triangles.len()
    )
    .map_err(io)?;
    for [x, y, z] in &mesh.positions {
        // `{:?}` is shortest round-trip, using an exponent for very large/small values.
        writeln!(w, "v {x:?} {y:?} {z:?}").map_err(io)?;
    }
    for [a, b, c] in &mesh.triangles {
        writeln!(
            w,
            "f {} {} {}",
            u64::from(*a) + 1,
            u64::from(*b) + 1,
            u64::from(*c) + 1
        )
        .map_err(io)?;
    }
    w.flush().map_err(io)
}

/// Writes a textured mesh as OBJ with its material and texture beside it, each file
/// atomically: `NAME.png` (the given PNG bytes), `NAME.mtl` (one material, `map_Kd
/// NAME.png`, white diffuse, no specular) and `NAME.obj` (`mtllib`, `usemtl`, `v`, then
/// `vt u 1−v` per vertex, OBJ's `v` growing upwards, then `f a/a b/b c/c`). `path` names the
/// OBJ; the others take its stem. The mesh is the one the texture coordinates belong to
/// (split at UV seams), so vertex `k` is `v` line `k` and `vt` line `k`.
pub fn write_obj_textured(
    path: &Path,
    mesh: &TriMesh,
    uv: &[[f32; 2]],
    png: &[u8],
) -> Result<(), MeshError> {
    mesh.validate().map_err(|e| e.at(path))?;
    if uv.len() != mesh.positions.len() {
        return Err(
            MeshError::invalid(crate::error::MeshProblem::AttributeCount {
                attribute: "vt",
                got: uv.len(),
                vertices: mesh.positions.len(),
            })
            .at(path),
        );
    }
    if let Some(vertex) = uv.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
        return Err(MeshError::invalid(crate::error::MeshProblem::NonFiniteUv { vertex }).at(path));
    }
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "mesh".into());
    let png_path = path.with_extension("png");
    let mtl_path = path.with_extension("mtl");
    write_atomic(&png_path, |w| w.write_all(png).map_err(MeshError::stream))?;
    write_atomic(&mtl_path, |w| {
        write!(
            w,
            "# cafm material\nnewmtl cafm\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nd 1\nillum 1\nmap_Kd {stem}.png\n"
        )
        .map_err(MeshError::stream)
    })?;
    write_atomic(path, |w| {
        let io = MeshError::stream;
        writeln!(
            w,
            "# cafm mesh: {} vertices, {} triangles, textured\nmtllib {stem}.mtl\nusemtl cafm",
            mesh.positions.len(),
            mesh.triangles.len()
        )
        .map_err(io)?;
        for [x, y, z] in &mesh.positions {
            writeln!(w, "v {x:?} {y:?} {z:?}").map_err(io)?;
        }
        for [u, v] in uv {
            writeln!(w, "vt {:?} {:?}", f64::from(*u), 1.0 - f64::from(*v)).map_err(io)?;
        }
        for t in &mesh.triangles {
            let [a, b, c] = t.map(|i| u64::from(i) + 1);
            writeln!(w, "f {a}/{a} {b}/{b} {c}/{c}").map_err(io)?;
        }
        w.flush().map_err(io)
    })
}

/// Parses OBJ: `v x y z [w]` (extra values such as vertex colours ignored) and
/// `f v[/vt][/vn] …` with 1-based or negative (relative) indices; polygons are
/// fan-triangulated. Needs at least one face.
pub(crate) fn parse_obj(path: &Path, bytes: &[u8]) -> Result<TriMesh, MeshError> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        MeshError::format(path, format!("not UTF-8 text (byte {})", e.valid_up_to()))
    })?;
    let mut mesh = TriMesh::default();
    // Triangles with their 1-based line, checked against the final vertex count (some
    // writers reference vertices defined further down).
    let mut tri_lines: Vec<usize> = Vec::new();
    for (ln, raw) in text.lines().enumerate() {
        let line_no = ln + 1;
        let err = |m: String| MeshError::format(path, format!("line {line_no}: {m}"));
        let line = raw.split('#').next().unwrap_or("");
        let mut tok = line.split_whitespace();
        match tok.next() {
            Some("v") => {
                let mut p = [0.0f64; 3];
                for (k, c) in p.iter_mut().enumerate() {
                    let t = tok
                        .next()
                        .ok_or_else(|| err(format!("vertex has {k} coordinates, needs 3")))?;
                    *c = t
                        .parse()
                        .map_err(|_| err(format!("invalid vertex coordinate {t:?}")))?;
                    if !c.is_finite() {
                        return Err(err(format!("non-finite vertex coordinate {t:?}")));
                    }
                }
                mesh.positions.push(p);
            }
            Some("f") => {
                let n = mesh.positions.len() as i64;
                let idx = tok
                    .map(|t| {
                        let v = t.split('/').next().unwrap_or("");
                        let k: i64 = v
                            .parse()
                            .map_err(|_| err(format!("invalid face vertex {t:?}")))?;
                        // OBJ: 1-based; negative counts back from the latest vertex.
                        let i = match k {
                            0 => return Err(err("face vertex index 0 (OBJ is 1-based)".into())),
                            k if k > 0 => k - 1,
                            k => n + k,
                        };
                        u32::try_from(i).map_err(|_| err(format!("face vertex {t:?} out of range")))
                    })
                    .collect::<Result<Vec<u32>, _>>()?;
                if idx.len() < 3 {
                    return Err(err(format!("face has {} vertices, needs 3", idx.len())));
                }
                for k in 2..idx.len() {
                    mesh.triangles.push([idx[0], idx[k - 1], idx[k]]);
                    tri_lines.push(line_no);
                }
            }
            _ => {}
        }
    }
    if mesh.triangles.is_empty() {
        return Err(MeshError::format(path, "no faces (no geometry)"));
    }
    let n = mesh.positions.len();
    for (tri, line_no) in mesh.triangles.iter().zip(&tri_lines) {
        if let Some(&i) = tri.iter().find(|&&i| i as usize >= n) {
            return Err(MeshError::format(
                path,
                format!(
                    "line {line_no}: face vertex {} out of range ({n} vertices)",
                    u64::from(i) + 1
                ),
            ));
        }
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<TriMesh, MeshError> {
        parse_obj(Path::new("t.obj"), s.as_bytes())
    }

    #[test]
    fn quads_negative_indices_and_slashes() {
        let m = parse(
            "# c\nv 0 0 0\nv 1 0 0 1.0\nv 1 1 0 0.5 0.5 0.5\nv 0 1 0\nvn 0 0 1\n\
             o a\nf 1/1/1 2//1 3 -1\nf -4 -3 -2\n",
        )
        .unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3], [0, 1, 2]]);
    }

    #[test]
    fn errors_name_the_line() {
        let e = parse("v 0 0 0\nv 1 x 0\n").unwrap_err().to_string();
        assert!(e.contains("t.obj") && e.contains("line 2"), "{e}");
        let e = parse("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 4") && e.contains("out of range"), "{e}");
        let e = parse("v 0 0 0\n").unwrap_err().to_string();
        assert!(e.contains("no faces"), "{e}");
        let e = parse("v 0 0 0\nf 1 2\n").unwrap_err().to_string();
        assert!(e.contains("needs 3"), "{e}");
        let e = parse("v 0 0 0\nf 0 1 1\n").unwrap_err().to_string();
        assert!(e.contains("1-based"), "{e}");
    }
}
