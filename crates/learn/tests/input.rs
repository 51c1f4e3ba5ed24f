//! A folder of meshes must be in dense correspondence; a mismatch names the file.

mod common;
use cafm_learn::{BuildError, MeshSet};
use cafm_mesh::{MeshFormat, TriMesh, write};
use common::*;

fn write_set(dir: &std::path::Path, meshes: &[TriMesh]) {
    for (i, m) in meshes.iter().enumerate() {
        let (name, fmt) = match i % 3 {
            0 => (format!("m{i:02}.obj"), MeshFormat::Obj),
            1 => (format!("m{i:02}.ply"), MeshFormat::PlyBinary),
            _ => (format!("m{i:02}.glb"), MeshFormat::Glb),
        };
        write(&dir.join(name), m, fmt).expect("write");
    }
}

fn meshes(seed: u64, count: usize) -> Vec<TriMesh> {
    let mut g = rng(seed);
    let base = cafm_synth::Template::new().mesh().clone();
    (0..count)
        .map(|_| TriMesh {
            positions: perturb(&mut g, &base.positions, 0.05),
            triangles: base.triangles.clone(),
        })
        .collect()
}

#[test]
fn reads_obj_ply_and_glb_in_name_order() {
    let dir = tempfile::tempdir().expect("tempdir");
    let ms = meshes(1, 5);
    write_set(dir.path(), &ms);
    std::fs::write(dir.path().join("notes.txt"), "not a mesh").expect("write");
    let set = MeshSet::read_dir(dir.path()).expect("read");
    assert_eq!(set.len(), 5);
    let names: Vec<_> = set
        .paths
        .iter()
        .map(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .unwrap_or("")
                .to_owned()
        })
        .collect();
    assert_eq!(
        names,
        ["m00.obj", "m01.ply", "m02.glb", "m03.obj", "m04.ply"]
    );
    // GLB stores f32 positions: agreement to f32 rounding of O(1) coordinates.
    for (s, m) in set.shapes.iter().zip(&ms) {
        assert!(max_dist(s, &m.positions) < 1e-6);
    }
    assert_eq!(set.triangles, ms[0].triangles);
}

#[test]
fn a_mesh_with_another_vertex_count_is_named() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut ms = meshes(2, 4);
    ms[2].positions.push([0.0, 0.0, 0.0]);
    write_set(dir.path(), &ms);
    let err = MeshSet::read_dir(dir.path()).expect_err("mismatch");
    match &err {
        BuildError::VertexCount {
            path,
            found,
            expected,
            ..
        } => {
            assert!(path.ends_with("m02.glb"), "{err}");
            assert_eq!((*found, *expected), (643, 642));
        }
        e => panic!("wrong error: {e}"),
    }
    assert!(
        err.to_string().contains("m02.glb") && err.to_string().contains("643"),
        "{err}"
    );
}

#[test]
fn a_mesh_with_other_triangles_is_named_with_the_triangle() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut ms = meshes(3, 4);
    // Same vertex and triangle counts, one triangle re-indexed.
    ms[3].triangles[17] = [
        ms[3].triangles[17][0],
        ms[3].triangles[18][1],
        ms[3].triangles[17][2],
    ];
    write_set(dir.path(), &ms);
    let err = MeshSet::read_dir(dir.path()).expect_err("mismatch");
    match &err {
        BuildError::Triangle { path, index, .. } => {
            assert!(path.ends_with("m03.obj"), "{err}");
            assert_eq!(*index, 17);
        }
        e => panic!("wrong error: {e}"),
    }
    let mut ms = meshes(4, 3);
    ms[1].triangles.pop();
    let set: Vec<_> = ms
        .into_iter()
        .enumerate()
        .map(|(i, m)| (format!("x{i}").into(), m))
        .collect();
    assert!(
        matches!(MeshSet::new(set), Err(BuildError::TriangleCount { ref path, .. }) if path.ends_with("x1"))
    );
}

#[test]
fn too_few_meshes_and_non_finite_vertices_are_errors() {
    let dir = tempfile::tempdir().expect("tempdir");
    write_set(dir.path(), &meshes(5, 1));
    assert!(matches!(
        MeshSet::read_dir(dir.path()),
        Err(BuildError::TooFewMeshes { found: 1, .. })
    ));
    let mut ms = meshes(6, 2);
    ms[1].positions[5][1] = f64::NAN;
    let set: Vec<_> = ms
        .into_iter()
        .enumerate()
        .map(|(i, m)| (format!("x{i}").into(), m))
        .collect();
    assert!(matches!(
        MeshSet::new(set),
        Err(BuildError::NotFinite { vertex: 5, .. })
    ));
}
