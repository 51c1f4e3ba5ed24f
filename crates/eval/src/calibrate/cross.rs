//! K-fold cross-validation of [`calibrate`](super::calibrate).

use cafm_fit::FitOptions;
use cafm_model::{LandmarkNoise, LandmarkScheme, MorphableModel};

use super::options::CalibrateOptions;
use super::result::ErrorSummary;
use super::run::calibrate;
use crate::error::{EvalError, OptionProblem};
use crate::lolo::{EvalOptions, EvalReport, Sample, evaluate_samples};

/// The result of [`cross_validate`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CrossValidation {
    /// Number of folds.
    pub folds: usize,
    /// Held-out error of the input scheme (base λ), pooled over the folds.
    pub before: ErrorSummary,
    /// Held-out error of each fold's calibrated scheme (its λ and noise), pooled.
    pub after: ErrorSummary,
    /// λ chosen in each fold.
    pub lambdas: Vec<f64>,
}

fn pooled(reports: &[EvalReport]) -> ErrorSummary {
    let names = reports
        .first()
        .map(|r| r.landmarks.clone())
        .unwrap_or_default();
    let mut by = vec![(0.0, 0usize); names.len()];
    let (mut s, mut n) = (0.0, 0usize);
    for r in reports {
        for row in &r.per_row {
            for (j, e) in row.errors.iter().enumerate() {
                if let Some(e) = e {
                    by[j].0 += e;
                    by[j].1 += 1;
                    s += e;
                    n += 1;
                }
            }
        }
    }
    ErrorSummary {
        mean: s / n.max(1) as f64,
        per_landmark: names
            .into_iter()
            .zip(by)
            .map(|(name, (s, n))| (name, s / n.max(1) as f64))
            .collect(),
    }
}

/// K-fold cross-validation of [`calibrate`]: row i is held out in fold `i mod K`; each
/// fold calibrates on the other rows and evaluates the held-out rows with the input
/// scheme and with the calibrated one.
pub fn cross_validate(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    noise: Option<&LandmarkNoise>,
    samples: &[Sample],
    folds: usize,
    options: &CalibrateOptions,
) -> Result<CrossValidation, EvalError> {
    if folds < 2 || folds > samples.len() {
        return Err(OptionProblem::Folds {
            folds,
            rows: samples.len(),
        }
        .into());
    }
    let mut before = Vec::new();
    let mut after = Vec::new();
    let mut lambdas = Vec::new();
    for f in 0..folds {
        let (mut train, mut test) = (Vec::new(), Vec::new());
        for (i, s) in samples.iter().enumerate() {
            if i % folds == f {
                test.push(s.clone());
            } else {
                train.push(s.clone());
            }
        }
        let cal = calibrate(model, scheme, noise, &train, options)?;
        let base = EvalOptions {
            fit: options.fit,
            normaliser: options.normaliser.clone(),
            noise: noise.cloned(),
            threads: options.threads,
        };
        before.push(evaluate_samples(model, scheme, &test, &base)?);
        let opts = EvalOptions {
            fit: FitOptions {
                lambda: Some(cal.lambda),
                ..options.fit
            },
            noise: cal.noise.clone(),
            ..base
        };
        after.push(evaluate_samples(model, &cal.scheme, &test, &opts)?);
        lambdas.push(cal.lambda);
    }
    Ok(CrossValidation {
        folds,
        before: pooled(&before),
        after: pooled(&after),
        lambdas,
    })
}
