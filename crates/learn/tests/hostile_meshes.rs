//! Issue 8: a mesh with a 1e308 coordinate gave "Procrustes 3×3: singular value
//! decomposition did not converge", naming no file. It is now refused at read time
//! naming the file and the vertex, and Procrustes failures name the mesh.

mod common;

use cafm_learn::{Alignment, BuildError, MeshSet, procrustes};
use cafm_mesh::{MeshFormat, write};
use common::*;

#[test]
fn an_absurd_coordinate_is_refused_at_read_time_naming_file_and_vertex() {
    let dir = tempfile::tempdir().unwrap();
    let mut r = rng(3);
    let base = random_shape(&mut r, 12);
    let tris = vec![[0, 1, 2], [2, 3, 4]];
    for i in 0..4 {
        let mut positions = base.clone();
        if i == 2 {
            positions[7][1] = 1e308;
        }
        let mesh = cafm_mesh::TriMesh {
            positions,
            triangles: tris.clone(),
        };
        write(
            &dir.path().join(format!("h{i}.obj")),
            &mesh,
            MeshFormat::Obj,
        )
        .unwrap();
    }
    let e = MeshSet::read_dir(dir.path()).unwrap_err();
    let m = e.to_string();
    let bad = dir.path().join("h2.obj");
    assert!(
        m.starts_with(&bad.display().to_string()) && m.contains("vertex 7"),
        "{m}"
    );
    assert!(!m.contains("singular value"), "{m}");
    assert!(
        matches!(&e, BuildError::CoordinateTooLarge { path, vertex: 7, position, .. }
            if *path == bad && position[1] == 1e308),
        "{e:?}"
    );
}

#[test]
fn procrustes_failures_name_the_mesh() {
    let mut r = rng(4);
    let x = random_shape(&mut r, 10);
    let huge: Vec<[f64; 3]> = x.iter().map(|p| p.map(|c| c * 1e300)).collect();
    for (a, b) in [(&huge, &x), (&x, &huge)] {
        let e = procrustes(a, b, Alignment::Similarity, "meshes/cat7.ply").unwrap_err();
        assert!(
            matches!(&e, BuildError::Alignment { name, .. } if name == "meshes/cat7.ply"),
            "{e:?}"
        );
        let m = e.to_string();
        assert!(
            m.starts_with("meshes/cat7.ply: ") && m.contains("cannot align it"),
            "{m}"
        );
    }
}

#[test]
fn the_model_makes_no_shape_that_learning_refuses() {
    use cafm_model::{MAX_ABS_COORDINATE, ModelError, MorphableModel, Provenance};
    assert_eq!(MAX_ABS_COORDINATE, cafm_mesh::MAX_ABS_COORDINATE);
    // One component that moves every coordinate by α.
    let mean = vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    let provenance = Provenance {
        description: "test".into(),
        path: None,
        sha256: None,
    };
    let model =
        MorphableModel::new(mean, vec![1.0; 9], vec![1.0], vec![[0, 1, 2]], provenance).unwrap();
    // The largest shape the model makes is a mesh a model can be learnt from.
    let edge = model.mesh(&[MAX_ABS_COORDINATE - 1.0]).unwrap();
    assert_eq!(edge.positions[1][0], MAX_ABS_COORDINATE);
    let pair = |m: &cafm_mesh::TriMesh| {
        vec![
            ("edge.obj".into(), m.clone()),
            ("mean.obj".into(), model.mesh(&[]).unwrap()),
        ]
    };
    MeshSet::new(pair(&edge)).unwrap();
    // One step beyond, both refuse it, under the same limit.
    let e = model.mesh(&[MAX_ABS_COORDINATE]).unwrap_err();
    assert!(
        matches!(e, ModelError::ShapeOutOfRange { vertex: 1, axis: 0, limit, .. }
            if limit == MAX_ABS_COORDINATE),
        "{e:?}"
    );
    let mut beyond = edge.clone();
    beyond.positions[1][0] = MAX_ABS_COORDINATE + 1.0;
    assert!(
        matches!(MeshSet::new(pair(&beyond)), Err(BuildError::CoordinateTooLarge { vertex: 1, limit, .. })
            if limit == MAX_ABS_COORDINATE)
    );
}
