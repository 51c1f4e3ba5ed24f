//! Generalised Procrustes removes the pose it is asked to remove, and only that.

mod common;
use cafm_learn::{Alignment, Transform, generalised_procrustes, procrustes};
use common::*;

fn names(m: usize) -> Vec<String> {
    (0..m).map(|i| format!("shape {i}")).collect()
}

fn centroid_size(s: &[[f64; 3]]) -> f64 {
    let n = s.len() as f64;
    let c: [f64; 3] = std::array::from_fn(|k| s.iter().map(|p| p[k]).sum::<f64>() / n);
    s.iter()
        .map(|p| (0..3).map(|k| (p[k] - c[k]).powi(2)).sum::<f64>())
        .sum::<f64>()
        .sqrt()
}

/// Tolerance: the SVD-based rotation is accurate to a few ulps times the point
/// count's accumulation; coordinates are O(10) after transforms.
const TOL: f64 = 1e-10;

#[test]
fn procrustes_recovers_a_known_similarity() {
    let mut r = rng(1);
    let x = random_shape(&mut r, 40);
    let t = random_transform(&mut r, false);
    let y = t.apply_all(&x);
    let est = procrustes(&x, &y, Alignment::Similarity, "x").expect("procrustes");
    assert!((est.scale - t.scale).abs() < TOL);
    for i in 0..3 {
        assert!((est.translation[i] - t.translation[i]).abs() < TOL);
        for j in 0..3 {
            assert!((est.rotation[i][j] - t.rotation[i][j]).abs() < TOL);
        }
    }
}

#[test]
fn similarity_alignment_removes_random_similarity_transforms() {
    let mut r = rng(2);
    let base = random_shape(&mut r, 60);
    // Copies of one shape under random similarities all align onto one shape.
    let copies: Vec<_> = (0..8)
        .map(|_| random_transform(&mut r, false).apply_all(&base))
        .collect();
    let aligned = generalised_procrustes(&copies, Alignment::Similarity, &names(8)).expect("gpa");
    for a in &aligned[1..] {
        assert!(
            max_dist(a, &aligned[0]) < TOL,
            "{}",
            max_dist(a, &aligned[0])
        );
    }
    // Different shapes: aligning transformed inputs gives the aligned originals up
    // to one global similarity (GPA fixes the frame only up to that).
    let shapes: Vec<_> = (0..10).map(|_| perturb(&mut r, &base, 0.2)).collect();
    let moved: Vec<_> = shapes
        .iter()
        .map(|s| random_transform(&mut r, false).apply_all(s))
        .collect();
    let a = generalised_procrustes(&shapes, Alignment::Similarity, &names(10)).expect("gpa");
    let b = generalised_procrustes(&moved, Alignment::Similarity, &names(10)).expect("gpa");
    let all_a: Vec<_> = a.concat();
    let all_b: Vec<_> = b.concat();
    let g = procrustes(&all_b, &all_a, Alignment::Similarity, "all").expect("global");
    let tol = 1e-8 * centroid_size(&all_a);
    assert!(max_dist(&g.apply_all(&all_b), &all_a) < tol);
    // Sizes are normalised: every aligned shape has almost the same centroid size.
    let sizes: Vec<f64> = b.iter().map(|s| centroid_size(s)).collect();
    let mean = sizes.iter().sum::<f64>() / sizes.len() as f64;
    assert!(
        sizes.iter().all(|s| (s / mean - 1.0).abs() < 0.1),
        "{sizes:?}"
    );
}

#[test]
fn rigid_alignment_removes_rigid_transforms_but_keeps_size() {
    let mut r = rng(3);
    let base = random_shape(&mut r, 50);
    let copies: Vec<_> = (0..6)
        .map(|_| random_transform(&mut r, true).apply_all(&base))
        .collect();
    let aligned = generalised_procrustes(&copies, Alignment::Rigid, &names(6)).expect("gpa");
    for a in &aligned[1..] {
        assert!(max_dist(a, &aligned[0]) < TOL);
    }
    // A scaled copy keeps its size under rigid alignment (and loses it under similarity).
    let scaled = Transform {
        scale: 1.5,
        ..random_transform(&mut r, true)
    }
    .apply_all(&base);
    let two = vec![base.clone(), scaled];
    let rigid = generalised_procrustes(&two, Alignment::Rigid, &names(2)).expect("gpa");
    let ratio = centroid_size(&rigid[1]) / centroid_size(&rigid[0]);
    assert!((ratio - 1.5).abs() < TOL, "{ratio}");
    let sim = generalised_procrustes(&two, Alignment::Similarity, &names(2)).expect("gpa");
    assert!(max_dist(&sim[0], &sim[1]) < TOL);
}

#[test]
fn no_alignment_changes_nothing_and_degenerate_shapes_are_named() {
    let mut r = rng(4);
    let shapes: Vec<_> = (0..3).map(|_| random_shape(&mut r, 10)).collect();
    assert_eq!(
        generalised_procrustes(&shapes, Alignment::None, &names(3)).expect("none"),
        shapes
    );
    let mut bad = shapes.clone();
    bad[2] = vec![[1.0, 2.0, 3.0]; 10];
    let err =
        generalised_procrustes(&bad, Alignment::Similarity, &names(3)).expect_err("degenerate");
    assert!(err.to_string().contains("shape 2"), "{err}");
}

proptest::proptest! {
    #![proptest_config(cafm_testdata::proptest_config(64))]

    /// Any similarity (scale 0.5–2, any rotation, translation up to ±15) applied to
    /// a generic cloud is recovered exactly by one Procrustes step.
    #[test]
    fn procrustes_inverts_any_similarity(seed in 0u64..u64::MAX, n in 4usize..60) {
        let mut r = rng(seed);
        let x = random_shape(&mut r, n);
        let t = random_transform(&mut r, false);
        let y = t.apply_all(&x);
        let est = procrustes(&x, &y, Alignment::Similarity, "x").expect("procrustes");
        // Coordinates are O(10): absolute error of a few hundred ulps at most.
        proptest::prop_assert!(max_dist(&est.apply_all(&x), &y) < 1e-11);
        let rigid = procrustes(&x, &y, Alignment::Rigid, "x").expect("procrustes");
        proptest::prop_assert!(rigid.scale == 1.0);
    }
}

#[test]
fn an_unknown_alignment_name_is_a_typed_error() {
    assert_eq!("rigid".parse::<Alignment>().unwrap(), Alignment::Rigid);
    let e = "similar".parse::<Alignment>().unwrap_err();
    assert!(
        matches!(&e, cafm_learn::BuildError::UnknownAlignment { text } if text == "similar"),
        "{e:?}"
    );
    assert!(
        e.to_string().contains("expected similarity, rigid or none"),
        "{e}"
    );
}
