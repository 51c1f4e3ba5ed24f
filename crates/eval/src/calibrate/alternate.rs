//! The alternation at one λ: a leave-one-out pass, then the most helpful move, until the
//! training error stops falling; with `noise`, again under the estimated noise.

use cafm_fit::FitOptions;
use cafm_model::{LandmarkNoise, LandmarkScheme};
use rayon::prelude::*;

use super::options::CalibrateOptions;
use super::prepare::Prepared;
use super::update::{Move, Observations, groups, observations, update_group};
use crate::error::EvalError;
use crate::lolo::{Engine, EvalOptions, LeftOut, RowEval, Sample};

fn summary_mean(rows: &[(RowEval, Vec<Option<LeftOut>>)]) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for (r, _) in rows {
        for e in r.errors.iter().flatten() {
            s += e;
            n += 1;
        }
    }
    if n == 0 { f64::NAN } else { s / n as f64 }
}

/// Per-landmark σⱼ = RMS of landmark j's normalised leave-one-out errors, scaled so that
/// the mean of `1/σⱼ²` is 1 (λ keeps its meaning).
fn estimate_noise(rows: &[(RowEval, Vec<Option<LeftOut>>)], n: usize) -> Option<LandmarkNoise> {
    let mut s2 = vec![0.0; n];
    let mut c = vec![0usize; n];
    for (r, _) in rows {
        for (j, e) in r.errors.iter().enumerate() {
            if let Some(e) = e {
                s2[j] += e * e;
                c[j] += 1;
            }
        }
    }
    if c.contains(&0) {
        return None;
    }
    let sigma: Vec<f64> = s2
        .iter()
        .zip(&c)
        .map(|(s, &k)| (s / k as f64).sqrt())
        .collect();
    if sigma.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
        return None;
    }
    let mean_w = sigma.iter().map(|s| 1.0 / (s * s)).sum::<f64>() / n as f64;
    let scale = mean_w.sqrt();
    Some(LandmarkNoise {
        sigma: sigma.iter().map(|s| s * scale).collect(),
    })
}

/// The best scheme one λ reached and the training means on the way.
pub(super) struct Run {
    /// The best scheme.
    pub(super) scheme: LandmarkScheme,
    /// Its noise, if estimated.
    pub(super) noise: Option<LandmarkNoise>,
    /// Its training leave-one-out mean.
    pub(super) mean: f64,
    /// The mean after each sweep (the first is the start scheme's).
    pub(super) sweeps: Vec<f64>,
}

/// Alternation at one λ: leave-one-out pass, move every point, until the training mean
/// stops falling; then (with `noise`) weigh by the estimated noise and alternate again.
pub(super) fn run_lambda(
    prep: &Prepared<'_>,
    start: &LandmarkScheme,
    start_noise: Option<LandmarkNoise>,
    samples: &[Sample],
    options: &CalibrateOptions,
    lambda: f64,
) -> Result<Run, EvalError> {
    let eval_opts = |noise: Option<LandmarkNoise>| EvalOptions {
        fit: FitOptions {
            lambda: Some(lambda),
            ..options.fit
        },
        normaliser: options.normaliser.clone(),
        noise,
        threads: None,
    };
    let n = start.len();
    let groups = groups(prep, n);
    let mut scheme = start.clone();
    let mut noise = start_noise;
    let mut sweeps = Vec::new();
    let mut best: Option<(LandmarkScheme, Option<LandmarkNoise>, f64)> = None;
    for round in 0..3 {
        let opts = eval_opts(noise.clone());
        let mut stale = 0;
        for _ in 0..options.max_sweeps * groups.len() {
            // One leave-one-out pass of the current scheme: its training error, and the
            // fits every move is computed from.
            let pass = Engine::new(prep.model, &scheme, &opts)?.rows(samples, true);
            let mean = summary_mean(&pass);
            sweeps.push(mean);
            if best.as_ref().is_none_or(|b| mean < b.2 * (1.0 - 1e-9)) {
                best = Some((scheme.clone(), noise.clone(), mean));
                stale = 0;
            } else {
                stale += 1;
                if stale == 3 {
                    break;
                }
            }
            // Greedy: only the group whose move helps most (relatively) moves, then
            // everything is refitted. The leave-one-out error hardly changes when all
            // points drift together (the camera absorbs it), and wrong points spoil the
            // fits that predict right ones; moving one point at a time, wrong ones first,
            // keeps right points where they are.
            let obs: Vec<Observations<'_>> =
                (0..n).map(|j| observations(j, samples, &pass)).collect();
            let moves: Vec<Move> = groups
                .par_iter()
                .map(|g| update_group(prep, &scheme, g, &obs, options.significance))
                .collect();
            let Some((g, m)) = groups
                .iter()
                .zip(moves)
                .filter(|(_, m)| m.significant)
                .max_by(|a, b| a.1.gain.total_cmp(&b.1.gain))
            else {
                break;
            };
            for (&(j, _), w) in g.iter().zip(m.defs) {
                scheme.landmarks[j].weights = w;
            }
        }
        if !options.noise || round == 2 {
            break;
        }
        // The points have settled for this noise: estimate it from the best scheme's
        // residuals and alternate again with it.
        let Some((bs, _, _)) = best.clone() else {
            break;
        };
        let b_pass = Engine::new(prep.model, &bs, &opts)?.rows(samples, false);
        match estimate_noise(&b_pass, n) {
            Some(nz) if Some(&nz) != noise.as_ref() => {
                scheme = bs;
                noise = Some(nz);
            }
            _ => break,
        }
    }
    let (scheme, noise, mean) = best.unwrap_or((start.clone(), None, f64::NAN));
    Ok(Run {
        scheme,
        noise,
        mean,
        sweeps,
    })
}
