//! Seeded sampling: reproducible per seed, and the empirical spread is the stated one.

mod common;

use cafm_model::{CAFM_PLAUSIBLE_SPREAD, MorphableModel, Spread};

fn tiny(sigma: Vec<f64>) -> MorphableModel {
    let k = sigma.len();
    let mean = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    let basis = (0..9 * k).map(|i| i as f64).collect();
    let prov = cafm_model::Provenance {
        description: "t".into(),
        path: None,
        sha256: None,
    };
    MorphableModel::new(mean, basis, sigma, vec![[0, 1, 2]], prov).unwrap()
}

#[test]
fn plausible_spread_is_one_over_root_fifty() {
    assert!((CAFM_PLAUSIBLE_SPREAD - 1.0 / 50f64.sqrt()).abs() <= f64::EPSILON * 0.15);
}

#[test]
fn same_seed_same_coefficients() {
    let m = tiny(vec![0.5, 2.0, 1.0]);
    for seed in [0, 1, u64::MAX] {
        for spread in [Spread::Sigma, Spread::Isotropic(0.3)] {
            let a = m.sample(seed, spread);
            assert_eq!(a.len(), 3);
            assert_eq!(a, m.sample(seed, spread));
        }
    }
    assert_ne!(m.sample(1, Spread::Sigma), m.sample(2, Spread::Sigma));
    // The spread only scales the same normal draws.
    let a = m.sample(9, Spread::Sigma);
    let b = m.sample(9, Spread::Isotropic(1.0));
    assert_eq!(a, vec![0.5 * b[0], 2.0 * b[1], b[2]]);
}

/// Over N seeds the sample std of αᵢ/sᵢ is 1 with standard error ≈ 1/√(2N), the sample
/// mean 0 with standard error 1/√N; 5 standard errors bound both.
fn check_spread(m: &MorphableModel, spread: Spread, scale: &[f64], seeds: u64) {
    let k = m.component_count();
    let mut sum = vec![0.0; k];
    let mut sq = vec![0.0; k];
    for seed in 0..seeds {
        for (i, a) in m.sample(seed, spread).iter().enumerate() {
            let z = a / scale[i];
            sum[i] += z;
            sq[i] += z * z;
        }
    }
    let n = seeds as f64;
    for i in 0..k {
        let mean = sum[i] / n;
        let std = (sq[i] / n - mean * mean).sqrt();
        assert!(mean.abs() < 5.0 / n.sqrt(), "component {i}: mean {mean}");
        assert!(
            (std - 1.0).abs() < 5.0 / (2.0 * n).sqrt(),
            "component {i}: std {std}"
        );
    }
}

#[test]
fn empirical_spread_matches_the_stated_one() {
    let sigma = vec![0.5, 2.0, 1e-3];
    let m = tiny(sigma.clone());
    check_spread(&m, Spread::Sigma, &sigma, 4000);
    check_spread(&m, Spread::Isotropic(0.14), &[0.14; 3], 4000);
    check_spread(&m, Spread::Isotropic(-0.14), &[0.14; 3], 4000);
}

/// Fraction of triangles whose normal points against the mean face's normal.
fn flipped(m: &MorphableModel, alpha: &[f64]) -> f64 {
    let n = |p: &[[f64; 3]], t: &[u32; 3]| {
        let [a, b, c] = t.map(|i| p[i as usize]);
        let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ]
    };
    let s = m.shape(alpha).unwrap();
    let bad = m
        .triangles()
        .iter()
        .filter(|t| {
            let (a, b) = (n(m.mean(), t), n(&s.vertices, t));
            a[0] * b[0] + a[1] * b[1] + a[2] * b[2] < 0.0
        })
        .count();
    bad as f64 / m.triangles().len() as f64
}

#[test]
fn real_model_spreads_and_the_readme_claim() {
    let Some(dir) = cafm_testdata::dir(
        cafm_testdata::Data::Model,
        "real_model_spreads_and_the_readme_claim",
    ) else {
        return;
    };
    let m = MorphableModel::load(&dir).unwrap();
    let k = m.component_count();
    check_spread(&m, Spread::Sigma, m.sigma(), 1000);
    check_spread(
        &m,
        Spread::Isotropic(CAFM_PLAUSIBLE_SPREAD),
        &vec![CAFM_PLAUSIBLE_SPREAD; k],
        1000,
    );
    // README: σ-spread faces break, 1/√50 ones look plausible. The σ (0.50–0.81) are 3.5–5.7
    // times 1/√50, and the folding they cause shows as many more reversed triangles.
    let seeds = 0..40;
    let avg = |spread| {
        seeds
            .clone()
            .map(|s| flipped(&m, &m.sample(s, spread)))
            .sum::<f64>()
            / 40.0
    };
    let (sigma, iso) = (
        avg(Spread::Sigma),
        avg(Spread::Isotropic(CAFM_PLAUSIBLE_SPREAD)),
    );
    eprintln!("reversed triangles: Sigma {sigma:.3}, Isotropic(1/√50) {iso:.3}");
    assert!(sigma > 3.0 * iso, "Sigma {sigma} vs Isotropic {iso}");
}
