//! Every writer's output reads back equal to what was written (OBJ/PLY bit-exact, GLB
//! equal to the f32-rounded mesh), checked by our readers and by independent ones
//! (tobj for OBJ, the gltf crate for GLB).

mod common;

use std::path::Path;

use cafm_mesh::{
    MeshFormat, TriMesh, read, vertex_normals, write, write_glb_to, write_obj_to, write_ply_to,
};
use common::{bounds, cube, f32_rounded, glb_json, octahedron, uv_sphere};
use proptest::prelude::*;

/// Compares bit patterns so `-0.0` vs `0.0` or a 1-ulp change would fail.
fn assert_bit_equal(got: &TriMesh, want: &TriMesh, what: &str) {
    assert_eq!(got.triangles, want.triangles, "{what}: triangles");
    assert_eq!(
        got.positions.len(),
        want.positions.len(),
        "{what}: vertex count"
    );
    for (i, (g, w)) in got.positions.iter().zip(&want.positions).enumerate() {
        assert_eq!(
            g.map(f64::to_bits),
            w.map(f64::to_bits),
            "{what}: vertex {i}: {g:?} vs {w:?}"
        );
    }
}

/// Writes `mesh` in every format to `dir` and checks each reads back as expected.
fn check_all_formats(dir: &Path, mesh: &TriMesh) {
    for (format, ext) in [
        (MeshFormat::Obj, "obj"),
        (MeshFormat::PlyAscii, "ply"),
        (MeshFormat::PlyBinary, "ply"),
        (MeshFormat::Glb, "glb"),
    ] {
        let path = dir.join(format!("m-{format:?}.{ext}"));
        write(&path, mesh, format).unwrap();
        let back = read(&path).unwrap();
        let want = if format == MeshFormat::Glb {
            f32_rounded(mesh)
        } else {
            mesh.clone()
        };
        assert_bit_equal(&back, &want, &format!("{format:?}"));
    }
}

#[test]
fn known_shapes_round_trip_in_every_format() {
    let dir = tempfile::tempdir().unwrap();
    // Values that need all 17 significant digits, a negative zero and a subnormal.
    let mut tricky = cube([0.1, -1.0 / 3.0, 1e-300]);
    tricky.positions[0] = [-0.0, 5e-324, 1.0 / 7.0];
    check_all_formats(dir.path(), &octahedron());
    check_all_formats(dir.path(), &uv_sphere(2.5, 12, 24));
    // GLB cannot hold 1e-300 as anything but 0 in f32; the f32-rounded expectation covers it.
    check_all_formats(dir.path(), &tricky);
}

#[test]
fn stream_writers_produce_the_path_writers_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = uv_sphere(1.0, 5, 7);
    let stream = |format: MeshFormat| {
        let mut buf = Vec::new();
        match format {
            MeshFormat::Obj => write_obj_to(&mut buf, &mesh),
            MeshFormat::PlyAscii => write_ply_to(&mut buf, &mesh, false),
            MeshFormat::PlyBinary => write_ply_to(&mut buf, &mesh, true),
            _ => write_glb_to(&mut buf, &mesh),
        }
        .unwrap();
        buf
    };
    let cases = [
        (MeshFormat::Obj, "obj"),
        (MeshFormat::PlyAscii, "ply"),
        (MeshFormat::PlyBinary, "ply"),
        (MeshFormat::Glb, "glb"),
    ];
    for (format, ext) in cases {
        let path = dir.path().join(format!("s.{ext}"));
        write(&path, &mesh, format).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), stream(format), "{format:?}");
    }
}

#[test]
fn binary_ply_has_the_documented_layout() {
    let mesh = octahedron();
    let mut buf = Vec::new();
    write_ply_to(&mut buf, &mesh, true).unwrap();
    let header_end = buf.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    let header = std::str::from_utf8(&buf[..header_end]).unwrap();
    assert!(header.contains("format binary_little_endian 1.0\n"));
    assert!(header.contains("property double x\n"));
    assert!(header.contains("property list uchar int vertex_indices\n"));
    // 6 vertices × 3 doubles + 8 faces × (1 + 3·4) bytes.
    assert_eq!(buf.len() - header_end, 6 * 24 + 8 * 13);
}

#[test]
fn tobj_reads_our_obj_with_the_same_geometry() {
    // tobj renumbers vertices by first use, so compare triangle corners, not indices.
    let mesh = uv_sphere(3.0, 6, 9);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.obj");
    write(&path, &mesh, MeshFormat::Obj).unwrap();
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..Default::default()
    };
    let (models, _) = tobj::load_obj(&path, &opts).unwrap();
    assert_eq!(models.len(), 1);
    let m = &models[0].mesh;
    assert_eq!(m.indices.len(), 3 * mesh.triangles.len());
    let corner = |i: u32| {
        let i = i as usize;
        [
            m.positions[3 * i],
            m.positions[3 * i + 1],
            m.positions[3 * i + 2],
        ]
    };
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for (k, &v) in tri.iter().enumerate() {
            assert_eq!(
                corner(m.indices[3 * t + k]),
                mesh.positions[v as usize],
                "triangle {t}"
            );
        }
    }
}

/// Loads a GLB with the gltf crate and checks counts, POSITION bounds, positions,
/// normals and indices against the mesh that was written.
fn check_glb_with_gltf_crate(bytes: &[u8], mesh: &TriMesh) {
    let (doc, buffers, _) = gltf::import_slice(bytes).unwrap();
    let json = glb_json(bytes);
    assert_eq!(json["asset"]["version"], "2.0");
    assert_eq!(json["asset"]["generator"], "cafm");
    let prims: Vec<_> = doc.meshes().flat_map(|m| m.primitives()).collect();
    assert_eq!(prims.len(), 1);
    let prim = &prims[0];
    assert_eq!(prim.mode(), gltf::mesh::Mode::Triangles);
    let pos_acc = prim.get(&gltf::Semantic::Positions).unwrap();
    assert_eq!(pos_acc.count(), mesh.positions.len());
    assert_eq!(prim.indices().unwrap().count(), 3 * mesh.triangles.len());
    assert_eq!(
        prim.indices().unwrap().data_type(),
        gltf::accessor::DataType::U32
    );
    let want = f32_rounded(mesh);
    let (lo, hi) = bounds(&want.positions);
    let as_vec = |v: Option<serde_json::Value>| -> Vec<f64> {
        v.unwrap()
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    assert_eq!(as_vec(pos_acc.min()), lo.to_vec(), "POSITION min");
    assert_eq!(as_vec(pos_acc.max()), hi.to_vec(), "POSITION max");

    let reader = prim.reader(|b| Some(&buffers[b.index()]));
    let positions: Vec<[f64; 3]> = reader
        .read_positions()
        .unwrap()
        .map(|p| p.map(f64::from))
        .collect();
    assert_eq!(positions, want.positions);
    let idx: Vec<u32> = reader.read_indices().unwrap().into_u32().collect();
    assert_eq!(
        idx,
        mesh.triangles.iter().flatten().copied().collect::<Vec<_>>()
    );
    let normals: Vec<[f32; 3]> = reader.read_normals().unwrap().collect();
    let want_n: Vec<[f32; 3]> = vertex_normals(mesh)
        .iter()
        .map(|n| n.map(|x| x as f32))
        .collect();
    assert_eq!(normals, want_n);
    for views in doc.views() {
        assert!(
            views.target().is_some(),
            "buffer view {} has a target",
            views.index()
        );
        assert_eq!(views.offset() % 4, 0);
    }
}

#[test]
fn glb_loads_in_the_gltf_crate_with_true_bounds() {
    for mesh in [
        octahedron(),
        cube([10.0, -20.0, 0.5]),
        uv_sphere(0.3, 8, 16),
    ] {
        let mut buf = Vec::new();
        write_glb_to(&mut buf, &mesh).unwrap();
        check_glb_with_gltf_crate(&buf, &mesh);
    }
}

/// Random meshes: 1–40 vertices, 1–60 triangles (degenerate ones included).
fn meshes(coord: impl Strategy<Value = f64> + Clone) -> impl Strategy<Value = TriMesh> {
    (1usize..40).prop_flat_map(move |n| {
        let p = prop::collection::vec([coord.clone(), coord.clone(), coord.clone()], n);
        let t = prop::collection::vec([0..n as u32, 0..n as u32, 0..n as u32], 1..60);
        (p, t).prop_map(|(positions, triangles)| TriMesh {
            positions,
            triangles,
        })
    })
}

proptest! {
    #![proptest_config(cafm_testdata::proptest_config(48))]

    /// Any finite f64 (all exponents, subnormals, signed zeros) survives OBJ and PLY.
    #[test]
    fn random_meshes_round_trip_obj_and_ply(mesh in meshes(
        prop::num::f64::POSITIVE | prop::num::f64::NEGATIVE | prop::num::f64::NORMAL
            | prop::num::f64::SUBNORMAL | prop::num::f64::ZERO
    )) {
        for binary in [false, true] {
            let mut buf = Vec::new();
            write_ply_to(&mut buf, &mesh, binary).unwrap();
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("r.ply");
            std::fs::write(&path, &buf).unwrap();
            assert_bit_equal(&read(&path).unwrap(), &mesh, "PLY");
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.obj");
        write(&path, &mesh, MeshFormat::Obj).unwrap();
        assert_bit_equal(&read(&path).unwrap(), &mesh, "OBJ");
    }

    /// GLB keeps f32-rounded positions, the triangles, and exact POSITION bounds.
    #[test]
    fn random_meshes_round_trip_glb(mesh in meshes(-1e6f64..1e6)) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.glb");
        write(&path, &mesh, MeshFormat::Glb).unwrap();
        assert_bit_equal(&read(&path).unwrap(), &f32_rounded(&mesh), "GLB");
        check_glb_with_gltf_crate(&std::fs::read(&path).unwrap(), &mesh);
    }
}
