//! The atlas of the demo model and of the released model: valid, low in stretch, the face on
//! few large charts, and the same bits on every thread count.

use cafm_trimesh::TriMesh;
use cafm_uv::UvAtlas;

fn mean_mesh(model: &cafm_model::MorphableModel) -> TriMesh {
    TriMesh {
        positions: model.mean().to_vec(),
        triangles: model.triangles().to_vec(),
    }
}

fn unwrap_on(threads: usize, mesh: &TriMesh) -> UvAtlas {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool");
    pool.install(|| UvAtlas::unwrap(mesh)).expect("an atlas")
}

/// Checks what every atlas must be and prints its figures.
fn check(name: &str, mesh: &TriMesh) -> UvAtlas {
    let one = unwrap_on(1, mesh);
    let two = unwrap_on(2, mesh);
    assert_eq!(
        one, two,
        "{name}: the atlas differs between 1 and 2 threads"
    );
    assert_eq!(one.triangles.len(), mesh.triangles.len());
    for (t, (a, m)) in one.triangles.iter().zip(&mesh.triangles).enumerate() {
        assert_eq!(
            a.map(|i| one.source[i as usize]),
            *m,
            "{name}: triangle {t} is not the model's"
        );
    }
    // Every model vertex has at least one copy; UVs inside the page.
    let mut seen = vec![false; mesh.positions.len()];
    for &s in &one.source {
        seen[s as usize] = true;
    }
    assert!(
        seen.iter().all(|&s| s),
        "{name}: a vertex has no atlas copy"
    );
    assert!(
        one.uv
            .iter()
            .all(|p| p.iter().all(|c| (0.0..=1.0).contains(c)))
    );
    // No triangle of a chart is flipped in UV (all have the same orientation).
    let flipped = one
        .triangles
        .iter()
        .filter(|t| {
            let q = t.map(|i| one.uv[i as usize].map(f64::from));
            (q[1][0] - q[0][0]) * (q[2][1] - q[0][1]) - (q[2][0] - q[0][0]) * (q[1][1] - q[0][1])
                < 0.0
        })
        .count();
    assert_eq!(flipped, 0, "{name}: flipped triangles in UV");
    let s = one.stretch(&mesh.positions);
    // Chart sizes by triangle count.
    let mut per_chart = vec![0usize; one.chart_count as usize];
    for t in &one.triangles {
        per_chart[one.chart[t[0] as usize] as usize] += 1;
    }
    per_chart.sort_unstable_by(|a, b| b.cmp(a));
    println!(
        "{name}: {} vertices → {} atlas vertices, {} charts (largest {:?}), L2 stretch {:.4}, \
         L∞ {:.3}, area off by >2×: {:.4}",
        mesh.positions.len(),
        one.vertex_count(),
        one.chart_count,
        &per_chart[..per_chart.len().min(6)],
        s.l2,
        s.linf,
        s.distorted_area
    );
    assert!(s.l2 < 1.15, "{name}: L2 stretch {}", s.l2);
    assert!(s.distorted_area < 0.02, "{name}: {}", s.distorted_area);
    one
}

#[test]
fn demo_model_atlas() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../fixtures/demo/model.cafm"
    );
    let model =
        cafm_model::MorphableModel::load(std::path::Path::new(path)).expect("the demo model");
    check("demo", &mean_mesh(&model));
}

#[test]
fn released_model_atlas() {
    let Some(dir) = cafm_testdata::dir(cafm_testdata::Data::Model, "released_model_atlas") else {
        return;
    };
    let model = cafm_model::MorphableModel::load(&dir).expect("the released model");
    check("release", &mean_mesh(&model));
}

#[test]
fn bad_meshes_are_errors() {
    let empty = TriMesh::default();
    assert!(matches!(
        UvAtlas::unwrap(&empty),
        Err(cafm_uv::UvError::Empty)
    ));
    let bad = TriMesh {
        positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        triangles: vec![[0, 1, 3]],
    };
    assert!(matches!(
        UvAtlas::unwrap(&bad),
        Err(cafm_uv::UvError::TriangleIndex { index: 3, .. })
    ));
    let nan = TriMesh {
        positions: vec![[f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        triangles: vec![[0, 1, 2]],
    };
    assert!(matches!(
        UvAtlas::unwrap(&nan),
        Err(cafm_uv::UvError::NonFinite { vertex: 0, .. })
    ));
}
