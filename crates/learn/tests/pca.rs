//! PCA recovers a known subspace, reconstructs its training data exactly, and
//! follows the documented basis/σ convention.

mod common;
use cafm_learn::{
    Alignment, BuildOptions, Components, MeshSet, Pca, build_model, principal_angles,
};
use cafm_mesh::TriMesh;
use common::*;

/// m shapes `mean + Σ c_ij b_j` for a random rank-r basis (rows b_j, not orthonormal).
fn low_rank(seed: u64, m: usize, n: usize, r: usize) -> (Vec<Vec<[f64; 3]>>, Vec<f64>) {
    let mut g = rng(seed);
    let mean = random_shape(&mut g, n);
    let basis: Vec<f64> = (0..r * 3 * n).map(|_| gauss(&mut g)).collect();
    let shapes = (0..m)
        .map(|_| {
            let c: Vec<f64> = (0..r).map(|j| gauss(&mut g) * (r - j) as f64).collect();
            (0..n)
                .map(|v| {
                    std::array::from_fn(|k| {
                        mean[v][k]
                            + (0..r)
                                .map(|j| c[j] * basis[j * 3 * n + 3 * v + k])
                                .sum::<f64>()
                    })
                })
                .collect()
        })
        .collect();
    (shapes, basis)
}

#[test]
fn exact_linear_combinations_give_back_the_subspace() {
    let (m, n, r) = (30, 80, 6);
    let (shapes, basis) = low_rank(10, m, n, r);
    let pca = Pca::new(&shapes, Components::Variance(1.0)).expect("pca");
    // The data has rank r exactly: the rank cutoff finds it.
    assert_eq!(pca.component_count(), r);
    let angles = principal_angles(&pca.basis, &basis, 3 * n).expect("angles");
    assert_eq!(angles.len(), r);
    // Backward-stable SVD: subspace error ~ ε·cond(data); cond here is O(10²).
    for a in &angles {
        assert!(*a < 1e-11, "{angles:?}");
    }
    // Every training shape is reconstructed exactly with all components.
    let scale = shapes
        .iter()
        .flatten()
        .flatten()
        .fold(0.0f64, |a, x| a.max(x.abs()));
    for s in &shapes {
        let alpha = pca.project(s, r);
        let rec: Vec<[f64; 3]> = (0..n)
            .map(|v| {
                std::array::from_fn(|k| {
                    pca.mean[v][k]
                        + (0..r)
                            .map(|j| alpha[j] * pca.basis[j * 3 * n + 3 * v + k])
                            .sum::<f64>()
                })
            })
            .collect();
        assert!(
            max_dist(&rec, s) < 1e-12 * scale * ((3 * n) as f64).sqrt(),
            "{}",
            max_dist(&rec, s)
        );
    }
}

#[test]
fn basis_rows_are_orthonormal_and_sigma_is_the_training_spread() {
    let mut g = rng(11);
    let base = random_shape(&mut g, 50);
    let shapes: Vec<_> = (0..25).map(|_| perturb(&mut g, &base, 0.1)).collect();
    let pca = Pca::new(&shapes, Components::Count(8)).expect("pca");
    let cols = 150;
    for i in 0..8 {
        for j in 0..8 {
            let d: f64 = (0..cols)
                .map(|c| pca.basis[i * cols + c] * pca.basis[j * cols + c])
                .sum();
            assert!((d - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12);
        }
    }
    // σᵢ² is the unbiased variance of the training coefficients along sᵢ (their mean is 0).
    for i in 0..8 {
        let a: Vec<f64> = shapes.iter().map(|s| pca.project(s, 8)[i]).collect();
        let mean = a.iter().sum::<f64>() / a.len() as f64;
        let var = a.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (a.len() - 1) as f64;
        assert!(mean.abs() < 1e-12);
        assert!((var.sqrt() / pca.sigma[i] - 1.0).abs() < 1e-12);
    }
    // Total variance: Σ over vertices/coordinates of the per-coordinate variance.
    let m = shapes.len() as f64;
    let total: f64 = (0..50)
        .flat_map(|v| (0..3).map(move |k| (v, k)))
        .map(|(v, k)| {
            let mu = shapes.iter().map(|s| s[v][k]).sum::<f64>() / m;
            shapes.iter().map(|s| (s[v][k] - mu).powi(2)).sum::<f64>() / (m - 1.0)
        })
        .sum();
    assert!((pca.total_variance / total - 1.0).abs() < 1e-12);
    assert!(pca.variance_kept() < 1.0 && pca.variance_kept() > 0.0);
}

#[test]
fn component_selection_by_count_and_variance() {
    let (shapes, _) = low_rank(12, 20, 30, 5);
    assert!(matches!(
        Pca::new(&shapes, Components::Count(6)),
        Err(cafm_learn::BuildError::TooManyComponents {
            requested: 6,
            available: 5
        })
    ));
    assert!(matches!(
        Pca::new(&shapes, Components::Count(0)),
        Err(cafm_learn::BuildError::NoComponents)
    ));
    for v in [0.0, 1.5, f64::NAN] {
        let e = Pca::new(&shapes, Components::Variance(v)).unwrap_err();
        assert!(
            matches!(e, cafm_learn::BuildError::VarianceRange { value } if value.to_bits() == v.to_bits()),
            "{e:?}"
        );
        assert!(e.to_string().starts_with("the variance fraction "), "{e}");
    }
    let pca = Pca::new(&shapes, Components::Variance(1.0)).expect("pca");
    let var: Vec<f64> = pca
        .sigma
        .iter()
        .map(|s| s * s / pca.total_variance)
        .collect();
    // Variance(v) keeps the fewest components whose cumulative fraction reaches v.
    let v = var[0] + var[1] + 0.5 * var[2];
    let k = Pca::new(&shapes, Components::Variance(v))
        .expect("pca")
        .component_count();
    assert_eq!(k, 3);
    assert!(Pca::new(&shapes, Components::Variance(0.0)).is_err());
    assert!(Pca::new(&shapes, Components::Count(0)).is_err());
}

#[test]
fn built_model_reproduces_training_meshes_through_the_model_api() {
    let (m, n, r) = (12, 40, 4);
    let (shapes, _) = low_rank(13, m, n, r);
    let meshes = shapes
        .iter()
        .enumerate()
        .map(|(i, s)| {
            (
                format!("m{i}.obj").into(),
                TriMesh {
                    positions: s.clone(),
                    triangles: fan(n),
                },
            )
        })
        .collect();
    let set = MeshSet::new(meshes).expect("set");
    let (model, summary) = build_model(
        &set,
        &BuildOptions {
            alignment: Alignment::None,
            components: Components::Variance(1.0),
        },
    )
    .expect("build");
    assert_eq!(
        (summary.meshes, summary.components, summary.alignment),
        (m, r, Alignment::None)
    );
    assert!((summary.variance_kept - 1.0).abs() < 1e-12);
    assert_eq!(
        cafm_learn::BuildSummary::parse(&model.provenance().description).map(|s| s.components),
        Some(r)
    );
    let scale = shapes
        .iter()
        .flatten()
        .flatten()
        .fold(0.0f64, |a, x| a.max(x.abs()));
    for s in &shapes {
        // α from the orthonormal basis, then S(α) by the model's eq. 2.
        let centred: Vec<f64> = s
            .iter()
            .zip(model.mean())
            .flat_map(|(p, q)| [p[0] - q[0], p[1] - q[1], p[2] - q[2]])
            .collect();
        let alpha: Vec<f64> = (0..r)
            .map(|i| {
                model
                    .component(i)
                    .iter()
                    .zip(&centred)
                    .map(|(a, b)| a * b)
                    .sum()
            })
            .collect();
        let shape = model.shape(&alpha).expect("shape");
        assert!(max_dist(&shape.vertices, s) < 1e-12 * scale * ((3 * n) as f64).sqrt());
    }
}

#[test]
fn principal_angles_match_a_closed_form() {
    // span(e1, e2) against span(cos a·e1 + sin a·e3, cos b·e2 + sin b·e4) in R⁵ has
    // principal angles exactly a and b, also when one is tiny (where acos of the
    // cosine alone would lose half the digits). Rows are scaled and mixed so the
    // function must orthonormalise them itself.
    for (a, b) in [
        (0.3f64, 1.1f64),
        (1e-9, 0.7),
        (0.0, std::f64::consts::FRAC_PI_2),
    ] {
        let p = [2.0, 1.0, 0.0, 0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0];
        let u = [a.cos(), 0.0, a.sin(), 0.0, 0.0];
        let w = [0.0, b.cos(), 0.0, b.sin(), 0.0];
        let q: Vec<f64> = (0..5)
            .map(|j| u[j] + w[j])
            .chain((0..5).map(|j| 5.0 * w[j]))
            .collect();
        let angles = principal_angles(&p, &q, 5).expect("angles");
        let mut want = [a, b];
        want.sort_by(f64::total_cmp);
        for (g, w) in angles.iter().zip(want) {
            // Backward-stable SVDs: errors of a few ulps, relative even for tiny angles.
            assert!((g - w).abs() <= 1e-14 + 1e-12 * w, "{angles:?} vs {want:?}");
        }
    }
}
