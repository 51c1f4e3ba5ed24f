//! [`calibrate`]: the λ search around the alternation, and the errors before and after.

use cafm_fit::FitOptions;
use cafm_model::{LandmarkNoise, LandmarkScheme, MorphableModel};

use super::alternate::{Run, run_lambda};
use super::options::CalibrateOptions;
use super::prepare::prepare;
use super::result::{Calibration, ErrorSummary, LambdaTrial};
use crate::error::{EvalError, OptionProblem};
use crate::lolo::{EvalOptions, Sample, evaluate_samples, with_threads};
use crate::surface::{combine, dist2};

/// Calibrates `scheme` to the annotations of `samples`: for each landmark, the point on
/// the mean mesh's surface (a triangle and barycentric weights, so a weighted vertex
/// combination) that best predicts the annotations when the landmark is left out.
///
/// Alternates, as FLAME learned its landmark embedding: (1) fit every row without
/// landmark j (eq. 8, the other landmarks with the current scheme), for every j — one
/// leave-one-out pass; (2) move each landmark's point to minimise
/// `Σ_rows |f·Pr·R·X_p(α) + t − u|² / normaliser²` over the triangles within the move
/// limit (for one triangle X_p is linear in the barycentrics, so this is a 2-variable
/// least-squares problem on the triangle, solved exactly); the current definition stays
/// a candidate. Repeat until the training leave-one-out mean stops falling, keeping the
/// best scheme. With `symmetric`, mirror partners share one triangle (mirrored); with
/// `noise`, per-landmark σ from the residuals weigh later fits; over `lambdas`, the λ
/// with the lowest training error wins.
pub fn calibrate(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    noise: Option<&LandmarkNoise>,
    samples: &[Sample],
    options: &CalibrateOptions,
) -> Result<Calibration, EvalError> {
    with_threads(options.threads, || {
        calibrate_inner(model, scheme, noise, samples, options)
    })?
}

fn calibrate_inner(
    model: &MorphableModel,
    scheme: &LandmarkScheme,
    noise: Option<&LandmarkNoise>,
    samples: &[Sample],
    options: &CalibrateOptions,
) -> Result<Calibration, EvalError> {
    let prep = prepare(model, scheme, options)?;
    let base = EvalOptions {
        fit: options.fit,
        normaliser: options.normaliser.clone(),
        noise: noise.cloned(),
        threads: None,
    };
    let before = evaluate_samples(model, scheme, samples, &base)?;
    let lambdas = if options.lambdas.is_empty() {
        vec![options.fit.resolved_lambda(model)]
    } else {
        options.lambdas.clone()
    };
    let mut trials = Vec::new();
    let mut best: Option<(Run, f64)> = None;
    for &lambda in &lambdas {
        let run = run_lambda(&prep, scheme, noise.cloned(), samples, options, lambda)?;
        trials.push(LambdaTrial {
            lambda,
            before: run.sweeps[0],
            after: run.mean,
            sweeps: run.sweeps.clone(),
        });
        if best.as_ref().is_none_or(|(b, _)| run.mean < b.mean) {
            best = Some((run, lambda));
        }
    }
    let Some((run, lambda)) = best else {
        return Err(OptionProblem::NoLambda.into());
    };
    let after_opts = EvalOptions {
        fit: FitOptions {
            lambda: Some(lambda),
            ..options.fit
        },
        noise: run.noise.clone(),
        ..base.clone()
    };
    let after = evaluate_samples(model, &run.scheme, samples, &after_opts)?;
    let mean = model.mean();
    let moved = run
        .scheme
        .landmarks
        .iter()
        .zip(&prep.origin)
        .map(|(l, o)| dist2(&combine(&l.weights, mean), o).sqrt())
        .collect();
    Ok(Calibration {
        scheme: run.scheme,
        noise: run.noise,
        lambda,
        before: ErrorSummary::of(&before),
        after: ErrorSummary::of(&after),
        trials,
        moved,
        max_move: prep.max_move,
        vertex_spacing: prep.spacing,
        rows: samples.len(),
        evaluated_rows: before.evaluated_rows,
    })
}
