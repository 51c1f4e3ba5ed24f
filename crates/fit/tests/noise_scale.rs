//! `Fitter::estimate_noise`: the MAD of the studentised residuals of a dataset's plain fits
//! recovers the landmark noise, and a dataset too small is a clear error.

mod common;

use cafm_fit::{FitError, FitOptions, FitResult, Fitter, Landmarks, LossKind, MIN_NOISE_DOF};
use common::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// `rows` sets with noise `sigma` px, α from the prior eq. 8 implies for that noise and λ
/// (αⱼ ~ N(0, σⱼ²σ²/λ)), and their plain fits.
fn dataset(
    fitter: &Fitter,
    model: &cafm_model::MorphableModel,
    scheme: &cafm_model::LandmarkScheme,
    lambda: f64,
    sigma: f64,
    rows: usize,
    seed: u64,
) -> Vec<(Landmarks, FitResult)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..rows)
        .map(|_| {
            let alpha = prior_alpha(model, lambda, sigma, &mut rng);
            let lm = observe(
                model,
                scheme,
                &alpha,
                &random_camera(&mut rng),
                sigma,
                &mut rng,
            );
            let fit = fitter.fit(&lm).unwrap();
            (lm, fit)
        })
        .collect()
}

/// 1, 2 and 4 px noise at a weak and a stiff prior: the estimate is within 25 % of the
/// truth (the bound), while the plain RMS of the residuals, which the shape
/// partly absorbs, is printed beside it. Eight
/// components: with as many as 2n − 6 the shape absorbs every residual of these strongly
/// observed random models, leaving nothing to estimate from.
#[test]
fn noise_estimate_recovers_known_noise() {
    let model = synthetic_model(41, 300, 8);
    let scheme = random_scheme(42, 300, 13);
    for (lambda, seed) in [(50.0, 43), (3000.0, 44)] {
        let opts = FitOptions {
            lambda: Some(lambda),
            ..FitOptions::default()
        };
        let fitter = Fitter::new(&model, &scheme, opts).unwrap();
        for sigma in [1.0, 2.0, 4.0] {
            let data = dataset(&fitter, &model, &scheme, lambda, sigma, 60, seed);
            let rows: Vec<(&Landmarks, &FitResult)> = data.iter().map(|(l, f)| (l, f)).collect();
            let est = fitter.estimate_noise(&rows).unwrap();
            eprintln!("λ = {lambda}, σ = {sigma}: estimated {}", est.sigma);
            assert!(
                (est.sigma / sigma - 1.0).abs() < 0.25,
                "λ = {lambda}, σ = {sigma}: estimated {} ({} residuals, {:.1} dof)",
                est.sigma,
                est.residuals,
                est.dof
            );
            assert!((est.loss_scale(LossKind::Cauchy) - 3.0 * est.sigma).abs() < 1e-12);
            assert!((est.loss_scale(LossKind::GemanMcClure) - 5.0 * est.sigma).abs() < 1e-12);
            assert_eq!(est.rows, 60);
            let rms = (data.iter().map(|(_, f)| f.rmse * f.rmse / 2.0).sum::<f64>()
                / data.len() as f64)
                .sqrt();
            eprintln!("  plain RMS per coordinate {rms}");
            assert!(est.dof < 26.0 * 60.0);
        }
    }
}

/// A moved point in every fifth row leaves the estimate near the noise (the median
/// ignores it); the RMS does not.
#[test]
fn noise_estimate_ignores_outliers() {
    let model = synthetic_model(45, 300, 8);
    let scheme = random_scheme(46, 300, 13);
    let lambda = 3000.0;
    let opts = FitOptions {
        lambda: Some(lambda),
        ..FitOptions::default()
    };
    let fitter = Fitter::new(&model, &scheme, opts).unwrap();
    let mut data = dataset(&fitter, &model, &scheme, lambda, 2.0, 60, 47);
    for (i, (lm, fit)) in data.iter_mut().enumerate() {
        if i % 5 == 0 {
            let p = lm.points[i % 13].as_mut().unwrap();
            p[0] += 60.0;
            *fit = fitter.fit(lm).unwrap();
        }
    }
    let rows: Vec<(&Landmarks, &FitResult)> = data.iter().map(|(l, f)| (l, f)).collect();
    let est = fitter.estimate_noise(&rows).unwrap();
    eprintln!("outliers: estimated {}", est.sigma);
    assert!((est.sigma / 2.0 - 1.0).abs() < 0.25, "{}", est.sigma);
}

/// One row of 5 landmarks has about 10 − 6 − (shape) residual degrees of freedom, below
/// [`MIN_NOISE_DOF`]: a typed error, not a guess. No rows at all is the same error.
#[test]
fn too_small_a_dataset_is_an_error() {
    let model = synthetic_model(48, 300, 30);
    let scheme = random_scheme(49, 300, 5);
    let fitter = Fitter::new(&model, &scheme, FitOptions::default()).unwrap();
    let lambda = fitter.lambda(&FitOptions::default());
    let data = dataset(&fitter, &model, &scheme, lambda, 1.0, 1, 50);
    let rows: Vec<(&Landmarks, &FitResult)> = data.iter().map(|(l, f)| (l, f)).collect();
    for rows in [&rows[..], &[]] {
        match fitter.estimate_noise(rows) {
            Err(FitError::TooFewResiduals { dof, needed }) => {
                assert!(dof < needed && needed == MIN_NOISE_DOF, "{dof} {needed}");
            }
            other => panic!("expected TooFewResiduals, got {other:?}"),
        }
    }
    // A fit of another fitter's size is refused.
    let other = Fitter::new(&model, &random_scheme(51, 300, 13), FitOptions::default()).unwrap();
    let e = other.estimate_noise(&rows).unwrap_err();
    assert!(matches!(e, FitError::Options { .. }), "{e}");
}
