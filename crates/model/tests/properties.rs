//! Property tests on small random models (fixed proptest seed, bounded case counts).

use cafm_model::{Landmark, LandmarkScheme, MorphableModel, Provenance};
use proptest::prelude::*;

/// Finite f64 drawn from all bit patterns (subnormals, −0, extremes included).
fn finite() -> impl Strategy<Value = f64> {
    any::<u64>()
        .prop_map(f64::from_bits)
        .prop_filter("finite", |x| x.is_finite())
}

/// A model with n vertices, K components, random arrays and a random convex scheme.
fn model(n: usize, k: usize) -> impl Strategy<Value = MorphableModel> {
    (
        prop::collection::vec(finite(), 3 * n),
        prop::collection::vec(-10.0..10.0f64, 3 * n * k),
        prop::collection::vec(1e-3..10.0f64, k),
        prop::collection::vec(
            prop::collection::vec((0..n as u32, 0.01..1.0f64), 1..4),
            1..5,
        ),
    )
        .prop_map(move |(mean, basis, sigma, lms)| {
            let mean = mean.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
            let tris = (0..n as u32 - 2).map(|i| [i, i + 1, i + 2]).collect();
            let prov = Provenance {
                description: "proptest".into(),
                path: None,
                sha256: None,
            };
            let mut m = MorphableModel::new(mean, basis, sigma, tris, prov).unwrap();
            let landmarks = lms
                .into_iter()
                .enumerate()
                .map(|(j, mut w)| {
                    w.sort_by_key(|p| p.0);
                    w.dedup_by_key(|p| p.0);
                    let total: f64 = w.iter().map(|p| p.1).sum();
                    let weights = w.into_iter().map(|(v, x)| (v, x / total)).collect();
                    Landmark {
                        name: format!("l{j}"),
                        weights,
                    }
                })
                .collect();
            m.add_scheme(LandmarkScheme {
                name: "random".into(),
                landmarks,
            })
            .unwrap();
            m
        })
}

proptest! {
    #![proptest_config(cafm_testdata::proptest_config(48))]

    /// Every array survives the model file bit for bit, whatever the float values.
    #[test]
    fn model_file_round_trip_is_bit_exact(m in (3usize..8, 0usize..4).prop_flat_map(|(n, k)| model(n, k))) {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.cafm");
        m.write_model_file(&p).unwrap();
        let r = MorphableModel::read_model_file(&p).unwrap();
        let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        prop_assert_eq!(bits(m.mean().as_flattened()), bits(r.mean().as_flattened()));
        prop_assert_eq!(bits(m.basis()), bits(r.basis()));
        prop_assert_eq!(bits(m.sigma()), bits(r.sigma()));
        prop_assert_eq!(m.triangles(), r.triangles());
        prop_assert_eq!(m.schemes(), r.schemes());
    }

    /// Eq. 2 restricted to landmarks: `X(α) = mean + B α` for weighted landmarks, within the
    /// rounding of the two evaluation orders (≤ 2(K+m)·ε·Σ|terms|, m weights per landmark).
    // `c` indexes both the coordinate of x and of the basis rows.
    #[allow(clippy::needless_range_loop)]
    #[test]
    fn landmark_basis_is_eq2_on_landmarks(
        m in (3usize..8, 1usize..5).prop_flat_map(|(n, k)| model(n, k).prop_map(move |m| (m, k))),
        alpha in prop::collection::vec(-3.0..3.0f64, 4),
    ) {
        let (m, k) = m;
        // A well-scaled mean keeps the bound meaningful (the random mean may be ±1e308).
        let mean: Vec<[f64; 3]> = (0..m.vertex_count()).map(|v| [v as f64, 1.0, -0.5]).collect();
        let m2 = {
            let mut x = MorphableModel::new(mean, m.basis().to_vec(), m.sigma().to_vec(), m.triangles().to_vec(), m.provenance().clone()).unwrap();
            x.add_scheme(m.schemes()[0].clone()).unwrap();
            x
        };
        let s = &m2.schemes()[0];
        let alpha = &alpha[..k];
        let lb = m2.landmark_basis(s).unwrap();
        let x = m2.landmarks(s, alpha).unwrap();
        let shape = m2.shape(alpha).unwrap();
        for (j, l) in s.landmarks.iter().enumerate() {
            for c in 0..3 {
                let row = &lb.basis[(3 * j + c) * k..(3 * j + c + 1) * k];
                let lin = lb.mean[j][c] + row.iter().zip(alpha).map(|(b, a)| b * a).sum::<f64>();
                let direct: f64 = l.weights.iter().map(|&(v, w)| w * shape.vertices[v as usize][c]).sum();
                let scale: f64 = l.weights.iter().map(|&(v, w)| {
                    w * (m2.mean()[v as usize][c].abs()
                        + (0..k).map(|i| (alpha[i] * m2.component(i)[3 * v as usize + c]).abs()).sum::<f64>())
                }).sum();
                let tol = 2.0 * (k + l.weights.len() + 1) as f64 * f64::EPSILON * scale;
                prop_assert!((x[j][c] - lin).abs() <= tol, "{} vs {} (tol {})", x[j][c], lin, tol);
                prop_assert!((x[j][c] - direct).abs() <= tol);
            }
        }
    }
}
