//! The Laplace posterior of a group fit (`Fitter::group_posterior`): its blocks against the
//! inverse of a finite-difference Hessian of the summed eq. 8, a group of one against the
//! single posterior, and the noise estimate's degrees of freedom.

// Index-heavy numeric checks read clearer (and match the formulas) with explicit indices.
#![allow(clippy::needless_range_loop)]

mod common;

use cafm_camera::{EulerAngles, Rotation, WeakPerspective};
use cafm_fit::{FitOptions, Fitter, LandmarkNoise, Landmarks, NoiseSource};
use common::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Inverse of a small symmetric positive definite matrix by Gauss–Jordan with pivoting
/// (test-side, independent of the crate's Cholesky).
fn inverse(a: &[f64], n: usize) -> Vec<f64> {
    let mut m = a.to_vec();
    let mut inv: Vec<f64> = (0..n * n)
        .map(|i| if i / n == i % n { 1.0 } else { 0.0 })
        .collect();
    for c in 0..n {
        let p = (c..n)
            .max_by(|&x, &y| m[x * n + c].abs().total_cmp(&m[y * n + c].abs()))
            .unwrap();
        for j in 0..n {
            m.swap(c * n + j, p * n + j);
            inv.swap(c * n + j, p * n + j);
        }
        let d = m[c * n + c];
        for j in 0..n {
            m[c * n + j] /= d;
            inv[c * n + j] /= d;
        }
        for r in 0..n {
            if r != c {
                let f = m[r * n + c];
                for j in 0..n {
                    m[r * n + j] -= f * m[c * n + j];
                    inv[r * n + j] -= f * inv[c * n + j];
                }
            }
        }
    }
    inv
}

fn camera_at(rng: &mut impl Rng, yaw: f64) -> WeakPerspective {
    WeakPerspective {
        scale: rng.random_range(150.0..250.0),
        rotation: Rotation::from_angles(EulerAngles {
            pitch: rng.random_range(-15.0..15.0),
            yaw,
            roll: rng.random_range(-15.0..15.0),
        }),
        translation: [
            rng.random_range(200.0..300.0),
            rng.random_range(200.0..300.0),
        ],
    }
}

/// Noise-free views of the mean shape (α = 0, the prior's mode) at three yaws: the optimum
/// has zero residuals, so the block-arrow Gauss–Newton matrix is the true Hessian, and every
/// block of the group posterior must equal σ_n² times the inverse of ½∇²L from central
/// second differences of the summed eq. 8 (evaluated through the model and camera crates)
/// over all cameras and α.
#[test]
fn group_posterior_matches_the_inverse_finite_difference_hessian() {
    let (k, lambda, noise) = (6, 50.0, 1.5);
    let model = synthetic_model(31, 200, k);
    let scheme = random_scheme(32, 200, 13);
    let opts = FitOptions {
        lambda: Some(lambda),
        ..FitOptions::default()
    };
    let fitter = Fitter::new(&model, &scheme, opts).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(33);
    for _ in 0..3 {
        let cams: Vec<WeakPerspective> = [-30.0, 0.0, 30.0]
            .iter()
            .map(|&y| camera_at(&mut rng, y))
            .collect();
        let sets: Vec<Landmarks> = cams
            .iter()
            .map(|c| observe(&model, &scheme, &vec![0.0; k], c, 0.0, &mut rng))
            .collect();
        let fit = fitter.fit_group(&sets).unwrap();
        let post = fitter
            .group_posterior(&sets, &fit, LandmarkNoise::Fixed(noise))
            .unwrap();
        assert_eq!(post.noise_source(), NoiseSource::Given);
        let g = sets.len();
        let n = NPOSE * g + k;
        // θ = (θ_1, …, θ_G, δα): each camera's (ω, δ log f, δt) and the shared δα.
        let total = |th: &[f64]| {
            let mut l = 0.0;
            let mut alpha = Vec::new();
            for (i, (lm, r)) in sets.iter().zip(&fit.images).enumerate() {
                let mut t = th[NPOSE * i..NPOSE * (i + 1)].to_vec();
                t.extend_from_slice(&th[NPOSE * g..]);
                let (c, a) = perturb(&r.camera, &fit.alpha, &t);
                l += objective(&model, &scheme, lm, &a, &c, 0.0);
                alpha = a;
            }
            l + lambda
                * alpha
                    .iter()
                    .zip(model.sigma())
                    .map(|(a, s)| (a / s).powi(2))
                    .sum::<f64>()
        };
        let step = |i: usize| {
            let p = if i < NPOSE * g { i % NPOSE } else { NPOSE };
            if p == 4 || p == 5 { 1e-2 } else { 1e-4 }
        };
        let mut h = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                let mut v = 0.0;
                for (si, sj, sign) in [
                    (1.0, 1.0, 1.0),
                    (1.0, -1.0, -1.0),
                    (-1.0, 1.0, -1.0),
                    (-1.0, -1.0, 1.0),
                ] {
                    let mut th = vec![0.0; n];
                    th[i] += si * step(i);
                    th[j] += sj * step(j);
                    v += sign * total(&th);
                }
                h[i * n + j] = 0.5 * v / (4.0 * step(i) * step(j));
            }
        }
        let cov = inverse(&h, n);
        let want = |i: usize, j: usize| noise * noise * cov[i * n + j];
        // The shared α block.
        let ac = post.alpha_covariance();
        for a in 0..k {
            for b in 0..k {
                let w = want(NPOSE * g + a, NPOSE * g + b);
                let scale = (ac.get(a, a) * ac.get(b, b)).sqrt();
                assert!(
                    (ac.get(a, b) - w).abs() < 1e-4 * scale,
                    "Σ_αα[{a}][{b}] = {} vs {w}",
                    ac.get(a, b)
                );
            }
        }
        // Each image's joint (camera, α) marginal.
        assert_eq!(post.images().len(), g);
        for (im, p) in post.images().iter().enumerate() {
            let c = p.covariance();
            let idx = |q: usize| {
                if q < NPOSE {
                    NPOSE * im + q
                } else {
                    NPOSE * g + q - NPOSE
                }
            };
            for a in 0..NPOSE + k {
                for b in 0..NPOSE + k {
                    let w = want(idx(a), idx(b));
                    let scale = (c.get(a, a) * c.get(b, b)).sqrt();
                    assert!(
                        (c.get(a, b) - w).abs() < 1e-4 * scale,
                        "image {im}: cov[{a}][{b}] = {} vs {w}",
                        c.get(a, b)
                    );
                }
            }
            assert_eq!(p.alpha_covariance().as_slice(), ac.as_slice());
        }
        // Three views pin the shape better than any one of them.
        for lm in &sets {
            let single = fitter
                .posterior(lm, &fitter.fit(lm).unwrap(), LandmarkNoise::Fixed(noise))
                .unwrap();
            let tr = |c: &cafm_fit::Covariance| (0..k).map(|a| c.get(a, a)).sum::<f64>();
            assert!(tr(ac) < tr(&single.alpha_covariance()));
        }
    }
}

/// A group of one is the single fit, and its posterior the single posterior (to rounding);
/// the estimated noise divides by Σ_g (2n_g − 6).
#[test]
fn a_group_of_one_has_the_single_posterior() {
    let k = 8;
    let model = synthetic_model(34, 200, k);
    let scheme = random_scheme(35, 200, 13);
    let fitter = Fitter::new(&model, &scheme, FitOptions::default()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(36);
    let alpha = random_alpha(&mut rng, k, 0.05);
    let mut lm = observe(
        &model,
        &scheme,
        &alpha,
        &camera_at(&mut rng, 20.0),
        1.0,
        &mut rng,
    );
    lm.points[3] = None;
    let one = std::slice::from_ref(&lm);
    let fit = fitter.fit_group(one).unwrap();
    for noise in [LandmarkNoise::Fixed(2.0), LandmarkNoise::Estimated] {
        let gp = fitter.group_posterior(one, &fit, noise).unwrap();
        let sp = fitter.posterior(&lm, &fit.images[0], noise).unwrap();
        assert!((gp.noise_sigma() - sp.noise_sigma()).abs() <= 1e-12 * sp.noise_sigma());
        assert_eq!(gp.noise_source(), sp.noise_source());
        let (a, b) = (gp.images()[0].covariance(), sp.covariance());
        for i in 0..a.dim() {
            for j in 0..a.dim() {
                let scale = (b.get(i, i) * b.get(j, j)).sqrt();
                assert!(
                    (a.get(i, j) - b.get(i, j)).abs() <= 1e-8 * scale,
                    "[{i}][{j}]"
                );
            }
        }
    }
    // Two sets with 12 and 13 landmarks: (24 − 6) + (26 − 6) degrees of freedom.
    let lm2 = observe(
        &model,
        &scheme,
        &alpha,
        &camera_at(&mut rng, -20.0),
        1.0,
        &mut rng,
    );
    let two = [lm.clone(), lm2];
    let fit = fitter.fit_group(&two).unwrap();
    let gp = fitter
        .group_posterior(&two, &fit, LandmarkNoise::Estimated)
        .unwrap();
    assert_eq!(
        gp.noise_source(),
        NoiseSource::Estimated {
            degrees_of_freedom: 38
        }
    );
    let e = fitter.group_posterior(&two[..1], &fit, LandmarkNoise::Estimated);
    assert!(e.is_err());
}
