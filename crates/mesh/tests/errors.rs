//! Bad input and bad meshes give typed errors naming the file, never a panic, and a
//! failed write leaves the target untouched.

mod common;

use std::path::{Path, PathBuf};

use cafm_mesh::{
    InvalidMeshKind, MeshError, MeshFormat, MeshProblem, TriMesh, read, write, write_ply_to,
};
use common::octahedron;

fn format_error(path: &Path) -> String {
    match read(path) {
        Err(e @ MeshError::Format { .. }) => {
            let MeshError::Format { path: p, message } = &e else {
                unreachable!()
            };
            assert_eq!(p, path, "error names the file");
            assert!(e.to_string().starts_with(&path.display().to_string()));
            message.clone()
        }
        other => panic!("{}: expected a format error, got {other:?}", path.display()),
    }
}

#[test]
fn malformed_obj() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.obj");
    std::fs::write(&path, "v 0 0 0\nv 1 0 0\nv 0 1 zero\nf 1 2 3\n").unwrap();
    assert!(format_error(&path).contains("line 3"));
    std::fs::write(&path, "# only a comment\nvn 0 0 1\n").unwrap();
    assert!(format_error(&path).contains("no faces"));
    std::fs::write(&path, [0xff, 0xfe, 0x00]).unwrap();
    assert!(format_error(&path).contains("UTF-8"));
}

#[test]
fn truncated_binary_ply() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cut.ply");
    let mut buf = Vec::new();
    write_ply_to(&mut buf, &octahedron(), true).unwrap();
    // Cut inside the last face record (8 faces of 13 bytes after 6 × 24 vertex bytes).
    buf.truncate(buf.len() - 5);
    std::fs::write(&path, &buf).unwrap();
    let m = format_error(&path);
    assert!(
        m.contains("element face 7") && m.contains("truncated"),
        "{m}"
    );
    // Cut inside the vertices.
    buf.truncate(buf.len() - 8 * 13);
    std::fs::write(&path, &buf).unwrap();
    let m = format_error(&path);
    assert!(
        m.contains("element vertex 5") && m.contains("truncated"),
        "{m}"
    );
}

#[test]
fn ply_face_index_out_of_range() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("range.ply");
    let mut buf = Vec::new();
    write_ply_to(&mut buf, &octahedron(), true).unwrap();
    // Patch face 4's second index (bytes: count, i0, i1, …) to 6 = vertex count.
    let at = buf.len() - 8 * 13 + 4 * 13 + 1 + 4;
    buf[at..at + 4].copy_from_slice(&6i32.to_le_bytes());
    std::fs::write(&path, &buf).unwrap();
    let m = format_error(&path);
    assert!(
        m.contains("element face 4: vertex index 6 out of range (6 vertices)"),
        "{m}"
    );
    // The same in ASCII.
    let text = format!(
        "ply\nformat ascii 1.0\nelement vertex 6\nproperty double x\nproperty double y\n\
         property double z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n{}3 0 1 99\n",
        "0 0 0\n".repeat(6)
    );
    std::fs::write(&path, text).unwrap();
    assert!(format_error(&path).contains("vertex index 99 out of range"));
}

#[test]
fn corrupt_glb_and_gltf() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("junk.glb");
    std::fs::write(&path, b"glTF\x02\0\0\0garbage").unwrap();
    format_error(&path);
    let path = dir.path().join("empty.gltf");
    std::fs::write(&path, r#"{"asset":{"version":"2.0"}}"#).unwrap();
    assert!(format_error(&path).contains("no triangle"));
}

#[test]
fn unsupported_extension() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mesh.stl");
    std::fs::write(&path, "solid").unwrap();
    assert!(matches!(read(&path), Err(MeshError::UnsupportedFormat { path: p }) if p == path));
    assert!(matches!(
        MeshFormat::from_path(&path),
        Err(MeshError::UnsupportedFormat { .. })
    ));
    assert!(matches!(
        read(Path::new("noext")),
        Err(MeshError::UnsupportedFormat { .. })
    ));
    assert_eq!(
        MeshFormat::from_path(Path::new("A.PLY")).unwrap(),
        MeshFormat::PlyBinary
    );
    assert_eq!(
        MeshFormat::from_path(Path::new("a.obj")).unwrap(),
        MeshFormat::Obj
    );
    assert_eq!(
        MeshFormat::from_path(Path::new("a.glb")).unwrap(),
        MeshFormat::Glb
    );
}

#[test]
fn missing_file_and_directory_are_io_errors() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("nope.obj");
    assert!(matches!(read(&path), Err(MeshError::Io { path: p, .. }) if p == path));
    let path = dir.path().join("no/such/dir/m.obj");
    let e = write(&path, &octahedron(), MeshFormat::Obj).unwrap_err();
    assert!(
        matches!(&e, MeshError::Io { path: p, .. } if p == &path),
        "{e:?}"
    );
}

const FORMATS: [(MeshFormat, &str); 4] = [
    (MeshFormat::Obj, "obj"),
    (MeshFormat::PlyAscii, "ply"),
    (MeshFormat::PlyBinary, "ply"),
    (MeshFormat::Glb, "glb"),
];

/// Files in `dir` (to see that no temporary file is left behind).
fn listing(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    v.sort();
    v
}

#[test]
fn invalid_meshes_are_rejected_and_leave_existing_files_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let mut out_of_range = octahedron();
    out_of_range.triangles[3][1] = 6; // == vertex count
    let mut non_finite = octahedron();
    non_finite.positions[2][0] = f64::INFINITY;
    let mut beyond_f32 = octahedron();
    beyond_f32.positions[1][2] = 1e39;
    let empty = TriMesh {
        positions: vec![[0.0; 3]],
        triangles: vec![],
    };
    for (format, ext) in FORMATS {
        let path = dir.path().join(format!("keep-{format:?}.{ext}"));
        std::fs::write(&path, "precious").unwrap();
        let before = listing(dir.path());
        type Want = fn(&MeshProblem) -> bool;
        let mut bad: Vec<(&TriMesh, &str, Want)> = vec![
            (&out_of_range, "triangle 3", |p| {
                matches!(
                    p,
                    MeshProblem::Geometry(InvalidMeshKind::IndexOutOfRange { triangle: 3, .. })
                )
            }),
            (&non_finite, "vertex 2", |p| {
                matches!(
                    p,
                    MeshProblem::Geometry(InvalidMeshKind::NonFiniteVertex { vertex: 2, .. })
                )
            }),
        ];
        if format == MeshFormat::Glb {
            bad.push((&beyond_f32, "f32 range", |p| {
                matches!(p, MeshProblem::OutsideF32 { vertex: 1, .. })
            }));
            bad.push((&empty, "at least one triangle", |p| {
                matches!(p, MeshProblem::NoTriangles)
            }));
        }
        for (mesh, want, kind) in bad {
            let e = write(&path, mesh, format).unwrap_err();
            match &e {
                MeshError::InvalidMesh {
                    path: Some(p),
                    problem,
                } => {
                    assert_eq!(p, &path);
                    assert!(kind(problem), "{format:?}: {problem:?}");
                    assert!(e.to_string().contains(want), "{format:?}: {e}");
                }
                other => panic!("{format:?}: {other:?}"),
            }
            assert!(e.to_string().starts_with(&path.display().to_string()));
            assert_eq!(std::fs::read_to_string(&path).unwrap(), "precious");
            assert_eq!(listing(dir.path()), before, "no temporary file left");
        }
        // A valid write replaces the file.
        write(&path, &octahedron(), format).unwrap();
        assert_ne!(std::fs::read(&path).unwrap(), b"precious");
        assert_eq!(listing(dir.path()), before);
    }
}

#[test]
fn validate_reports_the_first_problem() {
    let mut m = octahedron();
    assert!(m.validate().is_ok());
    m.triangles[5] = [0, 1, 7];
    let e = m.validate().unwrap_err().to_string();
    assert_eq!(
        e,
        "invalid mesh: triangle 5 [0, 1, 7] has vertex index 7, but the mesh has 6 vertices"
    );
    m.positions[4][2] = f64::NAN;
    assert!(m.validate().unwrap_err().to_string().contains("vertex 4"));
}

/// A `.gltf` with an external buffer: 4 `f32` vertices (48 bytes) then 6 `u16` indices.
fn write_gltf(dir: &Path, accessors: serde_json::Value, primitives: serde_json::Value) -> PathBuf {
    let mut bin = Vec::new();
    for v in [0.0f32, 0., 0., 1., 0., 0., 1., 1., 0., 0., 1., 0.5] {
        bin.extend_from_slice(&v.to_le_bytes());
    }
    for i in [0u16, 1, 2, 0, 2, 3] {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    std::fs::write(dir.join("data.bin"), &bin).unwrap();
    let json = serde_json::json!({
        "asset": { "version": "2.0" },
        "buffers": [{ "uri": "data.bin", "byteLength": bin.len() }],
        "bufferViews": [
            { "buffer": 0, "byteOffset": 0, "byteLength": 48 },
            { "buffer": 0, "byteOffset": 48, "byteLength": 12 },
        ],
        "accessors": accessors,
        "meshes": [{ "primitives": primitives }],
    });
    let path = dir.join("m.gltf");
    std::fs::write(&path, serde_json::to_string(&json).unwrap()).unwrap();
    path
}

#[test]
fn gltf_reader_merges_lists_strips_fans_and_skips_points() {
    let dir = tempfile::tempdir().unwrap();
    let accessors = serde_json::json!([
        { "bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3" },
        { "bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR" },
    ]);
    let prims = serde_json::json!([
        { "attributes": { "POSITION": 0 }, "indices": 1 },
        { "attributes": { "POSITION": 0 }, "mode": 5 },
        { "attributes": { "POSITION": 0 }, "mode": 6 },
        { "attributes": { "POSITION": 0 }, "mode": 0 },
    ]);
    let m = read(&write_gltf(dir.path(), accessors, prims)).unwrap();
    let quad = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.5],
    ];
    assert_eq!(m.positions, [quad, quad, quad].concat());
    // Strip: (0,1,2), (1,3,2); fan: (1,2,0), (2,3,0) (glTF 2.0 §3.7.2.1), offset by 4 and 8.
    assert_eq!(
        m.triangles,
        vec![
            [0, 1, 2],
            [0, 2, 3],
            [4, 5, 6],
            [5, 7, 6],
            [9, 10, 8],
            [10, 11, 8]
        ]
    );
}

#[test]
fn malformed_gltf_accessors_are_errors_not_panics() {
    let dir = tempfile::tempdir().unwrap();
    let prims = serde_json::json!([{ "attributes": { "POSITION": 0 }, "indices": 1 }]);
    let cases = [
        // POSITION claims more vertices than its 48-byte view holds.
        (
            serde_json::json!({ "bufferView": 0, "componentType": 5126, "count": 5, "type": "VEC3" }),
            "exceed buffer view",
        ),
        (
            serde_json::json!({ "bufferView": 0, "componentType": 5123, "count": 4, "type": "VEC3" }),
            "unexpected type",
        ),
        (
            serde_json::json!({ "bufferView": 0, "componentType": 5126, "count": 0, "type": "VEC3" }),
            "count is 0",
        ),
        (
            serde_json::json!({ "bufferView": 0, "componentType": 5126, "count": 4611686018427387904u64, "type": "VEC3" }),
            "exceed",
        ),
    ];
    for (pos, want) in cases {
        let acc = serde_json::json!([
            pos,
            { "bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR" },
        ]);
        let m = format_error(&write_gltf(dir.path(), acc, prims.clone()));
        assert!(m.contains("POSITION accessor") && m.contains(want), "{m}");
    }
    // An index beyond the primitive's vertices.
    let acc = serde_json::json!([
        { "bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3" },
        { "bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR" },
    ]);
    let path = write_gltf(dir.path(), acc, prims);
    let e = read(&path).unwrap_err();
    assert!(
        matches!(&e, MeshError::IndexOutOfRange { path: p, index: 3, vertices: 3, .. } if p == &path),
        "{e:?}"
    );
    assert!(
        e.to_string().contains("index 3 out of range (3 vertices)"),
        "{e}"
    );
}
